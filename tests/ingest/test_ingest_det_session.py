"""A session that points at a detection log: ingest.open_recording dispatches to the opener,
applies the activation plan, and the association runs on the session's targets."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analyses.association import associate_targets
from ingest.manifest import load_session
from ingest.recording import open_recording

MANIFEST = """
name = "bench-b"
environment = "anechoic"
radar = "B"

[recording]
format = "csv"
files = ["log.csv"]
frame_column = "fr"
time_column = "t"
radar = "B"

[recording.columns]
range_m = "rng"
azimuth_deg = "az"
velocity_mps = "vel"
snr_db = "snr"

[recording.units]
azimuth_deg = "rad"
snr_db = "linear"

[[targets]]
name = "cr20"
rcs_dbsm = 10.0
range_m = 20.0
azimuth_deg = 0.0

[[interferers]]
id = 1
array = 1
range_m = 5.0
azimuth_deg = -10.0
erp_dbm = 14.17
waveform = "LRR"

[[activation]]
start_frame = 0
active = []

[[activation]]
start_frame = 2
active = [1]
"""


def test_session_with_a_csv_log(tmp_path):
    pd.DataFrame(
        {
            "fr": [0, 0, 1, 2, 3, 3],
            "t": [0, 0, 0.1, 0.2, 0.3, 0.3],
            "rng": [20.0, 5.0, 20.1, 30.0, 19.9, 50.0],
            "az": [0, 0, 0.01, 0, 0, 0],
            "vel": [0.0] * 6,
            "snr": [1000.0, 10.0, 900.0, 800.0, 100.0, 10.0],
        }
    ).to_csv(tmp_path / "log.csv", index=False)
    (tmp_path / "session.toml").write_text(MANIFEST)
    ds = open_recording(tmp_path)
    assert ds.attrs["format"] == "csv"
    np.testing.assert_array_equal(ds["active_interferers"], [0, 0, 1, 1])
    a = associate_targets(ds, load_session(tmp_path).targets, range_tol_m=0.5, azimuth_tol_deg=2.0)
    np.testing.assert_array_equal(a["detected"].values[:, 0], [True, True, False, True])
    np.testing.assert_allclose(a["snr_db"].values[:, 0], [30.0, 29.542425, np.nan, 20.0], rtol=1e-6)
    np.testing.assert_array_equal(a["other_detections"], [1, 0, 1, 1])
    np.testing.assert_array_equal(a["active_interferers"], [0, 0, 1, 1])
