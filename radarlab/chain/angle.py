"""Angle FFT over a uniform linear (virtual) array.

Convention: a plane wave from azimuth ``theta`` (positive towards increasing element position)
gives element ``n`` the phase ``exp(+j 2 pi d n sin(theta))`` with ``d`` the spacing in
wavelengths; the FFT over elements then peaks at spatial frequency ``d sin(theta)`` and the
bin's ``azimuth_deg`` is ``asin(f / d)`` (NaN where ``|f / d| > 1``: bins no plane wave reaches,
which exist when ``d < 1/2``; for ``d > 1/2`` the axis is ambiguous (grating lobes)).
"""

from __future__ import annotations

import numpy as np
import scipy.fft
import xarray as xr

from radarlab.chain.windows import get_window

__all__ = ["angle_fft", "azimuth_axis_deg", "virtual_order"]


def azimuth_axis_deg(n_fft: int, spacing_wavelengths: float = 0.5) -> np.ndarray:
    """Azimuth of each (fft-shifted) angle bin, deg."""
    u = scipy.fft.fftshift(scipy.fft.fftfreq(n_fft)) / spacing_wavelengths
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(u) <= 1.0, np.degrees(np.arcsin(np.clip(u, -1.0, 1.0))), np.nan)


def virtual_order(x: xr.DataArray, dim: str = "channel") -> np.ndarray:
    """Indices that sort ``dim`` by virtual element position ``tx * n_rx + rx`` (from the
    ``tx``/``rx`` coords when present; otherwise the channel order)."""
    if "tx" in x.coords and "rx" in x.coords and x.coords["tx"].dims == (dim,):
        tx = np.asarray(x.coords["tx"].values, dtype=np.int64)
        rx = np.asarray(x.coords["rx"].values, dtype=np.int64)
        n_rx = int(rx.max()) + 1 if rx.size else 1
        return np.argsort(tx * n_rx + rx, kind="stable")
    return np.arange(x.sizes[dim])


def angle_fft(
    x: xr.DataArray | np.ndarray,
    *,
    n_fft: int = 64,
    spacing_wavelengths: float = 0.5,
    dim: str = "channel",
    window: str | None = "none",
    axis: int = -1,
) -> xr.DataArray | np.ndarray:
    """FFT over the array elements: dim ``azimuth`` (coord ``azimuth_deg``, deg) in place of
    ``dim``, fft-shifted, complex64. Channels are first put in virtual-position order.

    A plain array is transformed along ``axis`` and returned as a plain array.
    """
    if isinstance(n_fft, bool) or not isinstance(n_fft, int | np.integer) or n_fft < 1:
        raise ValueError(f"n_fft must be a positive integer, got {n_fft!r}")
    if not np.isfinite(spacing_wavelengths) or spacing_wavelengths <= 0:
        raise ValueError(f"spacing_wavelengths must be positive and finite, got {spacing_wavelengths!r}")
    if not isinstance(x, xr.DataArray):
        a = np.asarray(x)
        n = a.shape[axis]
        if n_fft < n:
            raise ValueError(f"n_fft ({n_fft}) must be >= the number of elements ({n})")
        w = get_window(window, n).reshape([-1 if i == axis % a.ndim else 1 for i in range(a.ndim)])
        out = scipy.fft.fft((a * w).astype(np.complex64, copy=False), n=n_fft, axis=axis, workers=-1)
        return scipy.fft.fftshift(out, axes=axis)
    if dim not in x.dims:
        raise ValueError(f"x has no dim {dim!r} (dims {x.dims})")
    n = x.sizes[dim]
    if n_fft < n:
        raise ValueError(f"n_fft ({n_fft}) must be >= the number of channels ({n})")
    ordered = x.isel({dim: virtual_order(x, dim)})
    w = get_window(window, n)

    def func(a: np.ndarray) -> np.ndarray:
        out = scipy.fft.fft((a * w).astype(np.complex64, copy=False), n=n_fft, axis=-1, workers=-1)
        return scipy.fft.fftshift(out, axes=-1)

    out = xr.apply_ufunc(
        func,
        ordered,
        input_core_dims=[[dim]],
        output_core_dims=[["azimuth"]],
        dask="parallelized",
        output_dtypes=[np.complex64],
        dask_gufunc_kwargs={"output_sizes": {"azimuth": n_fft}},
        exclude_dims={dim},
    )
    out = out.drop_vars([k for k, v in out.coords.items() if dim in v.dims], errors="ignore")
    out = out.assign_coords(
        azimuth=("azimuth", np.arange(n_fft) - n_fft // 2, {"units": "1", "long_name": "angle bin"}),
        azimuth_deg=(
            "azimuth",
            azimuth_axis_deg(n_fft, spacing_wavelengths),
            {"units": "deg", "long_name": "azimuth"},
        ),
    )
    order = [d if d != dim else "azimuth" for d in x.dims]
    out = out.transpose(*order)
    out.attrs = {
        **x.attrs,
        "long_name": "angle spectrum",
        "angle_n_fft": n_fft,
        "spacing_wavelengths": float(spacing_wavelengths),
    }
    out.name = "angle_spectrum"
    return out
