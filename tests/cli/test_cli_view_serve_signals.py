"""Issue 16, class 6: the web-viewer server of ``view --serve`` never outlives radarlab -- not
after SIGTERM, SIGHUP or SIGKILL of radarlab -- and listens on 127.0.0.1 only.

A stand-in for the rerun binary (a tiny HTTP server that records its pid and bind address)
keeps the test fast and independent of rerun's start-up time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from _procs import alive, wait_gone

ROOT = Path(__file__).resolve().parents[2]

FAKE_RERUN = textwrap.dedent(
    """\
    #!{python}
    import http.server, os, sys
    args = sys.argv[1:]
    bind = args[args.index("--bind") + 1]
    port = int(args[args.index("--web-viewer-port") + 1])
    open(os.environ["FAKE_RERUN_INFO"], "w").write(f"{{os.getpid()}} {{bind}}")
    http.server.HTTPServer((bind, port), http.server.SimpleHTTPRequestHandler).serve_forever()
    """
)

PARENT = textwrap.dedent(
    """\
    import sys
    from pathlib import Path
    import radarlab.viz.viewer as viewer
    viewer.rerun_binary = lambda: Path(sys.argv[1])
    served = viewer.serve_rrd(sys.argv[2])
    print("serving", flush=True)
    viewer.wait_until_interrupted(served)
    """
)


@pytest.fixture()
def fake(tmp_path):
    binary = tmp_path / "rerun"
    binary.write_text(FAKE_RERUN.format(python=sys.executable))
    binary.chmod(0o755)
    rrd = tmp_path / "view.rrd"
    rrd.write_bytes(b"RRF2")
    return binary, rrd, tmp_path / "info"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGKILL])
def test_the_server_dies_with_radarlab(fake, sig):
    binary, rrd, info = fake
    env = {**os.environ, "FAKE_RERUN_INFO": str(info), "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(binary), str(rrd)], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout.readline().strip() == "serving"
        child_pid, bind = info.read_text().split()
        assert bind == "127.0.0.1"
        assert alive(int(child_pid))
        parent.send_signal(sig)
        parent.wait(timeout=30)
        assert parent.returncode == -sig  # radarlab still ends as the signal asks
        assert wait_gone(int(child_pid)), f"the server {child_pid} outlived radarlab after {sig.name}"
    finally:
        if parent.poll() is None:
            parent.kill()
        if info.exists():
            pid = int(info.read_text().split()[0])
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
