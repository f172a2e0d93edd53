"""Writing radarlab datasets safely: netCDF (h5netcdf) through a temporary file in the target
folder and an atomic rename, so an interrupted run never leaves a half-written output."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

__all__ = ["atomic_path", "json_default", "read_netcdf", "write_json", "write_netcdf"]


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, on failure
    delete it. The parent folder is created if needed."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or ".part", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates 0600; give the output the permissions a plain open() would have
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _clean_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if isinstance(value, bool | np.bool_):
            out[key] = int(value)
        elif isinstance(value, list | tuple) and len(value) == 0:
            out[key] = [""]
        elif isinstance(value, dict):
            out[key] = json.dumps(value)
        elif value is None:
            out[key] = ""
        else:
            out[key] = value
    return out


def write_netcdf(ds: xr.Dataset, path: str | Path, *, compress: bool = False) -> Path:
    """Write ``ds`` to netCDF-4 (h5netcdf engine; complex64 is kept exactly) atomically.

    Lazy (dask-backed) variables are computed chunk by chunk while writing. With ``compress``
    the data variables are gzip-compressed (level 4, shuffled).
    """
    target = Path(path)
    out = ds.copy()
    out.attrs = _clean_attrs(dict(ds.attrs))
    for name in out.variables:
        out[name].attrs = _clean_attrs(dict(out[name].attrs))
        if out[name].dtype == bool:
            out[name] = out[name].astype(np.uint8).assign_attrs(out[name].attrs, radarlab_dtype="bool")
    encoding: dict[str, dict[str, Any]] = {}
    if compress:
        for name, var in out.data_vars.items():
            if var.ndim:
                encoding[name] = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    with atomic_path(target, suffix=".nc.part") as tmp:
        out.to_netcdf(tmp, engine="h5netcdf", encoding=encoding or None)
    return target


def read_netcdf(path: str | Path, *, chunks: dict[str, int] | None = None) -> xr.Dataset:
    """Open a radarlab netCDF file (lazily with ``chunks``) and restore boolean variables."""
    ds = xr.open_dataset(path, engine="h5netcdf", chunks=chunks)
    for name in list(ds.variables):
        if ds[name].attrs.get("radarlab_dtype") == "bool":
            attrs = {k: v for k, v in ds[name].attrs.items() if k != "radarlab_dtype"}
            ds[name] = ds[name].astype(bool).assign_attrs(attrs)
    for key in ("source_files",):
        value = ds.attrs.get(key)
        if isinstance(value, str):
            ds.attrs[key] = [value]
        elif isinstance(value, np.ndarray):
            ds.attrs[key] = [str(v) for v in value]
    return ds


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays and paths."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``obj`` as indented JSON atomically (numpy scalars and arrays converted)."""
    target = Path(path)
    with atomic_path(target, suffix=".json.part") as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=json_default, allow_nan=True) + "\n")
    return target
