"""radarlab init / validate, the shared opening options, compare's guidance on a non-session,
-o into a missing parent folder, and the length of every error line these produce."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import click
import pytest

from radarlab.cli import COMMANDS, cli, main

ROOT = Path(__file__).resolve().parents[2]
RADAR_A = ROOT / "fixtures" / "anechoic-radar-a"
RADAR_B = ROOT / "fixtures" / "anechoic-radar-b"
#: the error-line cap of radarlab.errors (about 300 characters)
CAP = 300
OPENING = {"--config", "--format", "--partial"}


def _run(capsys, *args: str) -> tuple[int, str, str]:
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def _short_lines(text: str) -> None:
    for line in text.splitlines():
        assert len(line) <= CAP, f"{len(line)} characters: {line}"


def _command(name: str) -> click.Command:
    return cli.get_command(click.Context(cli, **cli.context_settings), name)


@pytest.mark.parametrize("name", ["info", "ingest", "process", "view", "init"])
def test_every_opening_command_has_the_shared_options(name):
    from radarlab.commands.common import opening_options

    cmd = _command(name)
    opts = {o for p in cmd.params for o in p.opts}
    assert OPENING <= opts, f"{name} lacks {OPENING - opts}"

    @opening_options
    def reference(**kw):  # the one definition
        pass

    ref = {p.name: (p.opts, type(p.type).__name__, p.help) for p in reference.__click_params__}
    mine = {p.name: (p.opts, type(p.type).__name__, p.help) for p in cmd.params if set(p.opts) & OPENING}
    assert mine == ref


def test_init_validate_round_trip(tmp_path, capsys):
    out_dir = tmp_path / "a"
    rc, out, err = _run(
        capsys, "init", RADAR_A / "adc_data_Raw_0.bin", "--config", RADAR_A / "profile.cfg", "-o", out_dir
    )
    assert rc == 0, err
    text = (out_dir / "session.toml").read_text()
    data = tomllib.loads(text)
    assert data["recording"]["allow_outside_paths"] is True
    assert data["radar"] == "xWR16xx" and "TODO" in text
    rc, out, err = _run(capsys, "validate", out_dir)
    assert rc == 0 and "valid (adc" in out, err
    assert (RADAR_A / "session.toml").read_text().startswith('name = "anechoic-radar-a"')  # source untouched
    rc, out, err = _run(capsys, "init", RADAR_A / "adc_data_Raw_0.bin", "-o", out_dir)
    assert rc == 1 and "already exists" in err and len(err.splitlines()) == 1


def test_validate_lists_every_problem_one_line_each(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    text = (RADAR_B / "session.toml").read_text()
    text = text.replace("[simulation]\n", "[simulation]\nn_frame = 3\n").replace(
        "gate_m = 1.0", "gatem = 1.0"
    )
    text = text.replace(
        'files = ["detections.csv"]', 'files = ["detections.csv"]\nallow_outside_paths = "yes"'
    )
    (bad / "session.toml").write_text(text)
    rc, out, err = _run(capsys, "validate", bad)
    assert rc == 1
    lines = err.splitlines()
    assert lines[-1].startswith("Error: ") and "problem(s), listed above" in lines[-1]
    keys = ["recording.allow_outside_paths", "recording.files[0]", "simulation.n_frame", "analysis.gatem"]
    assert [line.split(":")[0].strip() for line in lines[:-1]] == keys
    _short_lines(err)
    rc, out, _ = _run(capsys, "validate", bad, "--json")
    assert rc == 1 and len(json.loads(out)["problems"]) == 4


@pytest.mark.parametrize("suffix", [".bag", ".nc", ".bin"])
def test_compare_on_a_non_session_says_how_to_make_one(tmp_path, capsys, suffix):
    f = tmp_path / f"capture{suffix}"
    f.write_bytes(b"\x00\xff" * 64)
    rc, out, err = _run(capsys, "compare", f)
    assert rc == 1 and out == ""
    assert len(err.splitlines()) == 1
    assert "compare needs a session" in err and "[[activation]]" in err and "radarlab init" in err
    _short_lines(err)


@pytest.mark.parametrize(
    ("args", "dirname"),
    [
        (["ingest", RADAR_B / "session.toml", "-o"], "x.nc"),
        (["process", RADAR_A, "-o"], "x.nc"),
        (["simulate", "anechoic", "-o"], "x.nc"),
        (["compare", RADAR_B, "--no-sim", "-o"], "report"),
        (["view", RADAR_A, "--rrd"], "x.rrd"),
        (["init", RADAR_A / "adc_data_Raw_0.bin", "-o"], "session"),
    ],
)
def test_output_into_a_missing_parent_is_refused_in_one_line(tmp_path, capsys, args, dirname):
    """Only the output's own folder may be created: a file's folder, or the output folder."""
    own_folder = not dirname.endswith((".nc", ".rrd"))
    target = tmp_path / "missing" / dirname if own_folder else tmp_path / "missing" / "own" / dirname
    rc, out, err = _run(capsys, *args, target)
    assert rc == 1
    assert len(err.splitlines()) == 1 and "no such folder" in err and "mkdir -p" in err, err
    assert not (tmp_path / "missing").exists()
    _short_lines(err)


def test_output_own_folder_is_created(tmp_path, capsys):
    rc, _, err = _run(capsys, "ingest", RADAR_B / "session.toml", "-o", tmp_path / "own" / "x.nc")
    assert rc == 0 and (tmp_path / "own" / "x.nc").is_file(), err


def test_every_command_with_an_output_checks_it():
    from radarlab.commands.common import output_path

    for name in COMMANDS:
        for p in _command(name).params:
            if "-o" in p.opts or "--rrd" in p.opts:
                assert p.callback is output_path, f"{name} {p.opts}"


def test_radar_label_from_the_configuration():
    from ingest.recording import open_recording

    assert open_recording(RADAR_A / "adc_data_Raw_0.bin").attrs["radar"] == "xWR16xx"
    assert open_recording(RADAR_A).attrs["radar"] == "A"  # the session says so
    csv = open_recording(
        RADAR_B / "detections.csv",
        options={
            "columns": {
                "range_m": "range",
                "azimuth_deg": "azimuth",
                "velocity_mps": "velocity",
                "snr_db": "snr",
            }
        },
    )
    assert csv.attrs["radar"] == "unknown"


def test_view_and_info_open_a_process_output(tmp_path, capsys):
    out = tmp_path / "p.nc"
    rc, _, err = _run(capsys, "process", RADAR_A, "-o", out, "--frames", ":4")
    assert rc == 0, err
    rc, _, err = _run(capsys, "view", out, "--rrd", tmp_path / "v.rrd", "--max-frames", "2")
    assert rc == 0, err
    assert (tmp_path / "v.rrd").stat().st_size > 0
    rc, out_text, err = _run(capsys, "info", out)
    assert rc == 0 and "detections" in out_text, err


def test_init_writes_the_steps_the_noise_floor_proposes(tmp_path, capsys):
    """A recording whose floor rises 6 dB from frame 12 on: init's skeleton names that frame
    as a proposed activation step (the change-point detector of ``radarlab steps``)."""
    import numpy as np

    from radarlab.datasets import adc_dataset
    from radarlab.io import write_netcdf
    from radarlab.waveform import RADAR_A

    wf = RADAR_A.replace(n_chirps=16, n_rx=1, n_samples=128, chirp_duration_s=128 / RADAR_A.sample_rate_hz)
    rng = np.random.default_rng(3)
    cube = (rng.normal(size=(24, 16, 1, 128)) + 1j * rng.normal(size=(24, 16, 1, 128))).astype(np.complex64)
    cube[12:] *= 2.0  # +6.02 dB
    write_netcdf(adc_dataset(cube, wf), tmp_path / "rec.nc")
    rc, _, err = _run(capsys, "init", tmp_path / "rec.nc", "-o", tmp_path / "s")
    assert rc == 0, err
    text = (tmp_path / "s" / "session.toml").read_text()
    assert "proposes steps starting at frames\n# 12 (+6.0 dB)" in text


def test_init_proposes_the_steps_that_steps_finds(tmp_path, capsys):
    """init's proposed steps are exactly ``radarlab steps --json``'s on the same recording
    (floor and bursts): on the field fixture that is the collision onset at frame 183 alone,
    where the floor-only detector proposed spurious up/down pairs and missed it."""
    import warnings

    from ingest.recording import open_recording
    from radarlab.io import write_netcdf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(ROOT / "fixtures" / "field-radar-a")
    rec = tmp_path / "field.nc"
    write_netcdf(ds, rec)
    rc, out, err = _run(capsys, "steps", rec, "--json")
    assert rc == 0, err
    found = json.loads(out)["detected"]
    assert [(s["start_frame"], s["kind"]) for s in found] == [(183, "collisions")]
    rc, _, err = _run(capsys, "init", rec, "-o", tmp_path / "s")
    assert rc == 0, err
    text = (tmp_path / "s" / "session.toml").read_text()
    listed = ", ".join(f"{s['start_frame']} ({s['delta_db']:+.1f} dB)" for s in found)
    assert f"proposes steps starting at frames\n# {listed}:" in text
