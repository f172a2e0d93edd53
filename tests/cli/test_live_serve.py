"""``radarlab live --serve`` with the real rerun binary: the server it starts is the viewer's
hardened one (:func:`radarlab.viz.viewer.serve_live`). Every socket the rerun process listens
on is bound to 127.0.0.1; the frames the monitor processed reach the server (a second client
reads the server's stream back and finds one noise-floor row per processed frame); and no
rerun process is left after SIGTERM of radarlab (the clean end) or after SIGKILL (the server
gets its parent-death signal). Skips where the rerun binary is absent."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from _procs import alive, child_env, free_udp_port, wait_gone

from radarlab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
FIELD = ROOT / "fixtures" / "field-radar-a"


def _rerun() -> Path:
    try:
        from radarlab.viz.viewer import rerun_binary

        return rerun_binary()
    except (ImportError, InputError) as err:
        pytest.skip(f"the rerun viewer binary is not installed ({err})")


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(fd))
        if m:
            inodes.add(m.group(1))
    found = []
    for table, v6 in (("tcp", False), ("tcp6", True)):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] != "0A" or cols[9] not in inodes:  # 0A: LISTEN
                continue
            addr_hex, port_hex = cols[1].split(":")
            raw = bytes.fromhex(addr_hex)
            if v6:
                raw = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                addr = socket.inet_ntop(socket.AF_INET6, raw)
            else:
                addr = socket.inet_ntop(socket.AF_INET, raw[::-1])
            found.append((addr, int(port_hex, 16)))
    return found


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


def _start_live(out: Path, port: int) -> tuple[subprocess.Popen, list[str], str]:
    cmd = [sys.executable, "-m", "radarlab.cli", "live", "--config", str(FIELD / "profile.cfg"), "-o", str(out),
           "--port", str(port), "--setup", str(FIELD / "session.toml"), "--no-keys", "--serve",
           "--duration", "60", "--json"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, env=child_env()
    )
    lines: list[str] = []

    def read() -> None:
        for raw in proc.stderr:
            lines.append(raw.decode())

    threading.Thread(target=read, daemon=True).start()
    deadline = time.monotonic() + 90
    while not any("receiving on udp" in ln for ln in lines):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("radarlab live --serve did not start: " + "".join(lines))
        time.sleep(0.05)
    url = next(ln for ln in lines if ln.startswith("live viewer: ")).split(": ", 1)[1].strip()
    return proc, lines, url


def _replay(port: int) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "radarlab.cli",
        "replay",
        str(FIELD),
        "--to",
        f"127.0.0.1:{port}",
        "--rate",
        "x4",
    ]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=child_env())


def _noise_floor_rows(rerun: Path, rrd: Path) -> int:
    printed = subprocess.run(
        [str(rerun), "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    # the Scalars rows only (the series' static SeriesLines style is a row of its own)
    pattern = r"with (\d+) rows .* - /series/db/noise_floor - data columns: \[Scalars:scalars\]"
    return sum(int(m.group(1)) for m in re.finditer(pattern, printed))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_live_serve_is_loopback_only_gets_the_data_and_dies_with_radarlab(tmp_path, sig):
    rerun = _rerun()
    port = free_udp_port()
    proc, lines, url = _start_live(tmp_path / "s", port)
    reader = None
    server_pid = None
    try:
        grpc_port = int(re.search(r"%3A(\d+)%2Fproxy", url).group(1))
        web_port = int(re.search(r"http://127\.0\.0\.1:(\d+)/", url).group(1))
        kids = [c for c in _children(proc.pid) if "rerun" in Path(f"/proc/{c}/cmdline").read_text()]
        assert len(kids) == 1, kids
        server_pid = kids[0]
        listening = _listening(server_pid)
        assert {p for _, p in listening} >= {grpc_port, web_port}
        assert {a for a, _ in listening} == {"127.0.0.1"}, listening  # never 0.0.0.0 or ::
        # a second client reads the server's stream back while the monitor logs into it
        reader = subprocess.Popen(
            [
                str(rerun),
                "download",
                "-o",
                str(tmp_path / "back"),
                f"rerun+http://127.0.0.1:{grpc_port}/proxy",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        sender = _replay(port)
        if sig == signal.SIGKILL:
            time.sleep(1.0)  # mid-stream
            proc.kill()
            proc.wait(timeout=30)
            sender.wait(timeout=60)
            assert wait_gone(server_pid), f"rerun {server_pid} outlived radarlab after SIGKILL"
            assert _port_free(grpc_port) and _port_free(web_port)
            return
        assert sender.wait(timeout=60) == 0, sender.stderr.read().decode()
        time.sleep(1.0)  # the frames after the last packet's reorder window
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0, "".join(lines)
        result = json.loads(out.decode().strip().splitlines()[-1])
        assert result["stopped_by"].startswith("SIGTERM")
        assert wait_gone(server_pid), f"rerun {server_pid} outlived radarlab after SIGTERM"
        assert _port_free(grpc_port) and _port_free(web_port)
        try:
            reader.wait(timeout=10)  # its stream ended with the server
        except subprocess.TimeoutExpired:
            reader.terminate()
            reader.wait(timeout=10)
        back = sorted((tmp_path / "back").glob("*.rrd"))
        assert len(back) == 1
        assert result["frames_processed"] > 0
        assert _noise_floor_rows(rerun, back[0]) == result["frames_processed"]
    finally:
        for p in (proc, reader):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)
        if server_pid is not None and alive(server_pid):
            os.kill(server_pid, signal.SIGKILL)
