"""Every warning line a command prints is one line of at most MAX_ERROR_CHARS characters,
whatever it quotes (issue 16): the sink is radarlab.cli.main (stderr filter, Python warnings
shown as one line) plus radarlab.commands.common.warn."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import click
import pytest

from radarlab import cli
from radarlab.commands.common import warn
from radarlab.errors import MAX_ERROR_CHARS


def _long_line_file(tmp_path: Path) -> tuple[Path, str]:
    path = tmp_path / "long.log"
    line = "frame 1 " + "x" * 10_000  # a 10 kB input line
    path.write_text(f"header\n{line}\n")
    return path, line


@pytest.fixture
def noisy_command(monkeypatch):
    """A command that warns quoting a 10 kB input line in every way a command or a library can."""

    @click.command("noisy")
    @click.argument("path", type=click.Path(exists=True, path_type=Path))
    def noisy(path: Path) -> None:
        line = path.read_text().splitlines()[1]
        warn(f"{path}: cannot read line 2: {line!r}")  # the commands' helper
        click.echo(f"Warning: {path}: line 2 is {line}", err=True)  # a bare echo in any command
        warnings.warn(f"{path}: a library quotes {line}", stacklevel=1)  # Python warnings
        warnings.warn(f"{path}: overflow in {line}", RuntimeWarning, stacklevel=1)
        click.echo(f"warning: {path}: summary quotes {line}")  # compare's summary on stdout
        click.echo("ok")

    monkeypatch.setitem(cli.cli.commands, "noisy", noisy)
    return noisy


def test_a_warning_from_a_10kB_line_is_one_capped_line_naming_the_file(tmp_path, capsys, noisy_command):
    path, line = _long_line_file(tmp_path)
    rc = cli.main(["noisy", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0
    err_lines = err.splitlines()
    assert len(err_lines) == 4, err_lines  # one line per warning, no quoted source line
    for text in err_lines:
        assert text.startswith("Warning: ") and str(path) in text
        assert len(text) <= MAX_ERROR_CHARS and text.endswith("...")
    assert "RuntimeWarning" in err_lines[3]  # a library's category is named
    out_lines = out.splitlines()
    assert out_lines[-1] == "ok"
    assert len(out_lines[0]) <= MAX_ERROR_CHARS and str(path) in out_lines[0]
    assert len(out) < len(line)


def test_main_restores_the_streams_and_showwarning(tmp_path, noisy_command):
    before = sys.stdout, sys.stderr, warnings.showwarning
    path, _ = _long_line_file(tmp_path)
    cli.main(["noisy", str(path)])
    assert (sys.stdout, sys.stderr, warnings.showwarning) == before


def test_short_lines_and_progress_redraws_pass_unchanged(capsys):
    stream = cli.CappedLines(sys.stderr)
    stream.write("Warning: short\n")
    stream.write("\r 10%|" + "#" * 400)  # a progress bar redrawn in place: not a line
    stream.write("\n")
    stream.write("a" * 200)
    stream.write("b" * 200 + "\n")  # a line written in two parts is left as written
    err = capsys.readouterr().err
    assert err == "Warning: short\n" + "\r 10%|" + "#" * 400 + "\n" + "a" * 200 + "b" * 200 + "\n"


def test_stale_part_warning_of_ingest_is_capped(tmp_path):
    """A real warning: ingest removes stale temporary files with long names (up to 255 characters
    each) and lists them; the line stays within the cap and names the folder."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for i in range(3):
        name = f".x{i}{'y' * 200}.nc.pid{dead.pid}.abc.nc.part"
        (out_dir / name).write_bytes(b"0" * 10)
    log = tmp_path / "det.csv"
    log.write_text(
        "frame,range_m,velocity_mps,azimuth_deg,snr_db\n"
        + "".join(f"{i},{10 + i},0.5,3,20\n" for i in range(5))
    )
    proc = subprocess.run(
        [sys.executable, "-m", "radarlab.cli", "ingest", str(log), "-o", str(out_dir / "det.nc")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if "temporary file" in line]
    assert len(warned) == 1 and warned[0].startswith("Warning: ") and str(out_dir) in warned[0]
    assert len(warned[0]) <= MAX_ERROR_CHARS
    assert not [p for p in out_dir.iterdir() if p.name.endswith(".part")]


def test_debug_mode_leaves_stderr_whole(tmp_path, capsys, monkeypatch, noisy_command):
    """RADARLAB_DEBUG=1 is for tracebacks: stderr is not cut (Python warnings still one line)."""
    monkeypatch.setenv("RADARLAB_DEBUG", "1")
    path, line = _long_line_file(tmp_path)
    assert cli.main(["noisy", str(path)]) == 0
    err_lines = capsys.readouterr().err.splitlines()
    assert line in err_lines[1]  # the bare echo, whole
    assert len(err_lines[2]) <= MAX_ERROR_CHARS  # a Python warning: one capped line all the same
