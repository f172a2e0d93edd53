"""Signal maps, detections and per-frame series in the rerun viewer (rerun-sdk 0.41).

:func:`log_dataset` logs an ADC dataset (recording or simulation) or a detection dataset to a
:class:`rerun.RecordingStream`; :func:`write_rrd` does that into an ``.rrd`` file (written
atomically) with :func:`default_blueprint` stored in it.

Timelines: ``frame`` (sequence: the frame number), ``time`` (duration: ``frame_time_s``) and,
where the activation is known, ``active_interferers`` (sequence: how many were on).

Entities (ADC datasets; detection logs have only the top view, the series and ``info``):

``frame/time_chirp``, ``frame/range_chirp``, ``frame/range_doppler``
    the three stages of the current frame as RGB images (colour map baked in, fixed limits per
    recording; slow time along x, fast time / range up the image, nearest range at the bottom).
``frame/range_doppler/detections``
    the chain's CFAR detections in that image's pixel coordinates.
``data/range_doppler_db``
    the range–Doppler map itself, float32 dB, a Tensor with dims (doppler, range): the chain's
    output, value for value.
``compare/clean/<stage>``, ``compare/interfered/<stage>`` (+ ``data/compare/<kind>/range_doppler_db``)
    static: an interference-free frame and an interfered one pinned side by side.
``top_view/host``, ``top_view/targets``, ``top_view/interferers``, ``top_view/detections``
    the set-up from above (x along the boresight drawn upwards, y to the left drawn leftwards, m;
    rerun's 2-D y axis points down, so a position is logged as (-y, -x)); detections coloured by
    SNR with a fixed colour range per recording; interferers red while on, grey while off.
``series/db/noise_floor``, ``series/db/snr/<target>``, ``series/count/detections``
    per frame, for every selected frame.
``info``
    a text document saying what was logged (which frames have maps, the decimation, scales).

Long sessions: the series and detections cover every selected frame; the maps are logged for at
most ``max_frames`` frames, evenly decimated (every k-th frame; :attr:`ViewSummary.describe`
says so). The recording is read once, in blocks of ``block_frames`` frames (plus the two pinned
frames), and each block's maps come from the same chain result as its series, so memory stays
bounded by one block whatever the length of the session.

Colour limits are fixed once per recording (:func:`radarlab.viz.maps.map_scales`) from the
first interference-free frame with every chirp received.

Over 500 lines because every entity of the viewer is logged in one bounded pass over the
frames.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import xarray as xr

from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import is_adc, is_detections
from radarlab.io import atomic_path
from radarlab.session import Session
from radarlab.viz.maps import (
    STAGE_TITLES,
    STAGES,
    FrameMaps,
    MapScales,
    colorize,
    complete_frames,
    display_array,
    frame_blocks,
    frame_maps,
    load_frames,
    map_scales,
    maps_of_result,
    pick_compare_frames,
)

__all__ = [
    "APPLICATION_ID",
    "ViewOptions",
    "ViewSummary",
    "default_blueprint",
    "log_dataset",
    "select_frames",
    "write_rrd",
]

APPLICATION_ID = "radarlab"
#: the timelines every recording is logged on (``active_interferers`` where the plan is known)
TIMELINES = ("frame", "time", "active_interferers")
_ACTIVE_RGB = (230, 40, 40)
_IDLE_RGB = (150, 150, 150)
_DETECTION_RGB = (255, 255, 255)  # CFAR detections drawn over the (coloured) range-Doppler map

Progress = Callable[[Iterable[Any], str, int], Iterable[Any]]


@dataclass(frozen=True)
class ViewOptions:
    """What to log. ``frames`` selects frame numbers ``start <= frame < stop`` (either end may
    be None); ``max_frames`` bounds the frames that get maps (decimated evenly);
    ``block_frames`` is how many frames are processed at a time; ``channel`` the position of
    the channel shown in the single-channel maps; ``dynamic_range_db`` the span of the dB colour
    scales above the reference frame's noise floor."""

    frames: tuple[int | None, int | None] = (None, None)
    max_frames: int = 32
    block_frames: int = 4
    channel: int = 0
    dynamic_range_db: float = 60.0
    cmap: str = "turbo"
    snr_cmap: str = "jet"
    config: ChainConfig | None = None

    def __post_init__(self) -> None:
        if self.max_frames < 1:
            raise ValueError(f"max_frames must be >= 1, got {self.max_frames!r}")
        if self.block_frames < 1:
            raise ValueError(f"block_frames must be >= 1, got {self.block_frames!r}")
        for key in ("cmap", "snr_cmap"):
            if getattr(self, key) not in matplotlib.colormaps:
                raise ValueError(
                    f"{key} {getattr(self, key)!r} is not a matplotlib colour map (e.g. turbo, viridis, jet)"
                )
        if not np.isfinite(self.dynamic_range_db) or self.dynamic_range_db <= 0:
            raise ValueError(f"dynamic_range_db must be positive, got {self.dynamic_range_db!r}")


@dataclass
class ViewSummary:
    """What :func:`log_dataset` logged."""

    kind: str  # "adc" or "detections"
    n_frames: int  # selected frames (series, detections)
    map_frames: list[int] = field(default_factory=list)  # frame numbers with maps
    map_step: int = 1  # decimation: maps every map_step-th selected frame
    clean_frame: int | None = None
    interfered_frame: int | None = None
    scales: MapScales | None = None
    n_detections: int = 0
    targets: list[str] = field(default_factory=list)
    timelines: list[str] = field(default_factory=list)
    has_activation: bool = False

    def describe(self) -> str:
        """One paragraph for the log / command line."""
        parts = [f"{self.n_frames} frames"]
        if self.kind == "adc":
            if self.map_step == 1:
                parts.append(f"maps for all {len(self.map_frames)} of them")
            else:
                parts.append(
                    f"maps for {len(self.map_frames)} frames (decimated: one frame in every "
                    f"{self.map_step}; raise --max-frames for more), series and detections for all"
                )
            if self.clean_frame is not None or self.interfered_frame is not None:
                parts.append(
                    f"compare: clean frame {self.clean_frame}, interfered frame {self.interfered_frame}"
                )
        else:
            parts.append("detection log: top view and series only (no signal maps)")
        parts.append(f"{self.n_detections} detections")
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "kind": self.kind,
            "n_frames": self.n_frames,
            "map_frames": self.map_frames,
            "map_step": self.map_step,
            "clean_frame": self.clean_frame,
            "interfered_frame": self.interfered_frame,
            "scales": self.scales.to_dict() if self.scales else None,
            "n_detections": self.n_detections,
            "targets": self.targets,
            "timelines": self.timelines,
        }


def select_frames(
    frame_numbers: np.ndarray, frames: tuple[int | None, int | None], max_frames: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """Positions of the selected frames (``start <= frame < stop``), the positions that get
    maps (at most ``max_frames``, every ``step``-th selected frame) and ``step``."""
    nums = np.asarray(frame_numbers)
    start, stop = frames
    keep = np.ones(nums.shape, dtype=bool)
    if start is not None:
        keep &= nums >= start
    if stop is not None:
        keep &= nums < stop
    sel = np.flatnonzero(keep)
    if sel.size == 0:
        raise ValueError(
            f"no frames in the selection {start}:{stop} (the data has frames "
            f"{int(nums.min()) if nums.size else '-'}..{int(nums.max()) if nums.size else '-'})"
        )
    step = max(1, math.ceil(sel.size / max_frames))
    return sel, sel[::step], step


class _Logger:
    """A recording stream plus the strictness every call uses."""

    def __init__(self, rec: rr.RecordingStream, strict: bool | None):
        self.rec = rec
        self.strict = strict

    def log(self, path: str, *entities: Any, static: bool = False) -> None:
        self.rec.log(path, *entities, static=static, strict=self.strict)

    def columns(self, path: str, indexes: list[Any], columns: Any) -> None:
        self.rec.send_columns(path, indexes=indexes, columns=columns, strict=self.strict)

    def at(self, frame: int, time_s: float, active: int | None) -> None:
        self.rec.set_time("frame", sequence=int(frame))
        if np.isfinite(time_s):
            self.rec.set_time("time", duration=float(time_s))
        if active is not None and active >= 0:
            self.rec.set_time("active_interferers", sequence=int(active))


def _filled_times(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(t)
    if ok.all() or not ok.any():
        return t
    idx = np.arange(t.size)
    return np.interp(idx, idx[ok], t[ok])


def _indexes(frames: np.ndarray, times: np.ndarray, active: np.ndarray | None) -> list[Any]:
    idx = [rr.TimeColumn("frame", sequence=np.asarray(frames, dtype=np.int64))]
    if np.isfinite(times).all():
        idx.append(rr.TimeColumn("time", duration=np.asarray(times, dtype=np.float64)))
    if active is not None:
        idx.append(rr.TimeColumn("active_interferers", sequence=np.asarray(active, dtype=np.int64)))
    return idx


def _top_xy(range_m: Any, azimuth_deg: Any) -> np.ndarray:
    """(N, 2) rerun 2-D positions (-y, -x) of polar positions (see the module docstring)."""
    r = np.asarray(range_m, dtype=np.float64)
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    return np.stack([-r * np.sin(az), -r * np.cos(az)], axis=-1).astype(np.float32)


def _snr_colors(snr_db: np.ndarray, limits: tuple[float, float], cmap: str) -> np.ndarray:
    lo, hi = limits
    norm = np.clip((np.asarray(snr_db, dtype=np.float64) - lo) / max(hi - lo, 1e-6), 0, 1)
    return matplotlib.colormaps[cmap](np.nan_to_num(norm), bytes=True)


def _log_setup(log: _Logger, session: Session | None) -> None:
    log.log(
        "top_view/host",
        rr.Points2D([[0.0, 0.0]], radii=0.4, colors=[[0, 0, 0]], labels=["host"]),
        static=True,
    )
    if session is None:
        return
    if session.targets:
        pos = _top_xy([t.range_m for t in session.targets], [t.azimuth_deg for t in session.targets])
        log.log(
            "top_view/targets",
            rr.Points2D(pos, radii=0.5, colors=[[40, 170, 60]], labels=[t.name for t in session.targets]),
            static=True,
        )


def _interferer_points(session: Session) -> tuple[np.ndarray, list[int], list[str]]:
    itfs = list(session.interferers)
    pos = _top_xy([i.range_m for i in itfs], [i.azimuth_deg for i in itfs])
    return pos, [i.id for i in itfs], [f"I{i.id} (array {i.array})" for i in itfs]


def _log_interferers(
    log: _Logger, session: Session | None, frames: np.ndarray, times: np.ndarray, active: np.ndarray | None
) -> None:
    if session is None or not session.interferers:
        return
    pos, ids, labels = _interferer_points(session)
    sets = [frozenset(a) for a in session.active_sets(frames, times)] if session.activation else None
    if sets is None:
        log.log(
            "top_view/interferers",
            rr.Points2D(pos, radii=0.35, colors=[_IDLE_RGB], labels=labels),
            static=True,
        )
        return
    previous: frozenset[int] | None = None
    for k, on in enumerate(sets):
        if on == previous:
            continue  # latest-at semantics: log only where the set changes
        previous = on
        colours = [_ACTIVE_RGB if i in on else _IDLE_RGB for i in ids]
        log.at(int(frames[k]), float(times[k]), None if active is None else int(active[k]))
        log.log("top_view/interferers", rr.Points2D(pos, radii=0.35, colors=colours, labels=labels))


def _rd_pixels(det: xr.Dataset, rd: xr.DataArray) -> np.ndarray:
    """Detections as (x, y) pixel positions in the displayed range–Doppler image."""
    vel = np.asarray(rd["velocity_mps"].values, dtype=np.float64)
    rng = np.asarray(rd["range_m"].values, dtype=np.float64)
    col = np.interp(det["velocity_mps"].values, vel, np.arange(vel.size))
    row = np.interp(det["range_m"].values, rng, np.arange(rng.size))
    return np.stack([col + 0.5, (rng.size - 1 - row) + 0.5], axis=-1).astype(np.float32)


def _log_maps(
    log: _Logger,
    prefix: str,
    data_path: str,
    maps: FrameMaps,
    scales: MapScales,
    options: ViewOptions,
    static: bool,
) -> None:
    for stage in STAGES:
        img = colorize(display_array(maps.stage(stage)), scales.of(stage), options.cmap)
        log.log(f"{prefix}/{stage}", rr.Image(img), static=static)
    rd = maps.range_doppler_db
    log.log(
        data_path,
        rr.Tensor(
            np.asarray(rd.values, dtype=np.float32),
            dim_names=["doppler", "range"],
            value_range=list(scales.range_doppler_db),
        ),
        static=static,
    )
    det = maps.detections
    if det is not None and det.sizes.get("detection", 0):
        snr = det["snr_db"].values
        log.log(
            f"{prefix}/range_doppler/detections",
            rr.Points2D(
                _rd_pixels(det, rd),
                radii=1.5,
                colors=[_DETECTION_RGB],
                labels=[
                    f"{r:.1f} m, {v:+.2f} m/s, {s:.1f} dB"
                    for r, v, s in zip(det["range_m"].values, det["velocity_mps"].values, snr)
                ],
            ),
            static=static,
        )
    elif not static:
        log.log(f"{prefix}/range_doppler/detections", rr.Points2D(np.zeros((0, 2), np.float32)))


def _entity_name(name: str) -> str:
    """``name`` usable as one entity-path part (letters, digits, ``_``, ``-``, ``.``)."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "_"


def _target_names(session: Session | None, n: int, coord: Any = None) -> list[str]:
    if session is not None and len(session.targets) == n:
        names = [t.name for t in session.targets]
    elif coord is not None and len(coord) == n:
        names = [f"target{c}" for c in np.asarray(coord)]
    else:
        names = [f"target{k}" for k in range(n)]
    return [_entity_name(s) for s in names]


@dataclass
class _PerFrame:
    frames: np.ndarray
    times: np.ndarray
    active: np.ndarray | None
    noise_floor_db: np.ndarray | None
    snr_db: np.ndarray | None  # (frame, target)
    targets: list[str]
    detections: dict[str, np.ndarray]  # per-detection columns


def _concat_detections(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    keys = ("detection_frame", "range_m", "azimuth_deg", "velocity_mps", "snr_db")
    return {k: np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in keys}


def _det_columns(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """Per-detection columns of a detection dataset."""
    if "detection" not in ds.dims:
        return _concat_detections([])
    out = {k: np.asarray(ds[k].values) for k in ("detection_frame", "range_m", "velocity_mps", "snr_db")}
    out["azimuth_deg"] = (
        np.asarray(ds["azimuth_deg"].values)
        if "azimuth_deg" in ds
        else np.zeros_like(out["range_m"], dtype=float)
    )
    return out


def _scan_adc(
    log: _Logger,
    ds: xr.Dataset,
    sel: np.ndarray,
    map_pos: np.ndarray,
    config: ChainConfig,
    target_ranges_m: list[float] | None,
    session: Session | None,
    options: ViewOptions,
    summary: ViewSummary,
    progress: Progress | None,
) -> _PerFrame:
    """One pass of the chain over every selected frame, block by block: keep the per-frame
    numbers and log the maps of the map frames as their block goes by; then pin the compare
    frames. Every frame is read once (plus the reference and the interfered frame)."""
    act = np.asarray(ds["active_interferers"].values[sel])
    complete = complete_frames(ds)[sel]
    i_ref, _ = pick_compare_frames(act, None, complete)  # the clean frame, if the plan says which
    if i_ref is None:
        i_ref = int(np.flatnonzero(complete)[0]) if complete.any() else 0

    def maps_at(position: int) -> FrameMaps:
        return frame_maps(
            load_frames(ds, [position]), config, channel=options.channel, target_ranges_m=target_ranges_m
        )[0]

    # the colour limits come first: from the interference-free frame (else the first frame)
    reference = maps_at(int(sel[i_ref]))
    scales = map_scales(reference, dynamic_range_db=options.dynamic_range_db)
    summary.scales = scales
    is_map = np.isin(sel, map_pos)
    known = bool((act >= 0).all())
    nf, snr, dets = [], [], []
    target_coord = None
    blocks = list(frame_blocks(sel.size, options.block_frames))
    it: Iterable[slice] = progress(blocks, "processing frames", len(blocks)) if progress else blocks
    for block in it:
        sub = load_frames(ds, sel[block])
        want = np.flatnonzero(is_map[block])
        proc = process(sub, config, target_ranges_m=target_ranges_m, keep_range_profile=want.size > 0)
        proc_maps = proc["maps"]
        nf.append(np.asarray(proc_maps["noise_floor_db"].values, dtype=np.float64))
        if "reference_snr_db" in proc_maps.data_vars and target_ranges_m:
            r = proc_maps["reference_snr_db"].transpose("frame", ...)
            snr.append(np.asarray(r.values, dtype=np.float64).reshape(r.sizes["frame"], -1))
            if target_coord is None and len(r.dims) > 1:
                other = r.dims[1]
                target_coord = r[other].values if other in r.coords else None
        dets.append(_det_columns(proc["detections"].to_dataset()))
        if want.size:
            for maps in maps_of_result(sub, proc, channel=options.channel, positions=want):
                log.at(maps.frame, maps.frame_time_s, maps.active_interferers if known else None)
                _log_maps(log, "frame", "data/range_doppler_db", maps, scales, options, static=False)
                summary.map_frames.append(maps.frame)
        del sub, proc
    snr_arr = np.concatenate(snr) if snr else None
    per = _PerFrame(
        frames=np.asarray(ds["frame"].values[sel]),
        times=_filled_times(ds["frame_time_s"].values[sel]),
        active=act if known else None,
        noise_floor_db=np.concatenate(nf),
        snr_db=snr_arr,
        targets=_target_names(session, 0 if snr_arr is None else snr_arr.shape[1], target_coord),
        detections=_concat_detections(dets),
    )
    i_clean, i_hit = pick_compare_frames(act, per.noise_floor_db, complete)
    for kind, i in (("clean", i_clean), ("interfered", i_hit)):
        if i is None:
            continue
        maps = reference if i == i_ref else maps_at(int(sel[i]))
        _log_maps(
            log,
            f"compare/{kind}",
            f"data/compare/{kind}/range_doppler_db",
            maps,
            scales,
            options,
            static=True,
        )
        setattr(summary, f"{kind}_frame", maps.frame)
    return per


def _scan_detections(ds: xr.Dataset, sel: np.ndarray, session: Session | None) -> _PerFrame:
    """A detection log: per-frame counts and, with a session, the SNR of the strongest
    detection within a range gate of each reference target (NaN where none)."""
    frames = np.asarray(ds["frame"].values[sel])
    det = _det_columns(ds)
    keep = np.isin(det["detection_frame"], frames)
    det = {k: v[keep] for k, v in det.items()}
    snr_arr = None
    names: list[str] = []
    if session is not None and session.targets:
        pos = np.searchsorted(frames, det["detection_frame"])
        snr_arr = np.full((frames.size, len(session.targets)), np.nan)
        analysis = dict(session.analysis or {})
        gate_m = float(analysis.get("target_gate_m", 1.0))
        for j, t in enumerate(session.targets):
            near = np.abs(det["range_m"] - t.range_m) <= gate_m
            np.fmax.at(snr_arr[:, j], pos[near], det["snr_db"][near])
        names = _target_names(session, len(session.targets))
    act = np.asarray(ds["active_interferers"].values[sel])
    return _PerFrame(
        frames=frames,
        times=_filled_times(ds["frame_time_s"].values[sel]),
        active=act if (act >= 0).all() else None,
        noise_floor_db=None,
        snr_db=snr_arr,
        targets=names,
        detections=det,
    )


def _log_series(log: _Logger, per: _PerFrame) -> None:
    idx = _indexes(per.frames, per.times, per.active)
    if per.noise_floor_db is not None:
        log.log(
            "series/db/noise_floor",
            rr.SeriesLines(colors=[[255, 120, 0]], names="noise floor (dB)", widths=2),
            static=True,
        )
        log.columns("series/db/noise_floor", idx, rr.Scalars.columns(scalars=per.noise_floor_db))
    if per.snr_db is not None:
        for j, name in enumerate(per.targets):
            path = f"series/db/snr/{name}"
            log.log(path, rr.SeriesLines(names=f"SNR {name} (dB)", widths=1.5), static=True)
            log.columns(path, idx, rr.Scalars.columns(scalars=per.snr_db[:, j]))
    counts = np.zeros(per.frames.size)
    if per.detections["detection_frame"].size:
        pos = np.searchsorted(per.frames, per.detections["detection_frame"])
        counts = np.bincount(pos, minlength=per.frames.size).astype(np.float64)
    log.log(
        "series/count/detections", rr.SeriesLines(colors=[[60, 120, 220]], names="detections"), static=True
    )
    log.columns("series/count/detections", idx, rr.Scalars.columns(scalars=counts))


def _log_top_detections(log: _Logger, per: _PerFrame, limits: tuple[float, float], cmap: str) -> None:
    det = per.detections
    order = np.argsort(det["detection_frame"], kind="stable")
    frames_of = det["detection_frame"][order]
    bounds = (
        np.searchsorted(frames_of, per.frames, side="left"),
        np.searchsorted(frames_of, per.frames, side="right"),
    )
    for k, frame in enumerate(per.frames):
        rows = order[bounds[0][k] : bounds[1][k]]
        log.at(int(frame), float(per.times[k]), None if per.active is None else int(per.active[k]))
        pos = _top_xy(det["range_m"][rows], det["azimuth_deg"][rows])
        log.log(
            "top_view/detections",
            rr.Points2D(pos, radii=0.15, colors=_snr_colors(det["snr_db"][rows], limits, cmap)),
        )


def _snr_limits(snr_db: np.ndarray) -> tuple[float, float]:
    s = np.asarray(snr_db, dtype=float)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return 0.0, 40.0
    lo, hi = np.percentile(s, [2, 98])
    return float(lo), float(max(hi, lo + 1.0))


def _info_text(ds: xr.Dataset, summary: ViewSummary) -> str:
    a = ds.attrs
    lines = [
        f"# radar {a.get('radar', '?')} — {a.get('source', '?')} ({a.get('format', '?')})",
        "",
        summary.describe() + ".",
        "",
    ]
    if summary.scales is not None:
        s = summary.scales
        lines += [
            f"Colour limits, fixed for the whole recording (from frame {s.reference_frame}):",
            f"- time–chirp |ADC|: {s.time_chirp[0]:.3g} … {s.time_chirp[1]:.3g}",
            f"- range–chirp: {s.range_chirp_db[0]:.1f} … {s.range_chirp_db[1]:.1f} dB",
            f"- range–Doppler: {s.range_doppler_db[0]:.1f} … {s.range_doppler_db[1]:.1f} dB",
            "",
        ]
        if summary.map_frames:
            lines.append(
                "Frames with maps: "
                + ", ".join(str(f) for f in summary.map_frames[:64])
                + (" …" if len(summary.map_frames) > 64 else "")
            )
    lines += ["", "Top view: x along the boresight (up), y to the left (left), m."]
    return "\n".join(lines)


def log_dataset(
    rec: rr.RecordingStream,
    ds: xr.Dataset,
    *,
    session: Session | None = None,
    options: ViewOptions | None = None,
    progress: Progress | None = None,
    strict: bool | None = None,
) -> ViewSummary:
    """Log ``ds`` (ADC or detection dataset) to ``rec``; see the module docstring for what
    goes where. ``session`` (a :class:`radarlab.session.Session`: recorded or a preset) adds the
    reference targets, the interferers and their activation; ``strict`` is passed to every log call (tests use
    True so bad data raises instead of being dropped). Returns a :class:`ViewSummary`."""
    options = options or ViewOptions()
    if not (is_adc(ds) or is_detections(ds)):
        raise ValueError(
            "view needs an ADC dataset (variable 'adc') or a detection dataset (dim 'detection')"
        )
    log = _Logger(rec, strict)
    sel, map_pos, step = select_frames(ds["frame"].values, options.frames, options.max_frames)
    _log_setup(log, session)
    target_ranges = [t.range_m for t in session.targets] if session is not None and session.targets else None
    if is_adc(ds):
        summary = ViewSummary(kind="adc", n_frames=int(sel.size), map_step=step)
        per = _scan_adc(
            log,
            ds,
            sel,
            map_pos,
            options.config or ChainConfig(),
            target_ranges,
            session,
            options,
            summary,
            progress,
        )
    else:
        per = _scan_detections(ds, sel, session)
        summary = ViewSummary(kind="detections", n_frames=int(sel.size))
    summary.n_detections = int(per.detections["detection_frame"].size)
    summary.targets = list(per.targets)
    summary.has_activation = per.active is not None
    summary.timelines = (
        ["frame"]
        + (["time"] if np.isfinite(per.times).all() else [])
        + (["active_interferers"] if per.active is not None else [])
    )
    snr_limits = _snr_limits(per.detections["snr_db"])
    _log_series(log, per)
    _log_top_detections(log, per, snr_limits, options.snr_cmap)
    _log_interferers(log, session, per.frames, per.times, per.active)
    log.log("info", rr.TextDocument(_info_text(ds, summary), media_type=rr.MediaType.MARKDOWN), static=True)
    return summary


def _stage_view(origin: str, title: str) -> rrb.Spatial2DView:
    return rrb.Spatial2DView(name=title, origin=origin)


def default_blueprint(summary: ViewSummary) -> rrb.Blueprint:
    """The paper's comparison: the three stages side by side for an interference-free and an
    interfered frame (tab "clean vs interfered"; tab "scrub frames" follows the time cursor),
    the per-frame series below, the top view beside. Detection logs get the series and the
    top view only."""
    series = rrb.Horizontal(
        rrb.TimeSeriesView(name="noise floor and reference SNR (dB)", origin="/series/db"),
        rrb.TimeSeriesView(name="detections per frame", origin="/series/count"),
        column_shares=[2, 1],
    )
    side = rrb.Vertical(
        rrb.Spatial2DView(name="top view (boresight up)", origin="/top_view"),
        rrb.TextDocumentView(name="about this recording", origin="/info"),
        row_shares=[3, 1],
    )
    if summary.kind != "adc":
        return rrb.Blueprint(rrb.Horizontal(series, side, column_shares=[2, 1]), collapse_panels=True)
    rows = []
    for kind, frame in (("clean", summary.clean_frame), ("interfered", summary.interfered_frame)):
        if frame is None:
            continue
        rows.append(
            rrb.Horizontal(
                *[
                    _stage_view(f"/compare/{kind}/{s}", f"{STAGE_TITLES[s]}, {kind} (frame {frame})")
                    for s in STAGES
                ]
            )
        )
    scrub = rrb.Vertical(
        rrb.Horizontal(*[_stage_view(f"/frame/{s}", f"{STAGE_TITLES[s]}, current frame") for s in STAGES]),
        rrb.TensorView(
            name="range–Doppler values (dB)",
            origin="/data/range_doppler_db",
            scalar_mapping=rrb.TensorScalarMapping(colormap="Turbo"),
        ),
        name="scrub frames",
    )
    tabs = [rrb.Vertical(*rows, name="clean vs interfered")] if rows else []
    maps = rrb.Tabs(*tabs, scrub, active_tab=0)
    left = rrb.Vertical(maps, series, row_shares=[3, 1])
    return rrb.Blueprint(rrb.Horizontal(left, side, column_shares=[3, 1]), collapse_panels=True)


def write_rrd(
    ds: xr.Dataset,
    path: str | Path,
    *,
    session: Session | None = None,
    options: ViewOptions | None = None,
    progress: Progress | None = None,
    strict: bool | None = None,
    recording_id: str | None = None,
) -> ViewSummary:
    """Log ``ds`` into the ``.rrd`` file ``path`` (atomically: a temporary file renamed on
    success) with :func:`default_blueprint`; no viewer is started."""
    target = Path(path)
    with atomic_path(target, suffix=".rrd") as tmp:
        # an .rrd was asked for by name: RERUN=off (which disables the SDK) must not drop it
        rerun_env = os.environ.pop("RERUN", None)
        try:
            rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or target.stem)
            rec.save(tmp)
            try:
                summary = log_dataset(
                    rec, ds, session=session, options=options, progress=progress, strict=strict
                )
                rec.send_blueprint(default_blueprint(summary))
            finally:
                rec.flush()
                rec.disconnect()
        finally:
            if rerun_env is not None:
                os.environ["RERUN"] = rerun_env
    return summary
