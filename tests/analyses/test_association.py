"""Reference-target association: known answers by hand."""

from __future__ import annotations

import numpy as np
import pytest

from analyses.association import associate_targets
from analyses.pd import detection_rate_steps, false_detections_steps
from ingest.columns import UNKNOWN_FRAME
from radarlab.datasets import detection_dataset
from radarlab.errors import InputError
from radarlab.session import Target

TARGETS = [Target("cr20", 10.0, 20.0, 0.0), Target("cr40", 10.0, 40.0, 10.0)]


def _dets(frame, r, az, snr, *, frames=None, vel=None, active=None):
    n = len(frame)
    return detection_dataset(
        frame,
        time_s=np.asarray(frame) * 0.1,
        range_m=r,
        azimuth_deg=az,
        velocity_mps=np.zeros(n) if vel is None else vel,
        snr_db=snr,
        frame=frames,
        frame_time_s=None if frames is None else np.asarray(frames) * 0.1,
        active_interferers=active,
    )


def test_gates_strongest_detection_and_other_detections():
    ds = _dets(
        [0, 0, 0, 0, 1, 1, 3],
        [20.3, 19.6, 5.0, 40.5, 20.2, 60.0, 39.5],
        [1.0, -2.0, 0.0, 12.0, 6.0, 0.0, 9.0],
        [30.0, 33.0, 9.0, 15.0, 25.0, 11.0, 14.0],
        frames=[0, 1, 2, 3],
    )
    a = associate_targets(ds, TARGETS, range_tol_m=1.0, azimuth_tol_deg=5.0)
    assert a["detected"].dims == ("frame", "target")
    np.testing.assert_array_equal(a["target"], ["cr20", "cr40"])
    np.testing.assert_array_equal(
        a["detected"], [[True, True], [False, False], [False, False], [False, True]]
    )
    # frame 0: two detections in cr20's gate, the stronger (33 dB at 19.6 m) is the target's
    np.testing.assert_allclose(a["snr_db"], [[33, 15], [np.nan, np.nan], [np.nan, np.nan], [np.nan, 14]])
    np.testing.assert_allclose(a["range_m"].sel(target="cr20")[0], 19.6)
    np.testing.assert_array_equal(a["n_gated"], [[2, 1], [0, 0], [0, 0], [0, 1]])
    # frame 1: 20.2 m at 6 deg is outside the 5 deg gate -> an other detection, as is 60 m
    np.testing.assert_array_equal(a["other_detections"], [1, 2, 0, 0])
    np.testing.assert_array_equal(a["n_detections"], [4, 2, 0, 1])
    np.testing.assert_allclose(a["target_range_m"], [20, 40])


def test_overlapping_gates_go_to_the_nearest_target():
    targets = [
        {"name": "a", "range_m": 10.0, "azimuth_deg": 0.0},
        {"name": "b", "range_m": 11.0, "azimuth_deg": 0.0},
    ]
    ds = _dets([0, 0], [10.4, 10.6], [0.0, 0.0], [20.0, 21.0])
    a = associate_targets(ds, targets, range_tol_m=1.0, azimuth_tol_deg=3.0)
    np.testing.assert_allclose(a["range_m"].values, [[10.4, 10.6]])
    np.testing.assert_array_equal(a["other_detections"], [0])


def test_azimuth_difference_wraps_and_velocity_gate():
    targets = [Target("back", 0.0, 15.0, 179.0, velocity_mps=-3.0)]
    ds = _dets([0, 1], [15.0, 15.0], [-179.0, -179.0], [12.0, 13.0], vel=np.array([-3.2, 5.0]))
    a = associate_targets(ds, targets, azimuth_tol_deg=3.0)
    np.testing.assert_array_equal(a["detected"].values[:, 0], [True, True])
    b = associate_targets(ds, targets, azimuth_tol_deg=3.0, velocity_tol_mps=0.5)
    np.testing.assert_array_equal(b["detected"].values[:, 0], [True, False])
    np.testing.assert_array_equal(b["other_detections"], [0, 1])


def test_feeds_the_per_step_curves():
    ds = _dets(
        [0, 1, 2, 2, 3],
        [20.0, 20.1, 33.0, 20.0, 50.0],
        [0, 0, 0, 0, 0],
        [30, 29, 10, 18, 9],
        frames=[0, 1, 2, 3],
        active=[0, 0, 2, 2],
    )
    a = associate_targets(ds, TARGETS[:1])
    rate = detection_rate_steps(a["detected"])
    np.testing.assert_allclose(rate.values[:, 0], [1.0, 0.5])
    false = false_detections_steps(a["other_detections"])
    np.testing.assert_allclose(false["false_per_frame"], [0.0, 1.0])
    np.testing.assert_array_equal(a["active_interferers"], [0, 0, 2, 2])


def test_bad_inputs():
    ds = _dets([UNKNOWN_FRAME], [20.0], [0.0], [10.0])
    with pytest.raises(InputError, match="frames are unknown"):
        associate_targets(ds, TARGETS)
    ok = _dets([0], [20.0], [0.0], [10.0])
    with pytest.raises(InputError, match="no reference targets"):
        associate_targets(ok, [])
    with pytest.raises(ValueError, match="range_tol_m must be a positive number"):
        associate_targets(ok, TARGETS, range_tol_m=0)
    with pytest.raises(InputError, match="not unique"):
        associate_targets(ok, [TARGETS[0], TARGETS[0]])
