"""ingest.authoring and the checks where configuration and data meet: the skeleton of a CSV
log guesses its column map, a stated-parameters .toml works as --config, text cubes and
binary files named .txt are refused in one line saying what they look like, and API errors
name the keyword argument (or, for a session, the manifest key) besides the CLI option."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from ingest.authoring import config_device, guess_columns, session_skeleton, validate_session
from ingest.recording import open_recording
from radarlab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
RADAR_A = ROOT / "fixtures" / "anechoic-radar-a"
RADAR_B = ROOT / "fixtures" / "anechoic-radar-b"
CAP = 300


def test_csv_skeleton_guesses_the_columns_and_validates(tmp_path):
    assert guess_columns(RADAR_B / "detections.csv")["range_m"] == "range"
    text, ds = session_skeleton(RADAR_B / "detections.csv", tmp_path / "b")
    data = tomllib.loads(text)
    assert data["recording"]["columns"]["velocity_mps"] == "velocity"
    assert data["radar"] == "unknown" and data["activation"] == [{"start_frame": 0, "active": []}]
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "session.toml").write_text(text)
    result = validate_session(tmp_path / "b")
    assert result.ok, result.problems
    assert result.summary["dims"]["frame"] == ds.sizes["frame"]


def test_skeleton_inside_the_session_folder_uses_relative_paths(tmp_path):
    (tmp_path / "detections.csv").write_bytes((RADAR_B / "detections.csv").read_bytes())
    data = tomllib.loads(session_skeleton(tmp_path / "detections.csv", tmp_path)[0])
    assert data["recording"]["files"] == ["detections.csv"] and "allow_outside_paths" not in data["recording"]


def test_stated_waveform_toml_as_config(tmp_path):
    np.save(tmp_path / "cube.npy", np.zeros((16, 4, 64), np.complex64))
    stated = tmp_path / "stated.toml"
    stated.write_text(
        "[waveform]\ncarrier_hz = 77e9\nslope_hz_per_s = 30e12\nsample_rate_hz = 5e6\nn_samples = 64\n"
        "chirp_duration_s = 20e-6\npri_s = 30e-6\nn_chirps = 16\nframe_rate_hz = 10.0\nn_rx = 4\nn_tx = 1\n"
    )
    ds = open_recording(tmp_path / "cube.npy", config=stated)
    assert ds.sizes["channel"] == 4 and ds.attrs["slope_hz_per_s"] == 30e12
    text, _ = session_skeleton(tmp_path / "cube.npy", tmp_path, config=stated)
    assert tomllib.loads(text)["waveform"]["n_chirps"] == 16  # stated parameters go into [waveform]
    stated.write_text("[waveform]\ncarrier_hz = 77e9\nslope = 1\n")
    with pytest.raises(InputError, match="unknown waveform key"):
        open_recording(tmp_path / "cube.npy", config=stated)


def test_text_cube_and_binary_txt_refused_in_one_line(tmp_path):
    cube = tmp_path / "frame.txt"
    np.savetxt(cube, (np.arange(64) + 1j * np.arange(64)).reshape(8, 8))
    with pytest.raises(InputError) as err:
        open_recording(cube)
    text = str(err.value)
    assert "complex numbers" in text and ".npy" in text and len(text) < CAP and "\n" not in text
    binary = tmp_path / "dump.txt"
    binary.write_bytes(bytes(range(256)) * 40)
    with pytest.raises(InputError, match="binary data") as err:
        open_recording(binary)
    assert len(str(err.value)) < CAP


def test_api_errors_name_the_keyword_argument(tmp_path):
    np.save(tmp_path / "cube.npy", np.zeros((16, 4, 64), np.complex64))
    with pytest.raises(InputError, match=r"--config or config="):
        open_recording(tmp_path / "cube.npy")


@pytest.mark.realdata
def test_partial_hint_names_the_keyword_and_the_manifest_key(realdata, tmp_path):
    pcap = realdata / "mmwave-capture-std/tests/pcaps/test_one_frame.pcap"
    cfg = realdata / "mmwave-capture-std/tests/configs/xwr18xx_profile_2023_01_01T00_00_00_000.cfg"
    with pytest.raises(InputError, match=r"--partial or partial=True"):
        open_recording(pcap, config=cfg)
    text, _ = session_skeleton(pcap, tmp_path, config=cfg, partial=True)
    (tmp_path / "session.toml").write_text(text.replace("partial = true", "partial = false"))
    with pytest.raises(InputError, match=r"--partial or \[recording\] partial = true"):
        open_recording(tmp_path)


def test_config_device_labels():
    assert config_device(RADAR_A / "profile.cfg") == "xWR16xx"
    assert config_device(None) == "unknown"
