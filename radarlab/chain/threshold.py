"""Fixed-threshold detection, the way a deployed radar is set up: a level in dB, or a level
calibrated once as ``margin_db`` above a reference (clean) noise floor and then left alone."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["calibrate_fixed_threshold", "fixed_threshold"]


def calibrate_fixed_threshold(noise_floor_db: Any, margin_db: float) -> float:
    """The fixed detection level, dB: the reference noise floor (dB; several values are
    power-averaged) plus ``margin_db``."""
    floor = np.asarray(noise_floor_db, dtype=np.float64)
    if floor.size == 0 or not np.all(np.isfinite(floor)):
        raise ValueError(f"noise_floor_db must be finite dB values, got {noise_floor_db!r}")
    if not math.isfinite(margin_db):
        raise ValueError(f"margin_db must be a finite number of dB, got {margin_db!r}")
    ref = 10.0 * math.log10(float(np.mean(10.0 ** (floor / 10.0))))
    return ref + float(margin_db)


def fixed_threshold(power_db: Any, level_db: float) -> np.ndarray:
    """Boolean mask of the cells of ``power_db`` (dB) above ``level_db`` (dB)."""
    if (
        isinstance(level_db, bool)
        or not isinstance(level_db, int | float | np.floating)
        or not math.isfinite(level_db)
    ):
        raise ValueError(f"level_db must be a finite number of dB, got {level_db!r}")
    arr = np.asarray(power_db)
    if np.any(np.isnan(arr)):
        raise ValueError("power_db contains NaN values")
    return arr > level_db
