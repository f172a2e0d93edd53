"""radarlab's own files: netCDF (h5netcdf) and plain HDF5 (h5py) round-trips of datasets.

:func:`write_hdf5` stores every variable of a dataset as an HDF5 dataset (complex64 as h5py's
``{r, i}`` compound), its dimensions as HDF5 dimension scales, its attributes as HDF5
attributes, and marks the file with ``radarlab_format``; :func:`open_hdf5` reads such a file
back exactly (values, dtypes, coordinates, attributes), with the data variables lazily
indexed. An ``.h5`` file that is not radarlab's is handed to the detection-table reader
(:func:`ingest.h5table.open_h5table`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from ingest.lazy import warn_non_finite_adc
from radarlab.errors import InputError
from radarlab.io import atomic_path, guarded_h5_file, read_netcdf
from radarlab.waveform import Waveform

__all__ = ["FORMAT_TAG", "open_hdf5", "open_netcdf", "write_hdf5"]

FORMAT_TAG = "radarlab-dataset-1"
_COORDS_ATTR = "radarlab_coords"
_DIMS_ATTR = "radarlab_dims"
_TYPE_ATTR = "radarlab_attr_types"


def open_netcdf(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """A radarlab netCDF file (ADC, detections or maps), lazily."""
    if len(paths) != 1:
        raise InputError(f"a netCDF dataset is one file, got {len(paths)}")
    path = Path(paths[0])
    try:
        ds = read_netcdf(path)
        warn_non_finite_adc(ds, path)
        return ds
    except (OSError, ValueError, KeyError, RuntimeError, TypeError, IndexError) as err:
        text = str(err).strip("'\"")
        raise InputError(f"not a readable netCDF file ({type(err).__name__}: {text})", path=path) from None


# --- attributes ------------------------------------------------------------------------------
def _encode_attr(value: Any) -> tuple[Any, str]:
    """An HDF5-storable attribute value and the tag that restores its Python type."""
    if isinstance(value, bool | np.bool_):
        return int(value), "bool"
    if isinstance(value, str):
        return value, "str"
    if isinstance(value, list | tuple):
        if all(isinstance(v, str) for v in value):
            return np.array(value, dtype=h5py.string_dtype()), "list_str"
        if all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value):
            return np.asarray(value, np.int64), "list_int"
        return json.dumps(list(value)), "json"
    if isinstance(value, dict):
        return json.dumps(value), "json"
    if isinstance(value, np.ndarray):
        return value, "array"
    if isinstance(value, int | np.integer):
        return np.int64(value), "int" if isinstance(value, int) else "np"
    if isinstance(value, float | np.floating):
        return np.float64(value), "float" if isinstance(value, float) else "np"
    if value is None:
        return "", "none"
    return json.dumps(value), "json"


def _decode_attr(value: Any, tag: str) -> Any:
    if isinstance(value, bytes):
        value = value.decode("utf-8")
    if tag == "bool":
        return bool(value)
    if tag == "str":
        return str(value)
    if tag == "list_str":
        return [v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in np.asarray(value).tolist()]
    if tag == "list_int":
        return [int(v) for v in np.asarray(value).ravel()]
    if tag == "json":
        return json.loads(value)
    if tag == "int":
        return int(value)
    if tag == "float":
        return float(value)
    if tag == "none":
        return None
    return value


def _write_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any]) -> None:
    types: dict[str, str] = {}
    for key, value in attrs.items():
        stored, tag = _encode_attr(value)
        obj.attrs[key] = stored
        types[key] = tag
    obj.attrs[_TYPE_ATTR] = json.dumps(types)


def _read_attrs(obj: h5py.HLObject) -> dict[str, Any]:
    types = json.loads(obj.attrs.get(_TYPE_ATTR, "{}"))
    out = {}
    for key, value in obj.attrs.items():
        if key in (
            _TYPE_ATTR,
            _COORDS_ATTR,
            _DIMS_ATTR,
            "radarlab_format",
            "CLASS",
            "NAME",
            "REFERENCE_LIST",
            "DIMENSION_LIST",
            "radarlab_dtype",
        ):
            continue
        out[key] = _decode_attr(value, types.get(key, "np"))
    return out


# --- writing ---------------------------------------------------------------------------------
def write_hdf5(ds: xr.Dataset, path: str | Path, *, compression: str | None = None) -> Path:
    """Write ``ds`` to a plain HDF5 file (h5py) atomically; :func:`open_hdf5` restores it
    exactly. Dimensions become HDF5 dimension scales (so generic HDF5/netCDF tools see named
    axes); lazy variables are written chunk by chunk along their first axis."""
    target = Path(path)
    with (  # through guarded_h5_file: a full disk is one error line, never HDF5's crash on close
        atomic_path(target, suffix=".h5.part") as tmp,
        guarded_h5_file(tmp, target) as fileobj,
        h5py.File(fileobj, "w") as f,
    ):
        f.attrs["radarlab_format"] = FORMAT_TAG
        _write_attrs(f, ds.attrs)
        f.attrs[_COORDS_ATTR] = json.dumps([str(c) for c in ds.coords])
        for dim in ds.dims:
            if dim not in ds.variables:
                f.create_dataset(str(dim), data=np.arange(ds.sizes[dim]))
                f[str(dim)].attrs["radarlab_index_only"] = 1
        for name, var in ds.variables.items():
            name = str(name)
            data = var
            dtype = var.dtype
            store_dtype = np.uint8 if dtype.kind == "b" else dtype
            if dtype.kind in "OUS":
                store_dtype = h5py.string_dtype()
            kwargs: dict[str, Any] = {}
            if var.ndim and compression:
                kwargs.update(compression=compression, shuffle=True)
            if var.ndim >= 2 and var.size > 1 << 20:
                kwargs["chunks"] = (1, *var.shape[1:])
            dset = f.create_dataset(name, shape=var.shape, dtype=store_dtype, **kwargs)
            if var.ndim == 0:
                value = np.asarray(data.values)
                dset[()] = value.astype(store_dtype) if dtype.kind not in "OUS" else str(value)
            elif var.ndim and var.shape[0]:
                step = max(1, (64 << 20) // max(1, var.nbytes // var.shape[0]))
                for a in range(0, var.shape[0], step):
                    block = np.asarray(data[a : a + step].values)
                    dset[a : a + step] = block.astype(str if dtype.kind in "OUS" else store_dtype)
            _write_attrs(dset, var.attrs)
            dset.attrs[_DIMS_ATTR] = json.dumps([str(d) for d in var.dims])
            dset.attrs["radarlab_dtype"] = str(dtype)
        for dim in ds.dims:
            f[str(dim)].make_scale(str(dim))
        for name, var in ds.variables.items():
            for i, dim in enumerate(var.dims):
                if str(name) != str(dim):
                    f[str(name)].dims[i].attach_scale(f[str(dim)])
    return target


# --- reading ---------------------------------------------------------------------------------
class H5BackendArray(BackendArray):
    """One HDF5 dataset, opened per read (read-only; safe for dask and pickling)."""

    def __init__(self, path: Path, name: str, shape: tuple[int, ...], dtype: np.dtype, as_bool: bool):
        self.path, self.name, self.shape, self.as_bool = path, name, shape, as_bool
        self.dtype = np.dtype(bool) if as_bool else np.dtype(dtype)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._raw)

    def _raw(self, key: tuple[Any, ...]) -> np.ndarray:
        with h5py.File(self.path, "r") as f:
            out = np.asarray(f[self.name][key])
        return out.astype(bool) if self.as_bool else out


def is_radarlab_hdf5(path: str | Path) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("radarlab_format") == FORMAT_TAG
    except OSError:
        return False


def open_hdf5(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """A radarlab HDF5 file (written by :func:`write_hdf5`), data variables lazy; any other
    HDF5 file is read as a detection table by :func:`ingest.h5table.open_h5table`."""
    files = [Path(p) for p in paths]
    if len(files) != 1 or not is_radarlab_hdf5(files[0]):
        for f in files:
            if not f.is_file():
                raise InputError("no such file", path=f)
            if not h5py.is_hdf5(f):
                raise InputError("not an HDF5 file", path=f)
        from ingest.h5table import open_h5table

        return open_h5table(files, waveform=waveform, config=config, options=options, partial=partial)
    path = files[0]
    try:
        ds = _open_radarlab_hdf5(path)
        warn_non_finite_adc(ds, path)
        return ds
    except InputError:
        raise
    except (KeyError, ValueError, TypeError, OSError, RuntimeError) as err:
        text = str(err).strip('"') or type(err).__name__
        raise InputError(
            f"tagged as radarlab's HDF5 but not readable as one: {type(err).__name__}: {text}",
            path=path,
            fix="re-write it with radarlab (ingest / write_hdf5), or remove its radarlab_format attribute",
        ) from None


#: coordinates up to this many elements are read when the file is opened; larger ones must
#: hold at least 1/1024 of their bytes on disk (a few bytes cannot claim gigabytes)
_EAGER_COORD_ELEMENTS = 1 << 22


def _open_radarlab_hdf5(path: Path) -> xr.Dataset:
    with h5py.File(path, "r") as f:
        attrs = _read_attrs(f)
        if _COORDS_ATTR not in f.attrs:
            raise InputError(
                f"tagged as radarlab's HDF5 but has no {_COORDS_ATTR} attribute (its coordinates "
                "are not named)",
                path=path,
                fix="re-write it with radarlab, or remove its radarlab_format attribute",
            )
        coord_names = set(json.loads(f.attrs[_COORDS_ATTR]))
        variables: dict[str, xr.Variable] = {}
        for name, dset in f.items():
            if not isinstance(dset, h5py.Dataset) or dset.attrs.get("radarlab_index_only"):
                continue
            if _DIMS_ATTR not in dset.attrs:
                raise InputError(f"dataset {name!r} has no {_DIMS_ATTR} attribute", path=path)
            dims = tuple(json.loads(dset.attrs[_DIMS_ATTR]))
            if len(dims) != dset.ndim:
                raise InputError(f"dataset {name!r} has {dset.ndim} axes but names {len(dims)}", path=path)
            if dset.size > _EAGER_COORD_ELEMENTS and name in coord_names:
                stored = dset.id.get_storage_size()
                if stored * 1024 < dset.size * dset.dtype.itemsize:
                    raise InputError(
                        f"coordinate {name!r} declares {dset.size} elements "
                        f"({dset.size * dset.dtype.itemsize} bytes) but the file stores {stored} bytes "
                        "of it: the file is truncated or corrupted",
                        path=path,
                    )
            stated = str(dset.attrs.get("radarlab_dtype", dset.dtype))
            as_bool = stated == "bool"
            var_attrs = _read_attrs(dset)
            if name in coord_names or dset.ndim == 0 or dset.dtype.kind == "O":
                data: Any = dset[()]
                if stated.startswith(("<U", "|S", "object", "<S")) or dset.dtype.kind == "O":
                    data = np.asarray(dset.asstr()[()]) if dset.ndim else dset.asstr()[()]
                elif as_bool:
                    data = np.asarray(data).astype(bool)
                else:
                    data = np.asarray(data).astype(np.dtype(stated))
            else:
                data = indexing.LazilyIndexedArray(
                    H5BackendArray(path, name, dset.shape, np.dtype(stated), as_bool)
                )
            variables[name] = xr.Variable(dims, data, attrs=var_attrs)
    coords = {k: v for k, v in variables.items() if k in coord_names}
    data_vars = {k: v for k, v in variables.items() if k not in coord_names}
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)
