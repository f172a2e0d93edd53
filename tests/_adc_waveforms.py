"""Waveforms the ADC reader tests share: a small 2-TX x 4-RX frame."""

from __future__ import annotations

from radarlab.waveform import Waveform

#: 8 chirps (4 loops x 2 TX) x 4 RX x 64 samples: small enough for hand-made cubes
SMALL_MIMO = Waveform(
    carrier_hz=77e9,
    slope_hz_per_s=30e12,
    sample_rate_hz=10e6,
    n_samples=64,
    chirp_duration_s=10e-6,
    pri_s=20e-6,
    n_chirps=8,
    frame_rate_hz=10.0,
    n_rx=4,
    n_tx=2,
)
