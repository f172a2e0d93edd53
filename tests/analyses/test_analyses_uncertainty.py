"""Errors of the per-step curves: the frame bootstrap and the chunk errors, on known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from analyses.uncertainty import bootstrap_steps, chunk_errors, mean_db_statistic, power_mean_db_statistic


def _frames(values_db, active):
    return xr.DataArray(
        np.asarray(values_db, dtype=float),
        dims="frame",
        coords={"frame": np.arange(len(values_db)), "active_interferers": ("frame", np.asarray(active))},
    )


def test_constant_steps_have_no_error_and_the_reference_step_none_by_definition():
    # every frame of step 2 exactly 3 dB above the clean floor: no resample can change the rise
    x = _frames([10.0] * 6 + [13.0] * 6, [0] * 6 + [2] * 6)
    out = bootstrap_steps(
        x,
        statistic=power_mean_db_statistic,
        baseline_n_active=0,
        rng=np.random.default_rng(1),
        name="noise_rise",
    )
    assert out["n_active"].values.tolist() == [0, 2]
    assert out["noise_rise_se_db"].values == pytest.approx([0.0, 0.0])
    assert out["noise_rise_lo_db"].values[1] == pytest.approx(3.0)  # the interval is the rise itself


def test_bootstrap_error_of_a_two_valued_step_matches_the_delta_method_and_repeats_with_the_seed():
    # step 1: half the frames at 0 dB, half at 10 dB (power 1 and 10): mean 5.5, sd 4.5 (ddof 0)
    vals = [0.0] * 40 + [0.0, 10.0] * 20
    x = _frames(vals, [0] * 40 + [1] * 40)

    def run(seed):
        return bootstrap_steps(
            x,
            statistic=power_mean_db_statistic,
            baseline_n_active=0,
            rng=np.random.default_rng(seed),
            n_boot=4000,
            name="r",
        )

    a = run(3)
    delta = 10 / math.log(10) * 4.5 / math.sqrt(40) / 5.5  # 0.562 dB
    assert a["r_se_db"].values[1] == pytest.approx(delta, rel=0.1)
    assert a["r_lo_db"].values[1] < 10 * math.log10(5.5) < a["r_hi_db"].values[1]
    assert a["r_se_db"].values[1] == run(3)["r_se_db"].values[1]  # same seed, same numbers
    # a loss (sign -1) of dB-averaged values with NaN where the target was not seen
    snr = _frames([20.0] * 10 + [18.0, np.nan] * 5, [0] * 10 + [4] * 10)
    loss = bootstrap_steps(
        snr,
        statistic=mean_db_statistic,
        baseline_n_active=0,
        rng=np.random.default_rng(0),
        sign=-1.0,
        name="l",
    )
    assert loss["l_se_db"].values[1] == pytest.approx(0.0)
    assert loss["l_lo_db"].values[1] == pytest.approx(2.0)


def test_chunk_errors_from_independent_chunk_means():
    # clean step: 2 chunks at exactly 0 dB; step 5: one chunk at power 1, one at power 3
    x = _frames([0.0] * 8 + [0.0] * 4 + [10 * math.log10(3.0)] * 4, [0] * 8 + [5] * 8)
    chunk = np.repeat([0, 1, 2, 3], 4)
    out = chunk_errors(x, chunk, how="power", baseline_n_active=0, name="r")
    se = 10 / math.log(10) * np.std([1.0, 3.0], ddof=1) / math.sqrt(2) / 2.0  # 2.171 dB
    sd = np.std([0.0, 10 * math.log10(3.0)], ddof=1)  # 3.374 dB
    assert out["r_se_db"].values == pytest.approx([0.0, se])
    assert out["r_recording_sd_db"].values == pytest.approx([0.0, sd])
    with pytest.raises(ValueError, match="how"):
        chunk_errors(x, chunk, how="median", baseline_n_active=0)
