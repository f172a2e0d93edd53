"""Angle FFT known answers: a plane wave from theta lands at azimuth_deg ~ theta."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from _chain_signals import point_target

from radarlab.chain.angle import angle_fft, azimuth_axis_deg
from radarlab.chain.fft import doppler_fft, range_fft
from radarlab.datasets import adc_dataset
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=32, n_rx=8)


@pytest.mark.parametrize("theta_deg", [-40.0, -12.5, 0.0, 21.0, 55.0])
def test_plane_wave_lands_at_its_azimuth(theta_deg):
    x = point_target(WF, range_m=30.0, azimuth_deg=theta_deg, n_channels=8)
    cube = doppler_fft(range_fft(adc_dataset(x, WF)))
    spec = angle_fft(cube, n_fft=64)
    assert spec.dims == ("frame", "doppler", "azimuth", "range")
    assert spec.azimuth_deg.attrs["units"] == "deg"
    power = np.abs(spec.values[0]) ** 2
    _, az, _ = np.unravel_index(power.argmax(), power.shape)
    found = float(spec.azimuth_deg[az])
    # within half an FFT bin in sin(theta) (1 / (2 d n_fft))
    assert abs(np.sin(np.radians(found)) - np.sin(np.radians(theta_deg))) <= 1 / 64 + 1e-9


def test_channels_are_put_in_virtual_array_order():
    x = point_target(WF, range_m=30.0, azimuth_deg=25.0, n_channels=8)[0, 0, :, :]  # (channel, sample)
    perm = np.array([3, 0, 7, 1, 6, 2, 5, 4])
    da = xr.DataArray(
        x[perm],
        dims=("channel", "sample"),
        coords={"tx": ("channel", np.zeros(8, int)), "rx": ("channel", perm)},
    )
    spec = angle_fft(da, n_fft=128)
    az = int(np.abs(spec.values).sum(axis=-1).argmax())
    assert float(spec.azimuth_deg[az]) == pytest.approx(25.0, abs=1.0)


def test_plain_array_and_invisible_bins():
    n = np.arange(4)
    snap = np.exp(2j * np.pi * 0.5 * n * np.sin(np.radians(-20.0)))
    spec = np.abs(angle_fft(snap, n_fft=256))
    assert azimuth_axis_deg(256)[spec.argmax()] == pytest.approx(-20.0, abs=0.5)
    dense = azimuth_axis_deg(64, spacing_wavelengths=0.4)  # |f / d| > 1 at the band edges
    assert np.isnan(dense).any() and np.nanmax(np.abs(dense)) <= 90.0
    with pytest.raises(ValueError, match="n_fft"):
        angle_fft(snap, n_fft=2)
    with pytest.raises(ValueError, match="spacing_wavelengths"):
        angle_fft(snap, spacing_wavelengths=0.0)
    with pytest.raises(ValueError, match="no dim 'channel'"):
        angle_fft(xr.DataArray(snap, dims="x"))
