"""MATLAB .mat detection logs: v5 (and v4/v6/v7) through ``scipy.io.loadmat``, v7.3 (HDF5)
through h5py. :mod:`ingest.columns` does the column map (which names fields or variables),
units and frames.

What a log may hold (reader option ``variable`` names the variable; default: the only struct
variable, else the file's top-level numeric vectors):

* column arrays: top-level numeric vectors of equal length, or a scalar struct whose fields are
  such vectors (``dets.range``, ``dets.azimuth`` ...): one row per detection;
* a struct array with one element per **detection** (every field a scalar): one row per element;
* a struct array with one element per **frame** (fields are vectors, one entry per detection of
  that frame; empty elements are frames without detections): the container frames. A field that
  is a scalar in every element is a per-frame value (e.g. its time stamp) and is repeated for
  each detection of the frame; if it is the time column it gives the frame times.

Reader option ``layout``: "detections" or "frames" forces how a struct array is read (default:
"detections" where every field of every element is a scalar, else "frames").
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import xarray as xr

from ingest.columns import (
    ColumnOptions,
    ColumnTable,
    open_log,
    plan_columns,
)
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["MAT_OPTIONS", "open_mat"]

MAT_OPTIONS: dict[str, str] = {
    "variable": "the variable holding the detections (default: the only struct, else the top-level vectors)",
    "layout": "'detections' or 'frames': one struct-array element per detection or per frame",
}


# ------------------------------------------------------------------ the two MAT flavours -> python


def _load_v5(path: Path) -> dict[str, Any]:
    """Variables as numpy arrays, structs as dicts, struct arrays as lists of dicts."""
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    if path.stat().st_size == 0:
        raise InputError("the .mat file is empty (0 bytes)", path=path)
    try:
        raw = loadmat(path, squeeze_me=False, struct_as_record=True, chars_as_strings=True)
    except (ValueError, TypeError, OSError, IndexError, KeyError, EOFError, MatReadError) as err:
        raise InputError(f"not a readable MATLAB file ({type(err).__name__}: {err})", path=path) from None
    out = {}
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        frames = _cell_frames(v, k, path)
        out[k] = frames if frames is not None else _v5_value(v, k, path)
    return out


def _is_text(x: Any) -> bool:
    return isinstance(x, str) or (isinstance(x, np.ndarray) and x.dtype.kind in "US")


def _text(x: Any) -> str:
    return str(x) if isinstance(x, str) else str(np.asarray(x).reshape(-1)[0]) if np.size(x) else ""


def _cell_frames(v: Any, name: str, path: Path) -> list[dict[str, np.ndarray]] | None:
    """A cell array with one cell per frame, each a cell matrix whose first row names the
    columns and whose other rows are detections (as AWR1642 recorders write it), as one dict of
    column vectors per frame; ``None`` if ``v`` is not laid out so."""
    if not (isinstance(v, np.ndarray) and v.dtype == object and v.size):
        return None
    cells = list(v.reshape(-1, order="F"))
    if not all(isinstance(c, np.ndarray) and c.dtype == object and c.ndim == 2 for c in cells):
        return None
    if not all(c.shape[0] >= 1 and all(_is_text(x) for x in c[0]) for c in cells):
        return None
    frames = []
    for f, c in enumerate(cells):
        header = [_text(x) for x in c[0]]
        cols: dict[str, np.ndarray] = {}
        for j, col in enumerate(header):
            values = []
            for r in range(1, c.shape[0]):
                x = c[r, j]
                if _is_text(x) or np.size(x) > 1:
                    raise InputError(
                        f"variable {name!r} is a cell array per frame with a header row, but cell "
                        f"{f + 1} row {r + 1} column {col!r} holds {_text(x)[:30]!r}, not one number",
                        path=path,
                    )
                try:
                    values.append(
                        float(np.asarray(x, dtype=np.float64).reshape(-1)[0]) if np.size(x) else np.nan
                    )
                except (TypeError, ValueError):
                    raise InputError(
                        f"variable {name!r}: cell {f + 1} row {r + 1} column {col!r} is not a number",
                        path=path,
                    ) from None
            cols[col] = np.asarray(values, np.float64)
        frames.append(cols)
    return frames


def _v5_value(v: Any, name: str = "", path: Path | None = None) -> Any:
    if isinstance(v, np.ndarray) and v.dtype.names:
        elements = [
            {n: _v5_value(e[n], f"{name}.{n}", path) for n in v.dtype.names} for e in v.reshape(-1, order="F")
        ]
        return elements[0] if v.size == 1 else elements
    if isinstance(v, np.ndarray) and v.dtype == object:
        try:
            return np.array(
                [
                    np.asarray(_v5_value(x), dtype=np.float64).reshape(-1)[0] if np.size(x) else np.nan
                    for x in v.reshape(-1, order="F")
                ]
            )
        except (TypeError, ValueError):
            raise InputError(
                f"variable {name!r} is a cell array holding text or nested cells radarlab cannot "
                "read as numbers (it reads column vectors, structs, struct arrays, and a cell per "
                "frame whose first row names the columns)",
                path=path,
            ) from None
    return np.asarray(v).reshape(-1, order="F")


def _load_v73(path: Path) -> dict[str, Any]:
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise InputError(f"not a readable MATLAB v7.3 (HDF5) file ({err})", path=path) from None
    with f:
        return {k: _v73_value(f, obj) for k, obj in f.items() if not k.startswith("#")}


def _v73_value(f: h5py.File, obj: Any, path: Path | None = None) -> Any:
    if isinstance(obj, h5py.Group):
        fields = {k: v for k, v in obj.items()}
        ref_fields = {
            k: v for k, v in fields.items() if isinstance(v, h5py.Dataset) and h5py.check_ref_dtype(v.dtype)
        }
        if ref_fields:  # a struct array: each field holds one reference per element
            n = next(iter(ref_fields.values())).size
            return [
                {k: _v73_value(f, f[v[()].reshape(-1)[i]]) for k, v in ref_fields.items()} for i in range(n)
            ]
        return {k: _v73_value(f, v) for k, v in fields.items()}
    from ingest.h5table import _check_claimed

    _check_claimed(obj, obj.name, Path(f.filename) if path is None else path)
    data = obj[()]
    if obj.attrs.get("MATLAB_empty", 0):
        return np.zeros(0)
    return np.asarray(data).reshape(-1)  # MATLAB is column-major: an N x 1 vector is stored (1, N)


# -------------------------------------------------------------------------- python -> the table


def _pick(variables: dict[str, Any], opts: ColumnOptions, path: Path) -> tuple[str, Any]:
    name = opts.reader.get("variable")
    if name is not None:
        if name not in variables:
            raise InputError(
                f"no variable {name!r}; the file has: {', '.join(variables) or 'none'}", path=path
            )
        return str(name), variables[name]
    structs = [k for k, v in variables.items() if isinstance(v, dict | list)]
    if len(structs) == 1:
        return structs[0], variables[structs[0]]
    if len(structs) > 1:
        raise InputError(
            f"several struct variables: {', '.join(structs)}",
            path=path,
            fix="name the one with the detections: variable = '...' in [recording]",
        )
    vectors = {k: v for k, v in variables.items() if isinstance(v, np.ndarray)}
    return "", vectors


def _columns_table(cols: Mapping[str, Any], path: Path) -> ColumnTable:
    arrays = {k: np.asarray(v).reshape(-1) for k, v in cols.items() if isinstance(v, np.ndarray)}
    lengths = {k: a.shape[0] for k, a in arrays.items()}
    if not arrays:
        raise InputError("no numeric column arrays found", path=path)
    common = max(set(lengths.values()), key=list(lengths.values()).count)
    return ColumnTable({k: a for k, a in arrays.items() if a.shape[0] == common})


def _elements_table(elements: list[dict[str, Any]], opts: ColumnOptions, path: Path) -> ColumnTable:
    names = list(dict.fromkeys(k for e in elements for k in e))
    sizes = np.array([[np.size(e.get(k, ())) for k in names] for e in elements], dtype=np.int64).reshape(
        len(elements), len(names)
    )
    layout = opts.reader.get("layout") or ("detections" if sizes.size == 0 or sizes.max() <= 1 else "frames")
    if layout not in ("detections", "frames"):
        raise InputError(f"option layout must be 'detections' or 'frames', got {layout!r}", path=path)
    if layout == "detections":
        cols = {
            k: np.array(
                [
                    np.asarray(e[k], dtype=np.float64).reshape(-1)[0] if np.size(e.get(k, ())) else np.nan
                    for e in elements
                ]
            )
            for k in names
        }
        return ColumnTable(cols)
    scalar = np.all(sizes == 1, axis=0)
    per_frame = [k for j, k in enumerate(names) if scalar[j]] if not scalar.all() else []
    detail = sizes[:, ~scalar] if not scalar.all() else sizes
    n_per = detail.max(axis=1) if detail.size else np.zeros(len(elements), np.int64)
    for j, k in enumerate(names):
        if k in per_frame:
            continue
        wrong = sizes[:, j] != n_per
        if wrong.any():
            i = int(np.argmax(wrong))
            raise InputError(
                f"struct element {i} has {sizes[i, j]} values of {k!r} but {n_per[i]} detections", path=path
            )
    cols: dict[str, np.ndarray] = {}
    for k in names:
        if k in per_frame:
            cols[k] = np.repeat([np.asarray(e[k], dtype=np.float64).reshape(-1)[0] for e in elements], n_per)
        else:
            parts = [np.asarray(e[k], dtype=np.float64).reshape(-1) for e in elements]
            cols[k] = np.concatenate(parts) if parts else np.zeros(0)
    frame_time = None
    plan = plan_columns([k for k in names if k not in per_frame] + per_frame, opts, container=True, path=path)
    if plan.get("time_s") in per_frame:
        frame_time = np.array(
            [np.asarray(e[plan["time_s"]], dtype=np.float64).reshape(-1)[0] for e in elements]
        )
    return ColumnTable(
        cols,
        row_frame=np.repeat(np.arange(len(elements)), n_per),
        frame_time_s=frame_time,
        n_frames=len(elements),
        time_source=f"per-frame field {plan.get('time_s')!r}" if frame_time is not None else None,
    )


def _read_one(path: Path, opts: ColumnOptions) -> ColumnTable:
    try:
        return _read_one_unguarded(path, opts)
    except InputError:
        raise
    except (ValueError, TypeError, IndexError, KeyError, OSError) as err:
        raise InputError(
            f"not a readable MATLAB detection log ({type(err).__name__}: {err})", path=path
        ) from None


def _read_one_unguarded(path: Path, opts: ColumnOptions) -> ColumnTable:
    v73 = h5py.is_hdf5(path)
    variables = _load_v73(path) if v73 else _load_v5(path)
    name, value = _pick(variables, opts, path)
    table = _elements_table(value, opts, path) if isinstance(value, list) else _columns_table(value, path)
    table.attrs.update({"mat_version": "7.3" if v73 else "5", "mat_variable": name or "(top-level vectors)"})
    return table


def open_mat(
    paths: list[Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open MATLAB detection log(s) (in the order of ``paths``) as a detection dataset.
    ``config`` and ``partial`` do not apply; ``waveform``, if given, is recorded in the attributes."""
    return open_log(
        paths, options, reader_options=MAT_OPTIONS, read_one=_read_one, format="mat", waveform=waveform
    )
