"""Known-answer tests of the per-step analyses on hand-made per-frame series."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.max_range import clean_max_range_m, measured_max_range, predicted_max_range, target_degradation
from analyses.noise_floor import noise_floor_steps
from analyses.pd import detection_rate_steps, false_detections_steps
from analyses.similarity import extra_loss, interferer_similarity, similarity_steps, waveform_similarity
from analyses.snr import snr_steps
from analyses.steps import NoCleanStepError, baseline_step, step_counts
from radarlab.waveform import RADAR_A


def _per_frame(values, active, name="noise_floor_db"):
    values = np.asarray(values, dtype=float)
    return xr.DataArray(
        values,
        dims="frame",
        name=name,
        coords={"frame": np.arange(values.size), "active_interferers": ("frame", active)},
    )


def test_three_db_in_half_the_frames_is_a_three_db_step():
    floor = _per_frame(np.r_[np.full(10, -80.0), np.full(10, -77.0)], np.r_[[0] * 10, [5] * 10])
    out = noise_floor_steps(floor)
    assert out["n_active"].values.tolist() == [0, 5]
    assert out["n_frames"].values.tolist() == [10, 10]
    assert out["noise_rise_db"].values == pytest.approx([0.0, 3.0], abs=1e-12)
    assert out["noise_floor_std_db"].values == pytest.approx([0.0, 0.0])
    assert out.attrs["averaging"] == "power"


def test_power_and_db_averaging_differ_as_derived():
    # step 1: half the frames untouched, half 10 dB up -> power mean 10 log10(5.5) = 7.404 dB, dB mean 5 dB
    floor = _per_frame(np.r_[np.zeros(4), 0, 10, 0, 10], np.r_[[0] * 4, [3] * 4])
    power = noise_floor_steps(floor, how="power")
    dbavg = noise_floor_steps(floor, how="db")
    assert power["noise_rise_db"].values[1] == pytest.approx(10 * np.log10(5.5), abs=1e-12)
    assert dbavg["noise_rise_db"].values[1] == pytest.approx(5.0, abs=1e-12)
    assert dbavg.attrs["averaging"] == "db"
    with pytest.raises(ValueError, match="how"):
        noise_floor_steps(floor, how="median")


def test_unknown_frames_are_left_out_and_steps_sorted():
    floor = _per_frame([1.0, 2.0, 3.0, 50.0, 1.0], [2, 0, 2, -1, 0])
    out = noise_floor_steps(floor, how="db")
    assert out["n_active"].values.tolist() == [0, 2]
    assert out["noise_floor_db"].values == pytest.approx([1.5, 2.0])
    assert step_counts(floor).tolist() == [0, 2]


def test_no_interference_free_step_is_a_clear_error():
    floor = _per_frame([1.0, 2.0], [3, 5])
    with pytest.raises(NoCleanStepError, match="no interference-free step"):
        noise_floor_steps(floor)
    out = noise_floor_steps(floor, baseline="lowest", how="db")
    assert out.attrs["baseline_n_active"] == 3
    assert out["noise_rise_db"].values == pytest.approx([0.0, 1.0])
    assert baseline_step(floor, 5) == 5
    with pytest.raises(ValueError, match="not one of the steps"):
        baseline_step(floor, 4)


def test_snr_loss_and_seen_fraction():
    snr = np.array([[20.0, 10.0], [20.0, 10.0], [17.0, np.nan], [15.0, 8.0]])
    da = xr.DataArray(
        snr,
        dims=("frame", "target"),
        coords={
            "frame": np.arange(4),
            "active_interferers": ("frame", [0, 0, 5, 5]),
            "target": ["cr60", "cr180"],
            "target_range_m": ("target", [60.0, 180.0]),
        },
    )
    out = snr_steps(da)
    assert out["snr_db"].sel(target="cr60").values == pytest.approx([20.0, 16.0])
    assert out["snr_loss_db"].sel(target="cr60").values == pytest.approx([0.0, 4.0])
    assert out["snr_loss_db"].sel(target="cr180").values == pytest.approx([0.0, 2.0])
    assert out["seen_fraction"].sel(target="cr180").values == pytest.approx([1.0, 0.5])
    assert "target_range_m" in out.coords


def test_predicted_range_follows_the_fourth_root():
    loss = xr.DataArray([0.0, 6.5, np.nan], dims="step", coords={"n_active": ("step", [0, 15, 20])})
    r = predicted_max_range(loss, 200.0)
    assert r.values[:2] == pytest.approx([200.0, 200.0 * 10 ** (-6.5 / 40)])
    loss = 1 - r.values[1] / 200.0
    assert loss == pytest.approx(0.312, abs=5e-4)  # the paper's 31 %
    assert np.isnan(r.values[2])
    # a target of 20 dB at 60 m with a 10 dB detection threshold: 60 * 10^(10/40)
    assert clean_max_range_m(60.0, 20.0, 10.0) == pytest.approx(60.0 * 10**0.25)
    with pytest.raises(ValueError):
        predicted_max_range(loss, -1.0)


def _radar_b_rates():
    """The paper's Radar B field run: 180 m degrades from 7 on and is lost from 12 on;
    200 m is lost from 3 on; 120 m and 140 m are lost from 20 on; 60 m and 80 m stay."""
    n = np.arange(31)
    ranges = [60.0, 80.0, 120.0, 140.0, 180.0, 200.0]
    rate = np.ones((n.size, len(ranges)))
    rate[n >= 3, 5] = 0.0
    rate[(n >= 7) & (n < 12), 4] = 0.7
    rate[n >= 12, 4] = 0.1
    rate[n == 13, 4] = 0.6  # one lucky step does not bring the target back for good
    rate[n >= 20, 2:4] = 0.2
    return xr.DataArray(
        rate,
        dims=("step", "target"),
        coords={
            "step": n,
            "n_active": ("step", n),
            "target_range_m": ("target", ranges),
            "target": [f"cr{int(r)}" for r in ranges],
        },
    )


def test_measured_range_and_degradation_of_the_180_m_target():
    rate = _radar_b_rates()
    rmax = measured_max_range(rate, fraction=0.5)
    assert rmax.values[0] == 200.0
    assert rmax.values[-1] == 80.0
    assert rmax.sel(step=12).item() == 140.0
    deg = target_degradation(rate, degraded_fraction=0.9, fraction=0.5)
    assert int(deg["degraded_from_n_active"].sel(target="cr180")) == 7
    assert int(deg["lost_from_n_active"].sel(target="cr180")) == 14
    assert int(deg["lost_from_n_active"].sel(target="cr60")) == -1
    rate2 = rate.copy()
    rate2[13, 4] = 0.1
    assert int(target_degradation(rate2)["lost_from_n_active"].sel(target="cr180")) == 12


def test_detection_rate_and_false_detections_per_step():
    detected = xr.DataArray(
        [[True, True], [True, False], [False, False], [True, False]],
        dims=("frame", "target"),
        coords={"frame": np.arange(4), "active_interferers": ("frame", [0, 0, 4, 4])},
    )
    rate = detection_rate_steps(detected)
    assert rate.values.tolist() == [[1.0, 0.5], [0.5, 0.0]]
    fa = false_detections_steps(
        xr.DataArray([0, 2, 5, 0], dims="frame", coords={"active_interferers": ("frame", [0, 0, 4, 4])})
    )
    assert fa["false_per_frame"].values.tolist() == [1.0, 2.5]
    assert fa["frames_with_false"].values.tolist() == [0.5, 0.5]


def test_similarity_of_slopes_to_radar_a():
    # radar A: 26 MHz/us, IF band 25 MHz, T_c 18.88 us
    assert waveform_similarity(RADAR_A, 25e12) == 1.0
    assert waveform_similarity(RADAR_A, 10e12) == pytest.approx(25e6 / (16e12 * 18.88e-6))
    assert waveform_similarity(RADAR_A, 26e12, band_hz=(79e9, 79.3e9)) == 0.0

    class Itf:
        def __init__(self, id, waveform):
            self.id, self.waveform = id, waveform

    sims = interferer_similarity(RADAR_A, [Itf(1, "LRR"), Itf(2, {"slope_hz_per_s": 25.5e12}), Itf(3, "SRR")])
    # radar A sweeps 76.889-77.38 GHz; a 27 MHz/us x 17.5 us SRR ramp starting in 77-80.53 GHz
    # overlaps it when it starts below 77.38 GHz: (77.38 - 77) / (81 - 0.4725 - 77)
    p_srr = (RADAR_A.carrier_hz + 26e12 * 18.88e-6 - 77e9) / (81e9 - 27e12 * 17.5e-6 - 77e9)
    assert sims[3] == pytest.approx(1.0 * p_srr)  # SRR spans 27-33: 26 is 1 MHz/us away
    assert sims[1] < 0.05  # LRR: 10 MHz/us, rarely in band
    assert sims[2] == 1.0


def test_extra_loss_of_similar_waveforms():
    n = np.arange(31)
    m = np.clip(n - 20, 0, None)  # interferers 21-30 are similar
    c = 0.12
    loss = 10 * np.log10(1 + c * (n - m)) + np.where(m > 0, 3.0, 0.0)
    loss_da = xr.DataArray(loss, dims="step", coords={"step": n, "n_active": ("step", n)})
    sets = {int(k): tuple(range(1, k + 1)) for k in n}
    sim = {i: (1.0 if i > 20 else 0.05) for i in range(1, 31)}
    marks = similarity_steps(n, sets, sim)
    assert marks.attrs["first_similar_n_active"] == 21
    assert marks["n_similar_active"].values.tolist() == m.tolist()
    out = extra_loss(loss_da, marks["n_similar_active"])
    assert out.attrs["inr_per_interferer"] == pytest.approx(c)
    assert np.nanmax(np.abs(out["extra_loss_db"].values[21:] - 3.0)) < 1e-9
    assert np.all(np.isnan(out["extra_loss_db"].values[:21]))
    assert out.attrs["mean_extra_loss_db"] == pytest.approx(3.0)
