"""Run radarlab's command line in a child process under a data-segment limit (RLIMIT_DATA) and
read back its peak private memory: what the bounded-memory tests of process and compare measure."""

from __future__ import annotations

import os
import subprocess
import sys

#: the child: the limit, a thread sampling RssAnon every 20 ms (private, anonymous memory; the
#: file pages of a memory-mapped capture are shared and not counted), then radarlab's main()
CHILD = """
import resource, sys, threading, time
resource.setrlimit(resource.RLIMIT_DATA, ({limit}, {limit}))
peak = [0]
def watch():
    while True:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("RssAnon:"):
                    peak[0] = max(peak[0], int(line.split()[1]))
        time.sleep(0.02)
threading.Thread(target=watch, daemon=True).start()
from radarlab.cli import main
rc = main(sys.argv[1:])
print("MAXRSS_KIB", peak[0], file=sys.stderr)
sys.exit(rc)
"""


def clean_env() -> dict[str, str]:
    """The child's environment: only what locates Python and radarlab (variables other tests
    set, e.g. for dask or rerun, must not change what is measured)."""
    keep = ("PATH", "HOME", "PYTHONPATH", "LANG", "TMPDIR", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
    return {k: os.environ[k] for k in keep if k in os.environ}


def run_cli_limited(args: list[str], limit_bytes: int, *, timeout_s: float = 900) -> tuple[int, str]:
    """``radarlab ARGS`` in a child under a ``limit_bytes`` data limit: (peak private memory in
    bytes, stderr). Fails the test if the command fails."""
    res = subprocess.run(
        [sys.executable, "-c", CHILD.format(limit=int(limit_bytes)), *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=clean_env(),
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return int(res.stderr.rsplit("MAXRSS_KIB", 1)[1].split()[0]) * 1024, res.stderr
