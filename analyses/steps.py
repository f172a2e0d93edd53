"""Activation steps: frames grouped by how many interferers were on.

Every curve of the comparison (noise floor, SNR, range, detector behaviour) is a function of
the *step*, i.e. of the number of active interferers given per frame by the
``active_interferers`` coordinate (see :mod:`radarlab.datasets`). Frames whose count is
unknown (-1) are left out. The step with ``n_active == 0`` is the interference-free
reference; :class:`NoCleanStepError` says so when it is missing.

A step dataset has the dimension ``step`` with the integer coordinate ``n_active`` (sorted
ascending) and ``n_frames`` (frames averaged in that step).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from radarlab.datasets import UNKNOWN_INTERFERERS
from radarlab.errors import InputError
from radarlab.physics import power_mean_db

__all__ = [
    "NoCleanStepError",
    "baseline_step",
    "frame_steps",
    "per_step",
    "step_counts",
    "step_summary",
]


class NoCleanStepError(InputError):
    """The data have no frame with zero active interferers, so a rise cannot be taken
    relative to the interference-free state."""


def frame_steps(obj: xr.Dataset | xr.DataArray) -> xr.DataArray:
    """The ``active_interferers`` count of every frame whose count is known (int, dim frame).

    Raises :class:`InputError` when the coordinate is missing or no frame has a known count.
    """
    if "active_interferers" not in obj.coords:
        raise InputError(
            "the data have no 'active_interferers' coordinate",
            fix="open the recording through its session.toml so the activation plan is applied",
        )
    act = obj.coords["active_interferers"]
    if act.dims != ("frame",):
        raise InputError(f"'active_interferers' has dims {act.dims}, expected ('frame',)")
    # positional selection on the numpy values (``where(drop=True)`` gives the same frames, slowly)
    keep = np.flatnonzero(np.asarray(act.values) != UNKNOWN_INTERFERERS)
    known = act.isel(frame=keep).astype(np.int64)
    if known.size == 0:
        raise InputError(
            "no frame has a known number of active interferers",
            fix="add an [[activation]] plan to the session manifest",
        )
    return known


def step_counts(obj: xr.Dataset | xr.DataArray) -> np.ndarray:
    """Sorted distinct numbers of active interferers in the data (int array)."""
    return np.unique(frame_steps(obj).values)


def baseline_step(obj: xr.Dataset | xr.DataArray, baseline: str | int = "clean") -> int:
    """The ``n_active`` of the reference step.

    ``baseline="clean"`` requires a step with no interferer on (else :class:`NoCleanStepError`);
    ``"lowest"`` takes the step with the fewest active interferers; an int names the step.
    """
    counts = step_counts(obj)
    if baseline == "clean":
        if 0 not in counts:
            raise NoCleanStepError(
                f"no interference-free step: the fewest active interferers in any frame is {counts[0]}",
                fix="record some frames with every interferer off, or pass baseline='lowest'",
            )
        return 0
    if baseline == "lowest":
        return int(counts[0])
    if isinstance(baseline, int | np.integer) and not isinstance(baseline, bool):
        if int(baseline) not in counts:
            raise InputError(f"baseline step {baseline} is not one of the steps {counts.tolist()}")
        return int(baseline)
    raise ValueError(f"baseline must be 'clean', 'lowest' or an int, got {baseline!r}")


def per_step(da: xr.DataArray, reduce: Callable[[xr.DataArray], Any]) -> Any:
    """Apply ``reduce`` (a function of one step's frames, reducing dim ``frame``; it returns a
    DataArray, or a Dataset of several reductions at once) to every step.

    Returns the result (DataArray or Dataset, as ``reduce``) with dim ``step``, coord
    ``n_active`` (ascending) and ``n_frames``. Frames whose interferer count is unknown are
    left out.
    """
    steps = frame_steps(da)
    values = np.asarray(steps.values)
    # the step of every frame is taken once in numpy; each step's frames are then picked by
    # position (no xarray groupby, whose per-call set-up dominated for short reductions)
    positions = np.flatnonzero(np.asarray(da.coords["active_interferers"].values) != UNKNOWN_INTERFERERS)
    sel = da.isel(frame=positions).assign_coords(active_interferers=("frame", values))
    levels, inverse, n_frames = np.unique(values, return_inverse=True, return_counts=True)
    order = np.argsort(inverse, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(n_frames)])
    parts = [reduce(sel.isel(frame=order[bounds[k] : bounds[k + 1]])) for k in range(levels.size)]
    out = xr.concat(parts, dim=pd.Index(levels, name="active_interferers"))
    out = out.assign_coords(n_frames=("active_interferers", n_frames.astype(np.int64)))
    out = out.rename({"active_interferers": "step"})
    out = out.assign_coords(n_active=("step", out["step"].values.astype(np.int64)))
    out = out.drop_vars("step").assign_coords(step=np.arange(out.sizes["step"]))
    out["n_active"].attrs = {"units": "1", "long_name": "active interferers"}
    out["n_frames"].attrs = {"units": "1", "long_name": "frames in the step"}
    out["step"].attrs = {"units": "1"}
    # a DataArray's groupby(...).map puts ``step`` where ``frame`` was; a Dataset's does not
    return _step_where_frame_was(out, tuple(da.dims)) if isinstance(da, xr.DataArray) else out


def _step_where_frame_was(out: Any, frame_dims: tuple) -> Any:
    """Dims in the order of the input: ``step`` where ``frame`` was, the input's other dims in
    their order, dims the reduction added last (the order xarray's ``groupby(...).map`` gives)."""

    def axis(dim: Any) -> float:
        name = "frame" if dim == "step" else dim
        return frame_dims.index(name) if name in frame_dims else 1e6

    def ordered(v: Any) -> Any:
        dims = tuple(sorted(v.dims, key=axis))
        return v if dims == v.dims else v.transpose(*dims)

    if isinstance(out, xr.Dataset):
        return out.map(ordered, keep_attrs=True)
    return ordered(out)


def step_summary(maps: xr.Dataset, n_detections: np.ndarray | None = None) -> list[dict[str, Any]]:
    """The noise floor of a chain result per activation step (:func:`frame_steps`: the frames
    with the same number of active interferers), as JSON-ready rows: first and last frame
    number, frame count, active interferers, noise floor (dB power average and mean of dB),
    its rise over the step with none active (else the step with the fewest) in dB, detections
    per frame. Frames whose count is unknown form one row with ``active_interferers = -1``
    when no frame's count is known."""
    floor = np.asarray(maps["noise_floor_db"].values, dtype=np.float64)
    frames = np.asarray(maps["frame"].values)
    act = np.asarray(maps["active_interferers"].values) if "active_interferers" in maps.coords else None
    ndet = np.zeros(frames.size) if n_detections is None else np.asarray(n_detections, dtype=float)
    if frames.size == 0:
        return []
    if act is None or not np.any(act != UNKNOWN_INTERFERERS):
        groups = [(UNKNOWN_INTERFERERS, np.arange(frames.size))]
    else:
        groups = [(int(n), np.flatnonzero(act == n)) for n in np.unique(act[act != UNKNOWN_INTERFERERS])]
    steps = []
    for n, idx in groups:
        f = floor[idx]
        steps.append(
            {
                "first_frame": int(frames[idx[0]]),
                "last_frame": int(frames[idx[-1]]),
                "n_frames": int(idx.size),
                "active_interferers": n,
                "noise_floor_db": float(power_mean_db(f)),
                "noise_floor_db_avg_of_db": float(np.mean(f)),
                "detections_per_frame": float(np.mean(ndet[idx])),
            }
        )
    ref = next((st for st in steps if st["active_interferers"] == 0), steps[0])
    for st in steps:
        st["rise_db"] = st["noise_floor_db"] - ref["noise_floor_db"]
    return steps
