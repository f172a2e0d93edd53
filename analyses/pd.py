"""Probability of detection and false detections per activation step.

Inputs are per-frame outcomes of associating a detection list with the session's reference
targets (:mod:`analyses.association`): ``detected`` (frame, target) booleans and
``n_false`` (frame) counts of detections that belong to no reference target. Outputs are per
step (:mod:`analyses.steps`).
"""

from __future__ import annotations

import xarray as xr

from analyses.steps import per_step

__all__ = ["detection_rate_steps", "false_detections_steps"]


def detection_rate_steps(detected: xr.DataArray, *, target_dim: str = "target") -> xr.DataArray:
    """Fraction of a step's frames in which each target was detected (step, target), 1."""
    if set(detected.dims) != {"frame", target_dim}:
        raise ValueError(f"detected must have dims ('frame', '{target_dim}'), got {detected.dims}")
    rate = per_step(detected.astype(float), lambda x: x.mean("frame"))
    return rate.transpose("step", target_dim).assign_attrs(units="1", long_name="detection rate")


def false_detections_steps(n_false: xr.DataArray) -> xr.Dataset:
    """Per step: mean false detections per frame, their standard deviation and the fraction
    of frames with at least one false detection."""
    if n_false.dims != ("frame",):
        raise ValueError(f"n_false must have the single dim 'frame', got {n_false.dims}")
    n = n_false.astype(float)
    return xr.Dataset(
        {
            "false_per_frame": per_step(n, lambda x: x.mean("frame")).assign_attrs(
                units="1", long_name="false detections per frame"
            ),
            "false_per_frame_std": per_step(n, lambda x: x.std("frame")).assign_attrs(units="1"),
            "frames_with_false": per_step(n, lambda x: (x > 0).mean("frame")).assign_attrs(
                units="1", long_name="fraction of frames with a false detection"
            ),
        }
    )
