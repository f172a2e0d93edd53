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

Over 500 lines because one dwell of the highway study runs synthesis, detection and attribution
in one pass over shared arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, undb
from radarlab.sim.highway.detection import cfar_constants, cfar_hits, target_rcs_dbsm
from radarlab.sim.highway.drop import Traffic
from radarlab.sim.highway.geometry import PATH_DIRECT, test_blockage, trace_paths
from radarlab.sim.highway.mosarim import (
    TECHNIQUES,
    MitigationPlan,
    check_technique,
    dither_offsets_s,
    host_polarization,
    polarization_factor,
    radar_polarization,
    tf_resource,
    transform_radars,
)
from radarlab.sim.highway.study import (
    CONFIGS,
    SCENARIO_NAMES,
    SCENARIO_SECONDS,
    TARGETS,
    DitheredHost,
    SceneDraw,
    StudySettings,
    _host_draw,
    _host_waveform,
    _seed,
    make_host,
    scene_draw,
)
from radarlab.sim.highway.topology import (
    ANTENNAS,
    HOST_MOUNT,
    MOUNTS,
    TOPOLOGIES,
    TYPE_NAMES,
    RadarSet,
    antenna_gain_db,
    mount_positions,
)
from radarlab.sim.host import Host
from radarlab.sim.ifsim import compose_frame
from radarlab.sim.interference import ReceivedInterferer, interference_bursts, synthesize_interference
from radarlab.sim.targets import PointTarget
from radarlab.waveform import Waveform

__all__ = ["MISS_FIELDS", "PATH_NAMES", "power_map", "simulate_batch", "simulate_dwells"]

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


def power_map(cube: np.ndarray, w2: np.ndarray, n_doppler_fft: int, n_range_fft: int) -> np.ndarray:
    """(Doppler, range) power map of a one-channel dwell ``cube`` (chirp, 1, sample), complex64,
    windowed by ``w2`` (chirp, sample), in FFT order along Doppler (zero Doppler is row 0): the
    map :func:`radarlab.chain.pipeline.range_doppler_block` gives for one channel, before its
    Doppler shift (the CA-CFAR wraps along Doppler, so the shift changes no decision), float32.
    One channel needs no channel sum, which is most of that function's cost on this map."""
    if cube.ndim != 3 or cube.shape[1] != 1:
        raise ValueError(f"power_map takes one channel (chirp, 1, sample), got shape {cube.shape}")
    spec = np.multiply(cube[:, 0, :], w2, dtype=np.complex64)
    spec = scipy.fft.fft(spec, n=n_range_fft, axis=-1, workers=1, overwrite_x=True)
    spec = scipy.fft.fft(spec, n=n_doppler_fft, axis=0, workers=1, overwrite_x=True)
    return spec.real**2 + spec.imag**2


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
    w_r, w_d, n_range_fft, n_doppler_fft, factor = cfar_constants(
        wf.n_chirps, wf.n_samples, settings.guard, settings.train, settings.pfa
    )
    target_bin = int(round(beat / wf.sample_rate_hz * n_range_fft))
    test_bins = np.arange(max(target_bin - 1, 0), min(target_bin + 2, n_range_fft))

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

    w2 = (w_d[:, None] * w_r[None, :]).astype(np.float32)

    def detect(cube: np.ndarray) -> tuple[bool, float]:
        power = power_map(cube, w2, n_doppler_fft, n_range_fft)
        hit = bool(cfar_hits(power, 0, test_bins, settings.guard, settings.train, settings.pfa, factor).any())
        return hit, float(np.mean(power, dtype=np.float64) / hst.noise_power_w)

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
        result: tuple[bool, float] | None = None
        for k in order:
            n_in = int(np.searchsorted(sorted_u, pens[k], side="left"))
            if n_in > n_done:
                new = by_u[n_done:n_in]
                n_done = n_in
                new_itfs = [itfs[i] for i in new]
                bursts = interference_bursts(hst, new_itfs, frame_start_s=t0, carriers_hz=carriers[new])
                if len(bursts):  # paths whose ramps never cross the host's IF band change nothing
                    if acc is None:
                        w = hst.waveform
                        acc = np.zeros((w.n_chirps, w.n_rx, w.n_samples), dtype=np.complex64)
                    synthesize_interference(hst, new_itfs, frame_start_s=t0, bursts=bursts, out=acc)
                    result = None
            if result is None:
                result = detect(clean if acc is None else clean + hst.to_dataset_layout(acc))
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
    itfs: list[ReceivedInterferer],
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
) -> tuple[list[ReceivedInterferer], np.ndarray, list[tuple[int, int, float]]]:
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
    itfs: list[ReceivedInterferer] = []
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
            ReceivedInterferer(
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
