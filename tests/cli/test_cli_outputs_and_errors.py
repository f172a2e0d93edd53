"""Issue 16, classes 2, 3 and 5: outputs written as a unit and never onto an input; stale
temporary files of killed runs cleaned up; every error one capped line from ``main()``."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from radarlab.cli import main
from radarlab.errors import MAX_ERROR_CHARS, InputError
from radarlab.io import STALE_AFTER_S, atomic_folder, check_output, remove_stale_parts, write_netcdf

ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------------------ folder swap
def _old_report(folder: Path) -> None:
    folder.mkdir()
    (folder / "report.html").write_text("<html>old</html>")
    (folder / "metrics.json").write_text('{"old": 1}')
    (folder / "curves_cr20.nc").write_text("old curve")
    (folder / "notes.txt").write_text("the user's own")


def test_the_folder_is_swapped_in_as_a_unit(tmp_path):
    out = tmp_path / "report"
    _old_report(out)
    with atomic_folder(out, owned=("report.html", "metrics.json", "curves_*.nc")) as tmp:
        assert tmp.parent == out.parent and tmp.name.startswith(".report.pid")
        (tmp / "report.html").write_text("<html>new</html>")
        (tmp / "metrics.json").write_text('{"new": 1}')
        assert (out / "report.html").read_text() == "<html>old</html>"  # untouched until the swap
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "notes.txt", "report.html"]
    assert (out / "report.html").read_text() == "<html>new</html>"  # the old curve is gone
    assert (out / "notes.txt").read_text() == "the user's own"
    assert [p.name for p in tmp_path.iterdir()] == ["report"]  # no temporary folder left


def test_a_crash_between_the_files_leaves_the_old_folder_whole(tmp_path):
    out = tmp_path / "report"
    _old_report(out)
    with pytest.raises(RuntimeError, match="killed"), atomic_folder(out) as tmp:
        (tmp / "report.html").write_text("<html>new</html>")
        raise RuntimeError("killed between report.html and metrics.json")
    assert (out / "report.html").read_text() == "<html>old</html>"
    assert (out / "metrics.json").read_text() == '{"old": 1}'
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


def test_write_report_swaps_its_folder(tmp_path):
    from analyses.report import write_report

    out = tmp_path / "report"
    _old_report(out)
    curve = xr.Dataset({"pd": ("step", np.array([0.9, 0.5]))}, coords={"step": [0, 1]})
    files = write_report(out, {"a": 1.0}, [], title="t", curves={"cr40": curve})
    assert files.html.read_text().startswith("<!DOCTYPE html") or "<html" in files.html.read_text()
    assert sorted(p.name for p in out.iterdir()) == [
        "curves_cr40.nc",
        "metrics.json",
        "notes.txt",
        "report.html",
    ]


# ----------------------------------------------------------------------- stale .part files
def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_parts_of_killed_runs_are_removed_and_live_ones_kept(tmp_path):
    dead = tmp_path / f".out.nc.pid{_dead_pid()}.abc.nc.part"
    dead.write_bytes(b"\0" * 1000)
    dead_dir = tmp_path / f".report.pid{_dead_pid()}.xyz.part"
    dead_dir.mkdir()
    (dead_dir / "report.html").write_text("half")
    live = tmp_path / f".out.nc.pid{os.getpid()}.def.nc.part"
    live.write_bytes(b"being written")
    old_style = tmp_path / ".out.nc.q1w2e3.nc.part"
    old_style.write_bytes(b"x")
    os.utime(old_style, (time.time() - STALE_AFTER_S - 10,) * 2)
    young_style = tmp_path / ".out.nc.r4t5y6.nc.part"
    young_style.write_bytes(b"y")
    user = tmp_path / "keep.part.txt"
    user.write_text("not hidden: the user's")
    with pytest.warns(UserWarning, match=r"removed 3 temporary file\(s\) of interrupted runs \(1005 bytes\)"):
        removed = remove_stale_parts(tmp_path)
    assert {p.name for p in removed} == {dead.name, dead_dir.name, old_style.name}
    assert live.exists() and young_style.exists() and user.exists()


def test_writing_an_output_cleans_its_folder(tmp_path):
    dead = tmp_path / f".x.nc.pid{_dead_pid()}.abc.nc.part"
    dead.write_bytes(b"\0" * 10)
    ds = xr.Dataset({"a": ("x", np.arange(3.0))})
    with pytest.warns(UserWarning, match="temporary file"):
        write_netcdf(ds, tmp_path / "x.nc")
    assert not dead.exists() and (tmp_path / "x.nc").exists()


# ---------------------------------------------------------------------------- check_output
def test_outputs_onto_inputs_or_foreign_files_are_refused(tmp_path):
    session = tmp_path / "s"
    session.mkdir()
    manifest = session / "session.toml"
    manifest.write_text("name = 's'\n")
    with pytest.raises(InputError, match="would overwrite the input session.toml"):
        check_output(session / "." / "session.toml", protected=[manifest])
    (tmp_path / "link.nc").symlink_to(manifest)
    with pytest.raises(InputError, match="would overwrite the input"):
        check_output(tmp_path / "link.nc", protected=[manifest])
    (tmp_path / "mine.txt").write_text("a thesis chapter")
    with pytest.raises(InputError, match="not a file radarlab wrote"):
        check_output(tmp_path / "mine.txt")
    with pytest.raises(InputError, match="is a folder"):
        check_output(session)
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    with pytest.raises(InputError, match="cannot be resolved|symlink"):
        check_output(tmp_path / "loop")
    nc = write_netcdf(xr.Dataset({"a": ("x", np.arange(2.0))}), tmp_path / "old.nc")
    assert check_output(nc, protected=[manifest]) == nc  # radarlab's own output may be replaced


# ------------------------------------------------------------------------------- main()
def test_internal_errors_are_one_line_and_the_traceback_needs_debug(tmp_path, capsys, monkeypatch):
    import radarlab.commands.ingest_cmd as cmd

    def boom(*a, **k):
        raise ZeroDivisionError("x" * 1000)

    monkeypatch.setattr(cmd, "_open", boom)
    f = tmp_path / "a.csv"
    f.write_text("frame,range\n0,1\n")
    monkeypatch.delenv("RADARLAB_DEBUG", raising=False)
    assert main(["info", str(f)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"Error: {f}: internal error: ZeroDivisionError: xxx")
    assert err.count("\n") == 1 and len(err.rstrip("\n")) <= MAX_ERROR_CHARS and "Traceback" not in err
    monkeypatch.setenv("RADARLAB_DEBUG", "1")
    assert main(["info", str(f)]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_usage_errors_and_long_input_errors_are_one_capped_line(tmp_path, capsys):
    assert main(["info", "--no-such-option", "x"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No such option" in err and "--help" in err
    big = tmp_path / "frame.txt"
    big.write_text(" ".join(["(1.0+2.0j)"] * 3000) + "\n")
    assert main(["info", str(big)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err.rstrip("\n")) <= MAX_ERROR_CHARS
    assert "complex numbers written as text" in err


def test_ingest_refuses_to_write_onto_its_session(tmp_path, capsys):
    import shutil

    session = tmp_path / "s"
    shutil.copytree(ROOT / "fixtures" / "anechoic-radar-b", session)
    before = (session / "session.toml").read_bytes()
    assert main(["ingest", str(session), "-o", str(session / "session.toml")]) == 1
    assert "would overwrite the input session.toml" in capsys.readouterr().err
    assert (session / "session.toml").read_bytes() == before


@pytest.mark.parametrize(
    ("argv", "why"),
    [
        (["process", "{s}", "-o", "{s}/session.toml"], "would overwrite the input session.toml"),
        (["process", "{s}", "-o", "{s}/profile.cfg"], "not a file radarlab wrote"),
        (["simulate", "{s}", "-o", "{s}/session.toml"], "would overwrite the input session.toml"),
        (["compare", "{s}", "-o", "{s}"], "would overwrite the input"),
        (["compare", "{s}", "-o", "{s}/.."], "holds the input"),
    ],
)
def test_process_simulate_and_compare_refuse_outputs_onto_the_session(tmp_path, capsys, argv, why):
    import shutil

    session = tmp_path / "s"
    shutil.copytree(ROOT / "fixtures" / "anechoic-radar-a", session)
    before = {p.name: p.read_bytes() for p in session.iterdir()}
    assert main([a.format(s=session) for a in argv]) == 1
    err = capsys.readouterr().err
    assert why in err and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in session.iterdir()} == before


def test_a_capped_error_line_keeps_the_file_and_the_fix():
    from radarlab.errors import error_line

    line = error_line(InputError("x" * 1000, path="/data/a.pcap", fix="pass --partial"))
    assert len(line) <= MAX_ERROR_CHARS
    assert line.startswith("Error: /data/a.pcap: xxx") and line.endswith("... (pass --partial)")
    assert error_line(InputError("short", path="p")) == "Error: p: short"
