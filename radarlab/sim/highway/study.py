"""The highway PD study: its 27 configurations, the host and its reference target, the dwell
size, and the simulation of one task (the dwells of one batch of one drop for one
configuration and technique, at every penetration rate of the sweep).

One dwell (one host frame), in order: the scene at the dwell's time
(:meth:`radarlab.sim.highway.drop.Traffic.at_time`); every radar of every equipped vehicle
transformed by the technique (:mod:`radarlab.sim.highway.mosarim`); exact pre-filters (RF
overlap with the host's IF support, the time slot, an upper bound of the received power
against ``min_power_dbm``); the surviving direct and wall paths
(:func:`radarlab.sim.highway.geometry.trace_paths`), blocked ones dropped; IF synthesis
(target + interference + thermal noise); Hann windows, range-Doppler FFT and 2-D CA-CFAR; the
dwell is a detection when the CFAR fires on the target's zero-Doppler cell or a range
neighbour. The model, its parameters and the measured findings: ``docs/highway.md``.

Penetrations share a task: the fitting draws are nested (a vehicle equipped at rate p is
equipped at every rate above p), so the interferer paths of a lower rate are a subset of those
at the task's highest rate. A task traces the paths once at the highest rate, synthesises each
path once, and sums the subsets in order of rate onto one clean frame (target + noise, drawn
once per dwell: common random numbers across rates). A rate with the same paths as the one
below it reuses its detection.

Units: ranges and lengths m, powers W (``_dbm``: dBm), angles rad, times s, frequencies Hz.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft

from radarlab.chain.cfar import cfar_threshold_factor, training_counts, training_variance_factor
from radarlab.chain.fft import scaled_window
from radarlab.chain.pipeline import map_cell_correlation, range_doppler_block
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, undb
from radarlab.sim.highway.drop import SCENARIOS, HighwayConfig, Traffic, count_los, drop_traffic
from radarlab.sim.highway.geometry import PATH_DIRECT, test_blockage, trace_paths
from radarlab.sim.highway.mosarim import (
    TECHNIQUES,
    MitigationPlan,
    check_technique,
    dither_offsets_s,
    fit_sweep,
    frequency_band,
    host_polarization,
    polarization_factor,
    radar_polarization,
    subband_hz,
    tf_resource,
    transform_radars,
)
from radarlab.sim.highway.topology import (
    ANTENNAS,
    HOST_MOUNT,
    MOUNTS,
    TOPOLOGIES,
    TYPE_NAMES,
    RadarSet,
    antenna_gain_db,
    draw_mount_waveforms,
    mount_positions,
)
from radarlab.sim.host import Host
from radarlab.sim.ifsim import compose_frame
from radarlab.sim.interference import Interferer, synthesize_interference
from radarlab.sim.targets import PointTarget, target_power_w
from radarlab.waveform import RADAR_TYPES, Waveform, draw_radar

__all__ = [
    "CONFIGS",
    "TARGETS",
    "DwellSize",
    "StudyConfig",
    "StudySettings",
    "clean_snr_db",
    "clean_margin_db",
    "simulate_dwells",
    "simulate_batch",
]

SCENARIO_NAMES = ("low", "medium", "high")
TOPOLOGY_NAMES = ("front", "partial", "full")
HOST_TYPES = ("SBZA", "SRR", "LRR")
SCENARIO_SECONDS = 10.0
#: "fixed": every radar's ramp start is drawn once per drop (a property of the radar, like its
#: slope and PRI); "per_frame": redrawn every host frame (the earlier model, kept to compare)
CARRIER_MODES = ("fixed", "per_frame")
#: a missed dwell's record (:func:`radarlab.sim.highway.attribution.explain_misses`) before its
#: dominant path is known -- what a noise miss (no interferer path) keeps
_NO_MISS_SOURCE: dict[str, object] = dict(
    frame=-1,
    n_paths=0,
    mount="",
    radar_type="",
    path="",
    length_m=math.nan,
    x_m=math.nan,
    y_m=math.nan,
    same_direction=False,
    inr_db=-math.inf,
    total_inr_db=-math.inf,
)
#: the fields of a missed dwell's record
MISS_FIELDS = tuple(_NO_MISS_SOURCE)
#: names of the path kinds of :mod:`radarlab.sim.highway.geometry` (PATH_DIRECT, _LEFT_WALL, _RIGHT_WALL)
PATH_NAMES = ("direct", "left_wall", "right_wall")


@dataclass(frozen=True)
class StudyConfig:
    """One row of the paper's configuration table."""

    index: int
    scenario: str
    topology: str
    host_radar: str


#: the paper's 27 configurations, in its table's order (Low/Front/SBZA = 0, SRR = 1, LRR = 2, ...)
CONFIGS: tuple[StudyConfig, ...] = tuple(
    StudyConfig(i, s, t, h)
    for i, (s, t, h) in enumerate(
        (s, t, h) for s in SCENARIO_NAMES for t in TOPOLOGY_NAMES for h in HOST_TYPES
    )
)

#: reference target per host type as built: (range_m, rcs_dbsm), on boresight, static
TARGETS: dict[str, tuple[float, float]] = {"LRR": (150.0, 4.0), "SRR": (60.0, -6.0), "SBZA": (60.0, -6.0)}


@dataclass(frozen=True)
class DwellSize:
    """``chirps``: keep about this many chirps of each host frame (None: the full frame)."""

    chirps: int | None = None


@dataclass(frozen=True)
class StudySettings:
    """Everything a task needs besides its key (``docs/highway.md`` states every default).

    ``dwells``: dwells per drop spread evenly over the 10-s scenario (None: every host frame);
    ``drops``: independent 3GPP drops per density (the nine configurations of a density share
    them); ``batch_dwells``: dwells per task. ``target_margin_db``: the reference target's clean
    post-processing SNR over the interior CA-CFAR threshold, dB, the same for every host type
    and drop (the target's RCS is set per drop to give it); None keeps :data:`TARGETS` as built
    (their margins are reported, about 6-8 dB). ``truck_fraction``, ``lateral_jitter_m`` and
    ``los_rule`` override the drop's calibrations (:class:`radarlab.sim.highway.drop.HighwayConfig`).
    """

    root_seed: int = 0
    dwells: int | None = None
    drops: int = 1
    batch_dwells: int = 16
    size: DwellSize = DwellSize()
    plan: MitigationPlan = MitigationPlan()
    noise_figure_db: float = 14.0
    pfa: float = 1e-4
    guard: tuple[int, int] = (1, 2)
    train: tuple[int, int] = (4, 8)
    min_power_dbm: float = -105.0
    target_margin_db: float | None = None
    truck_fraction: float | None = None
    lateral_jitter_m: float | None = None
    los_rule: str | None = None
    carriers: str = "fixed"

    def __post_init__(self) -> None:
        if self.carriers not in CARRIER_MODES:
            raise ValueError(f"carriers must be one of {CARRIER_MODES}, got {self.carriers!r}")
        if self.drops < 1 or self.batch_dwells < 1:
            raise ValueError(f"drops and batch_dwells must be >= 1, got {self.drops}, {self.batch_dwells}")

    def scenario(self, name: str) -> HighwayConfig:
        """The scenario preset with this study's drop overrides."""
        cfg = SCENARIOS[name]
        changes: dict[str, object] = {}
        if self.truck_fraction is not None:
            changes["truck_fraction"] = self.truck_fraction
        if self.lateral_jitter_m is not None:
            changes["lateral_jitter_m"] = self.lateral_jitter_m
        if self.los_rule is not None:
            changes["los_rule"] = self.los_rule
        return replace(cfg, **changes) if changes else cfg

    def dwells_per_drop(self, host_frame_rate_hz: float | None = None) -> int:
        """Dwells per drop (the 10-s scenario's frame count when ``dwells`` is None; the
        free-running frame rate is at most 30 FPS)."""
        if self.dwells is not None:
            return int(self.dwells)
        return int(SCENARIO_SECONDS * (host_frame_rate_hz or 30.0))

    @property
    def batches_per_drop(self) -> int:
        return math.ceil(self.dwells_per_drop() / self.batch_dwells)

    @property
    def n_batches(self) -> int:
        return self.drops * self.batches_per_drop


# --- scene (cached per worker process) -------------------------------------------------------
@dataclass(frozen=True)
class SceneDraw:
    """One drop with the radars of every mount of every vehicle."""

    traffic: Traffic
    fit_u: np.ndarray  # (N,) uniform per vehicle: equipped when < penetration
    radars: RadarSet  # (N * 7,) vehicle-major
    phase: np.ndarray  # (N * 7,) frame phase in [0, 1)
    drift_ppm: np.ndarray  # (N * 7,)
    los_count: int
    carrier_u: np.ndarray  # (N * 7,) where in its band each radar's ramp starts, [0, 1)


def _seed(root: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(root), spawn_key=tuple(int(k) for k in key)))


@functools.lru_cache(maxsize=128)
def scene_draw(root_seed: int, scenario: str, drop: int, cfg: HighwayConfig) -> SceneDraw:
    """Drop ``drop`` of ``scenario`` (cached: every task of a worker reuses it; the sweep
    submits tasks drop by drop, so a worker holds a few drops at a time)."""
    rng = _seed(root_seed, 0, SCENARIO_NAMES.index(scenario), drop)
    traffic = drop_traffic(cfg, rng)
    fit_u = rng.random(len(traffic))
    radars = draw_mount_waveforms(len(traffic), rng)
    phase = rng.random(len(radars))
    drift = rng.normal(0.0, 20.0, len(radars))
    carrier_u = rng.random(len(radars))
    return SceneDraw(traffic, fit_u, radars, phase, drift, count_los(traffic), carrier_u)


@functools.lru_cache(maxsize=1024)
def host_draw(root_seed: int, scenario: str, host_type: str, drop: int) -> tuple[Waveform, float]:
    """The host radar's full-size waveform and clock drift (ppm) in drop ``drop``."""
    return _host_draw(root_seed, scenario, host_type, drop)[:2]


@functools.lru_cache(maxsize=1024)
def _host_draw(root_seed: int, scenario: str, host_type: str, drop: int) -> tuple[Waveform, float, float]:
    """:func:`host_draw` plus where in its band the host's ramp starts, [0, 1)."""
    rng = _seed(root_seed, 1, SCENARIO_NAMES.index(scenario), HOST_TYPES.index(host_type), drop)
    waveform, _ = draw_radar(host_type, rng)
    drift = float(rng.normal(0.0, 20.0))
    return waveform, drift, float(rng.random())


class DitheredHost(Host):
    """A host whose chirps start late by per-chirp offsets (time dithering); set them with
    :meth:`with_offsets`. Everything else is :class:`radarlab.sim.host.Host`."""

    _offsets_s: np.ndarray | None = None

    def with_offsets(self, offsets_s: np.ndarray) -> DitheredHost:
        object.__setattr__(self, "_offsets_s", np.asarray(offsets_s, dtype=float))
        return self

    def chirp_starts_s(self, frame_start_s: float) -> np.ndarray:
        starts = super().chirp_starts_s(frame_start_s)
        return starts if self._offsets_s is None else starts + self._offsets_s


def _host_waveform(
    full: Waveform, technique: str, host_mount: int, host_lane: int, plan: MitigationPlan, size: DwellSize
) -> tuple[Waveform, tuple[float, float], int, float]:
    """The host's waveform under ``technique`` and dwell size, its carrier band, the factor
    n_full / n_kept of chirps, and the per-chirp idle time (PRI - T_c) of the full frame."""
    wf = full
    band = (77e9, 81e9)
    if technique in ("predefined_frequency", "time_frequency_coding"):
        if technique == "predefined_frequency":
            lo, hi = frequency_band(np.array([host_mount]), plan)
        else:
            _, sub = tf_resource(np.array([host_lane]), np.array([host_mount]), plan)
            lo, hi = subband_hz(sub, plan.tf_subbands, plan.subband_guard_hz)
        band = (float(lo[0]), float(hi[0]))
        tc = float(
            fit_sweep(
                np.array([wf.slope_hz_per_s]), np.array([wf.chirp_duration_s]), np.array([band[1] - band[0]])
            )[0]
        )
        n_samples = max(1, int(math.floor(tc * wf.sample_rate_hz * (1 - 1e-9))))
        wf = wf.replace(chirp_duration_s=tc, n_samples=n_samples, carrier_hz=band[0])
        if technique == "time_frequency_coding":
            usable = plan.tf_slot_s - plan.tf_guard_s
            wf = wf.replace(
                n_chirps=min(wf.n_chirps, int(usable / wf.pri_s)), frame_rate_hz=1.0 / plan.tf_frame_period_s
            )
    idle = wf.pri_s - wf.chirp_duration_s
    n_full = wf.n_chirps
    if size.chirps is not None and size.chirps < wf.n_chirps:
        d = wf.n_chirps // size.chirps
        wf = wf.replace(n_chirps=wf.n_chirps // d, pri_s=wf.pri_s * d)
    return wf, band, n_full / wf.n_chirps, idle


def make_host(
    waveform: Waveform,
    host_type: str,
    *,
    chirp_factor: float = 1.0,
    noise_figure_db: float = 14.0,
    drift_ppm: float = 0.0,
    dithered: bool = False,
) -> Host:
    """The host as the simulator sees it: EIRP of its type (plus 10 log10 ``chirp_factor``,
    the reduced-dwell compensation that applies to the target echo only)."""
    spec = RADAR_TYPES[host_type]
    tx_dbm = spec.element_power_dbm + 10.0 * math.log10(spec.n_elements) + 10.0 * math.log10(chirp_factor)
    cls = DitheredHost if dithered else Host
    return cls(
        waveform=waveform,
        tx_power_dbm=tx_dbm,
        tx_gain_dbi=spec.gain_dbi,
        rx_gain_dbi=spec.gain_dbi,
        noise_figure_db=noise_figure_db,
        drift_ppm=drift_ppm,
        radar=host_type,
    )


def _window_gain(n_samples: int, n_chirps: int) -> float:
    """Coherent processing gain of the Hann range and Doppler windows (noise-normalised)."""
    wr = scaled_window("hann", n_samples, scale="none").astype(float)
    wd = scaled_window("hann", n_chirps, scale="none").astype(float)
    return float(wr.sum() ** 2 / (wr**2).sum() * wd.sum() ** 2 / (wd**2).sum())


def clean_snr_db(
    host_type: str,
    waveform: Waveform | None = None,
    noise_figure_db: float = 14.0,
    rcs_dbsm: float | None = None,
) -> float:
    """Post-processing SNR of the reference target (``rcs_dbsm``, default :data:`TARGETS`) in a
    clean full dwell of ``waveform`` (default: drop 0's low-density host), on its range bin,
    Hann windows, dB."""
    if waveform is None:
        waveform = host_draw(0, "low", host_type, 0)[0]
    host = make_host(waveform, host_type, noise_figure_db=noise_figure_db)
    rng_m, rcs = TARGETS[host_type]
    p = target_power_w(host, PointTarget(rng_m, rcs if rcs_dbsm is None else rcs_dbsm))
    gain = _window_gain(waveform.n_samples, waveform.n_chirps)
    return float(10 * math.log10(p * gain / host.noise_power_w))


@functools.lru_cache(maxsize=64)
def _cfar_constants(
    n_chirps: int, n_samples: int, guard: tuple[int, int], train: tuple[int, int], pfa: float
) -> tuple[np.ndarray, np.ndarray, int, int, float]:
    """Per-shape CA-CFAR constants of a dwell (computed once per shape and worker, not every
    dwell): the Hann windows, the FFT lengths, and the threshold factor of the interior window
    for the windows' correlated cells (``alpha`` of :func:`radarlab.chain.cfar.ca_cfar`)."""
    w_r = scaled_window("hann", n_samples)
    w_d = scaled_window("hann", n_chirps)
    n_range_fft = scipy.fft.next_fast_len(n_samples)
    n_doppler_fft = scipy.fft.next_fast_len(n_chirps)
    correlation = map_cell_correlation(w_d, w_r, n_doppler_fft, n_range_fft, guard, train)
    return w_r, w_d, n_range_fft, n_doppler_fft, training_variance_factor(guard, train, correlation)


@functools.lru_cache(maxsize=64)
def _cell_alpha(
    n_doppler: int, n_range: int, guard: tuple[int, int], train: tuple[int, int], pfa: float, factor: float
) -> tuple[np.ndarray, np.ndarray]:
    """Training-cell count and ``alpha / count`` of every range cell of a (Doppler, range) map
    (Doppler wraps, so they do not depend on the Doppler cell)."""
    counts = training_counts((n_doppler, n_range), (0, 1), guard, train, (True, False))[0]
    alpha = np.asarray(cfar_threshold_factor(counts / factor, pfa), dtype=float)
    return counts, alpha / counts


def cfar_hits(
    power: np.ndarray,
    doppler: int,
    range_bins: np.ndarray,
    guard: tuple[int, int],
    train: tuple[int, int],
    pfa: float,
    factor: float,
) -> np.ndarray:
    """bool per cell ``(doppler, range_bins[k])`` of a (Doppler, range) power map: does the 2-D
    CA-CFAR fire there? The same decision as :func:`radarlab.chain.cfar.ca_cfar` with
    ``axes=(-2, -1)`` (Doppler wraps, range shrinks at the edges) and training-variance factor
    ``factor``, evaluated at these cells only (the study needs three cells, not the map)."""
    n_d, n_r = power.shape
    _, scale = _cell_alpha(n_d, n_r, guard, train, pfa, factor)
    gd, gr = guard
    td, tr_ = train
    out = np.zeros(len(range_bins), dtype=bool)
    rows_outer = np.arange(doppler - gd - td, doppler + gd + td + 1) % n_d
    rows_inner = np.arange(doppler - gd, doppler + gd + 1) % n_d
    p64 = power.astype(np.float64, copy=False)
    for k, r in enumerate(np.asarray(range_bins, dtype=int)):
        lo_o, hi_o = max(r - gr - tr_, 0), min(r + gr + tr_, n_r - 1) + 1
        lo_i, hi_i = max(r - gr, 0), min(r + gr, n_r - 1) + 1
        total = p64[rows_outer, lo_o:hi_o].sum() - p64[rows_inner, lo_i:hi_i].sum()
        out[k] = p64[doppler, r] > max(total, 0.0) * scale[r]
    return out


def clean_margin_db(
    settings: StudySettings, scenario: str, host_type: str, drop: int, rcs_dbsm: float
) -> float:
    """The reference target's clean margin in drop ``drop``: its post-processing SNR in a full
    dwell of the host without mitigation minus the interior CA-CFAR threshold
    ``10 log10 alpha`` (training cells correlated by the windows), dB."""
    wf = host_draw(settings.root_seed, scenario, host_type, drop)[0]
    snr = clean_snr_db(host_type, wf, settings.noise_figure_db, rcs_dbsm)
    *_, factor = _cfar_constants(wf.n_chirps, wf.n_samples, settings.guard, settings.train, settings.pfa)
    n_train = float(np.prod([2 * (g + t) + 1 for g, t in zip(settings.guard, settings.train)]))
    n_train -= float(np.prod([2 * g + 1 for g in settings.guard]))
    alpha = float(cfar_threshold_factor(n_train / factor, settings.pfa))
    return snr - 10 * math.log10(alpha)


def target_rcs_dbsm(settings: StudySettings, scenario: str, host_type: str, drop: int) -> tuple[float, float]:
    """(RCS in dBsm, clean margin in dB) of the reference target in drop ``drop``: the RCS of
    :data:`TARGETS`, or the RCS that gives ``settings.target_margin_db``."""
    built = TARGETS[host_type][1]
    margin = clean_margin_db(settings, scenario, host_type, drop, built)
    if settings.target_margin_db is None:
        return built, margin
    return built + settings.target_margin_db - margin, float(settings.target_margin_db)


# --- one task ------------------------------------------------------------------------------------
@dataclass
class _TaskRadars:
    rows: np.ndarray  # rows into the scene's radar arrays
    vehicle: np.ndarray
    mount: np.ndarray
    radars: RadarSet
    synchronized: np.ndarray
    slot: np.ndarray
    pol: np.ndarray
    waveforms: dict[int, Waveform]


def _waveform_of(tr: _TaskRadars, j: int) -> Waveform:
    wf = tr.waveforms.get(j)
    if wf is None:
        r = tr.radars
        wf = Waveform(
            carrier_hz=float(r.carrier_lo_hz[j]),
            slope_hz_per_s=float(r.slope_hz_per_s[j]),
            sample_rate_hz=25e6,
            n_samples=1,
            chirp_duration_s=float(r.chirp_duration_s[j]),
            pri_s=float(r.pri_s[j]),
            n_chirps=int(r.n_chirps[j]),
            frame_rate_hz=float(r.frame_rate_hz[j]),
            name=TYPE_NAMES[int(r.kind[j])],
        )
        tr.waveforms[j] = wf
    return wf


def simulate_batch(
    config_index: int,
    technique: str,
    penetration: float,
    batch: int,
    settings: StudySettings,
    *,
    attribute: bool = False,
) -> dict[str, object]:
    """One penetration of :func:`simulate_dwells` (the same dwells, noise and detections)."""
    return simulate_dwells(config_index, technique, (penetration,), batch, settings, attribute=attribute)[0]


def simulate_dwells(
    config_index: int,
    technique: str,
    penetrations: Sequence[float],
    batch: int,
    settings: StudySettings,
    *,
    attribute: bool = False,
) -> list[dict[str, object]]:
    """Run one task: the dwells of batch ``batch`` (drop ``batch // batches_per_drop``) for one
    configuration and technique at every rate of ``penetrations``. Returns one record per rate
    (in the order given): ``n_dwells``, ``n_detected``, ``drop``, ``hits`` and ``rises`` per
    dwell (rise = mean range-Doppler power / noise power, linear), ``noise_rise_db``,
    ``los_count``, ``n_vehicles``, ``n_radars``, ``mean_interferers`` (paths reaching the host
    per dwell), ``target_rcs_dbsm`` and ``target_margin_db``.

    ``attribute``: also ``misses``, one record per missed dwell naming the interferer path that
    put the most power into the host's frame (see
    :func:`radarlab.sim.highway.attribution.explain_misses`); the detections are the same."""
    check_technique(technique)
    pens = [float(p) for p in penetrations]
    if not pens or any(not 0.0 <= p <= 1.0 for p in pens):
        raise ValueError(f"penetrations must be a non-empty list of rates in [0, 1], got {penetrations}")
    cfg = CONFIGS[config_index]
    plan = settings.plan
    hw = settings.scenario(cfg.scenario)
    drop, chunk = divmod(int(batch), settings.batches_per_drop)
    scene = scene_draw(settings.root_seed, cfg.scenario, drop, hw)
    traffic = scene.traffic

    # interferers fitted at the highest rate, transformed by the technique; lower rates are subsets
    equipped = np.flatnonzero(scene.fit_u < max(pens))
    mounts = np.array(TOPOLOGIES[cfg.topology])
    vehicle = np.repeat(equipped, len(mounts))
    mount = np.tile(mounts, len(equipped))
    rows = vehicle * len(MOUNTS) + mount
    radars, timing = transform_radars(
        technique,
        scene.radars.take(rows),
        mount,
        traffic.lane[vehicle],
        plan,
        heading=traffic.heading[vehicle],
    )
    tr = _TaskRadars(
        rows,
        vehicle,
        mount,
        radars,
        timing["synchronized"],
        timing["slot"],
        radar_polarization(technique, mount),
        {},
    )
    radar_u = scene.fit_u[vehicle]

    # the host
    host_mount = HOST_MOUNT[cfg.host_radar]
    host_lane = hw.host_lane
    full_wf, host_drift, host_u = _host_draw(settings.root_seed, cfg.scenario, cfg.host_radar, drop)
    wf, band, chirp_factor, idle = _host_waveform(
        full_wf, technique, host_mount, host_lane, plan, settings.size
    )
    synchronized_host = technique == "time_frequency_coding"
    host = make_host(
        wf,
        cfg.host_radar,
        chirp_factor=chirp_factor,
        noise_figure_db=settings.noise_figure_db,
        drift_ppm=0.0 if synchronized_host else host_drift,
        dithered=technique == "time_dithering",
    )
    host_slot = int(tf_resource(np.array([host_lane]), np.array([host_mount]), plan)[0][0])
    hx, hy, hl, hwid = traffic.host
    host_pos, host_bore = mount_positions(
        np.array([hx]),
        np.array([hy]),
        np.array([hl]),
        np.array([hwid]),
        np.array([1.0]),
        np.array([host_mount]),
    )
    host_kind = TYPE_NAMES.index(cfg.host_radar)
    host_pol = host_polarization(technique, host_mount)
    t_range = TARGETS[cfg.host_radar][0]
    t_rcs, t_margin = target_rcs_dbsm(settings, cfg.scenario, cfg.host_radar, drop)
    target = PointTarget(t_range, t_rcs)
    beat = wf.slope_hz_per_s * 2 * target.range_m / SPEED_OF_LIGHT_M_PER_S
    w_r, w_d, n_range_fft, n_doppler_fft, factor = _cfar_constants(
        wf.n_chirps, wf.n_samples, settings.guard, settings.train, settings.pfa
    )
    target_bin = int(round(beat / wf.sample_rate_hz * n_range_fft))
    test_bins = np.arange(max(target_bin - 1, 0), min(target_bin + 2, n_range_fft))
    d0 = n_doppler_fft // 2

    # which frames of the 10-s scenario this batch simulates
    period = plan.tf_frame_period_s if synchronized_host else full_wf.frame_period_s
    n_total = int(SCENARIO_SECONDS / period)
    n_dwells = settings.dwells_per_drop(1.0 / period)
    frames_all = (np.arange(n_dwells) * n_total) // n_dwells
    frames = frames_all[chunk * settings.batch_dwells : (chunk + 1) * settings.batch_dwells]

    task_rng = _seed(settings.root_seed, 3, config_index, _tech_id(technique), batch)
    noise_rngs = task_rng.spawn(len(frames))
    sup_lo, sup_hi = host.if_filter.support_hz()
    floor_w = 1e-3 * undb(settings.min_power_dbm)
    g_r_peak = undb(ANTENNAS[cfg.host_radar].gain_dbi)
    order = np.argsort(pens, kind="stable")
    n_pen = len(pens)
    detected = [0] * n_pen
    n_paths_total = [0] * n_pen
    rises: list[list[float]] = [[] for _ in pens]
    hits: list[list[bool]] = [[] for _ in pens]
    misses: list[list[dict[str, object]]] = [[] for _ in pens]

    def detect(cube: np.ndarray) -> tuple[bool, float]:
        _, power = range_doppler_block(
            cube[None],
            w_r,
            w_d,
            range_n_fft=n_range_fft,
            doppler_n_fft=n_doppler_fft,
            n_range=n_range_fft,
            workers=1,
        )
        hit = bool(
            cfar_hits(power[0], d0, test_bins, settings.guard, settings.train, settings.pfa, factor).any()
        )
        return hit, float(np.mean(power[0], dtype=np.float64) / hst.noise_power_w)

    for frame, nrng in zip(frames, noise_rngs):
        if synchronized_host:
            t0 = host_slot * plan.tf_slot_s + frame * plan.tf_frame_period_s
        else:
            t0 = frame * full_wf.frame_period_s * host.clock_scale
        if settings.carriers == "per_frame":
            frng = _seed(settings.root_seed, 2, SCENARIO_NAMES.index(cfg.scenario), drop, int(frame))
            u_all = frng.random(len(scene.radars) + 1)
        else:
            u_all = np.append(scene.carrier_u, host_u)
        f_host = band[0] + u_all[-1] * max(band[1] - band[0] - wf.sweep_bandwidth_hz, 0.0)
        hst = replace(host, waveform=wf.replace(carrier_hz=f_host))
        if isinstance(hst, DitheredHost):
            hst.with_offsets(dither_offsets_s(wf, idle, nrng, plan))
        scene_now = traffic.at_time(t0)
        itfs, carriers, sources = _frame_interferers(
            tr,
            scene,
            scene_now,
            t0,
            u_all,
            hst,
            host_pos[0],
            float(host_bore[0]),
            host_kind,
            host_pol,
            host_slot,
            g_r_peak,
            floor_w,
            sup_lo,
            sup_hi,
            plan,
        )
        clean = compose_frame(hst, targets=[target], frame_start_s=t0, rng=nrng, digitise=False)
        # paths in order of their vehicle's fitting number: rate p keeps the first n(p)
        path_u = np.array([radar_u[s[0]] for s in sources])
        by_u = np.argsort(path_u, kind="stable")
        sorted_u = path_u[by_u]
        acc: np.ndarray | None = None
        n_done = 0
        result = detect(clean)
        for k in order:
            n_in = int(np.searchsorted(sorted_u, pens[k], side="left"))
            if n_in > n_done:
                new = by_u[n_done:n_in]
                if acc is None:
                    w = hst.waveform
                    acc = np.zeros((w.n_chirps, w.n_rx, w.n_samples), dtype=np.complex128)
                synthesize_interference(
                    hst, [itfs[i] for i in new], frame_start_s=t0, carriers_hz=carriers[new], out=acc
                )
                n_done = n_in
                result = detect((clean + hst.to_dataset_layout(acc)).astype(np.complex64))
            hit, rise = result
            detected[k] += hit
            hits[k].append(hit)
            rises[k].append(rise)
            n_paths_total[k] += n_in
            if attribute and not hit:
                sel = np.sort(by_u[:n_in])
                misses[k].append(
                    _dominant(
                        hst,
                        [itfs[i] for i in sel],
                        carriers[sel] if len(sel) else np.empty(0),
                        [sources[i] for i in sel],
                        tr,
                        scene_now,
                        t0,
                        int(frame),
                    )
                )
    out: list[dict[str, object]] = []
    for k, p in enumerate(pens):
        record: dict[str, object] = {
            "n_dwells": len(frames),
            "n_detected": detected[k],
            "drop": drop,
            "noise_rise_db": float(10 * np.log10(np.mean(rises[k]))) if rises[k] else 0.0,
            "rises": rises[k],
            "hits": hits[k],
            "los_count": scene.los_count,
            "n_vehicles": len(traffic),
            "n_radars": int((radar_u < p).sum()),
            "mean_interferers": n_paths_total[k] / max(len(frames), 1),
            "target_rcs_dbsm": float(t_rcs),
            "target_margin_db": float(t_margin),
        }
        if attribute:
            record["misses"] = misses[k]
        out.append(record)
    return out


def _dominant(
    host: Host,
    itfs: list[Interferer],
    carriers: np.ndarray,
    sources: list[tuple[int, int, float]],
    tr: _TaskRadars,
    traffic: Traffic,
    t0: float,
    frame: int,
) -> dict[str, object]:
    """The interferer path with the most energy in the host's frame (one missed dwell)."""
    record: dict[str, object] = {**_NO_MISS_SOURCE, "frame": frame, "n_paths": len(itfs)}
    if not itfs:
        return record
    inr = (
        np.array(
            [
                np.mean(np.abs(synthesize_interference(host, [i], frame_start_s=t0, carriers_hz=[c])) ** 2)
                for i, c in zip(itfs, carriers)
            ]
        )
        / host.noise_power_w
    )
    k = int(np.argmax(inr))
    jj, kind, length = sources[k]
    v = int(tr.vehicle[jj])
    with np.errstate(divide="ignore"):
        record.update(
            mount=MOUNTS[int(tr.mount[jj])].name,
            radar_type=TYPE_NAMES[int(tr.radars.kind[jj])],
            path=PATH_NAMES[kind],
            length_m=length,
            x_m=float(traffic.x_m[v]),
            y_m=float(traffic.y_m[v]),
            same_direction=bool(traffic.heading[v] > 0),
            inr_db=float(10 * np.log10(inr[k])),
            total_inr_db=float(10 * np.log10(inr.sum())),
        )
    return record


def _tech_id(technique: str) -> int:
    return TECHNIQUES.index(technique)


def _frame_interferers(
    tr: _TaskRadars,
    scene: SceneDraw,
    traffic: Traffic,
    t0: float,
    u_all: np.ndarray,
    host: Host,
    host_xy: np.ndarray,
    host_bore: float,
    host_kind: int,
    host_pol: int,
    host_slot: int,
    g_r_peak: float,
    floor_w: float,
    sup_lo: float,
    sup_hi: float,
    plan: MitigationPlan,
) -> tuple[list[Interferer], np.ndarray, list[tuple[int, int, float]]]:
    """The interferer paths that reach the host in one frame, their ramp starts, and per path
    its source: (row into ``tr``, path kind, path length in m)."""
    r = tr.radars
    if len(r) == 0:
        return [], np.empty(0), []
    sweep = r.sweep_hz
    carriers = r.carrier_lo_hz + u_all[tr.rows] * np.maximum(r.carrier_hi_hz - r.carrier_lo_hz - sweep, 0.0)
    w = host.waveform
    u = host.fast_time_s()
    f_h_lo = w.carrier_hz + w.slope_hz_per_s * u[0]
    f_h_hi = w.carrier_hz + w.slope_hz_per_s * u[-1]
    # beat = f_host - f_int must reach [sup_lo, sup_hi) for some pair of instants
    cand = (carriers < f_h_hi - sup_lo) & (carriers + sweep > f_h_lo - sup_hi)
    if tr.synchronized.any():
        cand &= ~tr.synchronized | (tr.slot == host_slot)
    idx = np.flatnonzero(cand)
    if idx.size == 0:
        return [], np.empty(0), []
    veh = tr.vehicle[idx]
    pos, bore = mount_positions(
        traffic.x_m[veh],
        traffic.y_m[veh],
        traffic.length_m[veh],
        traffic.width_m[veh],
        traffic.heading[veh],
        tr.mount[idx],
    )
    lam = SPEED_OF_LIGHT_M_PER_S / (carriers[idx] + 0.5 * sweep[idx])
    dist = np.hypot(*(pos - host_xy).T)
    eirp_w = 1e-3 * undb(r.eirp_dbm[idx])
    bound = eirp_w * g_r_peak * (lam / (4 * np.pi * np.maximum(dist, 0.1))) ** 2
    keep = bound >= floor_w
    if not keep.any():
        return [], np.empty(0), []
    idx, pos, bore, lam, eirp_w = idx[keep], pos[keep], bore[keep], lam[keep], eirp_w[keep]
    paths = trace_paths(
        pos,
        host_xy[None, :],
        None,
        traffic.config.walls,
        pairs=(np.arange(len(idx)), np.zeros(len(idx), dtype=int)),
    )
    j = paths.tx
    g_t = antenna_gain_db(r.kind[idx[j]], paths.aod_rad - bore[j])
    g_r = antenna_gain_db(np.full(len(j), host_kind), paths.aoa_rad - host_bore)
    off_t = np.abs(np.angle(np.exp(1j * (paths.aod_rad - bore[j]))))
    off_r = np.abs(np.angle(np.exp(1j * (paths.aoa_rad - host_bore))))
    pol = polarization_factor(
        tr.pol[idx[j]], host_pol, paths.kind != PATH_DIRECT, plan, np.maximum(off_t, off_r)
    )
    power = (
        eirp_w[j]
        * undb(g_t)
        * g_r_peak
        * undb(g_r)
        * (lam[j] / (4 * np.pi * paths.length_m)) ** 2
        * paths.reflection_power
        * pol
    )
    strong = np.flatnonzero(power >= floor_w)
    if strong.size == 0:
        return [], np.empty(0), []
    paths = test_blockage(paths.select(strong), pos, host_xy[None, :], traffic.rectangles())
    power = power[strong]
    j = paths.tx
    ok = ~paths.blocked
    itfs: list[Interferer] = []
    carrier_list = []
    sources: list[tuple[int, int, float]] = []
    for p in np.flatnonzero(ok):
        jj = int(idx[j[p]])
        wf = _waveform_of(tr, jj)
        period = wf.frame_period_s
        if tr.synchronized[jj]:
            start, drift = tr.slot[jj] * plan.tf_slot_s, 0.0
        else:
            start, drift = scene.phase[tr.rows[jj]] * period, scene.drift_ppm[tr.rows[jj]]
        itfs.append(
            Interferer(
                waveform=wf,
                power_w=float(power[p]),
                start_s=float(start + paths.length_m[p] / SPEED_OF_LIGHT_M_PER_S),
                drift_ppm=float(drift),
                carrier_policy="fixed",
                carrier_band_hz=(float(r.carrier_lo_hz[jj]), float(r.carrier_hi_hz[jj])),
                id=len(itfs),
            )
        )
        carrier_list.append(carriers[jj])
        sources.append((jj, int(paths.kind[p]), float(paths.length_m[p])))
    return itfs, np.array(carrier_list), sources
