"""Mitigation methods (radarlab.chain.mitigation): names and errors, known answers for
zeroing, the taper window and AR reconstruction, lazy blocks, and on a simulated session the
SNR kept by reconstruction versus zeroing."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.mitigation_eval import mitigation_frames
from radarlab.chain import mitigation
from radarlab.chain.bursts import detect_bursts
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.waveform import RADAR_A
from tests._mitigation_sim import TARGET_RANGE_M, scene, simulate, small_host, usrr_interferers

WF = RADAR_A.replace(n_chirps=8)


def tones_dataset(rng: np.random.Generator, *, noise: float = 0.0) -> xr.Dataset:
    """Two tones per chirp and channel (random phases), optional white noise."""
    n = WF.n_samples
    t = np.arange(n)
    shape = (1, WF.n_chirps, 4, n)
    x = np.zeros(shape, np.complex128)
    for f, a in ((0.05, 1.0), (0.21, 0.4)):
        ph = rng.uniform(0, 2 * np.pi, shape[:3])[..., None]
        x += a * np.exp(1j * (2 * np.pi * f * t + ph))
    x += noise * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)
    return adc_dataset(x.astype(np.complex64), WF, source="simulation")


def gap_mask(ds: xr.Dataset, start: int, stop: int) -> xr.DataArray:
    m = xr.zeros_like(ds["adc"], dtype=bool)
    m[..., start:stop] = True
    return m


def test_names_and_unknown_method_error():
    assert mitigation.MITIGATIONS == ("zero", "taper", "ar")
    with pytest.raises(InputError, match="valid names: zero, taper, ar"):
        mitigation.check_method("median")
    ds = tones_dataset(np.random.default_rng(0))
    with pytest.raises(InputError, match="zero, taper, ar"):
        mitigation.mitigate(ds, "clip")
    with pytest.raises(InputError, match="unknown parameter"):
        mitigation.mitigate(ds, "zero", taper_samples=4)
    with pytest.raises(InputError, match="positive whole number"):
        mitigation.mitigate(ds, "ar", ar_order=0)


def test_zero_keeps_dims_dtype_coords_and_clears_only_the_mask(rng):
    ds = tones_dataset(rng)
    mask = gap_mask(ds, 100, 160)
    out = mitigation.mitigate(ds, "zero", mask=mask)
    assert out.dims == ds["adc"].dims and out.dtype == np.complex64 and out.shape == ds["adc"].shape
    xr.testing.assert_identical(out.coords.to_dataset(), ds["adc"].coords.to_dataset())
    assert out.attrs["mitigation"] == "zero"
    assert np.all(out.values[..., 100:160] == 0)
    np.testing.assert_array_equal(out.values[..., :100], ds["adc"].values[..., :100])
    np.testing.assert_array_equal(out.values[..., 160:], ds["adc"].values[..., 160:])


def test_taper_weights_known_answer():
    m = np.zeros(20, bool)
    m[8:10] = True
    w = mitigation.taper_weights(m, 3)
    ramp = 0.5 * (1 - np.cos(np.pi * np.arange(1, 4) / 4))  # 1, 2, 3 samples away
    np.testing.assert_allclose(w[8:10], 0.0)
    np.testing.assert_allclose(w[5:8], ramp[::-1], rtol=1e-6)
    np.testing.assert_allclose(w[10:13], ramp, rtol=1e-6)
    np.testing.assert_allclose(w[:5], 1.0)
    np.testing.assert_allclose(w[13:], 1.0)


def test_ar_reconstructs_two_tones_across_a_long_gap(rng):
    ds = tones_dataset(rng)
    truth = ds["adc"].values
    out = mitigation.mitigate(ds, "ar", mask=gap_mask(ds, 150, 270)).values
    err = np.abs(out[..., 150:270] - truth[..., 150:270]).max()
    assert err < 1e-3  # a noiseless sum of two tones is an exact AR(2) process
    np.testing.assert_array_equal(out[..., :150], truth[..., :150])


def test_ar_with_one_side_only_and_with_noise(rng):
    ds = tones_dataset(rng, noise=0.05)
    x = ds["adc"].values
    # gap touching the end of the chirp: forward prediction only
    out = mitigation.mitigate(ds, "ar", mask=gap_mask(ds, 420, WF.n_samples)).values
    resid = out[..., 420:] - x[..., 420:]
    # the prediction error is of the order of the noise (0.05), far below the tone (1.0)
    assert np.sqrt(np.mean(np.abs(resid) ** 2)) < 0.25
    # a fully masked chirp has no context: zeroed
    full = mitigation.mitigate(ds, "ar", mask=gap_mask(ds, 0, WF.n_samples)).values
    assert np.all(full == 0)


def test_lazy_blocks_stay_lazy_and_match(rng):
    ds = tones_dataset(rng, noise=0.05)
    ds = xr.concat([ds, ds], "frame").assign_coords(frame=[0, 1])
    x = ds["adc"].values.copy()
    x[1, 3, :, 200:240] += 30.0 * np.exp(1j * 0.7 * np.arange(40))  # a burst
    ds["adc"] = (ds["adc"].dims, x, ds["adc"].attrs)
    for method in mitigation.MITIGATIONS:
        eager = mitigation.mitigate(ds, method)
        lazy = mitigation.mitigate(ds.chunk({"frame": 1, "sample": 100}), method)
        assert lazy.chunks is not None
        np.testing.assert_allclose(lazy.values, eager.values, atol=1e-5)
        # with a given (lazy) mask too
        mask = detect_bursts(ds)
        given = mitigation.mitigate(ds.chunk({"frame": 1}), method, mask=mask.chunk({"frame": 1}))
        assert given.chunks is not None
        np.testing.assert_allclose(given.values, eager.values, atol=1e-5)


def test_mask_from_bursts_round_trip(rng):
    from radarlab.chain.bursts import characterise_bursts

    ds = tones_dataset(rng, noise=0.05)
    mask = gap_mask(ds, 0, 0)
    mask[0, 2, :, 100:130] = True
    mask[0, 5, :, 300:340] = True
    table = characterise_bursts(ds, mask)
    assert table.sizes["burst"] == 2
    back = mitigation.mask_from_bursts(table, ds)
    xr.testing.assert_equal(back.drop_vars(list(back.coords)), mask.drop_vars(list(mask.coords)))


@pytest.fixture(scope="module")
def hit_session():
    host = small_host(128)
    sc = scene(
        usrr_interferers(host, (28e12, 29e12, 31e12, 33e12), inr_db=30.0, carrier_step_hz=20e6),
        clean_frames=1,
    )
    ds, truth = simulate(host, sc, n_frames=8, seed=11)
    return host, ds, truth


def test_reconstruction_keeps_more_snr_than_zeroing_on_hit_chirps(hit_session):
    _, ds, truth = hit_session
    hit_frames = np.flatnonzero(truth.any(("chirp", "channel", "sample")).values)
    assert hit_frames.size >= 1 and 0 not in hit_frames
    # the target's chirps are hit: a few % of all samples of those frames
    assert float(truth.isel(frame=hit_frames).mean()) > 0.02
    frames = mitigation_frames(ds, target_ranges_m=[TARGET_RANGE_M], methods=("none", "zero", "taper", "ar"))
    snr = frames["reference_snr_db"].isel(target=0)
    clean = float(snr.sel(mitigation="none").isel(frame=0))
    loss = clean - snr.isel(frame=hit_frames).mean("frame")
    print(
        "SNR loss vs the clean frame (dB):",
        {m: round(float(loss.sel(mitigation=m)), 2) for m in snr.mitigation.values},
    )
    assert float(loss.sel(mitigation="none")) > 10.0  # the interference costs a lot
    assert float(loss.sel(mitigation="zero")) > 0.5  # zeroing throws away target energy
    assert float(loss.sel(mitigation="ar")) < float(loss.sel(mitigation="zero")) - 0.5
    assert float(loss.sel(mitigation="ar")) < float(loss.sel(mitigation="taper"))
    # mitigation does not move the target's peak cell
    rng_m = frames["peak_range_m"].isel(target=0)
    vel = frames["peak_velocity_mps"].isel(target=0)
    assert np.all(rng_m == rng_m.sel(mitigation="none").isel(frame=0))
    assert np.all(vel == vel.sel(mitigation="none").isel(frame=0))
