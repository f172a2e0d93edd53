"""Per-frame detection analyses (detection rate with its error, farthest target detected,
degraded / lost steps with their intervals) on synthetic per-frame flags with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.curves import AnalysisConfig, detection_statistics
from analyses.max_range import NEVER
from analyses.pd import binomial_se, cluster_rate_se, detection_rate_steps, wilson_interval

RANGES = {"cr20": 20.0, "cr100": 100.0, "cr180": 180.0}
# detection rate per step (n_active 0, 3, 7, 12, 20) and target; every change of state is many SE
# away from its threshold with 400 frames per step (SE <= 0.025)
RATES = {
    "cr20": [1.0, 1.0, 1.0, 1.0, 1.0],
    "cr100": [1.0, 1.0, 0.97, 0.7, 0.3],
    "cr180": [1.0, 0.97, 0.75, 0.25, 0.1],
}
N_ACTIVE = [0, 3, 7, 12, 20]
N_FRAMES = 400


def _flags(rates=RATES, n_frames=N_FRAMES, seed=3, chunk=None) -> xr.DataArray:
    """Exactly round(rate * n) detections per step and target, in shuffled frames."""
    rng = np.random.default_rng(seed)
    cols = []
    for t in RANGES:
        col = []
        for p in rates[t]:
            k = int(round(p * n_frames))
            col.append(rng.permutation(np.r_[np.ones(k, bool), np.zeros(n_frames - k, bool)]))
        cols.append(np.concatenate(col))
    act = np.repeat(N_ACTIVE, n_frames)
    coords = {
        "frame": np.arange(act.size),
        "active_interferers": ("frame", act),
        "target": list(RANGES),
        "target_range_m": ("target", list(RANGES.values())),
    }
    if chunk is not None:
        coords["chunk"] = ("frame", chunk)
    return xr.DataArray(np.stack(cols, axis=1), dims=("frame", "target"), coords=coords)


def _stats(flags: xr.DataArray, **cfg) -> xr.Dataset:
    curves = xr.Dataset({"detection_rate": detection_rate_steps(flags.drop_vars("chunk", errors="ignore"))})
    return detection_statistics(curves, flags, AnalysisConfig(n_boot=400, **cfg))


def test_detection_rate_has_its_binomial_error_and_frame_count():
    out = _stats(_flags())
    for t, rates in RATES.items():
        assert out["detection_rate"].sel(target=t).values == pytest.approx(rates)
        p = np.asarray(rates)
        assert out["detection_rate_se"].sel(target=t).values == pytest.approx(np.sqrt(p * (1 - p) / N_FRAMES))
    assert out["n_units"].values.tolist() == [N_FRAMES] * 5
    assert out.attrs["detection_units"] == "frame"
    # the Wilson interval holds the rate and is not empty at 100 %
    lo, hi = out["detection_rate_lo"].values, out["detection_rate_hi"].values
    assert (lo <= out["detection_rate"].values + 1e-12).all() and (
        out["detection_rate"].values <= hi + 1e-12
    ).all()
    assert float(out["detection_rate_lo"].sel(target="cr20").isel(step=0)) < 1.0


def test_farthest_target_in_half_the_frames_and_the_steps_of_degradation_and_loss():
    out = _stats(_flags())
    assert out["max_range_measured_m"].values.tolist() == [180.0, 180.0, 180.0, 100.0, 20.0]
    # every decision is >= 3 SE from its threshold, so no replica changes it
    assert out["max_range_measured_se_m"].values == pytest.approx([0.0] * 5)
    want = {"cr20": (NEVER, NEVER), "cr100": (12, 20), "cr180": (7, 12)}
    for t, (deg, lost) in want.items():
        for name, value in (("degraded_from_n_active", deg), ("lost_from_n_active", lost)):
            assert int(out[name].sel(target=t)) == value, (t, name)
            assert int(out[f"{name}_lo"].sel(target=t)) == value, (t, name)
            assert int(out[f"{name}_hi"].sel(target=t)) == value, (t, name)
    assert out["degraded_from_n_active"].attrs["never"] == NEVER


def test_a_rate_at_its_threshold_gives_an_uncertain_range_and_an_interval():
    rates = {**RATES, "cr180": [1.0, 0.97, 0.75, 0.5, 0.1]}  # 50 % at 12 active: a coin flip
    out = _stats(_flags(rates))
    assert float(out["max_range_measured_se_m"].isel(step=3)) > 10.0  # 100 m or 180 m
    assert float(out["max_range_measured_lo_m"].isel(step=3)) == 100.0
    assert float(out["max_range_measured_hi_m"].isel(step=3)) == 180.0


def test_correlated_frames_count_as_one_unit_per_chunk():
    """Chunks of 10 identical frames: the rate's error is the binomial error over the chunks."""
    n_chunks, size = 40, 10
    per_chunk = np.zeros(n_chunks, bool)
    per_chunk[:12] = True  # 30 %
    flags = np.repeat(per_chunk, size)
    act = np.zeros(flags.size, int)
    chunk = np.repeat(np.arange(n_chunks), size)
    da = xr.DataArray(
        flags[:, None],
        dims=("frame", "target"),
        coords={
            "frame": np.arange(flags.size),
            "active_interferers": ("frame", act),
            "chunk": ("frame", chunk),
            "target": ["cr60"],
            "target_range_m": ("target", [60.0]),
        },
    )
    out = _stats(da)
    assert out["n_units"].values.tolist() == [n_chunks]
    assert out.attrs["detection_units"] == "chunk"
    se = float(out["detection_rate_se"].squeeze())
    assert se == pytest.approx(np.sqrt(0.3 * 0.7 / (n_chunks - 1)))
    assert se > 3 * float(binomial_se(0.3, flags.size))  # frames of one chunk are not independent


def test_error_helpers():
    assert binomial_se(np.array([0.5]), np.array([100]))[0] == pytest.approx(0.05)
    assert np.isnan(binomial_se(np.array([0.5]), np.array([0]))[0])
    lo, hi = wilson_interval(np.array([0.0]), np.array([20]))
    assert lo[0] == 0.0 and hi[0] == pytest.approx(0.161, abs=1e-3)  # the rule of three, roughly
    assert np.isnan(cluster_rate_se(np.array([[3.0]]), np.array([10])))


def test_the_radar_equation_is_called_out_where_the_detections_disagree():
    from analyses.metrics import range_disagreement

    out = _stats(_flags())
    out["max_range_predicted_m"] = xr.DataArray(
        [200.0, 150.0, 120.0, 90.0, 69.0],
        dims="step",
        attrs={"basis": "power-averaged noise-floor rise", "clean_max_range_m": 200.0},
    )
    dis = range_disagreement(out, 0.5)
    # 150 and 120 m: the 180 m reflector is still seen; 90 m: the 100 m one (70 %); 69 m: agrees
    assert dis["steps"] == [3, 7, 12]
    s = dis["sentence"]
    assert "power-averaged noise-floor rise" in s and "gives 90 m with 12 active" in s
    assert "100 m reflector (cr100) is still detected in 70 ± 2 % of 400 frames" in s
    assert "3 of 5 steps" in s and "clean range 200 m" in s
    # 100 m still seen where 90 m is predicted from 200 m: the clean range would have to exceed 222 m
    assert "the clean maximum range exceeds 222 m" in s
    out["max_range_predicted_m"] = xr.DataArray([200.0, 190.0, 190.0, 150.0, 60.0], dims="step")
    assert range_disagreement(out, 0.5) is None


def test_findings_say_never_and_show_no_sentinel():
    from analyses.metrics import findings

    out = _stats(_flags())
    out = out.assign_coords(n_active=("step", N_ACTIVE), n_frames=("step", [N_FRAMES] * 5))
    rows = findings(out, None, AnalysisConfig())
    deg = next(f for f in rows if f["quantity"].startswith("cr20 (20 m) degraded"))
    assert deg["measured"] is None and deg["measured_text"] == "never (up to 20)"
    assert "at no step up to 20 active" in deg["sentence"]
    lost = next(f for f in rows if f["quantity"].startswith("cr180 (180 m) lost"))
    assert lost["measured"] == 12.0 and lost["measured_text"] == "12"
    for f in rows:
        assert "-1" not in f["measured_text"] + f["simulated_text"] + f["sentence"]
        assert "[" not in f["quantity"] and "_" not in f["quantity"]  # named rows, no metric keys


def test_the_twin_counts_its_chunks_not_its_frames():
    from analyses.comparison import twin_units

    out = _stats(_flags())
    out = out.assign_coords(n_active=("step", N_ACTIVE), n_frames=("step", [N_FRAMES] * 5))
    out.attrs["twin_chunk_frames"] = 40
    tw = twin_units(out, AnalysisConfig(n_boot=200))
    assert tw["n_units"].values.tolist() == [10] * 5
    assert tw.attrs["detection_units"] == "chunk"
    chunk = tw["frame_detected"]["chunk"].values
    assert np.unique(chunk).size == 50 and (np.bincount(chunk) == 40).all()
    assert tw["detection_rate"].values == pytest.approx(out["detection_rate"].values)
