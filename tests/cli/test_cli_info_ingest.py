"""``radarlab info`` and ``radarlab ingest``: text and --json for raw files, sessions (with
their activation plan) and detection logs; errors as one line with exit 1; atomic output."""

from __future__ import annotations

import json

import numpy as np
import pytest

import radarlab.commands.ingest_cmd as ingest_cmd
from ingest.dca1000_writer import write_dca1000, write_pcap
from radarlab.cli import main
from radarlab.io import read_netcdf

SESSION = """
name = "bench"
environment = "anechoic"
radar = "A"

[recording]
format = "dca1000"
files = ["adc_data.bin"]

[recording.layout]
scheme = "four_lane"
iq_order = "QI"

[waveform]
carrier_hz = 77e9
slope_hz_per_s = 30e12
sample_rate_hz = 10e6
n_samples = 64
chirp_duration_s = 10e-6
pri_s = 20e-6
n_chirps = 8
frame_rate_hz = 10.0
n_rx = 4
n_tx = 2

[[interferers]]
id = 1
array = 1
range_m = 5.0
azimuth_deg = 0.0
erp_dbm = 10.0
waveform = "SRR"

[[activation]]
start_frame = 0
active = []

[[activation]]
start_frame = 3
active = [1]
"""
PROFILE = (
    "channelCfg 15 5 0\nadcCfg 2 1\nadcbufCfg -1 0 0 1 1\n"
    "profileCfg 0 77 10 0 10 0 0 30 0 64 10000 0 0 30\n"
    "chirpCfg 0 0 0 0 0 0 0 1\nchirpCfg 1 1 0 0 0 0 0 4\nframeCfg 0 1 4 0 100 1 0\n"
)


@pytest.fixture()
def cube(rng):
    shape = (5, 4, 8, 64)
    return rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)


@pytest.fixture()
def session(tmp_path, cube):
    folder = tmp_path / "bench"
    folder.mkdir()
    write_dca1000(folder / "adc_data.bin", cube, n_tx=2, scheme="four_lane", iq_order="QI")
    (folder / "session.toml").write_text(SESSION)
    return folder


def _run(capsys, *args):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_info_on_a_session_shows_waveform_shape_and_activation(session, capsys):
    rc, out, err = _run(capsys, "info", session)
    assert rc == 0, err
    assert "dca1000" in out and "5 frame x 4 chirp x 8 channel x 64 sample" in out
    assert "four_lane" in out and "from frame 3: 1 on [1]" in out and "1 on: 2 frames" in out
    rc, out, _ = _run(capsys, "info", session / "session.toml", "--json")
    d = json.loads(out)
    assert d["kind"] == "adc" and d["frames"] == 5 and d["shape"] == [5, 4, 8, 64]
    assert d["duration_s"] == pytest.approx(0.5) and d["lost_packets"] == 0
    assert d["activation"] == [
        {"start_frame": 0, "start_time_s": None, "active": [], "source": "planned"},
        {"start_frame": 3, "start_time_s": None, "active": [1], "source": "planned"},
    ]
    assert d["active_interferers"] == {"0": 3, "1": 2}
    assert d["waveform"]["slope_hz_per_s"] == 30e12 and d["virtual_channels"]["tx"] == [0] * 4 + [1] * 4


def test_info_reports_lost_packets_of_a_capture(tmp_path, cube, capsys):
    cfg = tmp_path / "profile.cfg"
    cfg.write_text(PROFILE)
    pcap = write_pcap(tmp_path / "cap.pcap", cube, n_tx=2, drop=[3, 4])
    rc, out, err = _run(capsys, "info", pcap, "--config", cfg)
    assert rc == 0, err
    assert "2 lost (2912 bytes zero-filled)" in out and "invalid chirps" in out
    rc, out, _ = _run(capsys, "info", pcap, "--config", cfg, "--json")
    d = json.loads(out)
    assert d["packets"]["lost_packets"] == 2 and d["invalid_chirps"] > 0 and d["format"] == "pcap"


def test_info_on_a_detection_log(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text(
        "frame,time_s,range_m,azimuth_deg,velocity_mps,snr_db\n0,0.0,1,0,0,10\n0,0.0,2,0,0,11\n"
        "1,0.05,3,1,0,12\n2,0.1,4,1,0,13\n"
    )
    rc, out, err = _run(capsys, "info", log, "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["kind"] == "detections" and d["frames"] == 3 and d["detections"] == 4
    assert d["frame_rate_hz"] == pytest.approx(20.0) and "range_m" in d["fields"]
    rc, out, _ = _run(capsys, "info", log)
    assert "4 (median 1 per frame, max 2)" in out


def test_ingest_writes_netcdf_with_progress_and_json(session, cube, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ingest_cmd, "_BLOCK_BYTES", 2 * 4 * 8 * 64 * 8)  # two frames per block
    out_nc = tmp_path / "out" / "bench.nc"
    rc, out, err = _run(capsys, "ingest", session, "-o", out_nc, "--json")
    assert rc == 0, err
    summary = json.loads(out)  # stdout holds only the JSON object
    assert summary["frame_blocks"] == 3 and summary["frames"] == 5 and summary["output"] == str(out_nc)
    assert "ingest adc_data.bin" in err or "ingest bench" in err  # the progress bar is on stderr
    ds = read_netcdf(out_nc)
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds["active_interferers"].values.tolist() == [0, 0, 0, 1, 1]
    assert list(out_nc.parent.iterdir()) == [out_nc]  # no temporary left behind


def test_ingest_failure_leaves_nothing_and_says_why_in_one_line(tmp_path, rng, capsys):
    cfg = tmp_path / "profile.cfg"
    cfg.write_text(PROFILE)
    raw = tmp_path / "adc_data.bin"
    write_dca1000(raw, rng.integers(-5, 5, (1, 2, 8, 64)) + 0j, n_tx=2)  # half a frame
    out_nc = tmp_path / "out.nc"
    rc, out, err = _run(capsys, "ingest", raw, "--config", cfg, "-o", out_nc)
    assert rc == 1 and out == ""
    assert err.startswith("Error: ") and err.count("\n") == 1
    assert "4096 bytes but one frame of this configuration needs 8192 bytes" in err
    assert not out_nc.exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "adc_data.bin",
        "profile.cfg",
    ]
    rc, out, err = _run(capsys, "ingest", raw, "--config", cfg, "-o", out_nc, "--partial", "--json")
    assert rc == 0 and json.loads(out)["invalid_chirps"] == 2


def test_trailing_partial_frame_warning_reaches_stderr(tmp_path, cube, capsys):
    cfg = tmp_path / "profile.cfg"
    cfg.write_text(PROFILE)
    (raw,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, trailing_bytes=500)
    rc, out, err = _run(capsys, "info", raw, "--config", cfg, "--format", "dca1000", "--json")
    assert rc == 0 and "Warning:" in err and "partial frame of 500 bytes" in err
    assert json.loads(out)["frames"] == 5
