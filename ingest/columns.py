"""Column arrays of a detection log -> the detection dataset: the ONE place where column maps,
units, derived quantities, row cleaning, time order and frame recovery are decided.

Every detection-log reader (:mod:`ingest.csvlog`, :mod:`ingest.h5table`, :mod:`ingest.mdf4`,
:mod:`ingest.rosbag`, :mod:`ingest.matlog`) only turns its file into a :class:`ColumnTable`
(one array per column of the file, one entry per detection row, plus the frames the container
itself delimits, if any) and hands it to :func:`detections_from_table`.

Options (the manifest's ``[recording]`` table without format/files/waveform_file)
    ``columns``      dataset name = name in the file (``range_m = "range"``). Dataset names are
                     ``detection_frame``, ``time_s`` and the detection variables of
                     :mod:`radarlab.datasets`. Unmapped names are looked for under their own name
                     (``range_m``) and, for the frame, ``frame``; a reader may add its own defaults
                     (the ROS reader maps ``x_m = "x"`` ...).
    ``units``        dataset name = unit string in the file (see :data:`UNITS`): lengths m, cm,
                     mm, km; angles deg or rad; velocities m/s or km/h; time s, ms, us, ns or
                     "datetime"; SNR/noise/power dB, "linear" (power ratio, 10 log10) or
                     "amplitude" (20 log10); RCS dBsm or m2. Default: the unit the file declares
                     (MDF4 signal units, HDF5 ``units`` attributes), else the dataset name's unit.
    ``frame_column`` / ``time_column``  names in the file of the frame number and detection time
                     (the same as ``columns.detection_frame`` / ``columns.time_s``).
    ``frame_gap_s``  start a new frame wherever the time stamp jumps by more than this.
    ``frames``       ``"timestamp"``: one frame per distinct time stamp (only when asked);
                     ``"unknown"``: state frames as unknown (below).
    ``all_frames``   with a frame column: also keep the frame numbers between the first and the
                     last that have no detections (their ``n_detections`` is 0).
    ``sort``         sort rows by (frame, time) instead of refusing time that goes backwards.
    ``absent``       dataset names the log does not have (filled with NaN, listed in the
                     ``absent_columns`` attribute) instead of an error.
    ``frame_rate_hz`` frame times ``frame / frame_rate_hz`` for logs without time stamps
                     (default: the waveform's frame rate, if a waveform is given).
    ``time_origin``  ``"file"`` (default: times as logged) or ``"first"`` (subtract the first
                     frame time; the subtracted value is kept in attribute ``time_origin_s``).
    ``radar``        the radar name (default "B").

Frames
    In order of precedence: the frames the container delimits (a ROS message, an MDF sample,
    a MATLAB struct element: numbered 0, 1, ... in file order, empty ones kept); a frame
    column; ``frame_gap_s`` (frames numbered 0, 1, ... from the first); ``frames =
    "timestamp"``. Where none applies the frames are **unknown** and nothing is invented: every
    detection gets ``detection_frame = -1`` (:data:`UNKNOWN_FRAME`), the dataset has the single
    frame -1 with ``frame_time_s`` NaN, attribute ``frame_recovery = "unknown"`` and an
    :class:`IngestWarning` says how to recover them. The attribute ``frame_recovery`` always
    says which rule gave the frames ("container", "column", "gap", "timestamp", "unknown").

Geometry
    x forward (boresight), y left, z up (ROS REP 103); ``azimuth_deg = atan2(y, x)`` (positive
    towards +y), ``elevation_deg = atan2(z, hypot(x, y))``, ``range_m = |(x, y, z)|``. Range and
    azimuth (and elevation with z) are derived from x/y(/z) when the log has no range/azimuth;
    x/y (and z with elevation) from range/azimuth(/elevation) when the log has no x/y (the
    azimuth's sine and cosine in single precision: < 0.02 mm at 100 m). The attribute
    ``derived_columns`` lists what was derived.

Cleaning and order
    Rows with NaN in any used column are dropped, counted in an :class:`IngestWarning` (rows that
    are entirely empty counted separately). Time (per detection, or per container frame) that goes
    backwards is an :class:`~radarlab.errors.InputError` naming the row, unless ``sort = true``;
    so are frame numbers that go backwards.

Over 500 lines because it is the one place where every detection log's columns, units, cleaning
and frames are decided.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.datasets import DETECTION_OPTIONAL, detection_dataset
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = [
    "COMMON_OPTIONS",
    "ColumnOptions",
    "ColumnTable",
    "IngestWarning",
    "UNITS",
    "UNKNOWN_FRAME",
    "concat_tables",
    "detections_from_table",
    "needed_columns",
    "open_log",
    "parse_options",
    "parse_unit",
    "plan_columns",
]

#: ``detection_frame`` of every detection (and the one frame) of a log whose frames are unknown.
UNKNOWN_FRAME = -1

#: Option keys every detection-log reader understands, with a one-line description.
COMMON_OPTIONS: dict[str, str] = {
    "columns": "table: dataset name = name in the file",
    "units": "table: dataset name = unit string in the file",
    "frame_column": "name in the file of the frame number",
    "time_column": "name in the file of the detection time",
    "frame_gap_s": "new frame where the time jumps by more than this (s)",
    "frames": "'timestamp' (one frame per distinct time) or 'unknown'",
    "all_frames": "keep frame numbers without detections between first and last",
    "sort": "sort rows by (frame, time) instead of refusing time that goes backwards",
    "absent": "list of dataset names the log does not have (filled with NaN)",
    "frame_rate_hz": "frame times from frame numbers for logs without time stamps",
    "time_origin": "'file' (times as logged) or 'first' (subtract the first frame time)",
    "radar": "radar name (default 'B')",
}


class IngestWarning(UserWarning):
    """Something in a log that was handled (rows dropped, frames unknown) but that the user
    should know about."""


# ---------------------------------------------------------------------------------------- units


@dataclass(frozen=True)
class Unit:
    """A unit string understood for one quantity: ``value_si = factor * value`` (scale) or
    ``value_db = factor * log10(value)`` (log)."""

    text: str
    kind: str  # "scale", "log" or "datetime"
    factor: float = 1.0

    def apply(self, values: np.ndarray, *, what: str, path: Path | None) -> np.ndarray:
        """Convert ``values`` (float64) to the dataset unit."""
        if self.kind == "scale":
            return values if self.factor == 1.0 else values * self.factor
        if self.kind == "log":
            if np.any(values < 0):
                bad = values[values < 0][0]
                raise InputError(
                    f"{what} is given as a linear {('power', 'amplitude')[self.factor == 20]} "
                    f"({self.text!r}) but holds negative values (e.g. {bad:g})",
                    path=path,
                    fix=f"set units.{what.split()[0]} to the file's real unit (e.g. 'dB')",
                )
            with np.errstate(divide="ignore"):
                return self.factor * np.log10(values)
        return values


_LENGTH = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "cm": 0.01,
    "mm": 1e-3,
    "km": 1e3,
}
_ANGLE = {
    "deg": 1.0,
    "degree": 1.0,
    "degrees": 1.0,
    "°": 1.0,
    "rad": 180.0 / math.pi,
    "radian": 180.0 / math.pi,
    "radians": 180.0 / math.pi,
}
_VELOCITY = {
    "m/s": 1.0,
    "mps": 1.0,
    "m s-1": 1.0,
    "m.s-1": 1.0,
    "km/h": 1 / 3.6,
    "kph": 1 / 3.6,
    "kmh": 1 / 3.6,
    "km h-1": 1 / 3.6,
}
_TIME = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
_RATIO_LOG = {
    "linear": 10.0,
    "power": 10.0,
    "linear_power": 10.0,
    "amplitude": 20.0,
    "linear_amplitude": 20.0,
}
_QUANTITY_KIND = {
    "range_m": "length",
    "x_m": "length",
    "y_m": "length",
    "z_m": "length",
    "azimuth_deg": "angle",
    "elevation_deg": "angle",
    "velocity_mps": "velocity",
    "snr_db": "ratio",
    "noise_db": "ratio",
    "power_db": "ratio",
    "rcs_dbsm": "area",
    "time_s": "time",
    "intensity": "count",
    "detection_frame": "count",
}

#: Unit strings understood for each kind of quantity (case-insensitive).
UNITS: dict[str, tuple[str, ...]] = {
    "length": tuple(_LENGTH),
    "angle": tuple(_ANGLE),
    "velocity": tuple(_VELOCITY),
    "time": (*_TIME, "datetime"),
    "ratio": ("dB", *_RATIO_LOG),
    "area": ("dBsm", "m2", "m^2"),
    "count": ("1", ""),
}

#: Every dataset name a column map may use.
DATASET_NAMES: tuple[str, ...] = tuple(
    dict.fromkeys(
        ["detection_frame", "time_s", "range_m", "azimuth_deg", "velocity_mps", "snr_db", *DETECTION_OPTIONAL]
    )
)


def parse_unit(name: str, text: str, *, path: Path | None = None, source: str = "units") -> Unit:
    """The :class:`Unit` of dataset quantity ``name`` given as ``text``; an unknown unit string
    is an :class:`InputError` naming it and listing the ones understood for that quantity."""
    kind = _QUANTITY_KIND[name]
    key = str(text).strip()
    low = key.lower()
    table: Mapping[str, float] = {
        "length": _LENGTH,
        "angle": _ANGLE,
        "velocity": _VELOCITY,
        "time": _TIME,
    }.get(kind, {})
    if low in table:
        return Unit(key, "scale", table[low])
    if kind == "time" and low in ("datetime", "iso8601", "iso"):
        return Unit(key, "datetime")
    if kind == "ratio":
        if low == "db":
            return Unit(key, "scale")
        if low in _RATIO_LOG:
            return Unit(key, "log", _RATIO_LOG[low])
    if kind == "area":
        if low == "dbsm":
            return Unit(key, "scale")
        if low in ("m2", "m^2", "m²"):
            return Unit(key, "log", 10.0)
    if kind == "count" and low in ("1", "", "-", "counts"):
        return Unit(key, "scale")
    raise InputError(
        f"unit {text!r} of {name} ({source}) is not understood; for a {kind} use one of: "
        f"{', '.join(repr(u) for u in UNITS[kind])}",
        path=path,
        fix=f"set units.{name} to one of those",
    )


# -------------------------------------------------------------------------------------- options


@dataclass(frozen=True)
class ColumnOptions:
    """The validated detection-log options (see the module docstring); ``reader`` holds the
    format's own options."""

    columns: dict[str, str] = field(default_factory=dict)
    units: dict[str, Unit] = field(default_factory=dict)
    frame_gap_s: float | None = None
    frames: str | None = None
    all_frames: bool = False
    sort: bool = False
    absent: tuple[str, ...] = ()
    frame_rate_hz: float | None = None
    time_origin: str = "file"
    radar: str = "B"
    reader: dict[str, Any] = field(default_factory=dict)


def _as_bool(key: str, value: Any, path: Path | None) -> bool:
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise InputError(f"option {key} must be true or false, got {value!r}", path=path)


def _as_positive(key: str, value: Any, path: Path | None) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = float("nan")
    if not out > 0 or not math.isfinite(out):
        raise InputError(f"option {key} must be a positive number, got {value!r}", path=path)
    return out


def parse_options(
    options: Mapping[str, Any] | None,
    reader_options: Mapping[str, str] | None = None,
    *,
    path: Path | None = None,
) -> ColumnOptions:
    """Validate ``options`` against :data:`COMMON_OPTIONS` plus the reader's own keys
    (``reader_options``: key -> description). Unknown keys, unknown dataset names, unknown unit
    strings and conflicting framing options are :class:`InputError` s."""
    opts = dict(options or {})
    reader_options = dict(reader_options or {})
    known = {**COMMON_OPTIONS, **reader_options}
    unknown = sorted(k for k in opts if k not in known)
    if unknown:
        raise InputError(
            f"unknown option(s) {', '.join(unknown)} for this detection log; known options: "
            f"{', '.join(sorted(known))}",
            path=path,
            fix="remove or rename them in [recording]",
        )
    columns_in = opts.get("columns") or {}
    units_in = opts.get("units") or {}
    for key, table in (("columns", columns_in), ("units", units_in)):
        if not isinstance(table, Mapping):
            raise InputError(f"option {key} must be a table (dataset name = ...), got {table!r}", path=path)
        bad = sorted(k for k in table if k not in DATASET_NAMES)
        if bad:
            raise InputError(
                f"{key} names unknown dataset name(s) {', '.join(bad)}; dataset names: "
                f"{', '.join(DATASET_NAMES)}",
                path=path,
            )
    columns = {str(k): str(v) for k, v in columns_in.items()}
    for key, role in (("frame_column", "detection_frame"), ("time_column", "time_s")):
        if key in opts:
            name = str(opts[key])
            if role in columns and columns[role] != name:
                raise InputError(
                    f"option {key} = {name!r} contradicts columns.{role} = {columns[role]!r}",
                    path=path,
                    fix="give only one of them",
                )
            columns[role] = name
    units = {str(k): parse_unit(str(k), v, path=path) for k, v in units_in.items()}
    frame_gap_s = _as_positive("frame_gap_s", opts["frame_gap_s"], path) if "frame_gap_s" in opts else None
    frames = opts.get("frames")
    if frames is not None and frames not in ("timestamp", "unknown"):
        raise InputError(f"option frames must be 'timestamp' or 'unknown', got {frames!r}", path=path)
    modes = [
        m
        for m, on in (
            ("frame_column", "detection_frame" in columns),
            ("frame_gap_s", frame_gap_s),
            ("frames", frames),
        )
        if on
    ]
    if len(modes) > 1:
        raise InputError(f"options {' and '.join(modes)} each delimit frames; give only one", path=path)
    absent = opts.get("absent", ())
    if isinstance(absent, str) or not isinstance(absent, Sequence):
        raise InputError(f"option absent must be a list of dataset names, got {absent!r}", path=path)
    bad = sorted(a for a in absent if a not in DATASET_NAMES or a in ("detection_frame", "time_s"))
    if bad:
        raise InputError(
            f"absent names {', '.join(map(str, bad))}, which are not detection variables; "
            f"use one of: {', '.join(DATASET_NAMES[2:])}",
            path=path,
        )
    time_origin = opts.get("time_origin", "file")
    if time_origin not in ("file", "first"):
        raise InputError(f"option time_origin must be 'file' or 'first', got {time_origin!r}", path=path)
    return ColumnOptions(
        columns=columns,
        units=units,
        frame_gap_s=frame_gap_s,
        frames=frames,
        all_frames=_as_bool("all_frames", opts.get("all_frames", False), path),
        sort=_as_bool("sort", opts.get("sort", False), path),
        absent=tuple(str(a) for a in absent),
        frame_rate_hz=(
            _as_positive("frame_rate_hz", opts["frame_rate_hz"], path) if "frame_rate_hz" in opts else None
        ),
        time_origin=str(time_origin),
        radar=str(opts.get("radar", "B")),
        reader={k: v for k, v in opts.items() if k in reader_options},
    )


# --------------------------------------------------------------------------------------- tables


@dataclass
class ColumnTable:
    """What a reader got out of its file(s).

    ``columns``: name in the file -> 1-D array with one entry per detection row (all the same
    length). ``units``: the unit each file column declares (if the format has units).
    ``row_frame`` / ``frame_time_s``: where the container delimits frames (one ROS message, one
    MDF sample, one struct element per frame), the 0-based container frame of each row and the
    time of each container frame (s; ``None`` if the container has no time). ``time_source``
    says where container frame times came from. ``attrs`` are added to the dataset. ``defaults``:
    the reader's own column map (dataset name -> name in the file), used where the options do
    not map a name."""

    columns: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    row_frame: np.ndarray | None = None
    frame_time_s: np.ndarray | None = None
    n_frames: int | None = None
    time_source: str | None = None
    attrs: dict[str, Any] = field(default_factory=dict)
    defaults: dict[str, str] = field(default_factory=dict)

    @property
    def n_rows(self) -> int:
        """Number of detection rows."""
        if self.row_frame is not None:
            return int(len(self.row_frame))
        return int(len(next(iter(self.columns.values())))) if self.columns else 0


def concat_tables(tables: Sequence[ColumnTable], *, paths: Sequence[Path] = ()) -> ColumnTable:
    """Several files of one log (in stream order) as one table: rows appended, container frames
    renumbered to follow on. The files must have the same columns."""
    if len(tables) == 1:
        return tables[0]
    names = list(tables[0].columns)
    for i, t in enumerate(tables[1:], 1):
        if list(t.columns) != names:
            where = paths[i] if i < len(paths) else None
            raise InputError(
                f"has columns {sorted(t.columns)} but the first file has {sorted(names)}",
                path=where,
                fix="list only files of the same log in [recording] files",
            )
    containered = [t.row_frame is not None for t in tables]
    if any(containered) and not all(containered):
        raise InputError(
            "files of one log mix container frames and plain rows", path=paths[0] if paths else None
        )
    out = ColumnTable(
        {n: np.concatenate([t.columns[n] for t in tables]) for n in names},
        units=dict(tables[0].units),
        time_source=tables[0].time_source,
        attrs=dict(tables[0].attrs),
        defaults=dict(tables[0].defaults),
    )
    if all(containered):
        offsets = np.cumsum([0] + [int(t.n_frames or 0) for t in tables[:-1]])
        out.row_frame = np.concatenate([t.row_frame + o for t, o in zip(tables, offsets)])  # type: ignore[operator]
        out.n_frames = int(sum(int(t.n_frames or 0) for t in tables))
        if all(t.frame_time_s is not None for t in tables):
            out.frame_time_s = np.concatenate([t.frame_time_s for t in tables])  # type: ignore[misc]
    return out


# ------------------------------------------------------------------------------------- planning

_DEFAULT_NAMES: dict[str, tuple[str, ...]] = {"detection_frame": ("detection_frame", "frame")}


def plan_columns(
    available: Iterable[str],
    opts: ColumnOptions,
    *,
    defaults: Mapping[str, str] | None = None,
    container: bool,
    path: Path | None,
) -> dict[str, str]:
    """Dataset name -> name in the file for every column that will be used (``container``: the
    reader delimits frames itself, so no frame column is looked for). Raises the missing-columns
    error naming every missing column and listing the columns that exist."""
    avail = list(available)
    have = set(avail)
    explicit = dict(opts.columns)
    defaults = dict(defaults or {})
    plan: dict[str, str] = {}
    missing: list[str] = []
    for name in DATASET_NAMES:
        if name in opts.absent:
            continue
        if name == "detection_frame" and name not in explicit and (opts.frame_gap_s or opts.frames):
            continue  # frames come from the time stamps (or are unknown) as asked
        if name in explicit:
            if explicit[name] in have:
                plan[name] = explicit[name]
            else:
                missing.append(f"{name} (mapped to {explicit[name]!r})")
            continue
        candidates = ([defaults[name]] if name in defaults else []) + list(_DEFAULT_NAMES.get(name, (name,)))
        found = next((c for c in candidates if c in have), None)
        if found is not None:
            plan[name] = found
    if container and "detection_frame" not in explicit:
        plan.pop("detection_frame", None)  # the container's own frames win over a stray column
    xy = "x_m" in plan and "y_m" in plan
    for name in ("range_m", "azimuth_deg"):
        if (
            name not in plan
            and name not in opts.absent
            and not xy
            and not any(m.startswith(name) for m in missing)
        ):
            missing.append(f"{name} (looked for {_looked_for(name, defaults)}; or give x_m and y_m)")
    for name in ("velocity_mps", "snr_db"):
        if name not in plan and name not in opts.absent and not any(m.startswith(name) for m in missing):
            missing.append(f"{name} (looked for {_looked_for(name, defaults)})")
    if missing:
        shown = ", ".join(repr(a) for a in avail[:60]) + (
            f" ... ({len(avail)} in all)" if len(avail) > 60 else ""
        )
        raise InputError(
            f"missing column(s): {'; '.join(missing)}. The file has: {shown or 'no columns'}",
            path=path,
            fix="map them in [recording.columns] (dataset name = name in the file), "
            "or list them in [recording] absent = [...] if the log lacks them",
        )
    return plan


def _looked_for(name: str, defaults: Mapping[str, str]) -> str:
    names = ([defaults[name]] if name in defaults else []) + list(_DEFAULT_NAMES.get(name, (name,)))
    return " or ".join(repr(n) for n in dict.fromkeys(names))


def needed_columns(
    available: Iterable[str],
    options: ColumnOptions,
    *,
    defaults: Mapping[str, str] | None = None,
    container: bool = False,
    path: Path | None = None,
) -> list[str]:
    """The names in the file a reader has to read (for readers that can read columns
    selectively); raises the same missing-columns error as :func:`detections_from_table`."""
    plan = plan_columns(available, options, defaults=defaults, container=container, path=path)
    return list(dict.fromkeys(plan.values()))


# ------------------------------------------------------------------------------------ numerics


def _numeric(name: str, file_name: str, values: Any, path: Path | None) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim != 1:
        arr = arr.reshape(-1)
    if arr.dtype.kind in "fiub":
        return arr.astype(np.float64, copy=False)
    if arr.dtype.kind == "M":
        raise InputError(
            f"column {file_name!r} ({name}) holds date-times",
            path=path,
            fix=f"set units.{name} = 'datetime'" if name == "time_s" else "map a numeric column",
        )
    import pandas as pd  # strings or objects: find the first value that is not a number

    num = pd.to_numeric(pd.Series(arr), errors="coerce").to_numpy(dtype=np.float64)
    text = pd.Series(arr).astype("string").str.strip()
    bad = (
        np.isnan(num)
        & text.notna().to_numpy()
        & (text.fillna("").to_numpy() != "")
        & ~text.fillna("").str.lower().isin(["nan", "na", "n/a", "null", "none"]).to_numpy()
    )
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(
            f"column {file_name!r} ({name}) is not numeric: row {i} holds {arr[i]!r}",
            path=path,
            fix="map a numeric column, or fix the log",
        )
    return num


def _datetime_seconds(file_name: str, values: Any, path: Path | None) -> np.ndarray:
    import pandas as pd

    try:
        t = pd.to_datetime(pd.Series(np.asarray(values).reshape(-1)), utc=True, errors="raise")
    except (ValueError, TypeError) as err:
        raise InputError(f"column {file_name!r} (time_s) is not a date-time: {err}", path=path) from None
    ns = t.dt.as_unit("ns").to_numpy(dtype="datetime64[ns]").astype(np.int64).astype(np.float64)
    ns[t.isna().to_numpy()] = np.nan
    return ns * 1e-9


def _first_backwards(values: np.ndarray) -> int | None:
    """Index i of the first value smaller than the one before it (NaN ignored), else None."""
    if values.shape[0] < 2:
        return None
    with np.errstate(invalid="ignore"):
        back = np.diff(values) < 0
    if not back.any():
        return None
    return int(np.argmax(back)) + 1


# ------------------------------------------------------------------------------------- building


def detections_from_table(
    table: ColumnTable,
    options: ColumnOptions,
    *,
    paths: Sequence[Path],
    format: str,
    waveform: Waveform | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    """The detection dataset of ``table`` following ``options`` (see the module docstring for
    every rule). Returns the output of :func:`radarlab.datasets.detection_dataset`."""
    path = Path(paths[0]) if paths else None
    container = table.row_frame is not None
    n = table.n_rows
    for name, arr in table.columns.items():
        if np.shape(arr)[0] != n:
            raise InputError(f"column {name!r} has {np.shape(arr)[0]} rows, the others {n}", path=path)
    plan = plan_columns(table.columns, options, defaults=table.defaults, container=container, path=path)
    out_attrs: dict[str, Any] = dict(table.attrs)
    # ---- values in dataset units
    values: dict[str, np.ndarray] = {}
    for name, file_name in plan.items():
        unit_text = table.units.get(file_name)
        if name in options.units:
            unit = options.units[name]
        elif unit_text not in (None, ""):
            unit = parse_unit(
                name, str(unit_text), path=path, source=f"declared by the file for {file_name!r}"
            )
        else:
            unit = None
        raw = table.columns[file_name]
        if name == "time_s" and (
            np.asarray(raw).dtype.kind == "M" or (unit is not None and unit.kind == "datetime")
        ):
            values[name] = _datetime_seconds(file_name, raw, path)
            out_attrs["time_reference"] = "seconds since 1970-01-01 UTC"
            continue
        if name == "detection_frame" and np.asarray(raw).dtype.kind in "iu":
            values[name] = np.asarray(raw).reshape(-1).astype(np.int64, copy=False)  # whole, never NaN
            continue
        arr = _numeric(name, file_name, raw, path)
        values[name] = unit.apply(arr, what=f"{name} (column {file_name!r})", path=path) if unit else arr
    out_attrs["column_map"] = [f"{k}={v}" for k, v in plan.items()]
    # ---- frames first (on every row whose frame-defining column is there), then drop NaN rows.
    # ``rows`` (file row numbers in output order) stays None while it is simply every row.
    row_frame = None if table.row_frame is None else np.asarray(table.row_frame, dtype=np.int64)
    # a column whose sum is finite holds no NaN or inf (one pass, no mask): only the others get a
    # mask; +-inf is treated like NaN (dropped and counted)
    with np.errstate(invalid="ignore", over="ignore"):
        isnan = {
            k: ~np.isfinite(v)
            for k, v in values.items()
            if v.dtype.kind == "f" and not np.isfinite(np.add.reduce(v))
        }
    n_inf = {k: int(np.isinf(values[k]).sum()) for k in isnan}
    bad = np.zeros(n, bool)
    for mask in isnan.values():
        bad |= mask
    impossible = _impossible_rows(values, path)
    if impossible is not None:
        bad |= impossible
        out_attrs["impossible_rows_count"] = int(impossible.sum())
    any_bad = bool(bad.any())
    if row_frame is not None:
        key = None
    elif "detection_frame" in values:
        key = "detection_frame"
    elif (options.frame_gap_s or options.frames == "timestamp") and "time_s" in values:
        key = "time_s"
    else:
        key = None
    rows = np.flatnonzero(~isnan[key]) if key in isnan and isnan[key].any() else None

    def take(arr: np.ndarray | None) -> np.ndarray | None:
        return arr if arr is None or rows is None else arr[rows]

    frames, frame_time, det_frame, order = _frames(
        take(values.get("detection_frame")),
        take(values.get("time_s")),
        take(row_frame),
        rows,
        n if rows is None else int(rows.shape[0]),
        table,
        options,
        out_attrs,
        path,
    )
    if order is not None:
        rows = order if rows is None else rows[order]
    if any_bad:
        keep = ~(bad if rows is None else bad[rows])
        rows = np.flatnonzero(keep) if rows is None else rows[keep]
        det_frame = det_frame[keep]
        n_float = sum(v.dtype.kind == "f" for v in values.values())
        n_empty = int(np.logical_and.reduce(list(isnan.values())).sum()) if len(isnan) == n_float else 0
        per_col = ", ".join(
            f"{k} {int(m.sum())}" + (f" ({n_inf[k]} inf)" if n_inf.get(k) else "")
            for k, m in isnan.items()
            if m.any()
        )
        n_nonfinite = int(np.logical_or.reduce(list(isnan.values())).sum()) if isnan else 0
        nonfinite = f"with NaN or empty values ({n_empty} entirely empty; NaN per column: {per_col})"
        if impossible is None or not impossible.any():
            text = f"dropped {int(bad.sum())} of {n} rows {nonfinite}"
        else:
            first = int(np.argmax(impossible))
            text = f"dropped {int(bad.sum())} of {n} rows: " + (
                f"{n_nonfinite} {nonfinite}; " if n_nonfinite else ""
            )
            text += (
                f"{int(impossible.sum())} with impossible values (negative range, |azimuth| > 180 deg "
                f"or |elevation| > 90 deg; first at row {first}: {_describe_impossible(values, first)})"
            )
        warnings.warn(f"{path}: {text}", IngestWarning, stacklevel=3)
        out_attrs["dropped_rows_count"] = int(bad.sum())
    values = {k: (v if rows is None else v[rows]) for k, v in values.items() if k != "detection_frame"}
    n_kept = int(det_frame.shape[0])
    # ---- derived geometry
    derived = _derive_geometry(values)
    if derived:
        out_attrs["derived_columns"] = derived
    for name in options.absent:
        values[name] = np.full(n_kept, np.nan)
    if options.absent:
        out_attrs["absent_columns"] = list(options.absent)
    time_s = values.pop("time_s", None)
    rate = options.frame_rate_hz or (waveform.frame_rate_hz if waveform is not None else None)
    if frame_time is None and time_s is None:
        if rate is not None and frames.shape[0] and frames[0] != UNKNOWN_FRAME:
            frame_time = frames / rate
            out_attrs["time_source"] = f"frame number / {rate:g} Hz"
        else:
            frame_time = np.full(frames.shape[0], np.nan)
            out_attrs["time_source"] = "unknown (the log has no time stamps)"
    elif "time_s" in plan:
        out_attrs["time_source"] = f"column {plan['time_s']!r}"
    elif table.time_source:
        out_attrs["time_source"] = table.time_source
    if options.time_origin == "first":
        ref = frame_time if frame_time is not None else time_s
        origin = float(np.nanmin(ref)) if ref is not None and np.isfinite(ref).any() else 0.0
        frame_time = None if frame_time is None else frame_time - origin
        time_s = None if time_s is None else time_s - origin
        out_attrs["time_origin_s"] = origin
    optional = {k: v for k, v in values.items() if k in DETECTION_OPTIONAL}
    if waveform is not None:
        out_attrs.update(waveform.to_attrs())
    if attrs:
        out_attrs.update(attrs)
    return detection_dataset(
        det_frame,
        time_s=time_s,
        range_m=values["range_m"],
        azimuth_deg=values["azimuth_deg"],
        velocity_mps=values["velocity_mps"],
        snr_db=values["snr_db"],
        frame=frames,
        frame_time_s=frame_time,
        radar=options.radar,
        source="recording",
        format=format,
        source_files=[str(p) for p in paths],
        attrs=out_attrs,
        **optional,
    )


#: the physical bounds of a detection: range >= 0 m, |azimuth| <= 180 deg, |elevation| <= 90 deg
_BOUNDS = {"range_m": (0.0, np.inf), "azimuth_deg": (-180.0, 180.0), "elevation_deg": (-90.0, 90.0)}


def _impossible_rows(values: Mapping[str, np.ndarray], path: Path | None) -> np.ndarray | None:
    """Rows whose range, azimuth or elevation lies outside :data:`_BOUNDS` (NaN rows are not
    counted here); ``None`` where every row is possible."""
    out = None
    for name, (lo, hi) in _BOUNDS.items():
        v = values.get(name)
        if v is None or v.dtype.kind != "f" or not v.shape[0]:
            continue
        # two NaN-skipping reductions (no temporaries) decide whether a mask is needed at all
        if lo <= np.fmin.reduce(v) and np.fmax.reduce(v) <= hi:
            continue
        with np.errstate(invalid="ignore"):
            mask = (v < lo) | (v > hi)
        if mask.any():
            out = mask if out is None else out | mask
    return out


def _describe_impossible(values: Mapping[str, np.ndarray], row: int) -> str:
    """The out-of-bounds values of one row, e.g. ``range_m = -50``."""
    parts = []
    for name, (lo, hi) in _BOUNDS.items():
        v = values.get(name)
        if v is not None and v.dtype.kind == "f" and not (lo <= v[row] <= hi) and np.isfinite(v[row]):
            parts.append(f"{name} = {v[row]:g}")
    return ", ".join(parts)


#: ``all_frames`` may add at most this many empty frames per frame with detections (plus
#: :data:`MAX_EMPTY_FRAMES_BASE`): a frame number beyond that is corrupted, not a gap
MAX_EMPTY_FRAMES_PER_FRAME = 100
MAX_EMPTY_FRAMES_BASE = 1_000_000


def _derive_geometry(values: dict[str, np.ndarray]) -> list[str]:
    """Fill range/azimuth/elevation from x/y/z or the reverse, in place; returns what was derived."""
    derived: list[str] = []
    have = set(values)
    if {"x_m", "y_m"} <= have:
        x, y = values["x_m"], values["y_m"]
        z = values.get("z_m")
        if "range_m" not in have:
            values["range_m"] = np.sqrt(x * x + y * y + (z * z if z is not None else 0.0))
            derived.append("range_m")
        if "azimuth_deg" not in have:
            values["azimuth_deg"] = np.degrees(np.arctan2(y, x))
            derived.append("azimuth_deg")
        if z is not None and "elevation_deg" not in have:
            values["elevation_deg"] = np.degrees(np.arctan2(z, np.hypot(x, y)))
            derived.append("elevation_deg")
    elif {"range_m", "azimuth_deg"} <= have:
        # single-precision trigonometry (2-3x faster over a million rows): relative error below
        # 2e-7, i.e. below 0.02 mm at 100 m, far under any radar's range resolution
        r = values["range_m"]
        az = np.radians(values["azimuth_deg"]).astype(np.float32)
        el = np.radians(values["elevation_deg"]) if "elevation_deg" in have else None
        ground = r * np.cos(el) if el is not None else r
        x = np.cos(az).astype(np.float64)
        x *= ground
        y = np.sin(az).astype(np.float64)
        y *= ground
        values["x_m"], values["y_m"] = x, y
        derived += ["x_m", "y_m"]
        if el is not None and "z_m" not in have:
            values["z_m"] = r * np.sin(el)
            derived.append("z_m")
    return derived


def _run_starts(det: np.ndarray) -> np.ndarray:
    """Indices where a run of equal values starts in the non-decreasing ``det``."""
    if not det.shape[0]:
        return np.zeros(0, np.int64)
    return np.flatnonzero(np.concatenate(([True], det[1:] != det[:-1])))


def _frame_times(det: np.ndarray, t: np.ndarray | None, frames: np.ndarray) -> np.ndarray | None:
    """Earliest finite detection time of each frame (NaN where none), or None without times;
    ``det`` (the frame of each row) is non-decreasing."""
    if t is None:
        return None
    ft = np.full(frames.shape[0], np.nan)
    if det.shape[0]:
        starts = _run_starts(det)
        ft[np.searchsorted(frames, det[starts])] = np.fmin.reduceat(t, starts)
    return ft


def _frames(
    fr: np.ndarray | None,
    t: np.ndarray | None,
    row_frame: np.ndarray | None,
    rows: np.ndarray | None,
    n: int,
    table: ColumnTable,
    options: ColumnOptions,
    out_attrs: dict[str, Any],
    path: Path | None,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray | None]:
    """Frames of ``n`` rows (file row numbers ``rows``, None for 0 .. n-1) whose frame column
    ``fr``, time ``t`` and container frame ``row_frame`` are given: (frames, frame_time_s or
    None, detection_frame per row in the returned order, the order as a permutation of the rows
    or None)."""
    order: np.ndarray | None = None
    if options.all_frames and fr is None:
        raise InputError(
            "all_frames applies only to logs with a frame column",
            path=path,
            fix="give frame_column, or remove all_frames",
        )

    def check_order(arr: np.ndarray, what: str, row_numbers: np.ndarray | None, unit: str = "row") -> None:
        i = _first_backwards(arr)
        if i is not None:
            row = i if row_numbers is None else int(row_numbers[i])
            raise InputError(
                f"{what} goes backwards at {unit} {row} ({arr[i]:.9g} after {arr[i - 1]:.9g})",
                path=path,
                fix="set sort = true in [recording] to sort the rows",
            )

    if row_frame is not None:  # frames delimited by the container
        if "detection_frame" in options.columns or options.frame_gap_s or options.frames:
            raise InputError(
                "this log delimits its frames itself (one message, sample or element per "
                "frame); frame_column, frame_gap_s and frames do not apply",
                path=path,
            )
        n_frames = int(table.n_frames if table.n_frames is not None else (row_frame.max() + 1 if n else 0))
        frames = np.arange(n_frames)
        ft = None if table.frame_time_s is None else np.asarray(table.frame_time_s, dtype=np.float64)
        if ft is not None:
            if options.sort:
                perm = np.argsort(ft, kind="stable")
                rank = np.empty_like(perm)
                rank[perm] = np.arange(perm.shape[0])
                row_frame = rank[row_frame]
                ft = ft[perm]
            else:
                check_order(ft, "frame time", None, unit="frame (message / sample / element)")
        if options.sort:
            order = np.lexsort((t, row_frame)) if t is not None else np.argsort(row_frame, kind="stable")
            row_frame = row_frame[order]
        elif t is not None:
            check_order(t, "time", rows)
        if ft is None:
            ft = _frame_times(row_frame, t[order] if (t is not None and order is not None) else t, frames)
        out_attrs["frame_recovery"] = "container"
        return frames, ft, row_frame, order

    if fr is not None:  # a frame column
        fractional = np.mod(fr, 1.0) != 0 if fr.dtype.kind == "f" else np.zeros(1, bool)
        if fractional.any():
            i = int(np.argmax(fractional))
            raise InputError(
                f"frame column holds a non-integer frame number {fr[i]:g} at row "
                f"{i if rows is None else int(rows[i])}",
                path=path,
                fix="map the frame counter in columns.detection_frame / frame_column",
            )
        if options.sort:
            order = np.lexsort((t, fr)) if t is not None else np.argsort(fr, kind="stable")
            fr, t = fr[order], (t[order] if t is not None else None)
        else:
            check_order(fr, "frame number", rows)
            if t is not None:
                check_order(t, "time", rows)
        if fr.dtype.kind == "f" and fr.size and np.abs(fr).max() > 2.0**53:
            i = int(np.argmax(np.abs(fr) > 2.0**53))
            raise InputError(
                f"frame number {fr[i]:.6g} at row {i if rows is None else int(rows[i])} is beyond "
                "2**53 (not an exact integer): the frame column is corrupted",
                path=path,
            )
        det = fr.astype(np.int64, copy=False)
        uniq = det[_run_starts(det)]
        if options.all_frames and n:
            span = int(uniq[-1]) - int(uniq[0]) + 1
            limit = MAX_EMPTY_FRAMES_BASE + MAX_EMPTY_FRAMES_PER_FRAME * len(uniq)
            if span > limit:
                gaps = np.diff(uniq)
                k = int(np.argmax(gaps)) if len(gaps) else 0
                raise InputError(
                    f"all_frames would make {span} frames (numbers {int(uniq[0])}..{int(uniq[-1])}) "
                    f"for {len(uniq)} frames with detections; the largest jump is {int(uniq[k])} -> "
                    f"{int(uniq[k + 1]) if len(gaps) else int(uniq[k])}: a frame number is corrupted "
                    f"(at most {limit} frames are made)",
                    path=path,
                    fix="correct the frame number, or remove all_frames",
                )
        frames = np.arange(uniq[0], uniq[-1] + 1) if options.all_frames and n else uniq
        out_attrs["frame_recovery"] = "column"
        return frames, _frame_times(det, t, frames), det, order

    if options.frame_gap_s or options.frames == "timestamp":
        what = "frame_gap_s" if options.frame_gap_s else "frames = 'timestamp'"
        if t is None:
            raise InputError(
                f"{what} needs a time column, and the log has none",
                path=path,
                fix="map it in columns.time_s / time_column",
            )
        if options.sort:
            order = np.argsort(t, kind="stable")
            t = t[order]
        else:
            check_order(t, "time", rows)
        if options.frame_gap_s:
            det = np.zeros(n, np.int64)
            det[1:] = np.cumsum(np.diff(t) > options.frame_gap_s)
            out_attrs["frame_recovery"] = "gap"
            out_attrs["frame_gap_s"] = float(options.frame_gap_s)
        else:
            det = np.unique(t, return_inverse=True)[1].astype(np.int64)
            out_attrs["frame_recovery"] = "timestamp"
        frames = np.arange(det[-1] + 1 if n else 0)
        return frames, _frame_times(det, t, frames), det, order

    # frames unknown: state it, never invent them
    if t is not None:
        if options.sort:
            order = np.argsort(t, kind="stable")
        else:
            check_order(t, "time", rows)
    if options.frames != "unknown":
        warnings.warn(
            f"{path}: the log has no frame index, so its frames are unknown (detection_frame = -1); "
            "give frame_column, frame_gap_s or frames = 'timestamp' in [recording] to recover them",
            IngestWarning,
            stacklevel=4,
        )
    out_attrs["frame_recovery"] = "unknown"
    return np.array([UNKNOWN_FRAME]), np.array([np.nan]), np.full(n, UNKNOWN_FRAME, dtype=np.int64), order


def table_from_mapping(columns: Mapping[str, Any]) -> ColumnTable:
    """A :class:`ColumnTable` of plain columns (no container frames) from a mapping of arrays."""
    return ColumnTable({str(k): np.asarray(v).reshape(-1) for k, v in columns.items()})


def check_reader_paths(paths: Sequence[Path | str], *, folders: bool = False) -> list[Path]:
    """The recording's files as Paths; an empty list or a missing file (or folder, where
    ``folders``) is an InputError."""
    out = [Path(p) for p in paths]
    if not out:
        raise InputError("no files given for the detection log", fix="list them in [recording] files")
    for p in out:
        if not (p.is_file() or (folders and p.is_dir())):
            raise InputError("no such file" + (" or folder" if folders else ""), path=p)
    return out


def open_log(
    paths: Sequence[Path | str],
    options: Mapping[str, Any] | None,
    *,
    reader_options: Mapping[str, str],
    read_one: Callable[[Path, ColumnOptions], ColumnTable],
    format: str,
    waveform: Waveform | None = None,
    folders: bool = False,
) -> xr.Dataset:
    """What every detection-log opener does: check the paths, validate the options (common
    plus ``reader_options``), read each file with ``read_one``, append them in order and build
    the detection dataset."""
    files = check_reader_paths(paths, folders=folders)
    opts = parse_options(options, reader_options, path=files[0])
    tables = [read_one(p, opts) for p in files]
    return detections_from_table(
        concat_tables(tables, paths=files), opts, paths=files, format=format, waveform=waveform
    )
