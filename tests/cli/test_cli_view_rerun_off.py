"""Issue 16: ``RERUN=off radarlab view SESSION --rrd out.rrd`` writes the file it was asked for
(RERUN=off disables rerun's SDK, which used to fail with "No application id found")."""

from __future__ import annotations

from pathlib import Path

from radarlab.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_rrd_is_written_with_rerun_off(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RERUN", "off")
    out = tmp_path / "out.rrd"
    assert main(["view", str(ROOT / "fixtures" / "anechoic-radar-b"), "--rrd", str(out)]) == 0
    assert out.stat().st_size > 1000 and out.read_bytes()[:3] == b"RRF"
    assert "Error" not in capsys.readouterr().err
    import os

    assert os.environ["RERUN"] == "off"  # restored for the rest of the process
