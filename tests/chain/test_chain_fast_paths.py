"""The per-call shortcuts of ``process()`` (issue 18) give the very bits of the general code
they replace: the channel power's strided re^2 + im^2, the noise floor on the plan's cached
noise cells, and peak grouping through ``peak_cells`` on sparse masks."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from radarlab.chain.noise import noise_floor_db
from radarlab.chain.peaks import group_peaks
from radarlab.chain.pipeline import ChainConfig, _grouped, plan_chain, process_block, range_doppler_block
from radarlab.datasets import adc_dataset
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=32, n_rx=2, n_tx=2)


def _cube(rng: np.random.Generator, n_frame: int = 2) -> np.ndarray:
    shape = (n_frame, WF.n_chirps, 4, WF.n_samples)
    x = rng.standard_normal(shape, dtype=np.float32) + 1j * rng.standard_normal(shape, dtype=np.float32)
    n = np.arange(WF.n_samples)
    x += 5.0 * np.exp(2j * np.pi * 40 * n / WF.n_samples)  # a tone at range bin 40, zero Doppler
    return x.astype(np.complex64)


def test_channel_power_is_the_two_term_sum_over_channels_bit_for_bit():
    rng = np.random.default_rng(11)
    x = _cube(rng)
    w_r = np.hanning(WF.n_samples).astype(np.float32)
    w_d = np.hanning(WF.n_chirps).astype(np.float32)
    cube, power = range_doppler_block(
        x, w_r, w_d, range_n_fft=WF.n_samples, doppler_n_fft=WF.n_chirps, n_range=WF.n_samples // 2
    )
    flat = cube.view(np.float32)
    both = np.einsum("fdcr,fdcr->fdr", flat, flat)
    # the reduction the chain used before, and by hand: (sum_c re^2) + (sum_c im^2), / channels
    old = both.reshape(*both.shape[:-1], -1, 2).sum(axis=-1) / np.float32(4)
    assert power.dtype == np.float32
    np.testing.assert_array_equal(power, np.fft.fftshift(old, axes=1))
    re2 = np.einsum("fdcr,fdcr->fdr", cube.real, cube.real)
    im2 = np.einsum("fdcr,fdcr->fdr", cube.imag, cube.imag)
    np.testing.assert_array_equal(power, np.fft.fftshift((re2 + im2) / np.float32(4), axes=1))


@pytest.mark.parametrize("method", ["mean", "median", "trimmed"])
@pytest.mark.parametrize("targets", [None, (10.0, 30.0)])
def test_block_floor_on_cached_cells_equals_noise_floor_db(method, targets):
    rng = np.random.default_rng(12)
    x = _cube(rng)
    ds = adc_dataset(x, WF, radar="A", source="simulation", format="simulation")
    cfg = ChainConfig(noise_method=method, exclude_range_m=(20.0,), detector="none")
    plan = plan_chain(ds, cfg, target_ranges_m=targets)
    res = process_block(x, plan)
    _, power = range_doppler_block(
        x,
        plan.window_range,
        plan.window_doppler,
        range_n_fft=plan.range_n_fft,
        doppler_n_fft=plan.doppler_n_fft,
        n_range=plan.n_range,
    )
    rd = xr.DataArray(
        power, dims=("frame", "doppler", "range"), coords=plan.map_coords, attrs={"n_looks": plan.n_looks}
    )
    want = noise_floor_db(rd, **plan.noise_kw).values
    np.testing.assert_array_equal(res.noise_floor_db, want)
    # the excluded ranges really are left out: the cached cells follow the settings
    kept_ranges = plan.range_m[plan.noise_cells % plan.n_range]
    for r in (20.0, *(targets or ())):
        assert np.abs(kept_ranges - r).min() > cfg.exclude_guard_m


def test_noise_cell_cache_is_keyed_by_the_exclusions():
    ds = adc_dataset(
        _cube(np.random.default_rng(13), 1), WF, radar="A", source="simulation", format="simulation"
    )
    a = plan_chain(ds, ChainConfig()).noise_cells
    b = plan_chain(ds, ChainConfig(exclude_range_m=(15.0,))).noise_cells
    assert b.size < a.size and set(b.tolist()) < set(a.tolist())
    assert not a.flags.writeable


@pytest.mark.parametrize("density", [0.001, 0.02, 0.3, 0.9])
def test_grouped_keeps_exactly_group_peaks_cells(density):
    rng = np.random.default_rng(14)
    power = rng.exponential(size=(3, 32, 64)).astype(np.float32)
    mask = rng.random(power.shape) < density
    mask[0, 0, 0] = mask[0, -1, 0] = True  # a pair across the circular Doppler edge
    got = _grouped(mask, power)
    assert got.dtype == bool
    np.testing.assert_array_equal(got, group_peaks(mask, power))
