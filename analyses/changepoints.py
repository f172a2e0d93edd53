"""Activation steps proposed from the noise floor: change points of the per-frame floor (dB).

When the operator switches interferers on one by one, the floor of the host radar rises in
steps. :func:`detect_steps` finds the frames where the floor's level changes, by penalised
least squares over piecewise-constant levels (optimal partitioning with PELT pruning, exact
for that cost, near-linear time), on the series after a 3-frame running median (an isolated
interfered frame is a spike, not a step). The noise of the floor is estimated robustly from
the first differences (MAD), and a change is kept only when it is at least ``min_step_db`` and
each level lasts ``min_frames`` frames.

Limits: a change is found where the floor *level* changes. Interference that hits only some
frames of a step (sparse collisions, as in the bundled sessions, where 0 to 4 of the 17 to 19
frames of each step are hit and the first hit comes 1 to 6 frames after the step starts) does
not move the level, and no detector on the floor can place such a step to the frame; the
operator's marks are the plan there, the detector's proposals are shown beside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from radarlab.errors import InputError

__all__ = ["Step", "detect_steps", "robust_sigma_db", "steps_of_recording"]


@dataclass(frozen=True)
class Step:
    """A change of the floor: from ``start_frame`` (position in the series) on, the level is
    ``level_db`` (dB), ``delta_db`` above the previous level (negative: a fall)."""

    start_frame: int
    level_db: float
    delta_db: float


def robust_sigma_db(x: np.ndarray) -> float:
    """Standard deviation of the frame-to-frame noise of a series (MAD of first differences
    / sqrt 2; steps and spikes barely move it), dB."""
    d = np.diff(np.asarray(x, float))
    d = d[np.isfinite(d)]
    if d.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def _running_median3(x: np.ndarray) -> np.ndarray:
    if x.size < 3:
        return x.copy()
    y = x.copy()
    y[1:-1] = np.median(np.stack([x[:-2], x[1:-1], x[2:]]), axis=0)
    return y


def _pelt(x: np.ndarray, penalty: float, min_size: int) -> list[int]:
    """Change positions minimising sum of squared deviations from segment means + penalty
    per change (PELT: Killick et al. 2012), every segment at least ``min_size`` long."""
    n = x.size
    s1 = np.concatenate([[0.0], np.cumsum(x)])
    s2 = np.concatenate([[0.0], np.cumsum(x * x)])

    def cost(a: np.ndarray, b: int) -> np.ndarray:
        m = b - a
        return s2[b] - s2[a] - (s1[b] - s1[a]) ** 2 / m

    f = np.full(n + 1, np.inf)
    f[0] = -penalty
    last = np.zeros(n + 1, np.int64)
    candidates = np.array([0], np.int64)
    for t in range(min_size, n + 1):
        ok = candidates[t - candidates >= min_size]
        vals = f[ok] + cost(ok, t) + penalty
        k = int(np.argmin(vals))
        f[t] = vals[k]
        last[t] = ok[k]
        # prune the start positions that can never be optimal again (PELT, K = 0)
        young = t - candidates < min_size
        keep = young.copy()
        keep[~young] = f[candidates[~young]] + cost(candidates[~young], t) <= f[t]
        candidates = np.append(candidates[keep], t - min_size + 1)
    cps = []
    t = n
    while t > 0:
        t = int(last[t])
        if t > 0:
            cps.append(t)
    return sorted(set(cps))


def detect_steps(
    floor_db: np.ndarray,
    *,
    min_step_db: float = 0.5,
    min_frames: int = 3,
    sigma_db: float | None = None,
    penalty_factor: float = 3.0,
) -> list[Step]:
    """Steps of a per-frame floor series (dB; NaN frames are bridged by their neighbours).

    The penalty per change is ``penalty_factor * 2 * sigma^2 * ln(n)`` (sigma: ``sigma_db`` or
    :func:`robust_sigma_db`); after the fit, neighbouring levels closer than ``min_step_db``
    are merged. Returns the steps in order; the level before the first is the series' start.
    """
    x = np.asarray(floor_db, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"floor_db must be one series per frame, got shape {x.shape}")
    n = x.size
    if n < 2 * min_frames:
        return []
    good = np.isfinite(x)
    if not good.any():
        return []
    if not good.all():
        idx = np.arange(n)
        x = np.interp(idx, idx[good], x[good])
    y = _running_median3(x)
    sigma = robust_sigma_db(x) if sigma_db is None else float(sigma_db)
    sigma = max(sigma, 1e-3)
    penalty = penalty_factor * 2.0 * sigma**2 * np.log(n)
    cps = _pelt(y, penalty, min_frames)
    # merge changes too small to be an activation step
    changed = True
    while changed and cps:
        changed = False
        bounds = [0, *cps, n]
        levels = [float(np.median(x[a:b])) for a, b in zip(bounds[:-1], bounds[1:])]
        deltas = np.abs(np.diff(levels))
        k = int(np.argmin(deltas))
        if deltas[k] < min_step_db:
            del cps[k]
            changed = True
    bounds = [0, *cps, n]
    levels = [float(np.median(x[a:b])) for a, b in zip(bounds[:-1], bounds[1:])]
    return [Step(int(c), levels[i + 1], levels[i + 1] - levels[i]) for i, c in enumerate(cps)]


def steps_of_recording(floor: xr.DataArray, **kwargs: float) -> list[dict[str, float | int]]:
    """Proposed steps of a chain result's ``noise_floor_db`` (dim frame), with the frame
    *numbers* of the recording: ``start_frame``, ``level_db``, ``delta_db``."""
    if floor.dims != ("frame",):
        raise InputError(f"noise_floor_db has dims {floor.dims}, expected ('frame',)")
    frames = np.asarray(floor["frame"].values, dtype=np.int64)
    steps = detect_steps(np.asarray(floor.values, float), **kwargs)
    return [
        {"start_frame": int(frames[s.start_frame]), "level_db": s.level_db, "delta_db": s.delta_db}
        for s in steps
    ]
