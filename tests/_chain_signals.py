"""Synthetic IF signals for the chain tests, following the convention of
:mod:`radarlab.chain.fft`: x(t, m) = a exp(j 2 pi (2 |slope| R_m t / c + 2 R_m / lambda))."""

from __future__ import annotations

import numpy as np

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import Waveform


def point_target(
    wf: Waveform,
    *,
    range_m: float,
    velocity_mps: float = 0.0,
    azimuth_deg: float = 0.0,
    n_channels: int = 1,
    amplitude: float = 1.0,
    n_frames: int = 1,
    chirp_period_s: float | None = None,
    spacing_wavelengths: float = 0.5,
) -> np.ndarray:
    """(frame, chirp, channel, sample) complex64 echo of one point target."""
    t = wf.adc_start_s + np.arange(wf.n_samples) / wf.sample_rate_hz
    period = wf.pri_s if chirp_period_s is None else chirp_period_s
    n_chirp = wf.n_chirps if chirp_period_s is None else wf.n_loops
    r_m = range_m + velocity_mps * np.arange(n_chirp) * period
    beat = 2.0 * abs(wf.slope_hz_per_s) * r_m / SPEED_OF_LIGHT_M_PER_S
    phase = beat[:, None] * t[None, :] + 2.0 * r_m[:, None] / wf.wavelength_m
    chan = spacing_wavelengths * np.arange(n_channels) * np.sin(np.radians(azimuth_deg))
    x = amplitude * np.exp(2j * np.pi * (phase[:, None, :] + chan[None, :, None]))
    return np.broadcast_to(x[None], (n_frames, *x.shape)).astype(np.complex64)


def complex_noise(rng: np.random.Generator, shape: tuple[int, ...], power: float = 1.0) -> np.ndarray:
    """Circular complex Gaussian noise of mean power ``power`` per sample, complex64."""
    scale = np.sqrt(power / 2.0)
    return (
        scale
        * (rng.standard_normal(shape, dtype=np.float32) + 1j * rng.standard_normal(shape, dtype=np.float32))
    ).astype(np.complex64)
