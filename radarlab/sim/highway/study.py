"""The highway PD study's definitions: its 27 configurations, the reference targets as built,
the dwell size, the study settings, the drops and host draws (cached per worker process), and
the host as the simulator sees it. The target's margin and the CFAR at the test cells:
:mod:`radarlab.sim.highway.detection`; one task's dwells: :mod:`radarlab.sim.highway.dwell`;
the model and its parameters: ``docs/highway.md``.

Randomness (one root seed, :class:`numpy.random.SeedSequence` spawn keys): ``(0, scenario,
drop)`` the drop, the fitting numbers and every mount's waveform and clock; ``(1, scenario,
host type, drop)`` the host; ``(2, scenario, drop, frame)`` the frame's ramp starts
(``carriers="per_frame"``); ``(3, config, technique, batch)`` the task's noise and dither.
The first three are common to all techniques, penetrations and topologies (common random
numbers).

Units: ranges m, RCS dBsm, powers W (``_dbm``: dBm), times s, frequencies Hz.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from radarlab.sim.highway.drop import SCENARIOS, HighwayConfig, Traffic, count_los, drop_traffic
from radarlab.sim.highway.mosarim import (
    MitigationPlan,
    fit_sweep,
    frequency_band,
    subband_hz,
    tf_resource,
)
from radarlab.sim.highway.topology import (
    RadarSet,
    draw_mount_waveforms,
)
from radarlab.sim.host import Host
from radarlab.waveform import RADAR_TYPES, Waveform, draw_radar

__all__ = [
    "CONFIGS",
    "TARGETS",
    "DwellSize",
    "StudyConfig",
    "StudySettings",
    "host_draw",
    "make_host",
    "scene_draw",
]

SCENARIO_NAMES = ("low", "medium", "high")
TOPOLOGY_NAMES = ("front", "partial", "full")
HOST_TYPES = ("SBZA", "SRR", "LRR")
SCENARIO_SECONDS = 10.0
#: "fixed": every radar's ramp start is drawn once per drop (a property of the radar, like its
#: slope and PRI); "per_frame": redrawn every host frame (the earlier model, kept to compare)
CARRIER_MODES = ("fixed", "per_frame")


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
