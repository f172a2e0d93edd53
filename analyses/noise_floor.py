"""Noise-floor rise against the number of active interferers.

Input: the per-frame noise floor in dB (dim ``frame``, coordinate ``active_interferers``), as
the chain's :func:`radarlab.chain.pipeline.process` writes it (``noise_floor_db``). Output, per
activation step (:mod:`analyses.steps`): the step's floor, the spread of its frames, and the
rise over the reference step.

Averaging across frames follows ``docs/physics.md``: by default the **power**
(linear) is averaged and converted to dB (``how="power"``); ``how="db"`` averages the dB
values instead, which gives a lower rise when most frames are hit by nothing. The method used
is stored in the ``averaging`` attribute of the result.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from analyses.steps import baseline_step, per_step
from radarlab.physics import power_mean_db

__all__ = ["average_db", "noise_floor_steps"]

AVERAGING = ("power", "db")


def average_db(values_db: xr.DataArray, dim: str = "frame", how: str = "power") -> xr.DataArray:
    """Average dB values over ``dim``: power mean converted to dB (``how="power"``) or the
    plain mean of the dB values (``how="db"``). NaNs are skipped."""
    if how not in AVERAGING:
        raise ValueError(f"how must be one of {AVERAGING}, got {how!r}")
    if how == "db":
        return values_db.mean(dim, skipna=True)
    return xr.apply_ufunc(
        power_mean_db, values_db, input_core_dims=[[dim]], kwargs={"axis": -1, "skipna": True}
    )


def _mean_se_db(values_db: xr.DataArray, how: str) -> xr.DataArray:
    """Standard error (dB) of a power mean (delta method) or of a mean of dB values, over frames."""
    n = np.isfinite(values_db).sum("frame")
    if how == "db":
        return values_db.std("frame", ddof=1, skipna=True) / np.sqrt(n.where(n > 1))
    lin = 10.0 ** (values_db / 10.0)
    return (
        10.0
        / np.log(10.0)
        * lin.std("frame", ddof=1, skipna=True)
        / np.sqrt(n.where(n > 1))
        / lin.mean("frame", skipna=True)
    )


def noise_floor_steps(
    noise_floor_db: xr.DataArray,
    *,
    how: str = "power",
    baseline: str | int = "clean",
) -> xr.Dataset:
    """Per-step noise floor, spread and rise, dB.

    ``noise_floor_db``: per-frame floor in dB with the ``active_interferers`` coordinate.
    ``how``: ``"power"`` (default) or ``"db"`` averaging across the frames of a step.
    ``baseline``: reference step for the rise (see :func:`analyses.steps.baseline_step`;
    ``"clean"`` raises :class:`analyses.steps.NoCleanStepError` when no frame is free of
    interference).

    Returns a Dataset with dim ``step`` (coords ``n_active``, ``n_frames``) holding
    ``noise_floor_db`` (averaged as ``how`` says; dB re whatever the per-frame floor is re, its
    ``reference`` attribute), ``noise_floor_se_db`` (its standard error), ``noise_floor_std_db``
    (standard deviation of the per-frame dB values), ``noise_floor_min_db``/``noise_floor_max_db`` and
    ``noise_rise_db`` (floor minus the reference step's floor).
    """
    if noise_floor_db.dims != ("frame",):
        raise ValueError(f"noise_floor_db must have the single dim 'frame', got {noise_floor_db.dims}")
    ref = baseline_step(noise_floor_db, baseline)

    def stats(x: xr.DataArray) -> xr.Dataset:
        return xr.Dataset(
            {
                "noise_floor_db": average_db(x, "frame", how),
                "noise_floor_std_db": x.std("frame", skipna=True),
                "noise_floor_min_db": x.min("frame", skipna=True),
                "noise_floor_max_db": x.max("frame", skipna=True),
                "noise_floor_se_db": _mean_se_db(x, how),
            }
        )

    out = per_step(noise_floor_db, stats)  # one pass over the steps for all five
    out["noise_floor_db"].attrs.update({"units": "dB", "long_name": f"noise floor ({how}-averaged)"})
    out["noise_floor_std_db"].attrs.update(
        {"units": "dB", "long_name": "spread of the per-frame floor (1 sigma)"}
    )
    out["noise_floor_min_db"].attrs.update({"units": "dB"})
    out["noise_floor_max_db"].attrs.update({"units": "dB"})
    out["noise_floor_se_db"].attrs.update(
        {
            "units": "dB",
            "long_name": "standard error of the step's floor (frames independent)",
        }
    )
    # variables in the order they always had (the standard error was added last)
    out = out[
        [
            "noise_floor_db",
            "noise_floor_std_db",
            "noise_floor_min_db",
            "noise_floor_max_db",
            "noise_floor_se_db",
        ]
    ]
    ref_floor = out["noise_floor_db"].where(out["n_active"] == ref, drop=True).item()
    out["noise_rise_db"] = (out["noise_floor_db"] - ref_floor).assign_attrs(
        units="dB",
        reference=f"the floor of the step with {ref} active",
        long_name=f"noise-floor rise over the step with {ref} active",
    )
    if "reference" in noise_floor_db.attrs:
        out["noise_floor_db"].attrs["reference"] = noise_floor_db.attrs["reference"]
    out.attrs = {"averaging": how, "baseline_n_active": int(ref)}
    return out
