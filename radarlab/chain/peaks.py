"""Peak grouping: keep the detected cells that are local maxima among detected cells."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.ndimage as ndi

__all__ = ["group_peaks"]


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
