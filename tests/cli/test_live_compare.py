"""Issue 19, end to end: a bundled Radar A capture replayed (``radarlab replay``) into
``radarlab live`` on loopback, with the source session's set-up (``--setup``: receiver,
targets, interferers, layout) and its activation plan as the operator's marks file
(``--marks``), becomes a session on which ``radarlab compare`` gives the very measured numbers
it gives on the source: the same measured curves (every variable, every step) and the same
measured headline, and the same mitigation evaluation; and, since the twin depends on the
set-up alone, which the live session copied, the same twin and agreement. The twin runs 8
frames per step (its cost is then that of the measurement); the two compares cannot share
cache entries (their keys include the whole manifest text). About 50 s."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import xarray as xr
from _procs import child_env, free_udp_port

from ingest.manifest import load_session
from radarlab.cli import main
from radarlab.io import read_netcdf

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "fixtures" / "field-radar-a"


def _live_session(tmp: Path) -> Path:
    """``radarlab live`` receiving ``radarlab replay`` of the source; returns the session."""
    marks = tmp / "plan.marks"
    marks.write_text(
        "# the source session's plan, as the operator marks it\n"
        + "".join(
            f"{st.start_frame} on {' '.join(map(str, st.active))}\n"
            for st in load_session(SOURCE).activation
            if st.active
        )
    )
    out = tmp / "live-session"
    port = free_udp_port()
    cmd = [sys.executable, "-m", "radarlab.cli", "live", "--config", str(SOURCE / "profile.cfg"), "-o", str(out),
           "--port", str(port), "--setup", str(SOURCE / "session.toml"), "--marks", str(marks), "--no-keys",
           "--idle-stop", "1.5", "--duration", "120", "--json"]  # fmt: skip
    live = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, env=child_env()
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(b.decode() for b in live.stderr), daemon=True).start()
    try:
        deadline = time.monotonic() + 90
        while not any("receiving on udp" in ln for ln in lines):
            assert live.poll() is None and time.monotonic() < deadline, "live did not start: " + "".join(
                lines
            )
            time.sleep(0.05)
        sent = subprocess.run(
            [
                sys.executable,
                "-m",
                "radarlab.cli",
                "replay",
                str(SOURCE),
                "--to",
                f"127.0.0.1:{port}",
                "--rate",
                "x4",
            ],  # fmt: skip
            env=child_env(),
            capture_output=True,
            timeout=120,
        )
        assert sent.returncode == 0, sent.stderr.decode()
        stdout, _ = live.communicate(timeout=120)
    finally:
        if live.poll() is None:
            live.kill()
            live.wait(timeout=10)
    assert live.returncode == 0, "".join(lines)
    result = json.loads(stdout.decode().strip().splitlines()[-1])
    assert result["stopped_by"] == "idle" and not result["partial"]
    return out


def _compare(session: Path, out: Path, cache: Path, capsys) -> dict:
    code = main(["compare", str(session), "--twin-frames-per-step", "8", "-o", str(out), "--cache-dir", str(cache),
                 "--json"])  # fmt: skip
    assert code == 0
    return json.loads(capsys.readouterr().out)


def test_compare_on_a_live_session_gives_the_numbers_of_the_source(tmp_path, capsys):
    live = _live_session(tmp_path)
    s_live, s_src = load_session(live), load_session(SOURCE)
    assert [(st.start_frame, st.active) for st in s_live.activation] == [
        (st.start_frame, st.active) for st in s_src.activation
    ]
    assert s_live.targets == s_src.targets and s_live.interferers == s_src.interferers
    cache = tmp_path / "cache"
    got = _compare(live, tmp_path / "report-live", cache, capsys)
    want = _compare(SOURCE, tmp_path / "report-source", cache, capsys)
    assert got["headline"]["measured"] == want["headline"]["measured"]
    # the twin depends on the set-up alone, which the live session copied: the same too
    assert got["headline"]["simulated"] == want["headline"]["simulated"]
    assert got["agreement"] == want["agreement"] and got["verdict"] == want["verdict"]
    for name in ("curves_measured.nc", "curves_mitigation.nc", "curves_simulated.nc"):
        a = read_netcdf(tmp_path / "report-live" / name).load()
        b = read_netcdf(tmp_path / "report-source" / name).load()
        assert set(a.data_vars) == set(b.data_vars) and a.sizes["step"] == len(s_src.activation)
        xr.testing.assert_equal(a, b)  # the same numbers, to the bit
