"""Peak grouping: keep the detected cells that are local maxima among detected cells, as a
mask (:func:`group_peaks`, any axes) or as the indices of a (frame, doppler, range) map's peaks
(:func:`peak_cells`, the same rule visiting only the detected cells; tested equal)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.ndimage as ndi

__all__ = ["group_peaks", "peak_cells"]


def group_peaks(
    mask: Any, power: Any, *, axes: Sequence[int] = (-2, -1), wrap: Sequence[bool] | None = None
) -> np.ndarray:
    """Detected cells that hold the largest ``power`` in their 3x3 neighbourhood (3 cells for
    a single axis) of detected cells. ``wrap``: circular axes (default: the first of two axes,
    the Doppler axis). Returns a boolean mask with the shape of ``mask``."""
    m = np.asarray(mask, dtype=bool)
    p = np.asarray(power)
    if m.shape != p.shape:
        raise ValueError(f"mask shape {m.shape} does not match power shape {p.shape}")
    ax = tuple(a % m.ndim for a in axes)
    if len(ax) > m.ndim:
        raise ValueError(f"axes {tuple(axes)} do not fit a {m.ndim}-D mask")
    wraps = wrap if wrap is not None else ((True, False) if len(ax) == 2 else (False,))
    size = [1] * m.ndim
    modes = ["nearest"] * m.ndim
    for a, w in zip(ax, wraps):
        size[a] = 3
        modes[a] = "wrap" if w else "constant"
    # float maps keep their dtype (the max is exact either way), anything else goes to float64
    masked = np.where(m, p if p.dtype.kind == "f" else p.astype(np.float64), -np.inf)
    local_max = ndi.maximum_filter(masked, size=size, mode=modes, cval=-np.inf)
    return m & (masked >= local_max)


def peak_cells(mask: np.ndarray, power: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices (frame, doppler, range) of the peaks of a (frame, doppler, range) detection
    ``mask`` on the linear ``power`` map: exactly the cells that
    :func:`radarlab.chain.peaks.group_peaks` keeps with ``axes=(-2, -1)`` (a detected cell
    holding the largest power among the detected cells of its 3x3 neighbourhood, Doppler
    circular, range edges open), in C order.

    Only the detected cells are visited (the masks are sparse), so the cost follows the
    number of detections rather than the map's size."""
    if mask.shape != power.shape or mask.ndim != 3:
        raise ValueError(
            f"mask {mask.shape} and power {power.shape} must be the same (frame, doppler, range)"
        )
    n_dop, n_rng = mask.shape[1:]
    flat_mask = mask.reshape(-1)
    flat_power = power.reshape(-1)
    cell = np.flatnonzero(flat_mask)  # detected cells, C order (as np.nonzero gives them)
    fd, r = np.divmod(cell, n_rng)
    f, d = np.divmod(fd, n_dop)
    value = flat_power[cell]
    best = value.copy()
    for dd in (-1, 0, 1):
        # the neighbouring Doppler row (circular), as a flat offset to the row start
        row = (f * n_dop + (d + dd) % n_dop) * n_rng
        for dr in (-1, 0, 1):
            if dd == 0 and dr == 0:
                continue
            rn = r + dr
            inside = (rn >= 0) & (rn < n_rng)
            other = row + np.clip(rn, 0, n_rng - 1)
            neighbour = np.where(inside & flat_mask[other], flat_power[other], -np.inf)
            np.maximum(best, neighbour, out=best)
    keep = value >= best
    return f[keep], d[keep], r[keep]
