"""The highway PD study: its 27 configurations, the host and its reference target, the dwell
size, and the simulation of one batch of dwells (what one dask task runs).

One dwell (one host frame):

1. the scene at the dwell's time (vehicles moved, :meth:`radarlab.sim.highway.drop.Traffic.at_time`);
2. every radar fitted to an equipped vehicle, transformed by the technique
   (:mod:`radarlab.sim.highway.mosarim`), with this frame's ramp start;
3. cheap exact pre-filters: the ramps must come within the host's IF support in RF, (for
   time-frequency coding) share the host's time slot, and an upper bound of the received power
   (peak gains, free space, no reflection loss) must reach ``min_power_dbm``;
4. the survivors' direct and two wall paths (:func:`radarlab.sim.highway.geometry.trace_paths`),
   blocked ones dropped; each remaining path is one
   :class:`radarlab.sim.interference.Interferer` with power
   ``EIRP * g_t(AoD) * G_r * g_r(AoA) * (lambda / 4 pi L)^2 * |R|^2 * polarisation factor``
   and delay ``L / c``;
5. IF synthesis by the simulator (:func:`radarlab.sim.interference.synthesize_interference`,
   :func:`radarlab.sim.ifsim.compose_frame`: target + interference + thermal noise);
6. the chain: Hann windows, range and Doppler FFT (:func:`radarlab.chain.pipeline.range_doppler_block`),
   2-D CA-CFAR (:func:`radarlab.chain.cfar.ca_cfar`, threshold for the windows' correlated
   cells, as in the chain); the dwell is a detection when the CFAR
   fires on the target's zero-Doppler cell or a range neighbour.

Host: the radar under test, drawn with :func:`radarlab.waveform.draw_radar` from its type's
ranges (one RX; EIRP from the table: P_t + 10 log10 #elements plus the gain), noise figure
``noise_figure_db`` (14 dB), ideal complex IF band [0, f_s). Reference target: a static point
reflector on boresight at ``TARGETS[type]`` (range, RCS), which gives a clean post-processing
SNR of 16-18 dB for every type (LRR: 4 dBsm at 150 m; SRR, SBZA: -6 dBsm at 60 m;
:func:`clean_snr_db` reports it).

Reduced dwell (``DwellSize.chirps``): the host keeps every D-th chirp of its frame
(D = n_chirps // chirps, PRI x D, same frame span, same fast time: every chirp kept is one of
the full frame's chirps with exactly its timing, samples and interference) and its transmit
power is raised by 10 log10(n_full / n_kept), so the target's post-Doppler-FFT SNR equals the
full dwell's. Interference and noise are noise-like in the range-Doppler map: their mean
power per cell is the mean over the kept chirps of the same per-chirp powers, unchanged in
expectation, and the CFAR's training-cell count is the same. So the per-dwell margin of the
target over the CFAR threshold -- what decides PD -- has the full dwell's distribution for
noise-like interference. What it cannot keep is chirp-to-chirp *coherent* interference: a
Doppler line integrates over n chirps like the target does, so in the reduced dwell it sits
up to 10 log10(D) dB lower relative to the (compensated) target. Measured with
``benchmarks/bench_highway.py --measure-config`` on the same drop and frames (55 cells each):
configuration 17 (medium/full/LRR host) reduced - full PD mean +0.003, mean |.| 0.005, max
0.034; configuration 24 (high/full/SBZA host, SBZA-on-SBZA interference with similar slopes
and PRIs is the most coherent) mean +0.057, max 0.154 -- the reduced dwell is optimistic there.

Carriers: every radar's ramp start is drawn once per drop (``StudySettings.carriers =
"fixed"``), like every other parameter of the paper's waveform table; ``"per_frame"`` redraws
it every host frame (the earlier model; in effect frequency hopping, itself a mitigation).
Both give the same mean PD (12 drops x 8 dwells, root seed 0, no mitigation, penetration 1:
0.880 fixed, 0.876 per frame); with fixed carriers a radar that shares the host's band and
sits near it stays there for the whole 10 s, so PD varies more from drop to drop.

Why PD is flatter than the paper's (measured with :func:`simulate_batch`, quick dwells):

* Interference that arrives is a kill, whatever the density. One-way interference from a radar
  in line of sight with either antenna's main lobe on the path is 20-60 dB above the noise per
  IF sample out to a few hundred metres, while the clean target clears the CA-CFAR threshold
  by only ~8 dB (LRR host; ~6 dB SBZA). Binned by the strongest path's per-sample INR, dwells
  below 20 dB were never missed (>300 dwells); above, 16-30 % were. A 10 dB stronger target
  lifts every PD (0.96 at full penetration) but leaves the densities as flat as before.
* So PD is the chance that none of the strong radars overlaps the host in RF *and* time.
  Per radar and dwell that is small: with carriers uniform over 77-81 GHz, a pair's ramps come
  within the host's IF band with probability about (S_host + S_int) / 4 GHz = 0.1-0.3, and
  the frames (15-30 % transmit duty at 25-30 FPS, by the paper's own table) overlap in about a
  third of the dwells -- the 16-30 % above. Time dithering cannot change that, which is why it
  gives little.
* Blockage equalises the densities. The count of vehicles in line of sight is about the same
  (~32 / 29 / 21); the high density cuts the interferer paths per dwell (penetration 1, all
  configurations: low 16, medium 8.5, high 3.8) but the radars it leaves are the nearest
  ones, each still a kill. PD at full penetration, no mitigation, 6 drops: low 0.88, medium
  0.91, high 0.84 (root seed 0). The paper's "low density
  above 95 %" holds here up to half penetration (0.95-0.97) only, and its "medium worse than
  high" is not reproduced. Averaged over 6 drops PD never falls near the paper's 20 %; in the
  full study's single drop per density (``reports/highway_full.md``) two high-density
  SRR-host configurations do, from 70 % penetration on -- the drop's nested penetration
  draws equip a near neighbour there, which then masks the target in most dwells.
* What masks the target (:func:`radarlab.sim.highway.attribution.explain_misses`, quick dwells,
  penetration 1, no mitigation, all nine configurations of a density): the dominant path of
  a missed dwell is a direct path from a near neighbour, never a wall image. Median path
  length low 45 m (76 % within 50 m), medium 15 m (68 % within 20 m), high 7 m (92 % within
  20 m, all from the host's own carriageway). Such a neighbour exists at every density --
  the 3GPP gaps are exponential, so even the low density puts a vehicle within 20 m of the
  host in some drops -- while the far radars that blockage hides in dense traffic mask
  nothing. That is why blockage does not make the high density better than the medium one.
* Parameters the paper does not state move the level, not the ordering (quick dwells, no
  mitigation, mean PD at penetration 1 for low / medium / high, measured with the textbook
  CFAR factor, before the window correction that lowers PD by about 0.005): as built
  0.88 / 0.91 / 0.85;
  reference target 6 dB weaker 0.49 / 0.62 / 0.54, 3 dB weaker 0.78 / 0.85 / 0.75, 6 dB
  stronger 0.94 / 0.97 / 0.91; antenna floor 35 or 45 dB instead of 25 dB unchanged (the
  masking paths are main-lobe paths); trucks 30 % 0.89 / 0.89 / 0.82, none 0.88 / 0.85 /
  0.74; carriers redrawn every frame (``carriers="per_frame"``) 0.92 / 0.85 / 0.87 -- medium
  below high, but by 0.02, about one binomial standard error of these 432 dwells per
  density, so not a robust reproduction. No setting gives "low above 95 %".
* The drop matters more than the density: same-direction vehicles keep their places, and the
  per-drop PD of one configuration spans 0.25-1.0 (typical drops are clean, a few are hit in
  most dwells). The paper simulates one drop per density, so its density ordering may well
  lie within this spread; the quick study averages 6 drops.

Randomness (all from one root seed, :class:`numpy.random.SeedSequence` spawn keys):
``(0, scenario, replicate)`` the drop, the fitting numbers and every mount's waveform and
clock; ``(1, scenario, host type, replicate)`` the host; ``(2, scenario, replicate, frame)``
the frame's ramp starts; ``(3, config, technique, penetration ppm, batch)`` the task's own
noise and dither. The first three are common to all techniques, penetrations and topologies
(common random numbers: differences between techniques are not drop-to-drop noise); the
fourth is the task's seed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft

from radarlab.chain.cfar import ca_cfar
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
    "config_table",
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

#: reference target per host type: (range_m, rcs_dbsm), on boresight, static
TARGETS: dict[str, tuple[float, float]] = {"LRR": (150.0, 4.0), "SRR": (60.0, -6.0), "SBZA": (60.0, -6.0)}


def config_table() -> list[dict[str, object]]:
    """The configurations as rows (index, scenario, topology, host_radar)."""
    return [
        dict(index=c.index, scenario=c.scenario, topology=c.topology, host_radar=c.host_radar)
        for c in CONFIGS
    ]


@dataclass(frozen=True)
class DwellSize:
    """``chirps``: keep about this many chirps of each host frame (None: the full frame)."""

    chirps: int | None = None


@dataclass(frozen=True)
class StudySettings:
    """Everything a task needs besides its key. ``dwells``: dwells per replicate spread
    evenly over the 10-s scenario (None: every host frame of it); ``replicates``: independent
    drops; ``batch_dwells``: dwells per task."""

    root_seed: int = 0
    dwells: int | None = None
    replicates: int = 1
    batch_dwells: int = 16
    size: DwellSize = DwellSize()
    plan: MitigationPlan = MitigationPlan()
    noise_figure_db: float = 14.0
    pfa: float = 1e-4
    guard: tuple[int, int] = (1, 2)
    train: tuple[int, int] = (4, 8)
    min_power_dbm: float = -105.0
    target_rcs_offset_db: float = 0.0
    truck_fraction: float | None = None
    lateral_jitter_m: float | None = None
    carriers: str = "fixed"

    def __post_init__(self) -> None:
        if self.carriers not in CARRIER_MODES:
            raise ValueError(f"carriers must be one of {CARRIER_MODES}, got {self.carriers!r}")

    def scenario(self, name: str) -> HighwayConfig:
        """The scenario preset with this study's drop overrides."""
        cfg = SCENARIOS[name]
        changes = {}
        if self.truck_fraction is not None:
            changes["truck_fraction"] = self.truck_fraction
        if self.lateral_jitter_m is not None:
            changes["lateral_jitter_m"] = self.lateral_jitter_m
        return replace(cfg, **changes) if changes else cfg

    def dwells_per_replicate(self, host_frame_rate_hz: float | None = None) -> int:
        """Dwells per replicate (the 10-s scenario's frame count when ``dwells`` is None; the
        free-running frame rate is at most 30 FPS)."""
        if self.dwells is not None:
            return int(self.dwells)
        return int(SCENARIO_SECONDS * (host_frame_rate_hz or 30.0))

    @property
    def batches_per_replicate(self) -> int:
        return math.ceil(self.dwells_per_replicate() / self.batch_dwells)

    @property
    def n_batches(self) -> int:
        return self.replicates * self.batches_per_replicate


# --- scene (cached per worker process) -------------------------------------------------------
@dataclass(frozen=True)
class SceneDraw:
    """One replicate's drop with the radars of every mount of every vehicle."""

    traffic: Traffic
    fit_u: np.ndarray  # (N,) uniform per vehicle: equipped when < penetration
    radars: RadarSet  # (N * 7,) vehicle-major
    phase: np.ndarray  # (N * 7,) frame phase in [0, 1)
    drift_ppm: np.ndarray  # (N * 7,)
    los_count: int
    carrier_u: np.ndarray  # (N * 7,) where in its band each radar's ramp starts, [0, 1)


def _seed(root: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(root), spawn_key=tuple(int(k) for k in key)))


@functools.lru_cache(maxsize=16)
def scene_draw(root_seed: int, scenario: str, replicate: int, cfg: HighwayConfig) -> SceneDraw:
    """The drop of ``scenario`` for ``replicate`` (cached: every task of a worker reuses it)."""
    rng = _seed(root_seed, 0, SCENARIO_NAMES.index(scenario), replicate)
    traffic = drop_traffic(cfg, rng)
    fit_u = rng.random(len(traffic))
    radars = draw_mount_waveforms(len(traffic), rng)
    phase = rng.random(len(radars))
    drift = rng.normal(0.0, 20.0, len(radars))
    carrier_u = rng.random(len(radars))
    return SceneDraw(traffic, fit_u, radars, phase, drift, count_los(traffic), carrier_u)


@functools.lru_cache(maxsize=64)
def host_draw(root_seed: int, scenario: str, host_type: str, replicate: int) -> tuple[Waveform, float]:
    """The host radar's full-size waveform and clock drift (ppm) for ``replicate``."""
    return _host_draw(root_seed, scenario, host_type, replicate)[:2]


@functools.lru_cache(maxsize=64)
def _host_draw(
    root_seed: int, scenario: str, host_type: str, replicate: int
) -> tuple[Waveform, float, float]:
    """:func:`host_draw` plus where in its band the host's ramp starts, [0, 1)."""
    rng = _seed(root_seed, 1, SCENARIO_NAMES.index(scenario), HOST_TYPES.index(host_type), replicate)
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


def clean_snr_db(host_type: str, waveform: Waveform | None = None, noise_figure_db: float = 14.0) -> float:
    """Post-processing SNR of the reference target in a clean full dwell (Hann windows), dB."""
    if waveform is None:
        waveform = host_draw(0, "low", host_type, 0)[0]
    host = make_host(waveform, host_type, noise_figure_db=noise_figure_db)
    rng_m, rcs = TARGETS[host_type]
    p = target_power_w(host, PointTarget(rng_m, rcs))
    wr = scaled_window("hann", waveform.n_samples, scale="none").astype(float)
    wd = scaled_window("hann", waveform.n_chirps, scale="none").astype(float)
    gain = wr.sum() ** 2 / (wr**2).sum() * wd.sum() ** 2 / (wd**2).sum()
    return float(10 * math.log10(p * gain / host.noise_power_w))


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
    """Run one task: the dwells of batch ``batch`` for one (configuration, technique,
    penetration). Returns ``n_dwells``, ``n_detected``, ``replicate``, ``los_count`` and
    ``mean_interferers`` (paths reaching the host per dwell).

    ``attribute``: also return ``misses``, one record per missed dwell naming the interferer
    path that put the most power into the host's frame (see
    :func:`radarlab.sim.highway.attribution.explain_misses`); the
    detections are the same as without it."""
    check_technique(technique)
    if not 0.0 <= penetration <= 1.0:
        raise ValueError(f"penetration must lie in [0, 1], got {penetration}")
    cfg = CONFIGS[config_index]
    plan = settings.plan
    hw = settings.scenario(cfg.scenario)
    replicate, chunk = divmod(int(batch), settings.batches_per_replicate)
    scene = scene_draw(settings.root_seed, cfg.scenario, replicate, hw)
    traffic = scene.traffic

    # interferers fitted to this penetration and topology, transformed by the technique
    equipped = np.flatnonzero(scene.fit_u < penetration)
    mounts = np.array(TOPOLOGIES[cfg.topology])
    vehicle = np.repeat(equipped, len(mounts))
    mount = np.tile(mounts, len(equipped))
    rows = vehicle * len(MOUNTS) + mount
    radars, timing = transform_radars(technique, scene.radars.take(rows), mount, traffic.lane[vehicle], plan)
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

    # the host
    host_mount = HOST_MOUNT[cfg.host_radar]
    host_lane = hw.host_lane
    full_wf, host_drift, host_u = _host_draw(settings.root_seed, cfg.scenario, cfg.host_radar, replicate)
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
    t_range, t_rcs = TARGETS[cfg.host_radar]
    target = PointTarget(t_range, t_rcs + settings.target_rcs_offset_db)
    beat = wf.slope_hz_per_s * 2 * target.range_m / SPEED_OF_LIGHT_M_PER_S
    n_range_fft = scipy.fft.next_fast_len(wf.n_samples)
    n_doppler_fft = scipy.fft.next_fast_len(wf.n_chirps)
    target_bin = int(round(beat / wf.sample_rate_hz * n_range_fft))
    w_r = scaled_window("hann", wf.n_samples)
    w_d = scaled_window("hann", wf.n_chirps)
    correlation = map_cell_correlation(w_d, w_r, n_doppler_fft, n_range_fft, settings.guard, settings.train)

    # which frames of the 10-s scenario this batch simulates
    period = plan.tf_frame_period_s if synchronized_host else full_wf.frame_period_s
    n_total = int(SCENARIO_SECONDS / period)
    n_dwells = settings.dwells_per_replicate(1.0 / period)
    frames_all = (np.arange(n_dwells) * n_total) // n_dwells
    frames = frames_all[chunk * settings.batch_dwells : (chunk + 1) * settings.batch_dwells]

    task_rng = _seed(
        settings.root_seed, 3, config_index, _tech_id(technique), round(penetration * 1e6), batch
    )
    noise_rngs = task_rng.spawn(len(frames))
    sup_lo, sup_hi = host.if_filter.support_hz()
    floor_w = 1e-3 * undb(settings.min_power_dbm)
    g_r_peak = undb(ANTENNAS[cfg.host_radar].gain_dbi)
    detected = 0
    n_paths_total = 0
    rises: list[float] = []
    hits: list[bool] = []
    misses: list[dict[str, object]] = []
    for frame, nrng in zip(frames, noise_rngs):
        if synchronized_host:
            t0 = host_slot * plan.tf_slot_s + frame * plan.tf_frame_period_s
        else:
            t0 = frame * full_wf.frame_period_s * host.clock_scale
        if settings.carriers == "per_frame":
            frng = _seed(settings.root_seed, 2, SCENARIO_NAMES.index(cfg.scenario), replicate, int(frame))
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
        n_paths_total += len(itfs)
        itf = synthesize_interference(hst, itfs, frame_start_s=t0, carriers_hz=carriers) if itfs else None
        cube = compose_frame(
            hst, targets=[target], interference=itf, frame_start_s=t0, rng=nrng, digitise=False
        )
        _, power = range_doppler_block(
            cube[None],
            w_r,
            w_d,
            range_n_fft=n_range_fft,
            doppler_n_fft=n_doppler_fft,
            n_range=n_range_fft,
            workers=1,
        )
        mask, _ = ca_cfar(
            power[0],
            guard=settings.guard,
            train=settings.train,
            pfa=settings.pfa,
            axes=(-2, -1),
            cell_correlation=correlation,
        )
        d0 = n_doppler_fft // 2
        lo_bin, hi_bin = max(target_bin - 1, 0), min(target_bin + 2, n_range_fft)
        hit = bool(mask[d0, lo_bin:hi_bin].any())
        detected += hit
        hits.append(hit)
        if attribute and not hit:
            misses.append(_dominant(hst, itfs, carriers, sources, tr, scene_now, t0, int(frame)))
        rises.append(float(np.mean(power[0]) / hst.noise_power_w))
    out: dict[str, object] = {
        "n_dwells": len(frames),
        "n_detected": detected,
        "replicate": replicate,
        "noise_rise_db": float(10 * np.log10(np.mean(rises))) if rises else 0.0,
        "rises": rises,
        "hits": hits,
        "los_count": scene.los_count,
        "n_vehicles": len(traffic),
        "n_radars": len(rows),
        "mean_interferers": n_paths_total / max(len(frames), 1),
    }
    if attribute:
        out["misses"] = misses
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
