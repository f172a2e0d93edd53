"""The real TI mmWave ROS1 bag in ../shared/realdata/rio (skips with a reason where absent)."""

from __future__ import annotations

import numpy as np
import pytest

from ingest.formats import get_opener, guess_format
from radarlab.datasets import validate_detections

BAG = "rio/demo_datasets/ekf_rio/ti_mmwave_rospkg_demo.bag"


@pytest.fixture(scope="module")
def bag_ds(realdata):
    path = realdata / BAG
    if not path.is_file():
        pytest.skip(f"real ROS bag not present: {path} is missing")
    assert guess_format(path) == "rosbag"
    return get_opener("rosbag")([path])


@pytest.mark.realdata
def test_real_bag_frames_rate_and_fields(bag_ds):
    ds = validate_detections(bag_ds)
    assert ds.sizes["frame"] == 412
    t = ds["frame_time_s"].values
    rate_hz = (t.size - 1) / (t[-1] - t[0])
    assert rate_hz == pytest.approx(10.2, abs=0.1)
    assert np.all(np.diff(t) > 0)
    assert ds.attrs["ros_topic"] == "/ti_mmwave/radar_scan_pcl"
    assert ds.attrs["point_fields"] == ["x", "y", "z", "intensity", "velocity"]
    for name in ("x_m", "y_m", "z_m", "intensity", "velocity_mps", "range_m", "azimuth_deg", "elevation_deg"):
        assert np.isfinite(ds[name].values).all(), name


@pytest.mark.realdata
def test_real_bag_geometry_and_timing(bag_ds):
    ds = bag_ds
    assert float(ds["range_m"].max()) == pytest.approx(19.0, abs=0.5)
    np.testing.assert_allclose(
        ds["range_m"], np.sqrt(ds["x_m"] ** 2 + ds["y_m"] ** 2 + ds["z_m"] ** 2), rtol=1e-6
    )
    assert float(ds["x_m"].min()) > 0  # x is the boresight: everything is in front
    assert np.abs(ds["azimuth_deg"]).max() < 90
    # header stamps are zero in this bag: the time is the bag's record time (2021, s since 1970)
    assert ds.attrs["time_source"] == "bag record time (header.stamp is zero in every message)"
    t0 = float(ds["frame_time_s"][0])
    assert t0 > 1.6e9 and t0 < 1.7e9  # bag record time: seconds since 1970 (2020-2023)
    assert float(ds["frame_time_s"][-1] - ds["frame_time_s"][0]) == pytest.approx(40.2, abs=0.3)
    assert int(np.median(ds["n_detections"])) == 41
    # the TI driver's intensity is its SNR in dB (0.1 dB steps, >= its CFAR threshold)
    np.testing.assert_array_equal(ds["snr_db"], ds["intensity"])
    assert float(ds["snr_db"].min()) > 0
