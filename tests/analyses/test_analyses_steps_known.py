"""Per-step reductions against answers worked out by hand (interleaved steps, unknown frames)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.noise_floor import noise_floor_steps
from analyses.pd import detection_rate_steps, false_detections_steps
from analyses.steps import frame_steps, per_step

# frames 10..17; steps interleaved and two frames of unknown count (-1), which are left out
ACT = np.array([2, 0, -1, 2, 0, 2, -1, 0])
FRAMES = np.arange(10, 18)


def _da(values, dims=("frame",), **coords):
    return xr.DataArray(
        np.asarray(values, dtype=float),
        dims=dims,
        coords={"frame": FRAMES, "active_interferers": ("frame", ACT), **coords},
    )


def test_frame_steps_drops_the_unknown_frames_and_keeps_their_labels():
    steps = frame_steps(_da(np.zeros(8)))
    assert steps.frame.values.tolist() == [10, 11, 13, 14, 15, 17]
    assert steps.values.tolist() == [2, 0, 2, 0, 2, 0]
    assert steps.dtype == np.int64


def test_per_step_takes_each_steps_frames_in_order():
    # frame order inside a step is kept: "first frame of the step" picks 11 / 10
    da = _da(FRAMES)
    first = per_step(da, lambda x: x.isel(frame=0, drop=True))
    assert first["n_active"].values.tolist() == [0, 2]
    assert first["n_frames"].values.tolist() == [3, 3]
    assert first.values.tolist() == [11.0, 10.0]
    assert first["step"].values.tolist() == [0, 1]


def test_false_detections_per_step_by_hand():
    # step 0: frames 11, 14, 17 -> counts 1, 0, 5; step 2: frames 10, 13, 15 -> 2, 2, 2
    n = _da([2, 1, 99, 2, 0, 2, 99, 5])
    fa = false_detections_steps(n)
    assert fa["false_per_frame"].values.tolist() == [2.0, 2.0]
    sd0 = np.sqrt(((1 - 2) ** 2 + (0 - 2) ** 2 + (5 - 2) ** 2) / 2)  # sqrt(7)
    assert fa["false_per_frame_se"].values == pytest.approx([sd0 / np.sqrt(3), 0.0], rel=1e-12)
    assert fa["false_per_frame_std"].values == pytest.approx([np.sqrt(14 / 3), 0.0], rel=1e-12)
    assert fa["frames_with_false"].values == pytest.approx([2 / 3, 1.0], rel=1e-12)


def test_detection_rate_per_step_by_hand():
    hits = np.array([[1, 0], [1, 1], [0, 0], [0, 0], [0, 1], [1, 0], [1, 1], [1, 1]])
    det = _da(hits, dims=("frame", "target"), target=["a", "b"])
    rate = detection_rate_steps(det)
    # step 0 (frames 11, 14, 17): a 1,0,1 b 1,1,1; step 2 (10, 13, 15): a 1,0,1 b 0,0,0
    np.testing.assert_allclose(rate.values, [[2 / 3, 1.0], [2 / 3, 0.0]], rtol=1e-12)
    assert rate.dims == ("step", "target")


def test_noise_floor_power_mean_and_rise_by_hand():
    # step 0: 0, 0, 0 dB -> 0 dB; step 2: 0, 10, 20 dB -> 10 log10(111 / 3) dB
    floor = _da([0.0, 0.0, 50.0, 10.0, 0.0, 20.0, 50.0, 0.0])
    out = noise_floor_steps(floor)
    expected = 10 * np.log10(111 / 3)
    assert out["noise_floor_db"].values == pytest.approx([0.0, expected], abs=1e-12)
    assert out["noise_rise_db"].values == pytest.approx([0.0, expected], abs=1e-12)
    assert out["noise_floor_min_db"].values.tolist() == [0.0, 0.0]
    assert out["noise_floor_max_db"].values.tolist() == [0.0, 20.0]
