"""Non-coherent integration over channels and dB conversion."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

__all__ = ["abs2", "noncoherent_integration", "to_db"]


def abs2(x: np.ndarray) -> np.ndarray:
    """``|x|**2`` of a complex array as float32 (float64 for complex128), without a square root."""
    x = np.asarray(x)
    if not np.iscomplexobj(x):
        return np.square(x)
    return np.square(x.real) + np.square(x.imag)


def noncoherent_integration(x: Any, dim: str = "channel", *, axis: int | None = None) -> Any:
    """Mean ``|x|**2`` over ``dim`` (linear power; noise statistics: ``n_looks`` = the number of
    channels averaged, stored as attribute ``n_looks``).

    ``x`` is a DataArray (numpy or dask; lazy stays lazy) or a plain array (give ``axis``).
    """
    if isinstance(x, xr.DataArray):
        if dim not in x.dims:
            raise ValueError(f"x has no dim {dim!r} to integrate over (dims {x.dims})")
        n = x.sizes[dim]
        power = xr.apply_ufunc(
            abs2,
            x,
            dask="parallelized",
            output_dtypes=[np.float32] if x.dtype in (np.complex64, np.float32) else [np.float64],
        )
        out = power.mean(dim, keep_attrs=False)
        attrs = {k: v for k, v in x.attrs.items() if k not in ("units", "long_name")}
        attrs.update(
            {
                "units": "1",
                "long_name": "power integrated non-coherently over channels",
                "n_looks": int(n) * int(x.attrs.get("n_looks", 1)),
            }
        )
        out.attrs = attrs
        out.name = "power"
        return out
    if axis is None:
        raise ValueError("axis is required when x is a plain array")
    return abs2(np.asarray(x)).mean(axis=axis)


def to_db(x: Any, *, floor: float = 1e-30) -> Any:
    """``10 log10(max(x, floor))`` of a power (DataArray keeps coords; units become "dB")."""
    if isinstance(x, xr.DataArray):
        out = xr.apply_ufunc(
            lambda a: 10.0 * np.log10(np.maximum(a, a.dtype.type(floor))),
            x,
            dask="parallelized",
            output_dtypes=[x.dtype],
        )
        out.attrs = {**x.attrs, "units": "dB"}
        out.name = x.name
        return out
    a = np.asarray(x)
    return 10.0 * np.log10(np.maximum(a, floor))
