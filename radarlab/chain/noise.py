"""Noise-floor and reference-SNR estimators on range-Doppler power maps
(``docs/physics.md``, "Noise floor").

Within a frame the floor is the mean power of the channel-integrated range-Doppler map over
cells away from targets, zero Doppler and the range band edges. ``"median"`` and ``"trimmed"``
are robust alternatives made consistent with the mean on pure noise: a noise cell that averages
``n_looks`` channels is Gamma(n_looks) distributed, and the median / trimmed mean are divided by
their expected value for that distribution, so all three read the same mean noise power (and,
with the chain's noise-scaled windows, ``k T0 F B`` of the input). Across frames, average
*power* and then convert to dB (``how="power"``); ``how="db"`` averages dB values.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.special as sps
import xarray as xr

from radarlab.physics import power_mean_db

__all__ = [
    "NOISE_METHODS",
    "average_noise_floor_db",
    "estimator_bias",
    "floor_db_of_cells",
    "noise_cell_mask",
    "noise_floor_db",
    "reference_snr_db",
]

NOISE_METHODS = ("mean", "median", "trimmed")


def estimator_bias(method: str, n_looks: int = 1, trim: float = 0.1) -> float:
    """Expected value of the ``method`` statistic on unit-mean Gamma(n_looks) noise."""
    if method == "mean":
        return 1.0
    L = int(n_looks)
    if method == "median":
        return float(sps.gammaincinv(L, 0.5)) / L
    if method == "trimmed":
        a = float(sps.gammaincinv(L, trim))
        b = float(sps.gammaincinv(L, 1.0 - trim))
        return float(sps.gammainc(L + 1, b) - sps.gammainc(L + 1, a)) / (1.0 - 2.0 * trim)
    raise ValueError(f"method must be one of {NOISE_METHODS}, got {method!r}")


def _range_m(rd: xr.DataArray) -> np.ndarray:
    if "range_m" in rd.coords:
        return np.asarray(rd.coords["range_m"].values, dtype=np.float64)
    return np.arange(rd.sizes["range"], dtype=np.float64)


def _doppler_bins(rd: xr.DataArray) -> np.ndarray:
    if "doppler" in rd.coords and rd.coords["doppler"].dtype.kind in "iu":
        return np.asarray(rd.coords["doppler"].values, dtype=np.int64)
    if "velocity_mps" in rd.coords:
        v = np.asarray(rd.coords["velocity_mps"].values, dtype=np.float64)
        return np.arange(v.size) - int(np.argmin(np.abs(v)))
    n = rd.sizes["doppler"]
    return np.arange(n) - n // 2


def noise_cell_mask(
    rd_power: xr.DataArray,
    *,
    exclude_range_m: Sequence[float] = (),
    guard_m: float = 1.0,
    exclude_zero_doppler_bins: int | None = 1,
    edge_fraction: float = 0.05,
) -> xr.DataArray:
    """(doppler, range) boolean mask of the cells the noise floor uses: not within ``guard_m``
    of any ``exclude_range_m`` (targets), not the zero-Doppler bin nor the
    ``exclude_zero_doppler_bins`` bins on each side of it (None: keep all Doppler bins), not in
    the lowest / highest ``edge_fraction`` of the range bins."""
    for dim in ("doppler", "range"):
        if dim not in rd_power.dims:
            raise ValueError(f"rd_power must have dims (..., doppler, range), got {rd_power.dims}")
    if not 0.0 <= edge_fraction < 0.5:
        raise ValueError(f"edge_fraction must be in [0, 0.5), got {edge_fraction!r}")
    if not np.isfinite(guard_m) or guard_m < 0:
        raise ValueError(f"guard_m must be a finite distance >= 0 m, got {guard_m!r}")
    if exclude_zero_doppler_bins is not None and (
        isinstance(exclude_zero_doppler_bins, bool) or int(exclude_zero_doppler_bins) < 0
    ):
        raise ValueError(
            f"exclude_zero_doppler_bins must be an integer >= 0, got {exclude_zero_doppler_bins!r}"
        )
    r = _range_m(rd_power)
    n_r = r.size
    keep_r = np.ones(n_r, dtype=bool)
    n_edge = int(np.ceil(edge_fraction * n_r))
    if n_edge:
        keep_r[:n_edge] = False
        keep_r[n_r - n_edge :] = False
    ex = np.atleast_1d(np.asarray(exclude_range_m, dtype=np.float64))
    if ex.size and not np.all(np.isfinite(ex)):
        raise ValueError(f"exclude_range_m must be finite ranges in m, got {exclude_range_m!r}")
    for rr in ex:
        keep_r &= np.abs(r - rr) > guard_m
    bins = _doppler_bins(rd_power)
    n_d = bins.size
    keep_d = (
        np.ones(n_d, bool)
        if exclude_zero_doppler_bins is None
        else np.abs(bins) > int(exclude_zero_doppler_bins)
    )
    # for a short Doppler axis never exclude everything
    if not keep_d.any():
        keep_d[:] = True
    mask = keep_d[:, None] & keep_r[None, :]
    if not mask.any():
        raise ValueError(
            "no noise cells left after the exclusions (exclude_range_m / guard_m / edge_fraction)"
        )
    return xr.DataArray(mask, dims=("doppler", "range"))


def _reduce(cells: np.ndarray, method: str, trim: float) -> np.ndarray:
    if method == "mean":
        return cells.mean(axis=-1)
    if method == "median":
        return np.median(cells, axis=-1)
    n = cells.shape[-1]
    lo = int(np.floor(trim * n))
    hi = n - lo
    part = np.sort(cells, axis=-1)[..., lo:hi]
    return part.mean(axis=-1)


def floor_db_of_cells(cells: np.ndarray, *, method: str, n_looks: int, trim: float = 0.1) -> np.ndarray:
    """Noise floor, dB (of the map's power unit), of the noise cells gathered on the last axis
    of ``cells`` (linear power, any leading dims): the estimator ``method`` over the cells,
    divided by its bias for ``n_looks``. What :func:`noise_floor_db` computes once it has
    picked the cells; for callers that cache the cells' positions. ValueError on NaN/inf."""
    if not np.all(np.isfinite(cells)):
        raise ValueError("rd_power contains NaN or infinite values in the noise cells")
    if method == "mean":  # float64 accumulation, as for a float64 map
        level = cells.mean(axis=-1, dtype=np.float64)
    else:
        level = _reduce(cells.astype(np.float64, copy=False), method, trim)
    value = level / estimator_bias(method, n_looks, trim)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(value)


def noise_floor_db(
    rd_power: xr.DataArray,
    *,
    method: str = "mean",
    exclude_range_m: Sequence[float] = (),
    guard_m: float = 1.0,
    exclude_zero_doppler_bins: int | None = 1,
    edge_fraction: float = 0.05,
    n_looks: int | None = None,
    trim: float = 0.1,
) -> xr.DataArray:
    """Noise floor per frame, dB (of the map's power unit): see the module docstring.

    ``rd_power`` is linear power (frame, doppler, range) or (doppler, range); ``n_looks``
    defaults to its ``n_looks`` attribute (channels integrated), else 1.
    """
    if not isinstance(rd_power, xr.DataArray):
        raise ValueError(
            f"rd_power must be an xarray.DataArray (doppler, range), got {type(rd_power).__name__}"
        )
    if method not in NOISE_METHODS:
        raise ValueError(f"method must be one of {NOISE_METHODS}, got {method!r}")
    if not 0.0 <= trim < 0.5:
        raise ValueError(f"trim must be in [0, 0.5), got {trim!r}")
    if rd_power.attrs.get("units") == "dB":
        raise ValueError("rd_power must be linear power, not dB (convert with 10 ** (x / 10))")
    looks = int(n_looks if n_looks is not None else rd_power.attrs.get("n_looks", 1))
    mask = noise_cell_mask(
        rd_power,
        exclude_range_m=exclude_range_m,
        guard_m=guard_m,
        exclude_zero_doppler_bins=exclude_zero_doppler_bins,
        edge_fraction=edge_fraction,
    )
    lead = [d for d in rd_power.dims if d not in ("doppler", "range")]
    arr = np.asarray(rd_power.transpose(*lead, "doppler", "range").values)
    if arr.dtype.kind != "f":
        arr = arr.astype(np.float64)
    cells = arr[..., mask.values]  # in the map's own dtype: one copy of the noise cells only
    db = floor_db_of_cells(cells, method=method, n_looks=looks, trim=trim)
    coords = {k: v for k, v in rd_power.coords.items() if set(v.dims) <= set(lead)}
    return xr.DataArray(
        db,
        dims=lead,
        coords=coords,
        name="noise_floor_db",
        attrs={
            "units": "dB",
            "long_name": "noise floor",
            "method": method,
            "n_looks": looks,
            "n_cells": int(mask.values.sum()),
        },
    )


_noise_floor = noise_floor_db


def average_noise_floor_db(per_frame_db: Any, how: str = "power", dim: str = "frame") -> Any:
    """Average per-frame floors (dB): ``how="power"`` averages linear power then converts to
    dB (the physics notes' convention); ``how="db"`` averages the dB values."""
    if how not in ("power", "db"):
        raise ValueError(f"how must be 'power' or 'db', got {how!r}")
    if isinstance(per_frame_db, xr.DataArray):
        if how == "db":
            out = per_frame_db.mean(dim)
        else:
            out = xr.apply_ufunc(power_mean_db, per_frame_db, input_core_dims=[[dim]], kwargs={"axis": -1})
        out.attrs = {"units": "dB", "long_name": f"noise floor averaged over {dim} ({how})"}
        return out
    arr = np.asarray(per_frame_db, dtype=np.float64)
    if how == "db":
        return float(arr.mean())
    return float(power_mean_db(arr))


def reference_snr_db(
    rd_power: xr.DataArray,
    range_m: Sequence[float] | float,
    *,
    noise_floor_db: xr.DataArray | None = None,
    search_bins: int = 2,
    doppler_bins: int | None = 1,
    **noise_kwargs: Any,
) -> xr.DataArray:
    """SNR of reference targets at known ranges, dB per (frame, target): the peak power within
    ``search_bins`` range bins of each range (and within ``doppler_bins`` of zero Doppler; None
    = all Doppler bins) over the frame's noise floor (computed with ``noise_kwargs`` if not
    given, excluding the targets' ranges)."""
    ranges = np.atleast_1d(np.asarray(range_m, dtype=np.float64))
    if ranges.size == 0 or not np.all(np.isfinite(ranges)):
        raise ValueError(f"range_m must be finite target ranges in m, got {range_m!r}")
    r = _range_m(rd_power)
    if np.any(ranges < r.min()) or np.any(ranges > r.max()):
        raise ValueError(
            f"range_m {ranges.tolist()} is outside the map's range axis [{r.min():.2f}, {r.max():.2f}] m"
        )
    if noise_floor_db is None:
        noise_kwargs.setdefault("exclude_range_m", tuple(ranges))
        noise_floor_db = _noise_floor(rd_power, **noise_kwargs)
    lead = [d for d in rd_power.dims if d not in ("doppler", "range")]
    arr = np.asarray(rd_power.transpose(*lead, "doppler", "range").values)
    bins = _doppler_bins(rd_power)
    dsel = np.ones(bins.size, bool) if doppler_bins is None else np.abs(bins) <= int(doppler_bins)
    peaks = []
    for rr in ranges:
        k = int(np.argmin(np.abs(r - rr)))
        lo, hi = max(0, k - int(search_bins)), min(r.size, k + int(search_bins) + 1)
        peaks.append(arr[..., dsel, lo:hi].max(axis=(-2, -1)).astype(np.float64))
    peak = np.stack(peaks, axis=-1)
    floor = np.asarray(noise_floor_db.values, dtype=np.float64)[..., None]
    snr = 10.0 * np.log10(peak) - floor
    coords = {k: v for k, v in rd_power.coords.items() if set(v.dims) <= set(lead)}
    coords["target"] = ("target", np.arange(ranges.size), {"units": "1"})
    coords["target_range_m"] = ("target", ranges, {"units": "m", "long_name": "reference target range"})
    return xr.DataArray(
        snr,
        dims=(*lead, "target"),
        coords=coords,
        name="reference_snr_db",
        attrs={"units": "dB", "long_name": "reference target SNR over the noise floor"},
    )
