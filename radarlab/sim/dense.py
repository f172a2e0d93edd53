"""Dense reference for :mod:`radarlab.sim.interference`: the same dechirped-interference model
evaluated at every sample of every host chirp for every interferer (cost interferers x chirps x
samples). Kept to check the sparse synthesis in tests and benchmarks; the simulator never
calls it.

For each host sample it finds the interferer chirp that started last before it, tests whether
that chirp is still ramping, evaluates the beat frequency, weights by the filter response (zero
outside the support) and sums over interferers with their per-RX steering phase.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from radarlab.sim.host import Host
from radarlab.sim.interference import ReceivedInterferer, burst_values, interferer_chirp_starts_s

__all__ = ["synthesize_interference_dense"]


def synthesize_interference_dense(
    host: Host,
    interferers: Sequence[ReceivedInterferer],
    *,
    frame_start_s: float = 0.0,
    carriers_hz: Sequence[float] | None = None,
    channels: bool = True,
) -> np.ndarray:
    """Interference of one host frame, ``(n_chirps, n_rx, n_samples)`` complex128 (or
    ``(n_chirps, n_samples)`` with ``channels=False``), by brute force over every sample."""
    w = host.waveform
    u = host.fast_time_s()[None, :]  # (1, N)
    host_starts = host.chirp_starts_s(frame_start_s)[:, None]  # (K, 1)
    t = host_starts + u  # (K, N) true time of every sample
    t0 = float(t.min())
    t1 = float(t.max()) + 1.0 / w.sample_rate_hz
    if carriers_hz is None:
        carriers = np.array([itf.waveform.carrier_hz for itf in interferers], dtype=np.float64)
    else:
        carriers = np.asarray(carriers_hz, dtype=np.float64)
    out = np.zeros((w.n_chirps, w.n_rx, w.n_samples) if channels else t.shape, dtype=np.complex128)
    for j, itf in enumerate(interferers):
        if itf.power_w <= 0:
            continue
        wi = itf.waveform
        starts = interferer_chirp_starts_s(itf, t0, t1)
        if starts.size == 0:
            continue
        m = np.searchsorted(starts, t, side="right") - 1  # latest chirp started at or before t
        valid = m >= 0
        tau = starts[np.maximum(m, 0)] - host_starts  # (K, N)
        v = u - tau
        ramping = valid & (v >= 0.0) & (v < wi.chirp_duration_s)
        alpha_m = w.slope_hz_per_s - wi.slope_hz_per_s
        f_m = (host.chirp_carriers_hz()[:, None] - carriers[j]) + wi.slope_hz_per_s * tau
        beat = f_m + alpha_m * u
        h = np.where(ramping, host.if_filter.response(beat), 0.0)
        uu = np.broadcast_to(u, t.shape)
        x = burst_values(
            uu,
            tau,
            f_m,
            np.full(t.shape, alpha_m),
            np.full(t.shape, carriers[j]),
            np.full(t.shape, wi.slope_hz_per_s),
        )
        x = x * h * np.sqrt(itf.power_w * host.receive_gain)
        if channels:
            out += x[:, None, :] * host.rx_steering(itf.azimuth_deg)[None, :, None]
        else:
            out += x
    return out
