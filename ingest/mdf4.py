"""ASAM MDF4 detection logs (asammdf) with a signal-name map; :mod:`ingest.columns` does the
column map, units and frames (the column map names MDF signals).

Three layouts (reader option ``layout``; default: "array" if the file has array signals,
else "slots" if it has slot signals, else "flat"):

``array``  one sample per frame, each quantity an array signal holding N detection slots
           (asammdf exposes its elements as ``range[0]``, ``range[1]`` ...).
``slots``  one sample per frame, one scalar signal per detection slot and quantity, named by
           ``slot_format`` (default ``"{name}_{slot}"``: ``range_0 ... range_63``).
``flat``   one sample per detection; frames from a frame signal or time gaps as for a CSV log.

In the array and slot layouts every sample is a frame (numbered 0, 1, ... with the master
channel's time, in s from the measurement start) and its used slots are the first ``count``
ones, ``count`` being the signal named by ``count_signal`` (default: a signal called
``n_detections``, ``count`` or ``num_detections`` if there is one); without a count signal a
slot is used where its range (or x) is finite. Signal units (``Signal.unit``) are the units the
file declares.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.columns import (
    ColumnOptions,
    ColumnTable,
    needed_columns,
    open_log,
    plan_columns,
)
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["MDF4_OPTIONS", "open_mdf4"]

MDF4_OPTIONS: dict[str, str] = {
    "layout": "'array', 'slots' or 'flat' (default: from the signals in the file)",
    "count_signal": "signal holding the number of used detection slots per frame",
    "slot_format": "name of slot signals, default '{name}_{slot}'",
}
_COUNT_NAMES = ("n_detections", "count", "num_detections")
_MASTER = "time"  # the name under which the master channel's time stamps are offered


def _slot_regex(fmt: str, path: Path) -> re.Pattern[str]:
    if "{name}" not in fmt or "{slot}" not in fmt:
        raise InputError(f"slot_format {fmt!r} must contain {{name}} and {{slot}}", path=path)
    pattern = (
        re.escape(fmt)
        .replace(re.escape("{name}"), "(?P<name>.+?)")
        .replace(re.escape("{slot}"), r"(?P<slot>\d+)")
    )
    return re.compile(f"^{pattern}$")


def _matrix(samples: np.ndarray, name: str) -> np.ndarray:
    """(n_samples, n_slots) values of an array signal."""
    if samples.dtype.names:
        field = name if name in samples.dtype.names else samples.dtype.names[0]
        samples = samples[field]
    return np.asarray(samples).reshape(samples.shape[0], -1)


def _select(mdf: Any, names: list[str], path: Path) -> list[Any]:
    """``mdf.select(names)``, with asammdf's complaints (a name in several channel groups, ...)
    as one InputError line."""
    from asammdf.blocks.utils import MdfException

    try:
        return list(mdf.select(names))
    except MdfException as err:
        raise InputError(
            f"cannot read signals {', '.join(names[:8])}{' ...' if len(names) > 8 else ''}: {err}",
            path=path,
            fix="map signal names that occur once in the file",
        ) from None


def _same_length(sigs: list[Any], names: list[str], path: Path) -> None:
    lengths = {n: len(s.timestamps) for n, s in zip(names, sigs)}
    if len(set(lengths.values())) > 1:
        shown = ", ".join(f"{k} {v}" for k, v in list(lengths.items())[:8])
        raise InputError(
            f"signals differ in their number of samples ({shown}); a frame layout needs them "
            "in one time base",
            path=path,
            fix="log the detection signals in one channel group",
        )


def _read_one(path: Path, opts: ColumnOptions) -> ColumnTable:
    try:
        return _read_one_unguarded(path, opts)
    except InputError:
        raise
    except Exception as err:  # asammdf raises many kinds on damaged data blocks (zlib, struct, ...)
        raise InputError(f"the MDF file is damaged ({type(err).__name__}: {err})", path=path) from None


def _read_one_unguarded(path: Path, opts: ColumnOptions) -> ColumnTable:
    from asammdf import MDF

    try:
        mdf = MDF(path)
    except Exception as err:  # asammdf raises many kinds on a file that is not MDF
        raise InputError(f"not a readable MDF file ({type(err).__name__}: {err})", path=path) from None
    try:
        names = [n for n in mdf.channels_db if n != _MASTER]
        have = set(names)
        arrays = [n for n in names if f"{n}[0]" in have]
        regex = _slot_regex(str(opts.reader.get("slot_format", "{name}_{slot}")), path)
        slots: dict[str, dict[int, str]] = {}
        for n in names:
            m = regex.match(n)
            if m:
                slots.setdefault(m["name"], {})[int(m["slot"])] = n
        layout = opts.reader.get("layout") or ("array" if arrays else "slots" if slots else "flat")
        if layout not in ("array", "slots", "flat"):
            raise InputError(f"option layout must be 'array', 'slots' or 'flat', got {layout!r}", path=path)
        start = str(mdf.header.start_time)
        attrs = {"mdf_layout": layout, "mdf_start_time": start}
        if layout == "flat":
            use = needed_columns([*names, _MASTER], opts, defaults={"time_s": _MASTER}, path=path)
            sel = [u for u in use if u != _MASTER]
            sigs = _select(mdf, sel, path) if sel else []
            _same_length(sigs, sel, path)
            columns = {n: np.asarray(s.samples) for n, s in zip(sel, sigs)}
            if _MASTER in use:
                columns[_MASTER] = np.asarray(sigs[0].timestamps, dtype=np.float64)
            units = {n: str(s.unit) for n, s in zip(sel, sigs)}
            return ColumnTable(
                columns,
                units=units,
                time_source=f"MDF master channel (s from {start})",
                attrs=attrs,
                defaults={"time_s": _MASTER},
            )
        count_name = opts.reader.get("count_signal") or next((c for c in _COUNT_NAMES if c in have), None)
        if count_name is not None and count_name not in have:
            raise InputError(
                f"count_signal {count_name!r} is not in the file; it has: {', '.join(names[:60])}", path=path
            )
        bases = arrays if layout == "array" else list(slots)
        plan = plan_columns(bases, opts, container=True, path=path)
        use = list(dict.fromkeys(plan.values()))
        if layout == "array":
            sel = list(use)
            sigs = _select(mdf, sel + ([count_name] if count_name else []), path)
            _same_length(sigs, sel + ([count_name] if count_name else []), path)
            mats = {n: _matrix(s.samples, n) for n, s in zip(sel, sigs)}
            units = {n: str(s.unit) for n, s in zip(sel, sigs)}
        else:
            sel = [slots[b][k] for b in use for k in sorted(slots[b])]
            sigs = _select(mdf, sel + ([count_name] if count_name else []), path)
            _same_length(sigs, sel + ([count_name] if count_name else []), path)
            by_name = dict(zip(sel, sigs))
            # (n_slots, n_frames) stacked row by row (contiguous copies), used through its
            # transpose: column_stack writes each slot with a stride of n_slots elements, 5x slower
            cols = {b: [np.asarray(by_name[slots[b][k]].samples) for k in sorted(slots[b])] for b in use}
            mats = {
                b: np.stack(c).T if all(a.ndim == 1 for a in c) else np.column_stack(c)
                for b, c in cols.items()
            }
            units = {b: str(by_name[slots[b][min(slots[b])]].unit) for b in use}
        widths = {n: m.shape[1] for n, m in mats.items()}
        if len(set(widths.values())) > 1:
            raise InputError(f"signals have different numbers of detection slots: {widths}", path=path)
        times = np.asarray(sigs[0].timestamps, dtype=np.float64)
        n_frames, n_slots = next(iter(mats.values())).shape
        if count_name is not None:
            count = np.asarray(sigs[-1].samples, dtype=np.int64).reshape(-1)
            if np.any((count < 0) | (count > n_slots)):
                bad = int(np.argmax((count < 0) | (count > n_slots)))
                raise InputError(
                    f"count signal {count_name!r} says {count[bad]} detections in frame {bad}, "
                    f"but there are {n_slots} slots",
                    path=path,
                )
            valid = np.arange(n_slots)[None, :] < count[:, None]
            attrs["mdf_count_signal"] = count_name
        else:
            key = plan.get("range_m") or plan["x_m"]
            valid = np.isfinite(mats[key].astype(np.float64, copy=False))
            count = valid.sum(axis=1)
        row_frame = np.repeat(np.arange(n_frames), count)
        columns = {n: m[valid] for n, m in mats.items()}
        return ColumnTable(
            columns,
            units=units,
            row_frame=row_frame,
            frame_time_s=times,
            n_frames=n_frames,
            time_source=f"MDF master channel (s from {start})",
            attrs=attrs,
        )
    finally:
        mdf.close()


def open_mdf4(
    paths: list[Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open MDF4 detection log(s) (in the order of ``paths``) as a detection dataset.
    ``config`` and ``partial`` do not apply; ``waveform``, if given, is recorded in the
    attributes."""
    return open_log(
        paths, options, reader_options=MDF4_OPTIONS, read_one=_read_one, format="mdf4", waveform=waveform
    )
