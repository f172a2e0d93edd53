"""Point reflectors at the host's IF: radar-equation echoes with their beat frequency, Doppler
phase progression and per-channel phase.

An echo of a reflector at range ``R(t) = R0 + v t`` (``v`` > 0 receding, ``R0`` at t = 0 of
the simulation) returns with delay ``tau = 2 R / c``; in the dechirped IF ``tx * conj(rx)`` of
a chirp starting at ``T`` it is

    A * exp(j 2 pi (f_v tau + alpha_v u tau - alpha_v tau^2 / 2)) * steering(tx, rx)

with ``u`` the time since the ramp start, beat ``alpha_v tau`` (inside [0, f_s) up to the
IF-limited range) and a phase ``f_v tau`` that advances by ``2 f_v v T_loop / c`` per loop
(Doppler). ``A = sqrt(P_r * receive_gain)`` with ``P_r`` from the monostatic radar equation
(:func:`radarlab.physics.radar_received_power_w`) with the host's TX and RX gains toward the
target's azimuth. The virtual-channel phase is ``exp(-j 2 pi (x_tx + x_rx) sin(az) / lambda)``
(:meth:`radarlab.sim.host.Host.virtual_steering`), the TX being the one that fired the chirp.
A stepped-FM host uses each chirp's own carrier for ``f_v`` (:meth:`Host.chirp_carriers_hz`):
the beat, hence the range bin, is unchanged; the phase steps by ``Delta f * tau`` per chirp.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, radar_received_power_w, undb
from radarlab.sim.host import Host

__all__ = ["PointTarget", "TargetEchoes", "synthesize_targets", "target_power_w"]


@dataclass(frozen=True)
class PointTarget:
    """A point reflector: RCS (dBsm), range at t = 0 (m), azimuth (deg, positive toward +x of
    the array), radial velocity (m/s, positive receding)."""

    range_m: float
    rcs_dbsm: float = 10.0
    azimuth_deg: float = 0.0
    velocity_mps: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        for key in ("range_m", "rcs_dbsm", "azimuth_deg", "velocity_mps"):
            if not math.isfinite(getattr(self, key)):
                raise ValueError(f"target {self.name or ''} {key} must be finite".replace("  ", " "))
        if self.range_m <= 0:
            raise ValueError(f"target {self.name!r} range_m must be positive, got {self.range_m!r}")
        if not -90.0 <= self.azimuth_deg <= 90.0:
            raise ValueError(
                f"target {self.name!r} azimuth_deg must lie in [-90, 90], got {self.azimuth_deg!r}"
            )


def target_power_w(host: Host, target: PointTarget, range_m: float | None = None) -> float:
    """Echo power at the host antenna port, W (radar equation with the gains toward the target)."""
    r = target.range_m if range_m is None else range_m
    g_t = float(undb(host.tx_gain_dbi_toward(target.azimuth_deg)))
    g_r = float(undb(host.rx_gain_dbi_toward(target.azimuth_deg)))
    return float(
        radar_received_power_w(
            host.tx_power_w, g_t, g_r, host.waveform.wavelength_m, undb(target.rcs_dbsm), r
        )
    )


def _target_term(
    host: Host,
    tgt: PointTarget,
    chirp_t: np.ndarray | None,
    u: np.ndarray,
    tx: np.ndarray,
    dtype: type[np.complexfloating],
) -> tuple[np.ndarray, np.ndarray]:
    """One reflector's fast-time tone ``x`` ((1, N) or (K, N)) and channel phases ``steer``
    (K, n_rx), both of ``dtype``; the echo is ``x[:, None, :] * steer[:, :, None]``.
    ``chirp_t`` (K, 1) is only used for a moving reflector."""
    w = host.waveform
    c = SPEED_OF_LIGHT_M_PER_S
    amp = math.sqrt(target_power_w(host, tgt) * host.receive_gain)
    if tgt.velocity_mps == 0.0 and not host.stepped:
        # a static reflector: the same fast-time tone in every chirp
        tau = 2.0 * tgt.range_m / c
        cycles = w.carrier_hz * tau + w.slope_hz_per_s * tau * (u - 0.5 * tau)  # (1, N)
    else:
        f_v = host.chirp_carriers_hz()[:, None] if host.stepped else w.carrier_hz  # (K, 1) or scalar
        if tgt.velocity_mps == 0.0:
            r = tgt.range_m + 0.0 * u * np.ones((w.n_chirps, 1))  # (K, N), frame-independent
        else:
            r = tgt.range_m + tgt.velocity_mps * (chirp_t + u) * np.ones_like(u)  # (K, N)
        tau = 2.0 * r / c
        cycles = f_v * tau + w.slope_hz_per_s * tau * (u - 0.5 * tau)
    x = (amp * np.exp(2j * np.pi * (cycles - np.floor(cycles)))).astype(dtype)
    steer = host.virtual_steering(tgt.azimuth_deg)[tx].astype(dtype)  # (K, n_rx)
    return x, steer


def synthesize_targets(
    host: Host,
    targets: Sequence[PointTarget],
    *,
    frame_start_s: float = 0.0,
    dtype: type[np.complexfloating] = np.complex128,
) -> np.ndarray:
    """Echoes of ``targets`` for one host frame: ``(n_chirps, n_rx, n_samples)`` of ``dtype``
    (complex128 unless asked) in chirp time order (``Host.to_dataset_layout`` gives the
    dataset's (chirp, channel, sample)). Phases are computed in float64 either way."""
    return TargetEchoes(host, targets, dtype=dtype, cache=False)(frame_start_s)


class TargetEchoes:
    """:func:`synthesize_targets` for many frames of one host: ``echoes(frame_start_s)`` gives
    the same array, bit for bit, but the terms of static reflectors (``velocity_mps == 0``,
    which do not depend on the frame's start) are computed once (``cache=True``), and the
    leading run of static reflectors is summed once. Each call returns a new array."""

    def __init__(
        self,
        host: Host,
        targets: Sequence[PointTarget],
        *,
        dtype: type[np.complexfloating] = np.complex128,
        cache: bool = True,
    ):
        self.host = host
        self.targets = tuple(targets)
        self.dtype = dtype
        w = host.waveform
        self._shape = (w.n_chirps, w.n_rx, w.n_samples)
        self._u = host.fast_time_s()[None, :]  # (1, N)
        self._tx = host.chirp_tx()
        self._prefix: np.ndarray | None = None  # the sum of the leading static run
        self._n_prefix = 0
        self._terms: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if not cache:
            return
        for k, tgt in enumerate(self.targets):
            if tgt.velocity_mps == 0.0:
                self._terms[k] = _target_term(host, tgt, None, self._u, self._tx, dtype)
        n = 0
        while n < len(self.targets) and n in self._terms:
            n += 1
        if n:
            self._prefix = self._sum(range(n), None)
            self._n_prefix = n

    def _sum(self, ks: Sequence[int] | range, chirp_t: np.ndarray | None, out: np.ndarray | None = None):
        for k in ks:
            x, steer = self._terms.get(k) or _target_term(
                self.host, self.targets[k], chirp_t, self._u, self._tx, self.dtype
            )
            if out is None:
                out = np.empty(self._shape, dtype=self.dtype)
                np.multiply(x[:, None, :], steer[:, :, None], out=out)
            else:
                out += x[:, None, :] * steer[:, :, None]
        return out

    def __call__(self, frame_start_s: float = 0.0) -> np.ndarray:
        if not self.targets:
            return np.zeros(self._shape, dtype=self.dtype)
        rest = range(self._n_prefix, len(self.targets))
        chirp_t = None
        if any(self.targets[k].velocity_mps != 0.0 for k in rest):
            chirp_t = self.host.chirp_starts_s(frame_start_s)[:, None]  # (K, 1)
        out = None if self._prefix is None else self._prefix.copy()
        return self._sum(rest, chirp_t, out)
