"""Activation steps proposed from a recording: change points of the per-frame noise floor (dB)
and of the fraction of frames that show collisions.

When the operator switches interferers on one by one, what the host radar receives changes in
one of two ways, and :func:`detect_steps` looks for both:

level
    the floor's level moves (an interferer whose chirps cross the host's IF band in every
    frame, or a change of the receiver): penalised least squares over piecewise-constant
    levels (optimal partitioning with PELT pruning, exact for that cost, near-linear time) on
    the floor after a 3-frame running median, once over the frames without collisions and
    once over the frames in continuous interference (hit, with more than half of the
    ``2 * min_frames + 1`` frames around them hit); a mix of the two has no level, and the
    floor of sparse collisions follows their random overlap, not the set-up. The noise of
    each series is estimated robustly from its first differences (MAD); a change is kept when
    it is at least ``min_step_db`` and every level lasts ``min_frames`` frames.
collisions
    the interference is sparse: an interferer whose frame timing drifts against the host's
    hits only some frames, and the others are untouched, so the floor's *level* does not move
    (the bundled sessions: 0 to 15 of the 45 frames of a step are hit). What changes is the
    fraction of frames with a collision. A frame is *hit* when the chain's burst detector
    (:func:`radarlab.chain.bursts.detect_bursts`, per chirp and sample) found an interference
    burst in it, or when its floor is an excursion: more than ``k_sigma`` robust sigmas above
    the centred running median over ``2 * min_frames + 1`` frames (a rise that falls back
    within ``min_frames`` frames). The hit flags are segmented by the same PELT with the
    Bernoulli likelihood as cost and a BIC penalty (``rate_penalty_factor * ln n`` per change).
    A rise of the rate from none is placed at the first hit frame, which is the earliest frame
    the data can show it: the burst detector often sees a collision frames before the floor
    does (a weak burst on a few chirps; the anechoic session's first collision is seen by
    the bursts at frame 451 and by the floor at 457).

The first hit of a step can come frames after the operator switched (the interferer has not
yet drifted into the host's sampling window), and a step that adds interferers which never
overlap the host's IF band (or do so as often as before) changes nothing in the data: no
detector can find it. :func:`plan_visibility` says, for a known plan, which steps change the
data and from which frame on, by a rule that uses the recording only (see its docstring).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from radarlab.errors import InputError

__all__ = [
    "Step",
    "detect_steps",
    "excursions",
    "hit_frames",
    "plan_visibility",
    "recording_evidence",
    "robust_sigma_db",
    "steps_of_recording",
]

#: Likelihood-ratio statistic (G, chi-squared with 1 degree of freedom) a collision-rate change
#: must reach to count as a change of the data: 9 = the 3-sigma level.
G_VISIBLE = 9.0
#: A level change must reach this many combined standard errors of the two levels' medians.
Z_VISIBLE = 3.0


@dataclass(frozen=True)
class Step:
    """A change of the floor: from ``start_frame`` (position in the series) on, the level is
    ``level_db`` (dB), ``delta_db`` above the previous level (negative: a fall). ``kind`` is
    ``"level"`` (the floor's level moved; level = median) or ``"collisions"`` (the fraction of
    frames hit changed; level = the mean floor over the new segment, dB), ``hit_fraction``
    the fraction of frames hit from here to the next change (collision steps)."""

    start_frame: int
    level_db: float
    delta_db: float
    kind: str = "level"
    hit_fraction: float | None = None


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


def _bridged(x: np.ndarray) -> np.ndarray:
    """``x`` with NaN frames filled by linear interpolation between their finite neighbours."""
    good = np.isfinite(x)
    if good.all() or not good.any():
        return x.copy()
    idx = np.arange(x.size)
    return np.interp(idx, idx[good], x[good])


def excursions(
    floor_db: np.ndarray, *, min_frames: int = 10, k_sigma: float = 4.0, sigma_db: float | None = None
) -> np.ndarray:
    """Frames whose floor stands more than ``k_sigma`` robust sigmas (:func:`robust_sigma_db`)
    above the centred running median over ``2 * min_frames + 1`` frames: collisions that
    raise the floor for fewer than ``min_frames`` frames. NaN frames are never excursions."""
    x = np.asarray(floor_db, dtype=float)
    out = np.zeros(x.size, bool)
    good = np.isfinite(x)
    if good.sum() < 3:
        return out
    y = _bridged(x)
    sigma = max(robust_sigma_db(y) if sigma_db is None else float(sigma_db), 1e-3)
    half = int(min_frames)
    padded = np.pad(y, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    local = np.median(windows, axis=1)
    out[good] = (y - local)[good] > k_sigma * sigma
    return out


def hit_frames(
    floor_db: np.ndarray,
    bursts: np.ndarray | None = None,
    *,
    min_frames: int = 10,
    k_sigma: float = 4.0,
    sigma_db: float | None = None,
) -> np.ndarray:
    """Per frame: True when it shows a collision, i.e. ``bursts`` (per-frame count of samples
    the burst detector marked, or flags) is positive there, or its floor is an excursion
    (:func:`excursions`)."""
    hits = excursions(floor_db, min_frames=min_frames, k_sigma=k_sigma, sigma_db=sigma_db)
    if bursts is not None:
        b = np.asarray(bursts, dtype=float)
        if b.shape != hits.shape:
            raise ValueError(f"bursts must be one value per frame ({hits.size}), got shape {b.shape}")
        hits |= np.nan_to_num(b, nan=0.0) > 0
    return hits


# --- segmentation ----------------------------------------------------------------------------
def _gauss_cost(x: np.ndarray) -> Callable[[np.ndarray, int], np.ndarray]:
    s1 = np.concatenate([[0.0], np.cumsum(x)])
    s2 = np.concatenate([[0.0], np.cumsum(x * x)])

    def cost(a: np.ndarray, b: int) -> np.ndarray:
        return s2[b] - s2[a] - (s1[b] - s1[a]) ** 2 / (b - a)

    return cost


def _bernoulli_nll(k: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Negative log-likelihood of ``k`` hits in ``m`` frames at the fitted rate ``k / m``."""
    k = np.asarray(k, float)
    m = np.asarray(m, float)
    p = k / np.maximum(m, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(k > 0, k * np.log(np.where(p > 0, p, 1.0)), 0.0)
        b = np.where(m - k > 0, (m - k) * np.log(np.where(p < 1, 1.0 - p, 1.0)), 0.0)
    return -(a + b)


def _bernoulli_cost(h: np.ndarray) -> Callable[[np.ndarray, int], np.ndarray]:
    c = np.concatenate([[0.0], np.cumsum(h.astype(float))])

    def cost(a: np.ndarray, b: int) -> np.ndarray:
        return _bernoulli_nll(c[b] - c[a], b - a)

    return cost


def _pelt(n: int, cost: Callable[[np.ndarray, int], np.ndarray], penalty: float, min_size: int) -> list[int]:
    """Change positions minimising the summed segment ``cost(a, b)`` of ``[a, b)`` + penalty
    per change (PELT: Killick et al. 2012), every segment at least ``min_size`` long."""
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


def _level_steps(
    x: np.ndarray,
    where: np.ndarray,
    *,
    min_step_db: float,
    min_frames: int,
    penalty_factor: float,
    sigma_db: float | None = None,
) -> list[Step]:
    """Level changes of the frames ``where`` is True (taken as one series), at their frame
    positions; the noise sigma is ``sigma_db`` or that series' own robust one."""
    idx = np.flatnonzero(where & np.isfinite(x))
    n = idx.size
    if n < 2 * min_frames:
        return []
    y = x[idx]
    sigma = max(robust_sigma_db(y) if sigma_db is None else float(sigma_db), 1e-3)
    penalty = penalty_factor * 2.0 * sigma**2 * np.log(n)
    cps = _pelt(n, _gauss_cost(_running_median3(y)), penalty, min_frames)
    # merge changes too small to be an activation step
    while cps:
        bounds = [0, *cps, n]
        levels = [float(np.median(y[a:b])) for a, b in zip(bounds[:-1], bounds[1:])]
        deltas = np.abs(np.diff(levels))
        k = int(np.argmin(deltas))
        if deltas[k] >= min_step_db:
            break
        del cps[k]
    bounds = [0, *cps, n]
    levels = [float(np.median(y[a:b])) for a, b in zip(bounds[:-1], bounds[1:])]
    return [Step(int(idx[c]), levels[i + 1], levels[i + 1] - levels[i]) for i, c in enumerate(cps)]


def _collision_steps(
    x: np.ndarray, hits: np.ndarray, *, min_frames: int, rate_penalty_factor: float
) -> list[Step]:
    n = hits.size
    if not hits.any():
        return []
    cps = _pelt(n, _bernoulli_cost(hits), rate_penalty_factor * np.log(n), min_frames)
    bounds = [0, *cps, n]
    fractions = [float(hits[a:b].mean()) for a, b in zip(bounds[:-1], bounds[1:])]
    means = [float(np.nanmean(x[a:b])) for a, b in zip(bounds[:-1], bounds[1:])]
    return [
        Step(int(c), means[i + 1], means[i + 1] - means[i], "collisions", fractions[i + 1])
        for i, c in enumerate(cps)
    ]


def detect_steps(
    floor_db: np.ndarray,
    *,
    bursts: np.ndarray | None = None,
    min_step_db: float = 0.5,
    min_frames: int = 10,
    sigma_db: float | None = None,
    penalty_factor: float = 3.0,
    rate_penalty_factor: float = 2.0,
    k_sigma: float = 4.0,
) -> list[Step]:
    """Steps of a per-frame floor series (dB; NaN frames are bridged by their neighbours), of
    both kinds (module docstring): level changes and changes of the collision rate, where
    ``bursts`` (per frame: samples the burst detector marked, or flags) adds the chain's burst
    evidence to the floor's excursions.

    The penalty per level change is ``penalty_factor * 2 * sigma^2 * ln(n)`` (sigma:
    ``sigma_db`` or :func:`robust_sigma_db`); after the fit, neighbouring levels closer than
    ``min_step_db`` are merged. A collision change closer than ``min_frames`` to a level
    change is the same step (the level change is kept, at the earlier of the two frames).
    Returns the steps in frame order; the level before the first is the series' start.
    """
    x = np.asarray(floor_db, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"floor_db must be one series per frame, got shape {x.shape}")
    n = x.size
    if n < 2 * min_frames or not np.isfinite(x).any():
        return []
    y = _bridged(x)
    sigma = max(robust_sigma_db(y) if sigma_db is None else float(sigma_db), 1e-3)
    hits = hit_frames(x, bursts, min_frames=min_frames, k_sigma=k_sigma, sigma_db=sigma)
    # the levels of the frames without collisions and of the frames in continuous interference
    # (hit, and most frames around them hit), each on its own: a mix of the two has no level,
    # and the floor of sparse collisions follows their random overlap, not the set-up
    kw = {"min_step_db": min_step_db, "min_frames": min_frames, "penalty_factor": penalty_factor}
    window = 2 * min_frames + 1
    dense = np.convolve(hits.astype(float), np.ones(window) / window, mode="same") > 0.5
    levels = _level_steps(x, ~hits, sigma_db=sigma_db, **kw) + _level_steps(x, hits & dense, **kw)
    rates = _collision_steps(y, hits, min_frames=min_frames, rate_penalty_factor=rate_penalty_factor)
    out = sorted(levels, key=lambda s: s.start_frame)
    for r in rates:
        near = [
            i
            for i, s in enumerate(out)
            if s.kind == "level" and abs(s.start_frame - r.start_frame) < min_frames
        ]
        if near:
            i = near[0]
            s = out[i]
            out[i] = Step(min(s.start_frame, r.start_frame), s.level_db, s.delta_db, "level", r.hit_fraction)
        else:
            out.append(r)
    return sorted(out, key=lambda s: s.start_frame)


# --- recordings ------------------------------------------------------------------------------
def recording_evidence(
    ds: xr.Dataset, chain_cfg: Any = None, *, target_ranges_m: Sequence[float] | None = None
) -> tuple[xr.DataArray, np.ndarray]:
    """What the detector looks at in an ADC recording: the chain's ``noise_floor_db`` (dim
    frame, dB; the reference targets' ranges ``target_ranges_m`` left out of it as the chain
    does; NaN on frames with lost chirps, as in ``radarlab live``) and, per frame, the
    number of samples the burst detector marked (it never marks lost samples)."""
    from radarlab.chain.bursts import detect_bursts
    from radarlab.chain.pipeline import process

    floor = process(ds, chain_cfg, target_ranges_m=target_ranges_m or None)["maps"]["noise_floor_db"]
    if "valid" in ds:  # frames with lost chirps: zero-filled chirps pull the floor down
        whole = ds["valid"].all(dim=[d for d in ds["valid"].dims if d != "frame"])
        floor = floor.where(whole.values)
    mask = detect_bursts(ds)
    counts = np.asarray(mask.sum(dim=[d for d in mask.dims if d != "frame"]).values, dtype=np.int64)
    return floor, counts


def steps_of_recording(
    floor: xr.DataArray, bursts: np.ndarray | None = None, **kwargs: Any
) -> list[dict[str, Any]]:
    """Proposed steps of a chain result's ``noise_floor_db`` (dim frame; ``bursts``: per frame,
    see :func:`detect_steps`), with the frame *numbers* of the recording: ``start_frame``,
    ``level_db``, ``delta_db``, ``kind``, ``hit_fraction``."""
    if floor.dims != ("frame",):
        raise InputError(f"noise_floor_db has dims {floor.dims}, expected ('frame',)")
    frames = np.asarray(floor["frame"].values, dtype=np.int64)
    steps = detect_steps(np.asarray(floor.values, float), bursts=bursts, **kwargs)
    return [
        {
            "start_frame": int(frames[s.start_frame]),
            "level_db": s.level_db,
            "delta_db": s.delta_db,
            "kind": s.kind,
            "hit_fraction": s.hit_fraction,
        }
        for s in steps
    ]


def _g_statistic(k1: int, m1: int, k2: int, m2: int) -> float:
    """Likelihood-ratio statistic of two hit rates ``k1/m1`` and ``k2/m2`` differing."""
    return float(2.0 * (_bernoulli_nll(k1 + k2, m1 + m2) - _bernoulli_nll(k1, m1) - _bernoulli_nll(k2, m2)))


def plan_visibility(
    floor: xr.DataArray,
    plan_starts: Sequence[int],
    *,
    bursts: np.ndarray | None = None,
    detected: Sequence[dict[str, Any]] = (),
    min_step_db: float = 0.5,
    min_frames: int = 10,
    k_sigma: float = 4.0,
) -> list[dict[str, Any]]:
    """For each planned step after the first (``plan_starts``: frame numbers, ascending),
    whether the recording changes there, by a rule on the data alone (the plan gives only
    where its steps begin, not what they switch):

    - the *level*: the median floor of the step's frames without collisions moves from the
      previous step's by at least ``min_step_db`` and by at least 3 combined standard errors
      (SE of a median: 1.2533 sigma / sqrt(frames), sigma from :func:`robust_sigma_db`); or
    - the *collisions*: the fraction of hit frames (:func:`hit_frames`) differs from the
      previous step's at the 3-sigma level of the likelihood-ratio test (G >= 9).

    Returned per step: ``start_frame``, ``frames``, ``hit_frames``, ``hit_fraction`` and
    ``hit_fraction_before``, ``g`` (the test statistic), ``level_delta_db``, ``level_z``,
    ``visible`` (bool), ``evidence`` (``"level"``, ``"collisions"`` or None), ``evidence_frame``
    (the first frame the data show it: the step's start for a level change, the first hit of
    the step for a rise of the collision rate, the frame after the previous step's last hit for
    a fall), ``found_frame`` (the ``detected`` step nearest to the evidence frame within
    ``min_frames``, else None), ``lag_frames`` (found minus planned start) and
    ``found_within_one_frame`` (of the evidence frame)."""
    x = np.asarray(floor.values, dtype=float)
    frames = np.asarray(floor["frame"].values, dtype=np.int64)
    y = _bridged(x)
    sigma = max(robust_sigma_db(y), 1e-3)
    hits = hit_frames(x, bursts, min_frames=min_frames, k_sigma=k_sigma, sigma_db=sigma)
    pos = [int(np.searchsorted(frames, s)) for s in plan_starts] + [frames.size]
    found_at = np.array([int(d["start_frame"]) for d in detected], dtype=np.int64)
    out = []
    for j in range(1, len(plan_starts)):
        a, s, b = pos[j - 1], pos[j], pos[j + 1]
        before, here = slice(a, s), slice(s, b)
        m1, m2 = s - a, b - s
        k1, k2 = int(hits[before].sum()), int(hits[here].sum())
        g = _g_statistic(k1, m1, k2, m2) if m1 and m2 else 0.0
        quiet1 = x[before][~hits[before] & np.isfinite(x[before])]
        quiet2 = x[here][~hits[here] & np.isfinite(x[here])]
        if quiet1.size and quiet2.size:
            delta = float(np.median(quiet2) - np.median(quiet1))
            se = 1.2533 * sigma * np.sqrt(1.0 / quiet1.size + 1.0 / quiet2.size)
            z = delta / se
        else:
            delta, z = float("nan"), float("nan")
        level = bool(np.isfinite(z) and abs(delta) >= min_step_db and abs(z) >= Z_VISIBLE)
        collisions = g >= G_VISIBLE
        evidence_pos = None
        if level:
            evidence_pos = s
        elif collisions:
            if k2 / max(m2, 1) > k1 / max(m1, 1):
                evidence_pos = s + int(np.flatnonzero(hits[here])[0])
            else:
                prev = np.flatnonzero(hits[before])
                evidence_pos = a + int(prev[-1]) + 1 if prev.size else s
        evidence_frame = int(frames[evidence_pos]) if evidence_pos is not None else None
        found = None
        if evidence_frame is not None and found_at.size:
            d = np.abs(found_at - evidence_frame)
            if d.min() < min_frames:
                found = int(found_at[int(np.argmin(d))])
        out.append(
            {
                "start_frame": int(plan_starts[j]),
                "frames": int(m2),
                "hit_frames": k2,
                "hit_fraction": k2 / m2 if m2 else float("nan"),
                "hit_fraction_before": k1 / m1 if m1 else float("nan"),
                "g": g,
                "level_delta_db": delta,
                "level_z": z,
                "visible": level or collisions,
                "evidence": "level" if level else ("collisions" if collisions else None),
                "evidence_frame": evidence_frame,
                "found_frame": found,
                "lag_frames": None if found is None else found - int(plan_starts[j]),
                "found_within_one_frame": found is not None and abs(found - evidence_frame) <= 1,
            }
        )
    return out
