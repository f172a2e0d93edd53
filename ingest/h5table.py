"""Detection tables in HDF5 (h5py): a compound dataset (one field per column) or a group of
1-D column datasets of equal length. :mod:`ingest.columns` does the column map, units and frames.

Reader option ``table``: the HDF5 path of the compound dataset or the column group. Without it
the file must hold exactly one candidate (a compound dataset, or a group with 1-D datasets).
A column dataset's ``units`` attribute is the unit the file declares for it.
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
    needed_columns,
    open_log,
)
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["H5TABLE_OPTIONS", "open_h5table"]

H5TABLE_OPTIONS: dict[str, str] = {
    "table": "HDF5 path of the compound dataset or the group of column datasets"
}


def _candidates(f: h5py.File) -> list[str]:
    """HDF5 paths of every compound dataset and every group that holds 1-D datasets."""
    found: list[str] = []

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset) and obj.dtype.names:
            found.append("/" + name)
        elif isinstance(obj, h5py.Group) and any(
            isinstance(v, h5py.Dataset) and v.ndim == 1 and not v.dtype.names for v in obj.values()
        ):
            found.append("/" + name)

    visit("", f)
    f.visititems(visit)
    return [p.replace("//", "/") for p in found]


def _attr_text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.size == 1:
        return _attr_text(value.reshape(-1)[0])
    return str(value)


#: a dataset larger than this (bytes) must store at least 1/:data:`_MAX_RATIO` of its bytes
_CHECK_ABOVE_BYTES = 64 << 20
_MAX_RATIO = 4096


def _check_claimed(dset: h5py.Dataset, name: str, path: Path) -> None:
    """Refuse a dataset that claims far more rows than the file stores (a few bytes that
    declare terabytes: unwritten chunks read as fill values)."""
    nbytes = int(dset.size) * int(dset.dtype.itemsize)
    if nbytes <= _CHECK_ABOVE_BYTES:
        return
    stored = int(dset.id.get_storage_size())
    if stored * _MAX_RATIO < nbytes:
        raise InputError(
            f"{name!r} declares {dset.size} values ({nbytes} bytes) but the file stores {stored} "
            "bytes of it: the file is truncated or corrupted",
            path=path,
        )


def _read_one(path: Path, opts: ColumnOptions) -> ColumnTable:
    try:
        return _read_one_unguarded(path, opts)
    except InputError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as err:
        text = str(err).strip("'\"")
        raise InputError(
            f"not a readable HDF5 detection table ({type(err).__name__}: {text})", path=path
        ) from None


def _read_one_unguarded(path: Path, opts: ColumnOptions) -> ColumnTable:
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise InputError(f"not an HDF5 file ({err})", path=path) from None
    with f:
        where = opts.reader.get("table")
        if where is None:
            cands = _candidates(f)
            if len(cands) != 1:
                listing = ", ".join(cands) or "none"
                raise InputError(
                    f"{'no' if not cands else len(cands)} candidate detection tables "
                    f"(compound datasets or groups of column datasets): {listing}",
                    path=path,
                    fix="name one with table = '/path' in [recording]",
                )
            where = cands[0]
        if where not in f:
            raise InputError(
                f"no dataset or group {where!r} in the file; candidates: "
                f"{', '.join(_candidates(f)) or 'none'}",
                path=path,
            )
        obj = f[where]
        if isinstance(obj, h5py.Dataset):
            if not obj.dtype.names:
                raise InputError(
                    f"{where!r} is not a compound (table) dataset",
                    path=path,
                    fix="point table at a compound dataset or a group of column datasets",
                )
            names = list(obj.dtype.names)
            use = needed_columns(names, opts, path=path)
            _check_claimed(obj, where, path)
            data = obj.fields(use)[()] if len(use) > 1 else {use[0]: obj.fields(use[0])[()]}
            columns = {n: np.asarray(data[n]).reshape(-1) for n in use}
            units = {n: _attr_text(obj.attrs[f"{n}_units"]) for n in use if f"{n}_units" in obj.attrs}
        else:
            dsets = {
                k: v
                for k, v in obj.items()
                if isinstance(v, h5py.Dataset) and v.ndim == 1 and not v.dtype.names
            }
            use = needed_columns(list(dsets), opts, path=path)
            lengths = {n: dsets[n].shape[0] for n in use}
            if len(set(lengths.values())) > 1:
                raise InputError(
                    f"column datasets of {where!r} differ in length: "
                    f"{', '.join(f'{k} {v}' for k, v in lengths.items())}",
                    path=path,
                )
            for n in use:
                _check_claimed(dsets[n], f"{where.rstrip('/')}/{n}", path)
            columns = {n: dsets[n][()] for n in use}
            units = {n: _attr_text(dsets[n].attrs["units"]) for n in use if "units" in dsets[n].attrs}
    return ColumnTable(columns, units=units, attrs={"hdf5_table": where})


def open_h5table(
    paths: list[Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open HDF5 detection table(s) (rows appended in the order of ``paths``) as a detection
    dataset. ``config`` and ``partial`` do not apply to HDF5 tables; ``waveform``, if given, is
    recorded in the attributes and gives the frame rate of logs without time stamps."""
    return open_log(
        paths,
        options,
        reader_options=H5TABLE_OPTIONS,
        read_one=_read_one,
        format="h5table",
        waveform=waveform,
    )
