"""Starting rerun viewers for a written ``.rrd``: the native viewer where a display exists, or
the web viewer served on the loopback interface only (:func:`serve_rrd`); and the same server
started empty for a recording streamed into it live (:func:`serve_live`, ``radarlab live
--serve``).

The web viewer is served by the ``rerun`` binary shipped in the rerun-sdk wheel with
``--bind 127.0.0.1``: in rerun-sdk 0.41 ``rr.serve_grpc`` and ``rr.serve_web_viewer`` take no
bind address and listen on 0.0.0.0 (checked with ``ss -ltn``), which would expose the
recording to the network. rerun's own usage analytics follow the user's ``rerun analytics``
setting (they are off where ``CI`` is set).

The server never outlives radarlab: it is started with ``PR_SET_PDEATHSIG`` (Linux; it gets
SIGTERM when radarlab dies, even by SIGKILL), :func:`wait_until_interrupted` turns SIGTERM and
SIGHUP into a clean stop as Ctrl-C already was, and an ``atexit`` hook stops it on any other
exit.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from radarlab.children import die_with_parent
from radarlab.errors import InputError

__all__ = [
    "ServedViewer",
    "free_port",
    "has_display",
    "rerun_binary",
    "serve_live",
    "serve_rrd",
    "spawn_viewer",
    "wait_until_interrupted",
]

LOOPBACK = "127.0.0.1"


def has_display() -> bool:
    """True when an X11 or Wayland display is available ($DISPLAY / $WAYLAND_DISPLAY)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_binary() -> Path:
    """The real ``rerun`` viewer binary (not the Python wrapper script, whose death would leave
    the server running)."""
    try:
        import rerun_cli

        candidate = Path(rerun_cli.__file__).parent / "rerun"
        if candidate.is_file():
            return candidate
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise InputError("the rerun viewer binary was not found", fix="pip install 'rerun-sdk>=0.41,<0.42'")
    return Path(found)


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port that is free on ``host`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


@dataclass
class ServedViewer:
    """A running web-viewer server (a child process we started) and its URLs."""

    process: subprocess.Popen
    web_port: int
    grpc_port: int
    log: Any = None  # the server's stdout/stderr (a temporary file)

    def log_tail(self, n_bytes: int = 400) -> str:
        """The last ``n_bytes`` of the server's log."""
        if self.log is None:
            return ""
        self.log.flush()
        self.log.seek(0, os.SEEK_END)
        size = self.log.tell()
        self.log.seek(max(0, size - n_bytes))
        text = self.log.read().decode("utf-8", "replace")
        return re.sub(r"\x1b\[[0-9;]*m", "", text).strip()  # without the terminal colours

    @property
    def grpc_url(self) -> str:
        """The gRPC proxy's address (what an SDK connects to and a viewer reads from)."""
        return f"rerun+http://{LOOPBACK}:{self.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return f"http://{LOOPBACK}:{self.web_port}/?url={urllib.parse.quote(self.grpc_url, safe='')}"

    def stop(self, timeout_s: float = 5.0) -> None:
        """Terminate the server (only this child process)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=timeout_s)
        if self.log is not None:
            self.log.close()
            self.log = None


def _wait_listening(port: int, proc: subprocess.Popen, timeout_s: float) -> None:
    """Wait until our server answers HTTP on ``port`` (a bare TCP connect could be answered by
    some other program holding the port)."""
    deadline = time.monotonic() + timeout_s
    url = f"http://{LOOPBACK}:{port}/"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the rerun web viewer exited with code {proc.returncode} before serving")
        try:
            with urllib.request.urlopen(url, timeout=0.5) as resp:
                if resp.status == 200 and proc.poll() is None:
                    return
        except (OSError, ValueError):
            pass
        time.sleep(0.1)
    raise RuntimeError(f"the rerun web viewer did not answer on {url} within {timeout_s:.0f} s")


def serve_rrd(
    rrd_path: str | Path,
    *,
    web_port: int | None = None,
    grpc_port: int | None = None,
    server_memory_limit: str = "25%",
    startup_timeout_s: float = 30.0,
) -> ServedViewer:
    """Serve ``rrd_path`` in the web viewer on 127.0.0.1 only; returns once it listens.
    Stop it with :meth:`ServedViewer.stop`."""
    path = Path(rrd_path)
    if not path.is_file():
        raise InputError("no such .rrd file", path=path)
    return _serve(
        [str(path)],
        web_port=web_port,
        grpc_port=grpc_port,
        server_memory_limit=server_memory_limit,
        startup_timeout_s=startup_timeout_s,
    )


def serve_live(
    *,
    web_port: int | None = None,
    grpc_port: int | None = None,
    server_memory_limit: str = "25%",
    startup_timeout_s: float = 30.0,
) -> ServedViewer:
    """An empty gRPC server plus the web viewer, both on 127.0.0.1 only, for a recording
    streamed live into it (``RecordingStream.connect_grpc(served.grpc_url)``); returns once it
    listens. The same hardening as :func:`serve_rrd`: the server dies with its parent (even by
    SIGKILL) and is stopped at exit. The server buffers up to ``server_memory_limit`` for
    viewers that connect late (oldest data dropped beyond it). Stop it with
    :meth:`ServedViewer.stop`."""
    return _serve(
        [],
        web_port=web_port,
        grpc_port=grpc_port,
        server_memory_limit=server_memory_limit,
        startup_timeout_s=startup_timeout_s,
    )


def _serve(
    inputs: list[str],
    *,
    web_port: int | None,
    grpc_port: int | None,
    server_memory_limit: str,
    startup_timeout_s: float,
) -> ServedViewer:
    """Start ``rerun --serve-web`` on 127.0.0.1 (its gRPC proxy and the web viewer) with
    ``inputs`` (none: an empty proxy that SDKs stream into), as a child that dies with us."""
    web = web_port or free_port()
    grpc = grpc_port or free_port()
    cmd = [
        str(rerun_binary()),
        "--serve-web",
        "--bind",
        LOOPBACK,
        "--port",
        str(grpc),
        "--web-viewer-port",
        str(web),
        "--server-memory-limit",
        server_memory_limit,
        *inputs,
    ]
    # the server's log goes to a file, not a pipe nobody reads (a full pipe would stall it)
    log = tempfile.TemporaryFile(prefix="radarlab-rerun-serve-")
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, preexec_fn=_die_with_parent(os.getpid())
    )
    served = ServedViewer(process=proc, web_port=web, grpc_port=grpc, log=log)
    atexit.register(served.stop)
    try:
        _wait_listening(web, proc, startup_timeout_s)
    except RuntimeError as err:
        tail = served.log_tail()
        served.stop()
        raise RuntimeError(f"{err}; its log ends: {tail}") from None
    except BaseException:
        served.stop()
        raise
    return served


def _die_with_parent(parent_pid: int) -> Callable[[], None]:
    """A ``preexec_fn`` that makes the child receive SIGTERM when its parent dies
    (:func:`radarlab.children.die_with_parent`)."""
    return functools.partial(die_with_parent, parent_pid, signal.SIGTERM)


class _Stop(Exception):
    """Raised by the SIGTERM / SIGHUP handler inside :func:`wait_until_interrupted`."""


def wait_until_interrupted(
    served: ServedViewer, *, duration_s: float | None = None, sleep: Callable[[float], None] = time.sleep
) -> None:
    """Block until Ctrl-C, SIGTERM or SIGHUP (or ``duration_s`` seconds, or the server exits),
    then stop the server. A SIGTERM / SIGHUP is re-delivered afterwards with its previous
    handler, so radarlab still ends as that signal asks."""
    start = time.monotonic()
    received: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        received.append(signum)
        raise _Stop

    previous: dict[int, Any] = {}
    with contextlib.suppress(ValueError):  # only the main thread may set handlers
        for sig in (signal.SIGTERM, signal.SIGHUP):
            previous[sig] = signal.signal(sig, handler)
    try:
        while served.process.poll() is None:
            if duration_s is not None and time.monotonic() - start >= duration_s:
                break
            sleep(0.2)
    except (KeyboardInterrupt, _Stop):
        pass
    finally:
        served.stop()
        for sig, old in previous.items():
            signal.signal(sig, old)
    if received:
        os.kill(os.getpid(), received[0])


def spawn_viewer(rrd_path: str | Path) -> subprocess.Popen:
    """Open ``rrd_path`` in the native viewer, detached (it outlives this process)."""
    path = Path(rrd_path)
    if not path.is_file():
        raise InputError("no such .rrd file", path=path)
    return subprocess.Popen(
        [str(rerun_binary()), str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
