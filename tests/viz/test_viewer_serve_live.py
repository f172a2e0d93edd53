"""``radarlab.viz.viewer.serve_live`` (the server of ``radarlab live --serve``) is
``serve_rrd``'s server started empty: the same command but no recording, 127.0.0.1 only, and
it dies with its parent even on SIGKILL. A stand-in for the rerun binary (a tiny HTTP server
that writes its arguments and pid) keeps this fast and independent of rerun being installed;
tests/cli/test_live_serve.py runs the real binary."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from _procs import alive

import radarlab.viz.viewer as viewer

ROOT = Path(__file__).resolve().parents[2]

FAKE_RERUN = textwrap.dedent(
    """\
    #!{python}
    import http.server, json, os, sys
    args = sys.argv[1:]
    bind = args[args.index("--bind") + 1]
    port = int(args[args.index("--web-viewer-port") + 1])
    with open(os.environ["FAKE_RERUN_INFO"], "w") as fh:
        json.dump({{"pid": os.getpid(), "args": args}}, fh)
    http.server.HTTPServer((bind, port), http.server.SimpleHTTPRequestHandler).serve_forever()
    """
)


@pytest.fixture()
def fake(tmp_path, monkeypatch):
    binary = tmp_path / "rerun"
    binary.write_text(FAKE_RERUN.format(python=sys.executable))
    binary.chmod(0o755)
    info = tmp_path / "info.json"
    monkeypatch.setenv("FAKE_RERUN_INFO", str(info))
    monkeypatch.setattr(viewer, "rerun_binary", lambda: binary)
    return binary, info


def test_serve_live_is_serve_rrd_without_a_recording(fake, tmp_path):
    _, info = fake
    served = viewer.serve_live()
    try:
        live = json.loads(info.read_text())
        assert served.process.pid == live["pid"]
        args = live["args"]
        assert args[args.index("--bind") + 1] == "127.0.0.1" and "--serve-web" in args
        assert args[args.index("--port") + 1] == str(served.grpc_port)
        assert args[-1] == "25%"  # the last option's value: no recording after it
        assert served.grpc_url == f"rerun+http://127.0.0.1:{served.grpc_port}/proxy"
        assert served.url.startswith(f"http://127.0.0.1:{served.web_port}/?url=rerun%2Bhttp")
    finally:
        served.stop()
    assert served.process.poll() is not None
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"RRF2")
    served = viewer.serve_rrd(rrd)
    try:
        args = json.loads(info.read_text())["args"]
        assert args[-1] == str(rrd) and len(args) == len(live["args"]) + 1
        assert [a for a in args if a.startswith("--")] == [a for a in live["args"] if a.startswith("--")]
    finally:
        served.stop()


PARENT = textwrap.dedent(
    """\
    import sys, time
    from pathlib import Path
    import radarlab.viz.viewer as viewer
    viewer.rerun_binary = lambda: Path(sys.argv[1])
    served = viewer.serve_live()
    print("serving", flush=True)
    time.sleep(120)
    """
)


def test_serve_live_dies_with_its_parent_on_sigkill(fake):
    binary, info = fake
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(binary)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout.readline().strip() == "serving"
        pid = json.loads(info.read_text())["pid"]
        assert alive(pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        end = time.monotonic() + 15
        while alive(pid) and time.monotonic() < end:
            time.sleep(0.05)
        assert not alive(pid), "the live server outlived its SIGKILLed parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        if info.exists():
            pid = json.loads(info.read_text())["pid"]
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
