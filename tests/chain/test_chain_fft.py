"""Known-answer tests of the windows and the range / Doppler FFTs."""

from __future__ import annotations

import dask.array as dsa
import numpy as np
import pytest
import xarray as xr
from _chain_signals import point_target

from radarlab.chain.fft import doppler_fft, range_fft
from radarlab.chain.windows import get_window, window_gains
from radarlab.datasets import adc_dataset
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=64)


def test_windows_are_float32_and_named():
    for name in ("hann", "hamming", "blackman", "chebyshev", "none", "rect"):
        w = get_window(name, 64)
        assert w.dtype == np.float32 and w.shape == (64,)
    assert np.all(get_window("none", 8) == 1)
    # periodic Hann: coherent gain 1/2, noise gain 3/8
    cg, ng = window_gains(get_window("hann", 64))
    assert cg == pytest.approx(0.5, abs=1e-6) and ng == pytest.approx(0.375, abs=1e-6)
    # Chebyshev: the sidelobes sit at the requested level below the main lobe
    spec = np.abs(np.fft.fft(get_window("chebyshev", 64, sidelobe_db=60.0), 4096))
    with np.errstate(divide="ignore"):
        spec_db = 20 * np.log10(spec / spec.max())
    first_null = np.argmax(np.diff(spec_db[:400]) > 0)
    assert spec_db[first_null:2048].max() == pytest.approx(-60.0, abs=0.5)


def test_window_bad_input_names_argument():
    with pytest.raises(ValueError, match="window name"):
        get_window("kaiser-ish", 16)
    with pytest.raises(ValueError, match="n must"):
        get_window("hann", 0)
    with pytest.raises(ValueError, match="sidelobe_db"):
        get_window("chebyshev", 16, sidelobe_db=float("nan"))


@pytest.mark.parametrize("n_fft", [None, 1024])
@pytest.mark.parametrize("range_m", [12.34, 30.0, 101.7])
def test_tone_peaks_at_its_range_bin(range_m, n_fft):
    x = point_target(WF, range_m=range_m)[:, :4]
    rp = range_fft(x[0], WF, n_fft=n_fft)
    d_r = SPEED_OF_LIGHT_M_PER_S * WF.sample_rate_hz / (2 * WF.slope_hz_per_s * (n_fft or WF.n_samples))
    peak = int(np.abs(rp.values).mean(axis=(0, 1)).argmax())
    assert peak == round(range_m / d_r)
    assert abs(float(rp.range_m[peak]) - range_m) <= d_r / 2
    assert rp.dims == ("chirp", "channel", "range") and rp.dtype == np.complex64
    assert rp.range_m.attrs["units"] == "m"


def test_range_axis_one_sided_covers_the_if_band_and_two_sided_has_negative_ranges():
    rp = range_fft(point_target(WF, range_m=20.0)[0, :2], WF)
    assert float(rp.range_m[0]) == 0.0
    assert float(rp.range_m[-1]) == pytest.approx(WF.max_range_m * (1 - 1 / WF.n_samples))
    x = np.conj(point_target(WF, range_m=20.0)[0, :2])  # energy in the negative half
    two = range_fft(x, WF, two_sided=True, window="none")
    peak = int(np.abs(two.values).mean(axis=(0, 1)).argmax())
    assert float(two.range_m[peak]) == pytest.approx(-20.0, abs=WF.range_resolution_m / 2)


@pytest.mark.parametrize("velocity_mps", [-7.3, 4.1])
def test_moving_target_lands_in_its_doppler_bin_with_its_sign(velocity_mps):
    ds = adc_dataset(point_target(WF, range_m=25.0, velocity_mps=velocity_mps), WF)
    rd = doppler_fft(range_fft(ds))
    assert rd.dims == ("frame", "doppler", "channel", "range")
    power = np.abs(rd.values[0, :, 0, :]) ** 2
    d_idx, _ = np.unravel_index(power.argmax(), power.shape)
    v = float(rd.velocity_mps[d_idx])
    assert abs(v - velocity_mps) <= WF.velocity_resolution_mps / 2
    assert np.sign(v) == np.sign(velocity_mps)  # positive = receding
    assert float(rd.velocity_mps[rd.sizes["doppler"] // 2]) == 0.0


def test_tdm_doppler_period_comes_from_chirp_time():
    wf = RADAR_A.replace(n_chirps=128, n_tx=2, n_rx=4)
    x = point_target(wf, range_m=20.0, velocity_mps=3.0, n_channels=8, chirp_period_s=wf.doppler_period_s)
    ds = adc_dataset(x, wf)
    assert float(ds.chirp_time_s[1]) == pytest.approx(2 * wf.pri_s)
    rd = doppler_fft(range_fft(ds))
    power = np.abs(rd.values[0, :, 0, :]) ** 2
    d_idx, _ = np.unravel_index(power.argmax(), power.shape)
    assert abs(float(rd.velocity_mps[d_idx]) - 3.0) <= wf.velocity_resolution_mps / 2
    assert float(np.abs(rd.velocity_mps).max()) == pytest.approx(wf.max_velocity_mps, rel=1e-6)


def test_lazy_input_stays_lazy_and_equals_eager(rng):
    x = point_target(WF, range_m=40.0, velocity_mps=2.0, n_channels=4, n_frames=3)
    x = x + 0.1 * rng.standard_normal(x.shape).astype(np.float32)
    eager = adc_dataset(x.astype(np.complex64), WF)
    lazy = adc_dataset(dsa.from_array(x.astype(np.complex64), chunks=(1, 64, 4, 236)), WF)
    rp = range_fft(lazy, n_fft=512)
    rd = doppler_fft(rp)
    assert isinstance(rp.data, dsa.Array) and isinstance(rd.data, dsa.Array)
    ref = doppler_fft(range_fft(eager, n_fft=512))
    np.testing.assert_allclose(rd.values, ref.values, rtol=1e-5, atol=1e-5)


def test_noise_scaling_keeps_white_noise_power(rng):
    x = rng.standard_normal((64, 4, WF.n_samples)) + 1j * rng.standard_normal((64, 4, WF.n_samples))
    rd = doppler_fft(range_fft(x.astype(np.complex64), WF), WF)
    assert float(np.mean(np.abs(rd.values) ** 2)) == pytest.approx(2.0, rel=0.01)


def test_bad_input_raises_value_error_naming_the_argument():
    with pytest.raises(ValueError, match="waveform is required"):
        range_fft(np.zeros((4, WF.n_samples), np.complex64))
    with pytest.raises(ValueError, match="adc array must have 1 to 4 dims"):
        range_fft(np.zeros((1, 1, 1, 1, WF.n_samples), np.complex64), WF)
    with pytest.raises(ValueError, match="samples per chirp"):
        range_fft(np.zeros((4, 100), np.complex64), WF)
    with pytest.raises(ValueError, match="n_fft"):
        range_fft(np.zeros((4, WF.n_samples), np.complex64), WF, n_fft=100)
    with pytest.raises(ValueError, match="range_profile must be an xarray.DataArray"):
        doppler_fft(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="no dim 'chirp'"):
        doppler_fft(xr.DataArray(np.zeros((4, 4)), dims=("a", "range")), WF)
