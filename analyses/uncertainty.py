"""Statistical uncertainty of the per-step curves: a bootstrap over the frames of each step.

A step's rise (or loss) is a statistic of its frames against the reference step's frames. Both
sets are resampled with replacement, independently (they are different frames), the statistic
is recomputed, and the spread of the resampled differences gives the standard error (``se``)
and a percentile interval (``lo``, ``hi``; ``confidence`` 0.95 by default). Every draw comes
from the ``numpy.random.Generator`` passed in, so the same seed gives the same intervals.

Applied to a recording, the standard error says how well its few frames per step pin the
expected value down; applied to the simulated twin it is the twin's Monte Carlo error. The
bootstrap only knows the frames it is given, and treats them as independent: a step where no
interferer happened to hit the host in any frame gets a small interval around a rise near
0 dB, and frames of one recording share the interferers' timing draw. So the simulated twin,
which draws a new scene for every recording-length chunk of frames, gets its errors from the
chunk means instead (:func:`chunk_errors`), and the spread of one chunk's estimate says how far
a recording of that length scatters; the agreement (:mod:`analyses.agreement`) takes the
measurement's error as the larger of its bootstrap error and that spread.
"""

from __future__ import annotations

from collections.abc import Callable
from warnings import catch_warnings, simplefilter

import numpy as np
import xarray as xr

from analyses.steps import frame_steps
from radarlab.physics import power_mean_db

__all__ = [
    "DEFAULT_BOOTSTRAP",
    "bootstrap_steps",
    "chunk_errors",
    "mean_db_statistic",
    "power_mean_db_statistic",
    "unit_bootstrap_rates",
]

#: Bootstrap resamples per step.
DEFAULT_BOOTSTRAP = 1000

Statistic = Callable[[np.ndarray], np.ndarray]


def power_mean_db_statistic(x_db: np.ndarray) -> np.ndarray:
    """10 log10 of the mean power over axis 1 of ``(resample, frame, ...)`` dB values (NaN skipped)."""
    return np.asarray(power_mean_db(x_db, axis=1, skipna=True))


def mean_db_statistic(x_db: np.ndarray) -> np.ndarray:
    """Mean of the dB values over axis 1 (NaN skipped; all-NaN gives NaN)."""
    finite = np.isfinite(x_db)
    n = finite.sum(axis=1)
    total = np.where(finite, x_db, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def bootstrap_steps(
    values_db: xr.DataArray,
    *,
    statistic: Statistic,
    baseline_n_active: int,
    rng: np.random.Generator,
    n_boot: int = DEFAULT_BOOTSTRAP,
    confidence: float = 0.95,
    sign: float = 1.0,
    name: str = "value",
) -> xr.Dataset:
    """Bootstrap standard error and interval of ``sign * (statistic(step) - statistic(reference))``
    per activation step, dB.

    ``values_db``: per-frame values with dim ``frame`` first (any further dims, e.g. ``target``,
    are kept) and the ``active_interferers`` coordinate; ``statistic`` maps ``(resample, frame,
    ...)`` arrays to ``(resample, ...)``; ``sign=-1`` gives a loss (reference minus step).
    Returns ``{name}_se_db``, ``{name}_lo_db``, ``{name}_hi_db`` with dim ``step`` (coords
    ``n_active``, ``n_frames``, as :func:`analyses.steps.per_step`) plus the other dims. The
    reference step itself has zero error by definition (its rise is 0 dB exactly).
    """
    if n_boot < 2:
        raise ValueError(f"n_boot must be at least 2, got {n_boot!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    if values_db.dims[0] != "frame":
        raise ValueError(f"values_db must have 'frame' as its first dim, got {values_db.dims}")
    steps = frame_steps(values_db)
    sel = values_db.sel(frame=steps["frame"].values)
    x = np.asarray(sel.values, dtype=np.float64)
    counts = steps.values
    levels = np.unique(counts)
    rest = sel.dims[1:]

    def resampled(rows: np.ndarray) -> np.ndarray:
        idx = rng.integers(0, rows.size, size=(n_boot, rows.size))
        return statistic(x[rows][idx])

    ref_rows = np.flatnonzero(counts == baseline_n_active)
    ref = resampled(ref_rows) if ref_rows.size else None
    se, lo, hi, n_frames = [], [], [], []
    alpha = (1.0 - confidence) / 2.0
    for n in levels:
        rows = np.flatnonzero(counts == n)
        n_frames.append(rows.size)
        if ref is None or n == baseline_n_active:
            fill = 0.0 if ref is not None else np.nan
            shape = x.shape[1:]
            se.append(np.full(shape, fill))
            lo.append(np.full(shape, fill))
            hi.append(np.full(shape, fill))
            continue
        diff = sign * (resampled(rows) - ref)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(diff).sum(axis=0) >= 2
            se.append(
                np.where(ok, np.nanstd(np.where(np.isfinite(diff), diff, np.nan), axis=0, ddof=1), np.nan)
            )
            q = np.nanquantile(np.where(np.isfinite(diff), diff, np.nan), [alpha, 1.0 - alpha], axis=0)
        lo.append(np.where(ok, q[0], np.nan))
        hi.append(np.where(ok, q[1], np.nan))
    coords = {
        "step": np.arange(levels.size),
        "n_active": ("step", levels.astype(np.int64), {"units": "1", "long_name": "active interferers"}),
        "n_frames": ("step", np.asarray(n_frames, dtype=np.int64), {"units": "1"}),
    }
    for d in rest:
        for cname, c in sel.coords.items():
            if c.dims == (d,):
                coords[cname] = c
    dims = ("step", *rest)
    pct = f"{confidence:.0%}"
    return xr.Dataset(
        {
            f"{name}_se_db": (dims, np.asarray(se), {"units": "dB", "long_name": "bootstrap standard error"}),
            f"{name}_lo_db": (dims, np.asarray(lo), {"units": "dB", "long_name": f"{pct} interval, low end"}),
            f"{name}_hi_db": (
                dims,
                np.asarray(hi),
                {"units": "dB", "long_name": f"{pct} interval, high end"},
            ),
        },
        coords=coords,
        attrs={"n_boot": int(n_boot), "confidence": float(confidence)},
    )


def chunk_errors(
    values_db: xr.DataArray,
    chunk: np.ndarray,
    *,
    how: str,
    baseline_n_active: int,
    name: str = "value",
) -> xr.Dataset:
    """Errors of a step's rise (or loss) from independent *chunks* of frames, dB.

    Frames of one chunk share their interferers' timing draw (a simulated twin builds a new
    scene per chunk), so they are not independent; chunk means are. ``values_db``: per-frame
    values (dim ``frame`` first, coordinate ``active_interferers``); ``chunk``: the chunk id of
    every frame; ``how``: "power" (mean of linear power) or "db" (mean of the dB values). Per
    step (and further dims) returns ``{name}_se_db``, the standard error of the step's estimate
    from the spread of its chunk means (delta method for power), and ``{name}_recording_sd_db``,
    the spread of the estimate one chunk gives: what a recording of one chunk's length scatters
    by around the expectation (step and reference chunk independent). The reference step has 0.
    """
    if how not in ("power", "db"):
        raise ValueError(f"how must be 'power' or 'db', got {how!r}")
    steps = frame_steps(values_db)
    sel = values_db.sel(frame=steps["frame"].values)
    x = np.asarray(sel.values, dtype=np.float64)
    chunk = np.asarray(chunk)[np.searchsorted(values_db["frame"].values, steps["frame"].values)]
    counts = steps.values
    levels = np.unique(counts)

    def chunk_means(rows: np.ndarray) -> np.ndarray:
        ids = np.unique(chunk[rows])
        vals = x[rows]
        lin = 10.0 ** (vals / 10.0) if how == "power" else vals
        with catch_warnings():
            simplefilter("ignore", RuntimeWarning)
            return np.stack([np.nanmean(lin[chunk[rows] == c], axis=0) for c in ids])

    def spread(means: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(SE of the mean in dB, SD of one chunk's estimate in dB, n chunks)"""
        with catch_warnings():
            simplefilter("ignore", RuntimeWarning)
            k = np.isfinite(means).sum(axis=0)
            if how == "power":
                mean = np.nanmean(means, axis=0)
                se = 10.0 / np.log(10.0) * np.nanstd(means, axis=0, ddof=1) / np.sqrt(k) / mean
                sd = np.nanstd(10.0 * np.log10(means), axis=0, ddof=1)
            else:
                se = np.nanstd(means, axis=0, ddof=1) / np.sqrt(k)
                sd = np.nanstd(means, axis=0, ddof=1)
        return se, sd, k

    ref_rows = np.flatnonzero(counts == baseline_n_active)
    r_se, r_sd, _ = spread(chunk_means(ref_rows)) if ref_rows.size else (np.nan, np.nan, 0)
    se_out, sd_out, n_frames = [], [], []
    for n in levels:
        rows = np.flatnonzero(counts == n)
        n_frames.append(rows.size)
        if n == baseline_n_active:
            se_out.append(np.zeros(x.shape[1:]))
            sd_out.append(np.zeros(x.shape[1:]))
            continue
        se, sd, _ = spread(chunk_means(rows))
        se_out.append(np.sqrt(se**2 + np.square(r_se)))
        sd_out.append(np.sqrt(sd**2 + np.square(r_sd)))
    coords = {
        "step": np.arange(levels.size),
        "n_active": ("step", levels.astype(np.int64), {"units": "1", "long_name": "active interferers"}),
        "n_frames": ("step", np.asarray(n_frames, dtype=np.int64), {"units": "1"}),
    }
    rest = sel.dims[1:]
    for d in rest:
        for cname, c in sel.coords.items():
            if c.dims == (d,):
                coords[cname] = c
    dims = ("step", *rest)
    return xr.Dataset(
        {
            f"{name}_se_db": (
                dims,
                np.asarray(se_out),
                {"units": "dB", "long_name": "Monte Carlo standard error from independent chunks"},
            ),
            f"{name}_recording_sd_db": (
                dims,
                np.asarray(sd_out),
                {"units": "dB", "long_name": "spread of one recording-length estimate"},
            ),
        },
        coords=coords,
    )


def unit_bootstrap_rates(
    flags: np.ndarray,
    step_index: np.ndarray,
    unit: np.ndarray,
    *,
    n_steps: int,
    rng: np.random.Generator,
    n_boot: int = DEFAULT_BOOTSTRAP,
) -> np.ndarray:
    """Bootstrap replicas of per-step detection rates, resampling independent *units* within
    each step: frames for a recording, chunks (frames sharing one draw) for the simulated twin.

    ``flags``: (frame, target) booleans (detected); ``step_index``: (frame,) the step of each
    frame, 0 .. ``n_steps`` - 1; ``unit``: (frame,) the unit id of each frame. Returns
    (n_boot, step, target) rates (fractions): per replica, the detections of the drawn units
    over their frames. A step without frames gives NaN.
    """
    flags = np.asarray(flags, dtype=float)
    if flags.ndim != 2:
        raise ValueError(f"flags must be (frame, target), got shape {flags.shape}")
    out = np.full((n_boot, n_steps, flags.shape[1]), np.nan)
    for s in range(n_steps):
        rows = np.flatnonzero(np.asarray(step_index) == s)
        if rows.size == 0:
            continue
        ids, inverse = np.unique(np.asarray(unit)[rows], return_inverse=True)
        hits = np.zeros((ids.size, flags.shape[1]))
        np.add.at(hits, inverse, flags[rows])
        frames = np.bincount(inverse, minlength=ids.size).astype(float)
        draw = rng.integers(0, ids.size, size=(n_boot, ids.size))
        out[:, s, :] = hits[draw].sum(axis=1) / frames[draw].sum(axis=1)[:, None]
    return out
