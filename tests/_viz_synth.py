"""Small synthetic ADC datasets for the viz tests: point targets (tones), white noise and, in
chosen chirps of interfered frames, an analytic dechirped interference burst (a chirp in the
IF, present while its beat frequency is inside the pass band [0, f_s))."""

from __future__ import annotations

import numpy as np

from radarlab.datasets import adc_dataset
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import Waveform

SMALL = Waveform(
    carrier_hz=77e9,
    slope_hz_per_s=26e12,
    sample_rate_hz=25e6,
    n_samples=64,
    chirp_duration_s=3.0e-6,
    pri_s=4.0e-6,
    n_chirps=32,
    frame_rate_hz=15.0,
    n_rx=2,
    name="small",
)


def synth_adc(
    rng: np.random.Generator,
    *,
    n_frames: int = 4,
    waveform: Waveform = SMALL,
    target_ranges_m=(10.0, 25.0),
    target_amplitude: float = 0.5,
    noise_sigma: float = 0.05,
    interfered_frames=(2, 3),
    hit_chirps=(5, 6, 19),
    burst_amplitude: float = 2.0,
):
    """An ADC dataset (source "simulation"); ``active_interferers`` is 1 on the interfered
    frames, 0 elsewhere. Returns ``(ds, hit_chirps)``."""
    w = waveform
    t = w.adc_start_s + np.arange(w.n_samples) / w.sample_rate_hz
    n_ch = w.n_rx
    shape = (n_frames, w.n_chirps, n_ch, w.n_samples)
    noise = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) * (noise_sigma / np.sqrt(2))
    cube = noise.astype(np.complex64)
    for r in target_ranges_m:
        f_b = 2.0 * w.slope_hz_per_s * r / SPEED_OF_LIGHT_M_PER_S
        phase = 2 * np.pi * 2 * r / w.wavelength_m
        ch_phase = np.pi * np.arange(n_ch) * 0.3
        tone = target_amplitude * np.exp(1j * (2 * np.pi * f_b * t[None, :] + phase + ch_phase[:, None]))
        cube += tone[None, None].astype(np.complex64)
    # interference: beat sweeps down through the band at alpha_m = -40 MHz/us, crossing it in ~0.6 us
    alpha_m = -40e12
    for f in interfered_frames:
        for k, c in enumerate(hit_chirps):
            f0 = w.sample_rate_hz * (0.9 + 0.4 * k)  # start frequency: the burst centre moves with k
            beat = f0 + alpha_m * t
            burst = burst_amplitude * np.exp(1j * 2 * np.pi * (f0 * t + 0.5 * alpha_m * t**2))
            burst = np.where((beat >= 0) & (beat < w.sample_rate_hz), burst, 0)
            cube[f, c] += burst[None, :].astype(np.complex64)
    act = np.zeros(n_frames, dtype=np.int32)
    act[list(interfered_frames)] = 1
    ds = adc_dataset(cube, w, active_interferers=act, source="simulation", format="synthetic")
    return ds, tuple(hit_chirps)
