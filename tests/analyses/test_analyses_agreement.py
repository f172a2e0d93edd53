"""Agreement of measured and simulated curves, and the content-addressed cache."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.agreement import agreement, inconclusive_reason
from analyses.cache import Cache


def _curve(values, n_active):
    return xr.DataArray(
        np.asarray(values, dtype=float),
        dims="step",
        coords={"step": np.arange(len(values)), "n_active": ("step", n_active)},
    )


def test_difference_max_mean_and_verdict():
    m = _curve([0.0, 2.5, 5.1, 7.0], [0, 5, 10, 15])
    s = _curve([0.0, 2.0, 5.0, 8.0, 9.0], [0, 5, 10, 15, 20])
    a = agreement(m, s, name="noise_rise_db")
    assert a.table["difference_db"].values == pytest.approx([0.0, 0.5, 0.1, -1.0])
    assert a.max_abs_difference_db == pytest.approx(1.0)
    assert a.mean_difference_db == pytest.approx(-0.1)
    assert a.mean_abs_difference_db == pytest.approx(0.4)
    assert a.passed and a.tolerance_db == 1.5
    assert a.missing_in_measurement == (20,) and a.missing_in_simulation == ()
    assert not agreement(m, s, tolerance_db=0.9).passed
    rows = a.summary()["steps"]
    assert [r["n_active"] for r in rows] == [0, 5, 10, 15]


def test_agreement_rejects_curves_without_common_steps():
    with pytest.raises(ValueError, match="share no step"):
        agreement(_curve([1.0], [3]), _curve([1.0], [4]))
    with pytest.raises(ValueError, match="tolerance"):
        agreement(_curve([1.0], [3]), _curve([1.0], [3]), tolerance_db=-1)


def test_cache_hits_on_same_inputs_and_misses_on_changed_ones(tmp_path):
    data = tmp_path / "adc.bin"
    data.write_bytes(b"\x01\x02" * 100)
    cache = Cache(tmp_path / "cache")
    params = {"window": "hann", "pfa": 1e-4}
    key = cache.key("maps", files=[data], texts=["name = 'x'"], params=params)
    assert key == cache.key("maps", files=[data], texts=["name = 'x'"], params=dict(reversed(params.items())))
    assert key != cache.key("maps", files=[data], texts=["name = 'y'"], params=params)
    assert key != cache.key("maps", files=[data], texts=["name = 'x'"], params={**params, "pfa": 1e-5})
    calls = []

    def compute():
        calls.append(1)
        return xr.Dataset({"floor_db": ("frame", np.array([1.0, 2.0]) / 3.0, {"units": "dB"})})

    first = cache.dataset(key, compute)
    second = cache.dataset(key, compute)
    assert len(calls) == 1 and cache.hits == 1 and cache.misses == 1
    np.testing.assert_array_equal(first["floor_db"].values, second["floor_db"].values)
    data.write_bytes(b"\x01\x03" * 100)
    assert cache.key("maps", files=[data], texts=["name = 'x'"], params=params) != key
    cache.put_json(key, {"rise_db": 3.0})
    assert cache.get_json(key) == {"rise_db": 3.0}
    assert not list((tmp_path / "cache").rglob("*.part"))
    off = Cache(tmp_path / "off", enabled=False)
    off.dataset(key, compute)
    assert len(calls) == 2 and not (tmp_path / "off").exists()


def test_verdict_weighs_the_combined_standard_error():
    # tolerance 1.5 dB; step 5 differs by 1.0 (pass), step 10 by 2.5 with combined SE 0.5 dB
    # (2.5 <= 1.5 + 2 * 0.5: inconclusive), step 15 by 4.0 with combined SE 0.5 (fail)
    m = _curve([0.0, 3.0, 7.5, 12.0], [0, 5, 10, 15])
    s = _curve([0.0, 2.0, 5.0, 8.0], [0, 5, 10, 15])
    se_m = _curve([0.0, 0.3, 0.3, 0.3], [0, 5, 10, 15])
    se_s = _curve([0.0, 0.4, 0.4, 0.4], [0, 5, 10, 15])
    a = agreement(m, s, measured_se_db=se_m, simulated_se_db=se_s)
    assert a.table["combined_se_db"].values[1:] == pytest.approx([0.5, 0.5, 0.5])
    assert list(a.table["verdict"].values) == ["pass", "pass", "inconclusive", "fail"]
    assert a.verdict == "fail" and not a.passed
    # without the failing step the curve is inconclusive, not passed
    b = agreement(m[:3], s[:3], measured_se_db=se_m, simulated_se_db=se_s)
    assert b.verdict == "inconclusive"
    assert b.summary()["steps"][2]["verdict"] == "inconclusive"
    # without errors, 2.5 dB against 1.5 dB fails outright
    assert agreement(m[:3], s[:3]).verdict == "fail"


def test_inconclusive_reason_names_the_error_that_makes_the_band():
    """Step 10: |diff| 2.0 > 1.5 but < 1.5 + 2 * 0.5 with the measurement's own SE (0.5)
    larger than the twin's scatter (0.2): frames would tell. Step 15: |diff| 1.8 with the
    twin's recording scatter (0.6) the larger: the timing. Step 5 passes and is not named."""
    m = _curve([0.0, 1.0, 7.0, 9.8], [0, 5, 10, 15])
    s = _curve([0.0, 1.2, 5.0, 8.0], [0, 5, 10, 15])
    se_m = _curve([0.0, 0.1, 0.5, 0.1], [0, 5, 10, 15])
    sd = _curve([0.0, 0.1, 0.2, 0.6], [0, 5, 10, 15])
    a = agreement(m, s, measured_se_db=se_m, recording_sd_db=sd)
    assert [str(v) for v in a.table["verdict"].values] == ["pass", "pass", "inconclusive", "inconclusive"]
    text = inconclusive_reason(a.summary())
    assert text.startswith("inconclusive at 10, 15 active: |measured - twin| 2.00, 1.80 dB")
    assert "within it + 2 combined SE (0.50, 0.60 dB)" in text
    assert "the recording's frame error (0.50, 0.10 dB; more frames per step shrink it)" in text
    assert "the twin's scatter of one recording this long (0.20, 0.60 dB" in text
    assert text.endswith("at 10 the recording's is the larger, at 15 the twin's is the larger.")
    assert inconclusive_reason(agreement(m, m).summary()) is None
