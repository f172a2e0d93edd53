"""Probability of detection and false detections per activation step.

Inputs are per-frame outcomes of associating a detection list with the session's reference
targets (:mod:`analyses.association`): ``detected`` (frame, target) booleans and
``n_false`` (frame) counts of detections that belong to no reference target. Outputs are per
step (:mod:`analyses.steps`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from analyses.steps import per_step

__all__ = [
    "binomial_se",
    "cluster_rate_se",
    "detection_rate_steps",
    "false_detections_steps",
    "wilson_interval",
]

_Z95 = 1.959963984540054


def binomial_se(rate: np.ndarray | xr.DataArray, n: np.ndarray | xr.DataArray) -> np.ndarray | xr.DataArray:
    """Binomial standard error sqrt(p (1 - p) / n) of a rate ``p`` measured on ``n`` independent
    frames (same units as ``p``: a fraction in [0, 1]; NaN where n < 1). Zero at p = 0 or 1:
    read it with :func:`wilson_interval`, which is not."""
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.sqrt(rate * (1.0 - rate) / n)
    return xr.where(n >= 1, se, np.nan) if isinstance(se, xr.DataArray) else np.where(n >= 1, se, np.nan)


def wilson_interval(rate: np.ndarray, n: np.ndarray, z: float = _Z95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval (default 95 %) of a rate measured on ``n`` frames: (low, high)
    fractions, honest at 0 % and 100 % where the binomial SE is zero."""
    p = np.asarray(rate, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        den = 1.0 + z**2 / n
        centre = (p + z**2 / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)


def cluster_rate_se(hits: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Standard error of a rate sum(hits) / sum(frames) measured on independent *units* (e.g.
    the twin's chunks, whose frames share one draw and are not independent): ``hits``
    (unit, ...) detections per unit, ``frames`` (unit,) frames per unit; ratio-estimator
    (linearised) error, a fraction; NaN with fewer than 2 units."""
    hits = np.asarray(hits, dtype=float)
    m = np.asarray(frames, dtype=float).reshape((-1,) + (1,) * (hits.ndim - 1))
    k = hits.shape[0]
    if k < 2:
        return np.full(hits.shape[1:], np.nan)
    p = hits.sum(axis=0) / m.sum()
    resid = hits - p * m
    return np.sqrt((resid**2).sum(axis=0) / (k * (k - 1))) / m.mean()


def detection_rate_steps(detected: xr.DataArray, *, target_dim: str = "target") -> xr.DataArray:
    """Fraction of a step's frames in which each target was detected (step, target), 1."""
    if set(detected.dims) != {"frame", target_dim}:
        raise ValueError(f"detected must have dims ('frame', '{target_dim}'), got {detected.dims}")
    rate = per_step(detected.astype(float), lambda x: x.mean("frame"))
    return rate.transpose("step", target_dim).assign_attrs(units="1", long_name="detection rate")


def false_detections_steps(n_false: xr.DataArray) -> xr.Dataset:
    """Per step: mean false detections per frame, their standard deviation, its standard error
    (SD / sqrt(frames), NaN for one frame) and the fraction of frames with at least one false
    detection."""
    if n_false.dims != ("frame",):
        raise ValueError(f"n_false must have the single dim 'frame', got {n_false.dims}")
    n = n_false.astype(float)

    def stats(x: xr.DataArray) -> xr.Dataset:
        return xr.Dataset(
            {
                "false_per_frame": x.mean("frame"),
                "false_per_frame_std": x.std("frame"),
                "false_per_frame_se": x.std("frame", ddof=1) / np.sqrt(x.sizes["frame"]),
                "frames_with_false": (x > 0).mean("frame"),
            }
        )

    out = per_step(n, stats)  # one pass over the steps for all four
    out["false_per_frame"].attrs.update({"units": "1", "long_name": "false detections per frame"})
    out["false_per_frame_std"].attrs.update({"units": "1"})
    out["false_per_frame_se"].attrs.update(
        {
            "units": "1",
            "long_name": "standard error of the false detections per frame",
        }
    )
    out["frames_with_false"].attrs.update(
        {"units": "1", "long_name": "fraction of frames with a false detection"}
    )
    return out
