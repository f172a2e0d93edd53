"""Signal maps, detections and per-frame series in the rerun viewer (rerun-sdk 0.41).

:func:`log_dataset` logs an ADC dataset (recording or simulation) or a detection dataset to a
:class:`rerun.RecordingStream`; :func:`write_rrd` does that into an ``.rrd`` file (written
atomically) with :func:`default_blueprint` stored in it.

Timelines: ``frame`` (sequence: the frame number), ``time`` (duration: ``frame_time_s``) and,
where the activation is known, ``active_interferers`` (sequence: how many were on).

Entities (ADC datasets; detection logs have only the top view, the series and ``info``).
Every map is placed in physical coordinates: the image's own entity ``<map>/image`` carries
a static :class:`rerun.Transform3D` (scale = bin spacing, translation = first bin centre minus
half a bin, :func:`pixel_placement`), so pixel (j, i) lands on its bin centres and everything
else under ``<map>`` is logged in those coordinates; ``<map>/axes`` draws the frame, ticks
and tick labels there, and the blueprint frames each view on the map's extent.

``frame/time_chirp``, ``frame/range_chirp``, ``frame/range_doppler``
    the three stages of the current frame: x = fast time (µs) / range (m) / range (m), y =
    chirp time (ms) / chirp time (ms) / radial velocity (m/s, + receding; rerun's 2-D y axis
    points down, so receding is drawn below 0). Each image is a colour-index
    :class:`rerun.SegmentationImage` (one byte a pixel, fixed limits per recording); the
    annotation context at ``<map>`` gives each index its colour of the colour map and, as
    label, the value interval it stands for (dB re what the data's ``reference`` says).
``frame/range_doppler/detections``
    the chain's CFAR detections at their (range m, velocity m/s).
``frame/range_profile/plot/{zero_doppler,doppler_mean,noise_floor}``
    the frame's range profile as line strips through (range m, power dB re 1 ADC unit^2, the
    range–Doppler map's scale): the zero-Doppler cut, the power mean over Doppler and the
    frame's noise floor; ``plot`` flips y so power is drawn upwards.
``data/range_doppler_db``
    the range–Doppler map itself, float32 dB, a Tensor with dims (doppler, range): the chain's
    output, value for value.
``compare/clean/<map>``, ``compare/interfered/<map>`` (+ ``data/compare/<kind>/range_doppler_db``)
    static: an interference-free frame and an interfered one pinned side by side (with their
    range profiles).
``top_view/host``, ``top_view/targets``, ``top_view/interferers``, ``top_view/detections``
    the set-up from above (x along the boresight drawn upwards, y to the left drawn leftwards, m;
    rerun's 2-D y axis points down, so a position is logged as (-y, -x)); detections coloured by
    SNR with a fixed colour range per recording; interferers red while on, grey while off.
``series/db/noise_floor``, ``series/db/noise_floor_step``, ``series/db/snr/<target>``,
``series/count/detections``
    per frame, for every selected frame; ``noise_floor_step`` is the power mean of the floor
    over the frame's activation step (:func:`step_floor_db`). Every series name says what its
    dB are re.
``info``
    a text document saying what was logged (which frames have maps, the decimation, scales,
    axes, dB references).

:func:`log_range_doppler` and :func:`log_range_profile` log one map / profile in these
coordinates on any recording stream (the live monitor uses them).

Long sessions: the series and detections cover every selected frame; the maps are logged for at
most ``max_frames`` frames, evenly decimated (every k-th frame; :attr:`ViewSummary.describe`
says so). The recording is read once, in blocks of ``block_frames`` frames (plus the two pinned
frames), and each block's maps come from the same chain result as its series, so memory stays
bounded by one block whatever the length of the session. The block holding the reference frame
goes first (it sets the colour limits), and the maps of the frame that will be pinned as the
interfered one are kept as the floors go by, so no frame is read twice.

Cost: the static items (transforms, annotation contexts, axes, built once per extent) are
logged once; the map frames of a block after the first go out as one
:meth:`rerun.RecordingStream.send_columns` per image and profile-line entity, with the same
rows as logging them frame by frame (durations rounded to the ns as ``set_time`` rounds
them; frames without a finite time or floor are logged frame by frame); the series are
columns too.

Colour limits are fixed once per recording (:func:`radarlab.viz.maps.map_scales`) from the
first interference-free frame with every chirp received.

Over 500 lines because every entity of the viewer is logged in one bounded pass over the
frames.
"""

from __future__ import annotations

import functools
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
from rerun.encodings import ChannelDatatype

from radarlab.chain.pipeline import ChainConfig, process
from radarlab.chain.result import DB_REFERENCES
from radarlab.datasets import is_adc, is_detections
from radarlab.io import atomic_path
from radarlab.physics import power_mean_db
from radarlab.session import Session
from radarlab.viz.maps import (
    RANGE_CHIRP_REFERENCE,
    STAGE_TITLES,
    STAGES,
    FrameMaps,
    MapScales,
    colour_index,
    colour_table,
    complete_frames,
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
    "log_range_doppler",
    "log_range_profile",
    "map_axes",
    "pixel_placement",
    "range_profiles",
    "select_frames",
    "step_floor_db",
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
    #: per 2-D view kind (a stage or "range_profile"): (x extent, y extent) in its physical
    #: coordinates and the axis titles, as logged
    extents: dict[str, tuple[tuple[float, float], tuple[float, float], str, str]] = field(
        default_factory=dict
    )
    db_reference: str = ""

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
        #: map rows logged frame by frame and not yet flushed (see :func:`_log_map_frames`)
        self.map_rows_pending = False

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


def _indexes(
    frames: np.ndarray, times: np.ndarray, active: np.ndarray | None, *, rounded: bool = False
) -> list[Any]:
    """The time columns of per-frame rows (``times`` in s). ``rounded``: the durations rounded
    to the nearest ns, as :meth:`_Logger.at` (``set_time``) stores them, rather than truncated
    (what a float column gives), for rows that must match rows logged frame by frame."""
    idx = [rr.TimeColumn("frame", sequence=np.asarray(frames, dtype=np.int64))]
    if np.isfinite(times).all():
        t = np.asarray(times, dtype=np.float64)
        if rounded:
            t = np.round(1e9 * t).astype(np.int64).astype("timedelta64[ns]")
        idx.append(rr.TimeColumn("time", duration=t))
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


# ---------------------------------------------------------------- physical placement and axes


def pixel_placement(x_centres: Any, y_centres: Any) -> tuple[np.ndarray, np.ndarray]:
    """(translation, scale), both (3,) float, of the :class:`rerun.Transform3D` that puts the
    centre of image pixel (column j, row i) at ``(x_centres[j], y_centres[i])``: rerun draws
    pixel (j, i) over [j, j + 1] x [i, i + 1], so scale = the bin spacing (first to last centre
    over n - 1; 1 for a single bin) and translation = first centre - spacing / 2."""
    out = []
    for c in (x_centres, y_centres):
        c = np.asarray(c, dtype=np.float64)
        if c.ndim != 1 or c.size == 0 or not np.isfinite(c).all():
            raise ValueError("pixel centres must be a non-empty 1-D array of finite numbers")
        step = float((c[-1] - c[0]) / (c.size - 1)) if c.size > 1 else 1.0
        if step == 0.0:
            step = 1.0
        out.append((float(c[0]) - step / 2.0, step))
    (x0, dx), (y0, dy) = out
    return np.array([x0, y0, 0.0]), np.array([dx, dy, 1.0])


def _extent(centres: np.ndarray) -> tuple[float, float]:
    c = np.asarray(centres, dtype=np.float64)
    step = float((c[-1] - c[0]) / (c.size - 1)) if c.size > 1 else 1.0
    lo, hi = float(c[0]) - step / 2.0, float(c[-1]) + step / 2.0
    return (lo, hi) if lo <= hi else (hi, lo)


def _ticks(lo: float, hi: float) -> np.ndarray:
    from matplotlib.ticker import MaxNLocator

    t = MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    return t[(t >= lo - 1e-9 * abs(hi - lo)) & (t <= hi + 1e-9 * abs(hi - lo))]


def _log_axes(
    log: _Logger,
    entity: str,
    x_lim: tuple[float, float],
    y_lim: tuple[float, float],
    x_title: str,
    y_title: str,
    *,
    y_up: bool = False,
) -> None:
    """Static axes at ``entity``: a frame around ``x_lim`` x ``y_lim``, tick marks and tick
    labels (the values in the entity's own coordinates) along the x axis at the bottom of the
    screen and the y axis at the left, and the two axis titles. ``y_up``: the entity's y axis
    is drawn upwards (a parent flips it), so the screen's bottom is ``y_lim[0]``."""
    key = (tuple(float(v) for v in x_lim), tuple(float(v) for v in y_lim), x_title, y_title, bool(y_up))
    log.log(f"{entity}/axes", *_axes_archetypes(*key), static=True)


@functools.lru_cache(maxsize=64)
def _axes_archetypes(
    x_lim: tuple[float, float], y_lim: tuple[float, float], x_title: str, y_title: str, y_up: bool
) -> tuple[rr.LineStrips2D, rr.Points2D]:
    """The frame, ticks and labels of :func:`_log_axes`, built once per extent and titles (the
    live frame and the two pinned frames share them)."""
    (x0, x1), (y0, y1) = x_lim, y_lim
    span = max(x1 - x0, y1 - y0)
    tick = 0.015 * span
    bottom = y0 if y_up else y1
    out = -1.0 if y_up else 1.0  # the direction away from the frame below the x axis
    strips = [np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])]
    pts, labels = [], []
    for x in _ticks(x0, x1):
        strips.append(np.array([[x, bottom], [x, bottom + out * tick]]))
        pts.append([x, bottom + out * 2.5 * tick])
        labels.append(f"{x + 0.0:g}")  # + 0.0: no "-0"
    for y in _ticks(y0, y1):
        strips.append(np.array([[x0, y], [x0 - tick, y]]))
        pts.append([x0 - 4.0 * tick, y])
        labels.append(f"{y + 0.0:g}")
    pts.append([(x0 + x1) / 2.0, bottom + out * 6.0 * tick])
    labels.append(x_title)
    pts.append([x0 - 12.0 * tick, (y0 + y1) / 2.0])
    labels.append(y_title)
    return (
        rr.LineStrips2D(
            [s.astype(np.float32) for s in strips],
            radii=rr.components.Radius.ui_points(1.0),
            colors=[[200, 200, 200]],
        ),
        rr.Points2D(
            np.asarray(pts, dtype=np.float32),
            radii=rr.components.Radius.ui_points(0.5),
            colors=[[200, 200, 200]],
            labels=labels,
            show_labels=True,
        ),
    )


@functools.lru_cache(maxsize=16)
def colour_classes(limits: tuple[float, float], cmap: str, unit: str) -> rr.AnnotationContext:
    """The annotation context of a colour-index image (:func:`radarlab.viz.maps.colour_index`):
    class i has colour i of ``cmap``'s table and, as label, the value interval it stands for
    (``unit`` appended, e.g. "dB re 1 ADC unit^2"); the first and last classes hold everything
    clipped below / above ``limits``."""
    lut = colour_table(cmap)
    n = lut.shape[0]
    unit = unit.split(" (")[0]  # the short form: "dB re 1 ADC unit^2"
    lo, hi = float(limits[0]), float(limits[1])
    w = (hi - lo) / n
    classes = []
    for i in range(n):
        a, b = lo + i * w, lo + (i + 1) * w
        if i == 0:
            text = f"<= {b:.4g} {unit}"
        elif i == n - 1:
            text = f">= {a:.4g} {unit}"
        else:
            text = f"{a:.4g} … {b:.4g} {unit}"
        classes.append(rr.AnnotationInfo(id=i, label=text, color=tuple(int(c) for c in lut[i])))
    return rr.AnnotationContext(classes)


def _log_placed_image(
    log: _Logger,
    entity: str,
    values: np.ndarray,
    x_centres: np.ndarray | None,
    y_centres: np.ndarray | None,
    limits: tuple[float, float],
    cmap: str,
    unit: str,
    *,
    static: bool,
    placement: bool,
) -> None:
    """``values`` (rows along y, columns along x) at ``entity/image`` as a colour-index
    :class:`rerun.SegmentationImage` (one byte a pixel; the colours, and the value interval of
    each as its label, in the static annotation context at ``entity``), placed by a static
    transform so that pixel (j, i) sits at (x_centres[j], y_centres[i]). With ``placement``
    the transform and the context are logged (static): ``limits`` must then stay fixed until
    the next placement."""
    lut_n = colour_table(cmap).shape[0]
    if placement:
        translation, scale = pixel_placement(x_centres, y_centres)
        log.log(f"{entity}/image", rr.Transform3D(translation=translation, scale=scale), static=True)
        log.log(entity, colour_classes(tuple(float(x) for x in limits), cmap, unit), static=True)
    log.log(
        f"{entity}/image",
        rr.SegmentationImage(colour_index(values, limits, lut_n), opacity=1.0),
        static=static,
    )


#: the 2-D coordinates of each map: (x name, x unit, x factor from the coord, coord), (y ...)
_MAP_AXES = {
    "time_chirp": (("fast time", "µs", 1e6, "fast_time_s"), ("chirp time", "ms", 1e3, "chirp_time_s")),
    "range_chirp": (("range", "m", 1.0, "range_m"), ("chirp time", "ms", 1e3, "chirp_time_s")),
    "range_doppler": (("range", "m", 1.0, "range_m"), ("velocity, + receding", "m/s", 1.0, "velocity_mps")),
}


def map_axes(stage: str, map2d: xr.DataArray) -> tuple[np.ndarray, np.ndarray, str, str]:
    """The x and y pixel centres (physical units) and axis titles of a map of ``stage`` as
    the viewer places it: x = fast time (µs) or range (m) along the image's columns, y = chirp
    time (ms) or velocity (m/s) along its rows (the map's own (slow, fast) array, untransposed)."""
    (xn, xu, xf, xc), (yn, yu, yf, yc) = _MAP_AXES[stage]
    x = np.asarray(map2d[xc].values, dtype=np.float64) * xf
    y = np.asarray(map2d[yc].values, dtype=np.float64) * yf
    return x, y, f"{xn} ({xu})", f"{yn} ({yu})"


def _det_arrays(det: Any) -> dict[str, np.ndarray]:
    return {
        k: np.asarray(det[k], dtype=np.float64).reshape(-1) for k in ("range_m", "velocity_mps", "snr_db")
    }


def log_range_doppler(
    rec: rr.RecordingStream,
    entity: str,
    power_db: Any,
    range_m: Any,
    velocity_mps: Any,
    *,
    limits_db: tuple[float, float],
    reference: str = DB_REFERENCES["range_doppler"],
    detections: Any = None,
    cmap: str = "turbo",
    static: bool = False,
    placement: bool = True,
    strict: bool | None = None,
) -> None:
    """Log a range–Doppler map in physical coordinates at ``entity`` (make ``entity`` the
    origin of a :class:`rerun.blueprint.Spatial2DView`, as :func:`default_blueprint` does).

    ``power_db`` (n_doppler, n_range) dB (``reference`` says re what), ``range_m`` (n_range,)
    and ``velocity_mps`` (n_doppler,) the bin centres, uniformly spaced. Logs
    ``entity/image``, a colour-index image through ``cmap`` clipped to ``limits_db``, under a
    static :class:`rerun.Transform3D` putting pixel (j, i) at (range_m[j], velocity_mps[i]):
    x = range (m, right), y = velocity (m/s, down the screen; + receding). With ``placement``
    also that transform, the colours (annotation context at ``entity``, labels = dB
    intervals), the static ``entity/axes`` and ``entity/reference`` (pass False on later
    frames while the bins and ``limits_db`` stay the same; True again whenever they change).
    ``detections`` (mapping or Dataset with ``range_m``,
    ``velocity_mps``, ``snr_db``) go to ``entity/detections`` at their (range, velocity)."""
    log = _Logger(rec, strict)
    rd = np.asarray(power_db, dtype=np.float32)
    r = np.asarray(range_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    if rd.shape != (v.size, r.size):
        raise ValueError(f"power_db has shape {rd.shape}, expected (velocity, range) = ({v.size}, {r.size})")
    _log_placed_image(log, entity, rd, r, v, limits_db, cmap, reference, static=static, placement=placement)
    if placement:
        _log_axes(log, entity, _extent(r), _extent(v), "range (m)", "velocity (m/s, + receding)")
        log.log(f"{entity}/reference", rr.TextDocument(f"power: {reference}"), static=True)
    if detections is not None:
        _log_detections(log, f"{entity}/detections", _det_arrays(detections), static=static)


def _log_detections(log: _Logger, path: str, det: dict[str, np.ndarray], *, static: bool) -> None:
    if det["range_m"].size:
        log.log(
            path,
            rr.Points2D(
                np.stack([det["range_m"], det["velocity_mps"]], axis=-1).astype(np.float32),
                radii=rr.components.Radius.ui_points(3.0),
                colors=[_DETECTION_RGB],
                labels=[
                    f"{r:.1f} m, {v:+.2f} m/s, SNR {s:.1f} dB re floor"
                    # Python floats format as numpy's do, three times faster
                    for r, v, s in zip(
                        det["range_m"].tolist(), det["velocity_mps"].tolist(), det["snr_db"].tolist()
                    )
                ],
            ),
            static=static,
        )
    elif not static:
        log.log(path, rr.Points2D(np.zeros((0, 2), np.float32)))


def range_profiles(power_db: Any, velocity_mps: Any) -> dict[str, np.ndarray]:
    """Two 1-D range profiles of a (doppler, range) dB map, in the map's dB: ``zero_doppler``,
    the row of the Doppler bin nearest 0 m/s (static targets at full height), and
    ``doppler_mean``, the power mean over all Doppler bins (10 log10 of the mean of 10^(x/10),
    as :func:`radarlab.physics.power_mean_db`, in float32 with a float64 sum: what interference
    raises everywhere)."""
    rd = np.asarray(power_db, dtype=np.float32)
    v = np.asarray(velocity_mps, dtype=np.float64)
    lin = np.multiply(rd, np.float32(np.log(10.0) / 10.0))
    np.exp(lin, out=lin)
    with np.errstate(divide="ignore"):
        mean_db = 10.0 * np.log10(lin.mean(axis=0, dtype=np.float64))
    return {"zero_doppler": rd[int(np.argmin(np.abs(v)))].astype(np.float64), "doppler_mean": mean_db}


_PROFILE_RGB = {"zero_doppler": (255, 255, 255), "doppler_mean": (80, 200, 255), "noise_floor": (255, 120, 0)}
_PROFILE_TEXT = {"zero_doppler": "zero-Doppler cut", "doppler_mean": "power mean over Doppler"}


def log_range_profile(
    rec: rr.RecordingStream,
    entity: str,
    power_db: Any,
    range_m: Any,
    *,
    name: str = "zero_doppler",
    reference: str = DB_REFERENCES["range_doppler"],
    noise_floor_db: float | None = None,
    limits_db: tuple[float, float] | None = None,
    static: bool = False,
    placement: bool = True,
    strict: bool | None = None,
) -> None:
    """Log a 1-D range profile as a plot at ``entity`` (the origin of a Spatial2DView, as
    :func:`default_blueprint` does): ``entity/plot/<name>`` is a :class:`rerun.LineStrips2D`
    through the points (range_m[k], power_db[k]) (m, dB ``reference`` says re what);
    ``noise_floor_db`` adds ``entity/plot/noise_floor``, a horizontal line at that level over
    the profile's ranges. ``entity/plot`` carries a static transform flipping y (rerun's 2-D y
    points down), so higher power is drawn higher; with ``placement`` that transform and the
    axes (``limits_db`` the y extent, default the profile's span) are logged too (static)."""
    log = _Logger(rec, strict)
    r = np.asarray(range_m, dtype=np.float64).reshape(-1)
    p = np.asarray(power_db, dtype=np.float64).reshape(-1)
    if p.shape != r.shape:
        raise ValueError(f"power_db has {p.size} values, range_m {r.size}")
    plot = f"{entity}/plot"
    if placement:
        log.log(plot, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        finite = p[np.isfinite(p)]
        lim = limits_db or ((float(finite.min()), float(finite.max()) + 1.0) if finite.size else (0.0, 1.0))
        _log_axes(
            log,
            plot,
            _extent(r),
            (float(lim[0]), float(lim[1])),
            "range (m)",
            f"power ({reference})",
            y_up=True,
        )
    points, label = _profile_line(r, p, name, reference)
    log.log(
        f"{plot}/{_entity_name(name)}",
        rr.LineStrips2D(
            [points],
            radii=rr.components.Radius.ui_points(1.0),
            colors=[_PROFILE_RGB.get(name, (255, 255, 255))],
            labels=[label],
        ),
        static=static,
    )
    if noise_floor_db is not None and not np.isfinite(noise_floor_db):
        if not static:  # no floor for this frame (withheld): clear the previous frame's line
            log.log(f"{plot}/noise_floor", rr.LineStrips2D(np.zeros((0, 2, 2), np.float32)))
    elif noise_floor_db is not None:
        points, label = _floor_line(r, float(noise_floor_db), reference)
        log.log(
            f"{plot}/noise_floor",
            rr.LineStrips2D(
                [points],
                radii=rr.components.Radius.ui_points(1.0),
                colors=[_PROFILE_RGB["noise_floor"]],
                labels=[label],
            ),
            static=static,
        )


def _log_maps(
    log: _Logger,
    prefix: str,
    data_path: str,
    maps: FrameMaps,
    scales: MapScales,
    options: ViewOptions,
    static: bool,
    placement: bool,
    extents: dict[str, Any] | None = None,
) -> None:
    """The maps of one frame at ``prefix/<stage>`` (placed in physical coordinates), its
    range–Doppler values at ``data_path`` and its range profiles at ``prefix/range_profile``;
    with ``placement`` the static transforms and axes too (their extents go into ``extents``)."""
    extents = {} if extents is None else extents
    for stage in ("time_chirp", "range_chirp"):
        m = maps.stage(stage)
        # the pixel centres only place the image (static, logged once)
        x, y, xt, yt = map_axes(stage, m) if placement else (None, None, "", "")
        _log_placed_image(
            log,
            f"{prefix}/{stage}",
            np.asarray(m.values),
            x,
            y,
            scales.of(stage),
            options.cmap,
            "ADC units" if stage == "time_chirp" else RANGE_CHIRP_REFERENCE,
            static=static,
            placement=placement,
        )
        if placement:
            _log_axes(log, f"{prefix}/{stage}", _extent(x), _extent(y), xt, yt)
            extents[stage] = (_extent(x), _extent(y), xt, yt)
    rd = maps.range_doppler_db
    reference = str(rd.attrs.get("reference", DB_REFERENCES["range_doppler"]))
    r = np.asarray(rd["range_m"].values, dtype=np.float64)
    v = np.asarray(rd["velocity_mps"].values, dtype=np.float64)
    det = maps.detections
    log_range_doppler(
        log.rec,
        f"{prefix}/range_doppler",
        rd.values,
        r,
        v,
        limits_db=scales.range_doppler_db,
        reference=reference,
        detections=det if det is not None else _concat_detections([]),
        cmap=options.cmap,
        static=static,
        placement=placement,
        strict=log.strict,
    )
    if placement:
        extents["range_doppler"] = (_extent(r), _extent(v), "range (m)", "velocity (m/s, + receding)")
        extents["range_profile"] = (
            _extent(r),
            tuple(scales.range_doppler_db),
            "range (m)",
            f"power ({reference})",
        )
    log.log(
        data_path,
        rr.Tensor(
            np.asarray(rd.values, dtype=np.float32),
            dim_names=["doppler", "range"],
            value_range=list(scales.range_doppler_db),
        ),
        static=static,
    )
    for k, (name, prof) in enumerate(range_profiles(rd.values, v).items()):
        log_range_profile(
            log.rec,
            f"{prefix}/range_profile",
            prof,
            r,
            name=name,
            reference=reference,
            noise_floor_db=maps.noise_floor_db if k == 0 else None,
            limits_db=scales.range_doppler_db,
            static=static,
            placement=placement and k == 0,
            strict=log.strict,
        )


def _log_map_frames(
    log: _Logger,
    frames: list[FrameMaps],
    scales: MapScales,
    options: ViewOptions,
    placement: bool,
    extents: dict[str, Any],
    known: bool,
) -> None:
    """The maps of consecutive frames at ``frame/...`` and ``data/range_doppler_db``, each on
    its own time (frame, time and, where ``known``, active interferers): the same rows as
    :func:`_log_maps` frame by frame (the first with the static placement when
    ``placement``), but the images and the range-profile lines of the frames after the first
    go out as one :meth:`rerun.RecordingStream.send_columns` per entity (per-call overhead
    once per block). Frames without a finite time stamp or noise floor take the frame-by-frame
    path (their rows carry the time cursor / clearing line of the frame-by-frame logs)."""
    if not _columnar(frames):
        first, rest = frames, []
    elif placement:
        first, rest = frames[:1], frames[1:]
    else:
        first, rest = [], frames
    for n, maps in enumerate(first):
        log.at(maps.frame, maps.frame_time_s, maps.active_interferers if known else None)
        _log_maps(
            log, "frame", "data/range_doppler_db", maps, scales, options, False, placement and n == 0, extents
        )
        log.map_rows_pending = True
    if not rest:
        return
    if log.map_rows_pending:
        # rows logged one by one wait in rerun's batcher, columns go straight out: flush so that
        # every entity's rows stay in the order they were logged (frame order within a block)
        log.rec.flush()
        log.map_rows_pending = False
    idx = _indexes(
        np.array([m.frame for m in rest]),
        np.array([m.frame_time_s for m in rest], dtype=np.float64),
        np.array([m.active_interferers for m in rest]) if known else None,
        rounded=True,
    )
    lut_n = colour_table(options.cmap).shape[0]
    for stage in STAGES:
        images = [colour_index(np.asarray(m.stage(stage).values), scales.of(stage), lut_n) for m in rest]
        h, w = images[0].shape
        fmt = rr.components.ImageFormat(
            width=w, height=h, channel_datatype=ChannelDatatype.from_np_dtype(images[0].dtype)
        )
        log.columns(
            f"frame/{stage}/image",
            idx,
            rr.SegmentationImage.columns(
                buffer=[im.tobytes() for im in images], format=[fmt] * len(rest), opacity=[1.0] * len(rest)
            ),
        )
    refs = [str(m.range_doppler_db.attrs.get("reference", DB_REFERENCES["range_doppler"])) for m in rest]
    lines: dict[str, list[tuple[np.ndarray, str]]] = {
        "zero_doppler": [],
        "doppler_mean": [],
        "noise_floor": [],
    }
    for maps, reference in zip(rest, refs):
        rd = maps.range_doppler_db
        r = np.asarray(rd["range_m"].values, dtype=np.float64)
        v = np.asarray(rd["velocity_mps"].values, dtype=np.float64)
        # the per-frame logs that are not columns: detections (a varying number of points)
        # and the value tensor (rerun sends tensors one per row)
        log.at(maps.frame, maps.frame_time_s, maps.active_interferers if known else None)
        det = maps.detections
        _log_detections(
            log,
            "frame/range_doppler/detections",
            _det_arrays(det if det is not None else _concat_detections([])),
            static=False,
        )
        log.log(
            "data/range_doppler_db",
            rr.Tensor(
                np.asarray(rd.values, dtype=np.float32),
                dim_names=["doppler", "range"],
                value_range=list(scales.range_doppler_db),
            ),
        )
        for name, prof in range_profiles(rd.values, v).items():
            lines[name].append(_profile_line(r, prof, name, reference))
        lines["noise_floor"].append(_floor_line(r, float(maps.noise_floor_db), reference))
    for name, rows in lines.items():
        log.columns(
            f"frame/range_profile/plot/{name}",
            idx,
            rr.LineStrips2D.columns(
                strips=[xy for xy, _ in rows],
                radii=[rr.components.Radius.ui_points(1.0)] * len(rows),
                colors=[_PROFILE_RGB[name]] * len(rows),
                labels=[label for _, label in rows],
            ),
        )


def _columnar(frames: list[FrameMaps]) -> bool:
    """Whether these frames' rows can go out as columns: every time stamp and floor finite."""
    return all(np.isfinite(m.frame_time_s) and np.isfinite(m.noise_floor_db) for m in frames)


def _profile_line(
    range_m: np.ndarray, power_db: np.ndarray, name: str, reference: str
) -> tuple[np.ndarray, str]:
    """The (n, 2) float32 points (range m, power dB) and the label of the profile line ``name``."""
    r = np.asarray(range_m, dtype=np.float64).reshape(-1)
    p = np.asarray(power_db, dtype=np.float64).reshape(-1)
    return np.stack([r, p], axis=-1).astype(np.float32), f"{_PROFILE_TEXT.get(name, name)} ({reference})"


def _floor_line(range_m: np.ndarray, floor_db: float, reference: str) -> tuple[np.ndarray, str]:
    """The two float32 points and the label of the horizontal noise-floor line over the profile's ranges."""
    x0, x1 = float(np.min(range_m)), float(np.max(range_m))
    return (
        np.array([[x0, floor_db], [x1, floor_db]], dtype=np.float32),
        f"noise floor {floor_db:.1f} ({reference})",
    )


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


class _CompareCandidates:
    """Which frame :func:`pick_compare_frames` will pin, followed block by block as the
    floors go by, so that the pinned frames' maps are made in the same pass (at most one or
    two frames of a block get maps for it). With a known activation the clean frame is known
    up front (the reference) and the interfered one is the highest floor among the frames with
    the most interferers on; without, the lowest and the highest floor among the preferred
    (complete) frames. Ties go to the first frame, as nanargmax / nanargmin."""

    def __init__(self, act: np.ndarray, complete: np.ndarray):
        ok = np.asarray(complete, dtype=bool)

        def prefer(c: np.ndarray) -> np.ndarray:
            full = c[ok[c]]
            return full if full.size else c

        self.sets: dict[str, np.ndarray] = {}
        if (act >= 0).any():
            top = int(act[act >= 0].max())
            if top > 0:
                self.sets["hit"] = prefer(np.flatnonzero(act == top))
        else:
            pool = prefer(np.arange(act.size))
            self.sets = {"hit": pool, "clean": pool}
        self.held: dict[str, tuple[float, int]] = {}
        self.maps: dict[int, FrameMaps] = {}

    def improve(self, block: slice, nf: np.ndarray) -> set[int]:
        """Take the floors ``nf`` of the selected positions ``block``; the positions that now
        lead (and need maps)."""
        new = set()
        for key, members in self.sets.items():
            inside = members[(members >= block.start) & (members < block.stop)]
            if inside.size == 0:
                continue
            f = nf[inside - block.start]
            score = np.where(np.isfinite(f), f if key == "hit" else -f, -np.inf)
            j = int(np.argmax(score))  # first of the block's best
            cand = (float(score[j]), int(inside[j]))
            held = self.held.get(key)
            if held is None or cand[0] > held[0] or (cand[0] == held[0] and cand[1] < held[1]):
                self.held[key] = cand
                new.add(cand[1])
        return new

    def keep(self, i: int, maps: FrameMaps) -> None:
        self.maps[i] = maps
        leading = {i for _, i in self.held.values()}
        self.maps = {j: m for j, m in self.maps.items() if j in leading}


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
    frames. Every frame is read once: the block holding the reference frame (which sets the
    colour limits) goes first, and the maps of the frames that could be pinned are kept as
    they go by (a frame is read again only where that bookkeeping and
    :func:`pick_compare_frames` disagree)."""
    act = np.asarray(ds["active_interferers"].values[sel])
    complete = complete_frames(ds)[sel]
    i_ref, _ = pick_compare_frames(act, None, complete)  # the clean frame, if the plan says which
    if i_ref is None:
        i_ref = int(np.flatnonzero(complete)[0]) if complete.any() else 0
    # a mitigated range profile needs every channel; otherwise one channel is transformed
    full_profile = bool(config.mitigation)

    def maps_at(position: int) -> FrameMaps:
        return frame_maps(
            load_frames(ds, [position]), config, channel=options.channel, target_ranges_m=target_ranges_m
        )[0]

    is_map = np.isin(sel, map_pos)
    candidates = _CompareCandidates(act, complete)
    known = bool((act >= 0).all())
    blocks = list(frame_blocks(sel.size, options.block_frames))
    first = next(k for k, b in enumerate(blocks) if b.start <= i_ref < b.stop)
    order = [first] + [k for k in range(len(blocks)) if k != first]
    parts: dict[int, tuple[np.ndarray, np.ndarray | None, dict[str, np.ndarray]]] = {}
    target_coord = None
    reference: FrameMaps | None = None
    scales: MapScales | None = None
    placed = False
    it: Iterable[int] = progress(order, "processing frames", len(order)) if progress else order
    for k in it:
        block = blocks[k]
        sub = load_frames(ds, sel[block])
        proc = process(
            sub,
            config,
            target_ranges_m=target_ranges_m,
            keep_range_profile=full_profile and bool(is_map[block].any()),
        )
        proc_maps = proc["maps"]
        nf = np.asarray(proc_maps["noise_floor_db"].values, dtype=np.float64)
        snr = None
        if "reference_snr_db" in proc_maps.data_vars and target_ranges_m:
            r = proc_maps["reference_snr_db"].transpose("frame", ...)
            snr = np.asarray(r.values, dtype=np.float64).reshape(r.sizes["frame"], -1)
            if target_coord is None and len(r.dims) > 1:
                other = r.dims[1]
                target_coord = r[other].values if other in r.coords else None
        parts[k] = (nf, snr, _det_columns(proc["detections"].to_dataset()))
        pinned = candidates.improve(block, nf) | ({i_ref} if k == first else set())
        want_map = is_map[block]
        want = want_map | np.isin(np.arange(block.start, block.stop), sorted(pinned))
        keep = np.flatnonzero(want)
        if keep.size:
            if full_profile and not want_map.any():
                proc = process(sub, config, target_ranges_m=target_ranges_m, keep_range_profile=True)
            block_maps = maps_of_result(sub, proc, channel=options.channel, positions=keep, config=config)
            for j, maps in zip(keep, block_maps):
                i = int(block.start + j)
                if i == i_ref:
                    reference = maps
                    scales = map_scales(reference, dynamic_range_db=options.dynamic_range_db)
                    summary.scales = scales
                if i in pinned:
                    candidates.keep(i, maps)
            to_log = [maps for j, maps in zip(keep, block_maps) if want_map[j]]
            if to_log:
                assert scales is not None  # the reference block went first
                _log_map_frames(log, to_log, scales, options, not placed, summary.extents, known)
                summary.db_reference = str(to_log[-1].range_doppler_db.attrs.get("reference", ""))
                placed = True
                summary.map_frames.extend(m.frame for m in to_log)
        del sub, proc
    summary.map_frames.sort()
    assert reference is not None and scales is not None
    nf_all = np.concatenate([parts[k][0] for k in range(len(blocks))])
    snr_parts = [parts[k][1] for k in range(len(blocks)) if parts[k][1] is not None]
    snr_arr = np.concatenate(snr_parts) if snr_parts else None
    per = _PerFrame(
        frames=np.asarray(ds["frame"].values[sel]),
        times=_filled_times(ds["frame_time_s"].values[sel]),
        active=act if known else None,
        noise_floor_db=nf_all,
        snr_db=snr_arr,
        targets=_target_names(session, 0 if snr_arr is None else snr_arr.shape[1], target_coord),
        detections=_concat_detections([parts[k][2] for k in range(len(blocks))]),
    )
    i_clean, i_hit = pick_compare_frames(act, per.noise_floor_db, complete)
    for kind, i in (("clean", i_clean), ("interfered", i_hit)):
        if i is None:
            continue
        maps = reference if i == i_ref else (candidates.maps.get(i) or maps_at(int(sel[i])))
        _log_maps(
            log,
            f"compare/{kind}",
            f"data/compare/{kind}/range_doppler_db",
            maps,
            scales,
            options,
            True,
            True,
            summary.extents,
        )
        summary.db_reference = str(maps.range_doppler_db.attrs.get("reference", ""))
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


def step_floor_db(noise_floor_db: Any, active_interferers: Any) -> np.ndarray:
    """Per frame, the power mean (:func:`radarlab.physics.power_mean_db`, NaN frames left
    out) of ``noise_floor_db`` over the frames of its activation step, i.e. over every frame
    with the same number of active interferers (the grouping of :mod:`analyses.steps`, which
    the report's per-step floors use); constant over a step's frames, in the input's dB; NaN
    where the count is unknown (-1)."""
    nf = np.asarray(noise_floor_db, dtype=np.float64)
    act = np.asarray(active_interferers)
    if act.shape != nf.shape:
        raise ValueError(f"active_interferers has shape {act.shape}, noise_floor_db {nf.shape}")
    out = np.full(nf.shape, np.nan)
    for count in np.unique(act[act >= 0]):
        idx = act == count
        if np.isfinite(nf[idx]).any():
            out[idx] = power_mean_db(nf[idx], skipna=True)
    return out


def _log_series(log: _Logger, per: _PerFrame, active_interferers: np.ndarray | None = None) -> None:
    idx = _indexes(per.frames, per.times, per.active)
    ref = DB_REFERENCES["noise_floor_db"]
    if per.noise_floor_db is not None:
        log.log(
            "series/db/noise_floor",
            rr.SeriesLines(colors=[[255, 120, 0]], names=f"noise floor per frame ({ref})", widths=2),
            static=True,
        )
        log.columns("series/db/noise_floor", idx, rr.Scalars.columns(scalars=per.noise_floor_db))
        if active_interferers is not None and (np.asarray(active_interferers) >= 0).any():
            log.log(
                "series/db/noise_floor_step",
                rr.SeriesLines(
                    colors=[[255, 200, 0]], names=f"noise floor, power mean over the step ({ref})", widths=3
                ),
                static=True,
            )
            log.columns(
                "series/db/noise_floor_step",
                idx,
                rr.Scalars.columns(scalars=step_floor_db(per.noise_floor_db, active_interferers)),
            )
    if per.snr_db is not None:
        for j, name in enumerate(per.targets):
            path = f"series/db/snr/{name}"
            log.log(
                path,
                rr.SeriesLines(names=f"SNR {name} ({DB_REFERENCES['reference_snr_db']})", widths=1.5),
                static=True,
            )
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
    # one row per frame (none where it has no detection), sent as columns: positions and
    # colours partitioned by the frame's count, one radius per row
    counts = (bounds[1] - bounds[0]).astype(np.int64)
    rows = (
        np.concatenate([order[a:b] for a, b in zip(bounds[0], bounds[1])])
        if per.frames.size
        else np.zeros(0, dtype=np.int64)
    )
    pos = _top_xy(det["range_m"][rows], det["azimuth_deg"][rows])
    colours = _snr_colors(det["snr_db"][rows], limits, cmap)
    log.columns(
        "top_view/detections",
        _indexes(per.frames, per.times, per.active, rounded=True),
        [
            *rr.Points2D.columns(positions=pos, colors=colours).partition(counts),
            *rr.Points2D.columns(radii=np.full(per.frames.size, 0.15, dtype=np.float32)),
        ],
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
    ref = summary.db_reference or DB_REFERENCES["range_doppler"]
    lines = [
        f"# radar {a.get('radar', '?')} — {a.get('source', '?')} ({a.get('format', '?')})",
        "",
        summary.describe() + ".",
        "",
    ]
    if summary.scales is not None:
        s = summary.scales
        lines += [
            "Maps in physical coordinates (each view's axes are drawn in it):",
            "- time–chirp |ADC| (ADC units, linear): x fast time (µs), y chirp time (ms);",
            f"- range–chirp ({RANGE_CHIRP_REFERENCE}): x range (m), y chirp time (ms);",
            f"- range–Doppler ({ref}): x range (m), y radial velocity (m/s, + receding, "
            "drawn downwards); CFAR detections at their (range, velocity);",
            "- range profile: the zero-Doppler cut and the power mean over Doppler of the "
            f"range–Doppler map, with the frame's noise floor ({ref}).",
            "",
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
    lines += [
        "",
        f"Series: noise floor per frame and its power mean over each activation step "
        f"({DB_REFERENCES['noise_floor_db']}); reference SNR ({DB_REFERENCES['reference_snr_db']}).",
        "",
        "Top view: x along the boresight (up), y to the left (left), m.",
    ]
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
    _log_series(log, per, np.asarray(ds["active_interferers"].values[sel]))
    _log_top_detections(log, per, snr_limits, options.snr_cmap)
    _log_interferers(log, session, per.frames, per.times, per.active)
    log.log("info", rr.TextDocument(_info_text(ds, summary), media_type=rr.MediaType.MARKDOWN), static=True)
    return summary


def _bounds(
    extent: tuple[tuple[float, float], tuple[float, float], str, str] | None, *, y_up: bool = False
) -> rrb.VisualBounds2D | None:
    """The view bounds around a placed map or plot, with room for its axis labels."""
    if extent is None:
        return None
    (x0, x1), (y0, y1) = extent[0], extent[1]
    if y_up:
        y0, y1 = -y1, -y0
    span = max(x1 - x0, y1 - y0)
    return rrb.VisualBounds2D(
        x_range=[x0 - 0.2 * span, x1 + 0.03 * span], y_range=[y0 - 0.03 * span, y1 + 0.1 * span]
    )


def _stage_view(origin: str, title: str, summary: ViewSummary, stage: str) -> rrb.Spatial2DView:
    ext = summary.extents.get(stage)
    if ext is not None:
        title = f"{title}: x {ext[2]}, y {ext[3]}"
    return rrb.Spatial2DView(name=title, origin=origin, visual_bounds=_bounds(ext))


def _profile_view(origin: str, title: str, summary: ViewSummary) -> rrb.Spatial2DView:
    ext = summary.extents.get("range_profile")
    return rrb.Spatial2DView(
        name=f"{title}: x range (m), y power ({summary.db_reference or DB_REFERENCES['range_doppler']})",
        origin=origin,
        visual_bounds=_bounds(ext, y_up=True),
    )


def default_blueprint(summary: ViewSummary) -> rrb.Blueprint:
    """The paper's comparison: the three stages and the range profile side by side for an
    interference-free and an interfered frame (tab "clean vs interfered"; tab "scrub frames"
    follows the time cursor), the per-frame series below, the top view beside. The 2-D views
    are framed on the maps' physical extents. Detection logs get the series and the top view
    only."""
    series = rrb.Horizontal(
        rrb.TimeSeriesView(
            name=f"noise floor ({DB_REFERENCES['noise_floor_db']}) and reference SNR (dB re the floor)",
            origin="/series/db",
        ),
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
                    _stage_view(
                        f"/compare/{kind}/{s}", f"{STAGE_TITLES[s]}, {kind} (frame {frame})", summary, s
                    )
                    for s in STAGES
                ],
                _profile_view(
                    f"/compare/{kind}/range_profile", f"range profile, {kind} (frame {frame})", summary
                ),
            )
        )
    scrub = rrb.Vertical(
        rrb.Horizontal(
            *[_stage_view(f"/frame/{s}", f"{STAGE_TITLES[s]}, current frame", summary, s) for s in STAGES],
            _profile_view("/frame/range_profile", "range profile, current frame", summary),
        ),
        rrb.TensorView(
            name=f"range–Doppler values ({summary.db_reference or DB_REFERENCES['range_doppler']})",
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
