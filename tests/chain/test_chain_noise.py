"""Noise floor and reference SNR known answers (physics notes, "Noise floor convention")."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from _chain_signals import complex_noise, point_target

from radarlab.chain.fft import doppler_fft, range_fft
from radarlab.chain.integrate import noncoherent_integration, to_db
from radarlab.chain.noise import average_noise_floor_db, noise_cell_mask, noise_floor_db, reference_snr_db
from radarlab.datasets import adc_dataset
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, thermal_noise_power_w
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=128)
KTFB_W = thermal_noise_power_w(12.0, WF.sample_rate_hz)  # k T0 F B with F = 12 dB, B = f_s


def rd_power(x: np.ndarray) -> xr.DataArray:
    return noncoherent_integration(doppler_fft(range_fft(adc_dataset(x, WF))))


@pytest.fixture(scope="module")
def noise_cube() -> np.ndarray:
    return complex_noise(np.random.default_rng(5), (2, WF.n_chirps, 4, WF.n_samples), KTFB_W)


def test_noise_floor_reads_ktfb_and_estimators_agree(noise_cube):
    power = rd_power(noise_cube)
    assert power.attrs["n_looks"] == 4
    expected = 10 * np.log10(KTFB_W)
    floors = {m: noise_floor_db(power, method=m).values for m in ("mean", "median", "trimmed")}
    for method, value in floors.items():
        assert value.shape == (2,)
        np.testing.assert_allclose(value, expected, atol=0.05, err_msg=method)
    np.testing.assert_allclose(floors["median"], floors["mean"], atol=0.04)
    np.testing.assert_allclose(floors["trimmed"], floors["mean"], atol=0.04)
    # without the Gamma(n_looks) correction the median would read low by ~0.36 dB (4 looks)
    raw_median = 10 * np.log10(np.median(power.values[0]))
    assert expected - raw_median > 0.3


def test_noise_floor_ignores_a_strong_target(noise_cube):
    target = point_target(
        WF, range_m=40.0, velocity_mps=6.0, n_channels=4, n_frames=2, amplitude=0.3 * np.sqrt(KTFB_W)
    )
    power = rd_power(noise_cube + target)
    peak_snr = 10 * np.log10(float(power.max()) / KTFB_W)
    assert peak_snr > 30
    expected = 10 * np.log10(KTFB_W)
    plain_mean = noise_floor_db(power, method="mean").values
    assert np.all(plain_mean - expected > 0.1)  # the target biases an unguarded mean ...
    for method in ("mean", "median", "trimmed"):
        guarded = noise_floor_db(power, method=method, exclude_range_m=[40.0], guard_m=2.0).values
        np.testing.assert_allclose(guarded, expected, atol=0.05, err_msg=method)
    for method in ("median", "trimmed"):  # ... the robust estimators hardly notice it
        np.testing.assert_allclose(noise_floor_db(power, method=method).values, expected, atol=0.1)


def test_noise_cells_avoid_zero_doppler_edges_and_targets():
    rd = xr.DataArray(
        np.ones((8, 100)),
        dims=("doppler", "range"),
        coords={"doppler": np.arange(8) - 4, "range_m": ("range", np.arange(100) * 0.5)},
    )
    mask = noise_cell_mask(
        rd, exclude_range_m=[20.0], guard_m=1.0, exclude_zero_doppler_bins=1, edge_fraction=0.05
    ).values
    assert not mask[3:6].any() and mask[2].any() and mask[6].any()  # bins -1, 0, 1 excluded
    assert not mask[:, :5].any() and not mask[:, 95:].any()
    assert not mask[:, 38:43].any() and mask[0, 37] and mask[0, 43]


def test_average_noise_floor_power_vs_db():
    assert average_noise_floor_db([0.0, 10.0], how="power") == pytest.approx(10 * np.log10(5.5))
    assert average_noise_floor_db([0.0, 10.0], how="db") == pytest.approx(5.0)
    da = xr.DataArray([0.0, 10.0, 10.0], dims="frame")
    assert float(average_noise_floor_db(da)) == pytest.approx(10 * np.log10(7.0))


def test_reference_snr_known_answer(rng):
    bin_m = SPEED_OF_LIGHT_M_PER_S * WF.sample_rate_hz / (2 * WF.slope_hz_per_s * WF.n_samples)
    r = 100 * bin_m  # on a bin centre, static: zero Doppler
    a = 0.05
    x = point_target(WF, range_m=r, n_channels=4, amplitude=a) + complex_noise(
        rng, (1, WF.n_chirps, 4, WF.n_samples)
    )
    power = rd_power(x)
    snr = reference_snr_db(power, [r])
    # periodic Hann both ways: SNR = a^2 / sigma^2 * N_r * N_d * (cg^2 / ng)^2 with cg^2/ng = 2/3
    expected = 10 * np.log10(a**2 * WF.n_samples * WF.n_chirps * (2 / 3) ** 2)
    assert snr.dims == ("frame", "target")
    assert float(snr[0, 0]) == pytest.approx(expected, abs=0.15)
    assert float(to_db(power).max()) == pytest.approx(expected, abs=0.2)


def test_noise_bad_input_names_the_argument(noise_cube):
    power = rd_power(noise_cube[:1])
    with pytest.raises(ValueError, match="method"):
        noise_floor_db(power, method="mode")
    with pytest.raises(ValueError, match="linear power"):
        noise_floor_db(to_db(power))
    with pytest.raises(ValueError, match="edge_fraction"):
        noise_floor_db(power, edge_fraction=0.7)
    with pytest.raises(ValueError, match="exclude_range_m"):
        noise_floor_db(power, exclude_range_m=[np.nan])
    with pytest.raises(ValueError, match="no noise cells"):
        noise_floor_db(power, exclude_range_m=[70.0], guard_m=500.0)
    with pytest.raises(ValueError, match="range_m"):
        reference_snr_db(power, [500.0])
    bad = power.copy()
    bad[0, 10, 100] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        noise_floor_db(bad)
    with pytest.raises(ValueError, match="how"):
        average_noise_floor_db([1.0], how="median")
