"""Session manifests: parsing, validation with key paths, activation plans, round trip."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from ingest.manifest import apply_activation, load_session, write_session
from radarlab.errors import InputError, ManifestError

MANIFEST = """
name = "field-radar-a"
environment = "field"
radar = "A"

[recording]
format = "dca1000"
files = ["adc_data_Raw_0.bin"]

[recording.layout]
scheme = "two_lane"
iq_order = "IQ"

[waveform]
carrier_hz = 76.889e9
slope_hz_per_s = 26e12
sample_rate_hz = 25e6
n_samples = 472
chirp_duration_s = 18.88e-6
pri_s = 27.4e-6
n_chirps = 512
frame_rate_hz = 15.0
n_rx = 4
n_tx = 1

[receiver]
noise_figure_db = 12.0
lpf = "butterworth"

[[targets]]
name = "cr20"
rcs_dbsm = 10.0
range_m = 20.0

[[interferers]]
id = 1
array = 1
range_m = 5.0
azimuth_deg = -10.0
erp_dbm = 14.17
waveform = "LRR"
emulates = { range_m = 55.0, erp_dbm = 35.0 }

[[interferers]]
id = 2
range_m = 5.0
erp_dbm = 14.17
waveform = { carrier_hz = 77.0e9, slope_hz_per_s = 10e12, sample_rate_hz = 25e6, n_samples = 300, chirp_duration_s = 15e-6, pri_s = 19e-6, n_chirps = 256, frame_rate_hz = 25.0 }

[[activation]]
start_frame = 0
active = []

[[activation]]
start_frame = 40
active = [1, 2]
"""


def _session(tmp_path, text=MANIFEST):
    (tmp_path / "adc_data_Raw_0.bin").write_bytes(b"\0" * 16)
    (tmp_path / "session.toml").write_text(text)
    return tmp_path


def test_parses_the_design_example(tmp_path):
    s = load_session(_session(tmp_path))
    assert s.name == "field-radar-a" and s.environment == "field"
    assert s.recording.format == "dca1000"
    assert s.recording.files[0] == (tmp_path / "adc_data_Raw_0.bin").resolve()
    assert s.recording.options["layout"]["scheme"] == "two_lane"
    assert s.waveform.n_samples == 472 and s.waveform.range_resolution_m == pytest.approx(0.3054, abs=1e-3)
    assert s.receiver.noise_figure_db == 12.0 and s.receiver.extra == {"lpf": "butterworth"}
    assert s.targets[0].range_m == 20.0 and s.targets[0].x_m == pytest.approx(20.0)
    itf = s.interferer(1)
    # R_field = R_sim sqrt(P_field / P_sim): 55 m at 35 dBm is emulated at 5 m with 14.17 dBm
    assert itf.emulated_field_range_m == pytest.approx(5.0, rel=1e-3)
    assert s.interferer(2).waveform["slope_hz_per_s"] == 10e12
    counts = s.active_count(np.arange(100))
    assert counts[:40].tolist() == [0] * 40 and counts[40:].tolist() == [2] * 60


def test_session_toml_path_is_accepted_too(tmp_path):
    root = _session(tmp_path)
    assert load_session(root / "session.toml").name == load_session(root).name


def test_every_problem_is_reported_with_its_key_path(tmp_path):
    bad = (
        MANIFEST.replace("range_m = 20.0", "range_m = -3.0")
        .replace("active = [1, 2]", "active = [1, 7]")
        .replace('environment = "field"', 'environment = "moon"')
        .replace("n_samples = 472", "n_samples = 900")
    )
    with pytest.raises(ManifestError) as err:
        load_session(_session(tmp_path, bad))
    text = str(err.value)
    assert "targets[0].range_m: must be positive" in text
    assert "activation[1].active: names unknown interferer id(s) [7]" in text
    assert "environment: must be one of" in text
    assert "waveform: waveform sampling" in text  # 900 samples at 25 MHz do not fit 18.88 us
    assert len(err.value.problems) == 4
    assert str(tmp_path) in text


def test_missing_files_and_unknown_keys_are_named(tmp_path):
    text = MANIFEST.replace('files = ["adc_data_Raw_0.bin"]', 'files = ["nope.bin"]').replace(
        "rcs_dbsm = 10.0", "rcs_dbsm = 10.0\nrcs = 3"
    )
    (tmp_path / "session.toml").write_text(text)
    with pytest.raises(ManifestError) as err:
        load_session(tmp_path)
    assert "recording.files[0]: 'nope.bin' does not exist" in str(err.value)
    assert "targets[0].rcs: unknown key" in str(err.value)


def test_bad_toml_is_one_line_naming_the_file(tmp_path):
    (tmp_path / "session.toml").write_text("name = [")
    with pytest.raises(InputError, match="session.toml: not valid TOML"):
        load_session(tmp_path)


def test_activation_by_time_and_apply(tmp_path):
    text = MANIFEST.replace("start_frame = 0", "start_time_s = 0.0").replace(
        "start_frame = 40", "start_time_s = 1.0"
    )
    s = load_session(_session(tmp_path, text))
    ds = xr.Dataset(
        coords={"frame": ("frame", np.arange(30)), "frame_time_s": ("frame", np.arange(30) / 15.0)}
    )
    out = apply_activation(ds, s)
    assert out.active_interferers.values.tolist() == [0] * 15 + [2] * 15
    assert out.attrs["session"] == "field-radar-a"


def test_write_session_round_trips(tmp_path):
    s = load_session(_session(tmp_path))
    data = {
        "name": s.name,
        "environment": s.environment,
        "radar": s.radar,
        "recording": {"format": "dca1000", "files": ["adc_data_Raw_0.bin"], "layout": {"scheme": "two_lane"}},
        "waveform": {k: v for k, v in s.waveform.to_attrs().items() if k != "waveform_name"},
        "targets": [{"name": "cr20", "rcs_dbsm": 10.0, "range_m": 20.0}],
        "interferers": [
            {
                "id": 1,
                "range_m": 5.0,
                "erp_dbm": 14.17,
                "waveform": "LRR",
                "emulates": {"range_m": 55.0, "erp_dbm": 35.0},
            }
        ],
        "activation": [{"start_frame": 0, "active": []}, {"start_frame": 5, "active": [1]}],
    }
    data["waveform"]["complex_if"] = True
    out = tmp_path / "copy" / "session.toml"
    out.parent.mkdir()
    (out.parent / "adc_data_Raw_0.bin").write_bytes(b"")
    write_session(data, out)
    again = load_session(out)
    assert again.waveform == s.waveform
    assert again.interferers[0].emulates.range_m == 55.0
    assert again.active_count([0, 4, 5, 9]).tolist() == [0, 0, 1, 1]
