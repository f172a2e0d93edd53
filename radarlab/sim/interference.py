"""Analytic dechirped interference at the host radar's IF, synthesised only where it exists.

Model (paper, section "Interference phenomenology"; ``docs/physics.md``). Host chirp
``k`` starts at ``T_k``; an interferer chirp ``m`` reaches the host at ``s_m``; with
``tau = s_m - T_k`` and ``u`` the time since the host ramp start, the dechirped signal is

    x(u) = A * H(f_b(u)) * exp(j 2 pi (f_m u + alpha_m u^2 / 2 + f_i tau - alpha_i tau^2 / 2))
    f_m = f_v - f_i + alpha_i tau,   alpha_m = alpha_v - alpha_i,   f_b(u) = f_m + alpha_m u

present only while both radars ramp (``0 <= u - tau < T_c,i`` inside the host's ADC window)
and where the instantaneous beat ``f_b`` lies inside the IF filter support; ``H`` is the
filter's amplitude response (:class:`radarlab.sim.host.IFFilter`), ``A = sqrt(P_r * receive
gain)``. Each burst lasts about ``B_LPF / |alpha_m|`` around the time the beat crosses the band.
The constant phase ``f_i tau - alpha_i tau^2 / 2`` follows from both ramps restarting at phase
zero; it changes from chirp to chirp as tau walks, so bursts add with effectively random phase.
Per RX channel the burst carries the one-way steering phase of the interferer's azimuth.

Timing: interferer ``i`` has its own PRI, chirps per frame and frame period, all stretched by
``1 + drift_ppm * 1e-6`` (clock drift), and ``start_s``: the arrival time at the host of its
frame-0 chirp-0 (random frame phase plus propagation delay). The host's periods are stretched by
its own drift (:attr:`Host.clock_scale`). Carriers: ``carrier_policy = "fixed"`` (the default:
a radar keeps its carrier for the whole recording) uses the waveform's ``carrier_hz``;
``"hopping"`` is frequency hopping, a mitigation technique: the ramp start is redrawn uniformly
on ``carrier_band_hz`` for every host frame (:func:`frame_carriers_hz`). ``"per_frame"`` is
accepted as another name for ``"hopping"``. A stepped-FM host (:meth:`Host.chirp_carriers_hz`)
dechirps chirp ``k`` against its own carrier ``f_v,k``.

Public API (stable; the highway study builds on it):

* :class:`ReceivedInterferer` — waveform, received power at the host (W, after path loss, both antenna
  patterns and polarisation), ``start_s``, ``drift_ppm``, ``carrier_policy``,
  ``carrier_band_hz``, ``azimuth_deg`` (for per-channel phase), ``id``.
* :func:`draw_timing` — a random frame phase and clock drift for one interferer.
* :func:`frame_carriers_hz` — the ramp starts for one frame under each interferer's policy.
* :func:`interference_bursts` — every in-band burst of one host frame: a :class:`Bursts` table
  (interferer, chirp, first/last sample, f_m, alpha_m, tau); its cost grows with the number of
  (host chirp, interferer chirp) pairs, not with samples.
* :func:`synthesize_interference` — the interference samples of one host frame,
  ``(n_chirps, n_rx, n_samples)`` complex128 in chirp time order (``Host.to_dataset_layout``
  turns them into the dataset's (chirp, channel, sample)); ``channels=False`` gives
  ``(n_chirps, n_samples)`` on one antenna; ``out=`` adds them in place into a frame you hold
  (echoes + noise), touching only the in-band samples. Cost grows with the number of in-band
  samples (plus one vectorised pass over the (host chirp, interferer chirp) pairs).

Typical use for one dwell (the highway study)::

    carriers = frame_carriers_hz(interferers, rng)          # per-frame redraws where asked
    itf = synthesize_interference(host, interferers, frame_start_s=t0, carriers_hz=carriers)
    cube = radarlab.sim.ifsim.compose_frame(host, targets=[target], interference=itf,
                                            frame_start_s=t0, rng=noise_rng)  # (chirp, channel, sample)
* :func:`expected_inr` / :func:`expected_noise_rise_db` — the closed form of physics.md:
  ``INR_i = P_r,i eta_i B_ov,i / (k T0 F B_i B_v)`` (exact version: the filter's |H|^2 and the
  host's sampled sweep and range window), ``dNF = 10 log10(1 + sum INR_i)``.

:mod:`radarlab.sim.dense` evaluates the same model at every sample of every interferer; tests
check that this module reproduces it.

Over 500 lines because the burst synthesis and its closed-form expectation share the burst
geometry and are tested against each other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radarlab.sim.host import Host
from radarlab.waveform import Waveform

__all__ = [
    "CARRIER_POLICIES",
    "DEFAULT_CARRIER_BAND_HZ",
    "Bursts",
    "ReceivedInterferer",
    "burst_values",
    "carrier_policy_name",
    "draw_timing",
    "expected_inr",
    "expected_noise_rise_db",
    "frame_carriers_hz",
    "interference_bursts",
    "interferer_chirp_starts_s",
    "synthesize_interference",
]

CARRIER_POLICIES = ("fixed", "hopping")
#: Other names accepted for a carrier policy.
CARRIER_POLICY_ALIASES = {"per_frame": "hopping"}
#: The paper's interferer band: ramp starts are drawn uniformly on 77-81 GHz (Hz).
DEFAULT_CARRIER_BAND_HZ = (77e9, 81e9)


def carrier_policy_name(policy: str) -> str:
    """The canonical name of a carrier policy ("per_frame" -> "hopping"); ValueError if unknown."""
    name = CARRIER_POLICY_ALIASES.get(str(policy), str(policy))
    if name not in CARRIER_POLICIES:
        raise ValueError(f"carrier_policy must be one of {CARRIER_POLICIES}, got {policy!r}")
    return name


@dataclass(frozen=True)
class ReceivedInterferer:
    """One interfering radar as the host receives it.

    ``power_w``: received power at the host antenna port, W (one-way Friis with both antenna
    patterns and the polarisation loss already applied). ``start_s``: host-clock time at which
    its frame-0 chirp-0 arrives. ``drift_ppm``: its clock rate error. ``carrier_policy``:
    "fixed" (its carrier for the whole recording) or "hopping" (redrawn every host frame).
    ``carrier_band_hz``: (low, high) of the ramp starts that hopping draws uniformly, Hz.
    ``azimuth_deg``: direction of arrival at the host (per-channel phase).
    """

    waveform: Waveform
    power_w: float
    start_s: float = 0.0
    drift_ppm: float = 0.0
    carrier_policy: str = "fixed"
    carrier_band_hz: tuple[float, float] = DEFAULT_CARRIER_BAND_HZ
    azimuth_deg: float = 0.0
    id: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.waveform, Waveform):
            raise ValueError(f"interferer {self.id}: waveform must be a radarlab.waveform.Waveform")
        if not (math.isfinite(self.power_w) and self.power_w >= 0):
            raise ValueError(f"interferer {self.id}: power_w must be finite and >= 0, got {self.power_w!r}")
        for key in ("start_s", "drift_ppm", "azimuth_deg"):
            if not math.isfinite(getattr(self, key)):
                raise ValueError(f"interferer {self.id}: {key} must be finite")
        try:
            object.__setattr__(self, "carrier_policy", carrier_policy_name(self.carrier_policy))
        except ValueError as err:
            raise ValueError(f"interferer {self.id}: {err}") from None
        lo, hi = (float(v) for v in self.carrier_band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
            raise ValueError(
                f"interferer {self.id}: carrier_band_hz {self.carrier_band_hz} must be (low, high), "
                "high >= low"
            )
        object.__setattr__(self, "carrier_band_hz", (lo, hi))

    @property
    def clock_scale(self) -> float:
        return 1.0 + 1e-6 * self.drift_ppm

    @property
    def duty_cycle(self) -> float:
        """eta_i = T_c * n_chirps * FPS: probability of ramping at a random instant."""
        return self.waveform.transmit_duty_cycle


def draw_timing(
    waveform: Waveform,
    rng: np.random.Generator,
    *,
    drift_ppm_std: float = 20.0,
    propagation_delay_s: float = 0.0,
) -> tuple[float, float]:
    """A random frame phase (uniform over one frame period) and clock drift (normal, std
    ``drift_ppm_std``) for one interferer: ``(start_s, drift_ppm)``."""
    start = rng.uniform(0.0, waveform.frame_period_s) + propagation_delay_s
    drift = rng.normal(0.0, drift_ppm_std)
    return float(start), float(drift)


def frame_carriers_hz(interferers: Sequence[ReceivedInterferer], rng: np.random.Generator) -> np.ndarray:
    """Ramp start of every interferer for one host frame, Hz: the waveform's carrier for
    ``fixed`` (no draw), a uniform draw on ``carrier_band_hz`` for ``hopping``."""
    out = np.empty(len(interferers))
    for j, itf in enumerate(interferers):
        if itf.carrier_policy == "hopping":
            lo, hi = itf.carrier_band_hz
            out[j] = rng.uniform(lo, hi) if hi > lo else lo
        else:
            out[j] = itf.waveform.carrier_hz
    return out


def interferer_chirp_starts_s(itf: ReceivedInterferer, t0_s: float, t1_s: float) -> np.ndarray:
    """Arrival times (host clock) of every chirp of ``itf`` whose ramp overlaps [t0_s, t1_s), s."""
    w = itf.waveform
    period = w.frame_period_s * itf.clock_scale
    pri = w.pri_s * itf.clock_scale
    frame_len = (w.n_chirps - 1) * pri + w.chirp_duration_s
    j0 = math.floor((t0_s - itf.start_s - frame_len) / period)
    j1 = math.floor((t1_s - itf.start_s) / period)
    if j1 < j0:
        return np.empty(0)
    frames = itf.start_s + np.arange(j0, j1 + 1) * period
    starts = (frames[:, None] + np.arange(w.n_chirps)[None, :] * pri).ravel()
    keep = (starts < t1_s) & (starts + w.chirp_duration_s > t0_s)
    return starts[keep]


def burst_values(
    u_s: np.ndarray,
    tau_s: np.ndarray,
    f_m_hz: np.ndarray,
    alpha_m: np.ndarray,
    carrier_hz: np.ndarray,
    alpha_i: np.ndarray,
) -> np.ndarray:
    """Unit-amplitude dechirped interference at host fast time ``u_s`` (see the module
    docstring): exp(j 2 pi (f_m u + alpha_m u^2 / 2 + f_i tau - alpha_i tau^2 / 2))."""
    const = carrier_hz * tau_s - 0.5 * alpha_i * tau_s * tau_s
    const = const - np.floor(const)
    cycles = f_m_hz * u_s + 0.5 * alpha_m * u_s * u_s
    cycles = cycles - np.floor(cycles) + const
    return np.exp(2j * np.pi * cycles)


@dataclass(frozen=True)
class Bursts:
    """All in-band bursts of one host frame (one row per burst, arrays of equal length).

    ``interferer`` indexes the list given; ``chirp`` is the host chirp (time order);
    ``first``/``stop`` the sample range [first, stop); ``f_m_hz``, ``alpha_m`` (Hz/s) and
    ``tau_s`` the dechirp parameters; ``carrier_hz`` the interferer's ramp start."""

    interferer: np.ndarray
    chirp: np.ndarray
    first: np.ndarray
    stop: np.ndarray
    f_m_hz: np.ndarray
    alpha_m: np.ndarray
    tau_s: np.ndarray
    carrier_hz: np.ndarray
    alpha_i: np.ndarray

    @property
    def n_samples(self) -> np.ndarray:
        return self.stop - self.first

    def __len__(self) -> int:
        return int(self.chirp.shape[0])

    @property
    def total_samples(self) -> int:
        return int(np.sum(self.n_samples))


def _empty_bursts() -> Bursts:
    z = np.empty(0)
    zi = np.empty(0, dtype=np.int64)
    return Bursts(zi, zi, zi, zi, z, z, z, z, z)


def _carriers(interferers: Sequence[ReceivedInterferer], carriers_hz: Sequence[float] | None) -> np.ndarray:
    if carriers_hz is None:
        return np.array([itf.waveform.carrier_hz for itf in interferers], dtype=np.float64)
    arr = np.asarray(carriers_hz, dtype=np.float64)
    if arr.shape != (len(interferers),):
        raise ValueError(
            f"carriers_hz must have one entry per interferer ({len(interferers)}), got shape {arr.shape}"
        )
    return arr


#: Slack of the band-reach bound (Hz), far above the float64 rounding of the beat frequencies.
_REACH_MARGIN_HZ = 1e4


def _may_reach(
    host_rf_lo_hz: float, host_rf_hi_hz: float, carrier_hz: float, wi: Waveform, sup_lo: float, sup_hi: float
) -> bool:
    """False only when no beat of this interferer can fall inside the filter support in any
    host chirp: the beat ``f_host - f_itf`` lies between (lowest host RF - highest interferer
    RF) and (highest host RF - lowest interferer RF) whatever the timing, so an interferer whose
    interval misses the support has no burst (an exact bound, with :data:`_REACH_MARGIN_HZ`)."""
    swept = wi.slope_hz_per_s * wi.chirp_duration_s
    itf_lo = carrier_hz + min(0.0, swept)
    itf_hi = carrier_hz + max(0.0, swept)
    beat_lo = host_rf_lo_hz - itf_hi - _REACH_MARGIN_HZ
    beat_hi = host_rf_hi_hz - itf_lo + _REACH_MARGIN_HZ
    return beat_hi >= sup_lo and beat_lo <= sup_hi


def interference_bursts(
    host: Host,
    interferers: Sequence[ReceivedInterferer],
    *,
    frame_start_s: float = 0.0,
    carriers_hz: Sequence[float] | None = None,
) -> Bursts:
    """Every burst of one host frame starting at ``frame_start_s`` (true time, s): the sample
    ranges where an interferer chirp overlaps a host chirp's ADC window and the beat lies
    inside the filter support. Vectorised over interferers and chirps; the work grows with the
    number of (host chirp, interferer chirp) pairs plus the burst end samples."""
    w = host.waveform
    fs = w.sample_rate_hz
    n = w.n_samples
    u = host.fast_time_s()
    u_first, u_last = float(u[0]), float(u[-1])
    host_starts = host.chirp_starts_s(frame_start_s)
    sup_lo, sup_hi = host.if_filter.support_hz()
    carriers = _carriers(interferers, carriers_hz)
    t0 = float(host_starts[0]) + u_first
    t1 = float(host_starts[-1]) + u_last + 1.0 / fs
    chunks, owners = [], []
    host_rf = host.chirp_carriers_hz()
    host_rf_lo = float(host_rf.min()) + min(w.slope_hz_per_s * u_first, w.slope_hz_per_s * u_last)
    host_rf_hi = float(host_rf.max()) + max(w.slope_hz_per_s * u_first, w.slope_hz_per_s * u_last)
    for j, itf in enumerate(interferers):
        if itf.power_w <= 0:
            continue
        if not _may_reach(host_rf_lo, host_rf_hi, float(carriers[j]), itf.waveform, sup_lo, sup_hi):
            continue
        starts = interferer_chirp_starts_s(itf, t0, t1)
        if starts.size:
            chunks.append(starts)
            owners.append(np.full(starts.size, j))
    if not chunks:
        return _empty_bursts()
    starts = np.concatenate(chunks)
    owner = np.concatenate(owners)
    present = np.array([o[0] for o in owners])
    tc = np.array([itf.waveform.chirp_duration_s for itf in interferers])
    alpha = np.array([itf.waveform.slope_hz_per_s for itf in interferers])
    # one sorted key over all interferers: owner * span + time (chirps never overlap their own)
    span = (t1 - t0) + float(tc.max()) + 1.0
    key = owner * span + (starts - t0)
    margin = 1e-9  # widen the pair search; the exact per-sample test below decides
    base = present[:, None] * span - t0
    q_lo = (base + (host_starts[None, :] + u_first) - tc[present][:, None] - margin).ravel()
    q_hi = (base + (host_starts[None, :] + u_last) + margin).ravel()
    m_lo = np.searchsorted(key, q_lo, side="right")
    m_hi = np.searchsorted(key, q_hi, side="right")
    counts = m_hi - m_lo
    if not counts.any():
        return _empty_bursts()
    q = np.repeat(np.arange(counts.size), counts)
    m = m_lo[q] + (np.arange(q.size) - np.repeat(np.cumsum(counts) - counts, counts))
    k = q % w.n_chirps
    j = owner[m]
    tau = starts[m] - host_starts[k]
    alpha_i = alpha[j]
    tc_i = tc[j]
    alpha_m = w.slope_hz_per_s - alpha_i
    f_m = (host.chirp_carriers_hz()[k] - carriers[j]) + alpha_i * tau
    # fast-time interval where both ramp and the beat is inside the filter support
    lo = np.maximum(u_first, tau)
    hi = np.minimum(u_last, tau + tc_i)
    sloped = alpha_m != 0.0
    safe = np.where(sloped, alpha_m, 1.0)
    a = (sup_lo - f_m) / safe
    b = (sup_hi - f_m) / safe
    inside = (f_m >= sup_lo) & (f_m < sup_hi)
    lo = np.where(sloped, np.maximum(lo, np.minimum(a, b)), lo)
    hi = np.where(sloped, np.minimum(hi, np.maximum(a, b)), np.where(inside, hi, lo - 1.0))
    ok = hi >= lo - 2.0 / fs
    if not ok.any():
        return _empty_bursts()
    k, j, tau, f_m, lo, hi = k[ok], j[ok], tau[ok], f_m[ok], lo[ok], hi[ok]
    alpha_i, tc_i, alpha_m = alpha_i[ok], tc_i[ok], alpha_m[ok]
    # candidate samples with a margin, refined by the exact per-sample test
    first = np.clip(np.floor((lo - u_first) * fs).astype(np.int64) - 1, 0, n)
    stop = np.clip(np.ceil((hi - u_first) * fs).astype(np.int64) + 2, 0, n)
    first, stop = _refine(u, first, stop, tau, tc_i, f_m, alpha_m, host)
    keep = stop > first
    return Bursts(
        j[keep],
        k[keep],
        first[keep],
        stop[keep],
        f_m[keep],
        alpha_m[keep],
        tau[keep],
        carriers[j[keep]],
        alpha_i[keep],
    )


def _active(
    u: np.ndarray, tau: np.ndarray, tc_i: np.ndarray | float, beat: np.ndarray, host: Host
) -> np.ndarray:
    """The exact per-sample presence test shared with the dense reference."""
    v = u - tau
    return (v >= 0.0) & (v < tc_i) & (host.if_filter.response(beat) > 0.0)


def _refine(
    u: np.ndarray,
    first: np.ndarray,
    stop: np.ndarray,
    tau: np.ndarray,
    tc_i: np.ndarray,
    f_m: np.ndarray,
    alpha_m: np.ndarray,
    host: Host,
) -> tuple[np.ndarray, np.ndarray]:
    """Shrink each candidate range [first, stop) to the samples that pass :func:`_active`.

    The presence set of one burst is an interval (ramp overlap and beat-in-support are both
    intervals in u), so the first and last passing samples bound it; the margins make the
    analytic ends safe."""
    length = np.maximum(stop - first, 0)
    if length.size == 0:
        return first, stop
    rows = np.repeat(np.arange(length.size), length)
    idx = np.arange(rows.size) - np.repeat(np.cumsum(length) - length, length) + first[rows]
    uu = u[idx]
    act = _active(uu, tau[rows], tc_i[rows], f_m[rows] + alpha_m[rows] * uu, host)
    big = np.iinfo(np.int64).max
    new_first = np.full(length.size, big)
    new_stop = np.zeros(length.size, dtype=np.int64)
    np.minimum.at(new_first, rows[act], idx[act])
    np.maximum.at(new_stop, rows[act], idx[act] + 1)
    new_first = np.where(new_first == big, 0, new_first)
    return new_first, new_stop


def synthesize_interference(
    host: Host,
    interferers: Sequence[ReceivedInterferer],
    *,
    frame_start_s: float = 0.0,
    carriers_hz: Sequence[float] | None = None,
    channels: bool = True,
    bursts: Bursts | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Interference samples of one host frame: ``(n_chirps, n_rx, n_samples)`` complex128 in
    chirp time order (``channels=False``: ``(n_chirps, n_samples)``, no steering phase), in the
    host's sample units (amplitude sqrt(P_r * receive_gain) times the filter response).

    ``out`` (a complex array of that shape, e.g. a frame holding echoes and noise): the
    interference is added into it in place and it is returned; only in-band samples are touched,
    so the cost is the number of in-band samples."""
    w = host.waveform
    n = w.n_samples
    if bursts is None:
        bursts = interference_bursts(host, interferers, frame_start_s=frame_start_s, carriers_hz=carriers_hz)
    shape = (w.n_chirps, w.n_rx, n) if channels else (w.n_chirps, n)
    if out is not None and (out.shape != shape or out.dtype.kind != "c"):
        raise ValueError(f"out must be a complex array of shape {shape}, got {out.dtype} {out.shape}")
    if out is None:
        out = np.zeros(shape, dtype=np.complex128)
    if len(bursts) == 0:
        return out
    length = bursts.n_samples
    rows = np.repeat(np.arange(len(bursts)), length)
    sample = np.arange(rows.size) - np.repeat(np.cumsum(length) - length, length) + bursts.first[rows]
    u = host.fast_time_s()[sample]
    f_m = bursts.f_m_hz[rows]
    alpha_m = bursts.alpha_m[rows]
    beat = f_m + alpha_m * u
    amp = np.sqrt(np.array([itf.power_w for itf in interferers]) * host.receive_gain)
    vals = burst_values(u, bursts.tau_s[rows], f_m, alpha_m, bursts.carrier_hz[rows], bursts.alpha_i[rows])
    vals *= amp[bursts.interferer[rows]] * host.if_filter.response(beat)
    # accumulate in place (bursts of different interferers may share samples); only in-band
    # samples are touched
    flat_out = out.reshape(-1)
    chirp = bursts.chirp[rows]
    if not channels:
        np.add.at(flat_out, chirp * n + sample, vals)
        return out
    steer = np.stack([host.rx_steering(itf.azimuth_deg) for itf in interferers])  # (I, n_rx)
    s_rows = steer[bursts.interferer][rows]  # (in-band samples, n_rx)
    base = chirp * (w.n_rx * n) + sample
    for r in range(w.n_rx):
        np.add.at(flat_out, base + r * n, vals * s_rows[:, r])
    return out


# --- closed form -----------------------------------------------------------------------------
def _host_sweeps_hz(host: Host) -> np.ndarray:
    """RF frequency of every host sample of every distinct chirp carrier, Hz: (n_carriers, N)."""
    w = host.waveform
    carriers = np.unique(host.chirp_carriers_hz())
    return carriers[:, None] + w.slope_hz_per_s * host.fast_time_s()[None, :]


def _overlap_power(host: Host, carrier_hz: np.ndarray, sweep_hz: float, weights: np.ndarray) -> np.ndarray:
    """Weighted mean over the host samples (and its chirp carriers) of
    integral_{sweep_i} |H(f_host(u) - f)|^2 df, Hz, for every low end ``carrier_hz`` of the
    interferer's sweep."""
    f_host = _host_sweeps_hz(host)  # (C, N)
    x = f_host[None, :, :] - np.asarray(carrier_hz, dtype=np.float64)[:, None, None]
    g = host.if_filter.power_integral
    s = (g(x) - g(x - sweep_hz)).mean(axis=1)
    return s @ weights / weights.sum()


def _overlap_power_uniform(
    host: Host, lo_hz: float, hi_hz: float, sweep_hz: float, weights: np.ndarray
) -> float:
    """:func:`_overlap_power` averaged over sweep low ends uniform in [lo_hz, hi_hz], in closed
    form through the second antiderivative of |H|^2."""
    f_host = _host_sweeps_hz(host)
    gg = host.if_filter.power_integral2
    span = hi_hz - lo_hz
    s = (
        gg(f_host - lo_hz)
        - gg(f_host - hi_hz)
        - gg(f_host - lo_hz - sweep_hz)
        + gg(f_host - hi_hz - sweep_hz)
    ).mean(axis=0) / span
    return float(s @ weights / weights.sum())


def expected_inr(
    host: Host,
    interferer: ReceivedInterferer,
    *,
    random_carrier: bool | None = None,
    range_window: np.ndarray | None = None,
    carrier_hz: float | None = None,
) -> float:
    """Expected interference-to-noise ratio of one interferer in the range-Doppler map (linear).

    ``INR = P_r * eta_i * S / (k T0 F * f_s * B_i)``, with ``S`` the mean over the host's samples
    (weighted by ``range_window**2``; for a stepped-FM host also over its chirp carriers) of the
    interferer sweep's overlap with the filter, which is ``f_s * B_ov / B_v`` for the ideal
    filter: the physics notes' ``P_r eta B_ov / (k T0 F B_i B_v)``. The expectation is over the
    interferer's timing. ``random_carrier`` (default: the interferer hops) also averages over
    ramp starts uniform on ``carrier_band_hz``; otherwise the ramp start is ``carrier_hz``
    (default the waveform's).
    """
    wi = interferer.waveform
    n = host.waveform.n_samples
    weights = np.ones(n) if range_window is None else np.asarray(range_window, dtype=float) ** 2
    if weights.shape != (host.waveform.n_samples,):
        raise ValueError(f"range_window must have {host.waveform.n_samples} entries")
    if random_carrier is None:
        random_carrier = interferer.carrier_policy == "hopping"
    sweep = wi.sweep_bandwidth_hz
    # the closed form integrates over the sweep's low end: a down-chirp starts at its top
    below = 0.0 if wi.slope_hz_per_s > 0 else sweep
    lo, hi = interferer.carrier_band_hz
    if random_carrier and hi > lo:
        s = _overlap_power_uniform(host, lo - below, hi - below, sweep, weights)
    else:
        start = (lo if random_carrier else wi.carrier_hz) if carrier_hz is None else float(carrier_hz)
        s = float(_overlap_power(host, np.array([start - below]), sweep, weights)[0])
    noise_in = host.noise_density_w_per_hz * host.waveform.sample_rate_hz
    return interferer.power_w * interferer.duty_cycle * s / (noise_in * sweep)


def expected_noise_rise_db(host: Host, interferers: Sequence[ReceivedInterferer], **kwargs) -> float:
    """Closed-form expected noise-floor rise, dB: 10 log10(1 + sum_i INR_i)."""
    total = sum(expected_inr(host, itf, **kwargs) for itf in interferers)
    return 10.0 * math.log10(1.0 + total)
