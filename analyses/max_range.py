"""Maximum detection range: predicted from the radar equation and measured from detections.

*Predicted*: R_max falls with the fourth root of the noise power, so a noise-floor rise (or an
SNR loss) of ``d`` dB scales it by 10^(-d/40) (:func:`radarlab.physics.max_range_scale`;
6.5 dB -> x 0.688, a 31.2 % loss).

*Measured*: per step, the farthest reference target detected in at least ``fraction`` of the
frames (the paper's Radar B: 200 m with no interferer, 80 m with 30). Per target, the step from
which its detection is *degraded* (rate below ``degraded_fraction``) and the step from which it
is *lost* (rate below ``fraction``): the paper's 180 m reflector degrades from 7 active
interferers and is lost from 12 on.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from radarlab.physics import max_range_scale

__all__ = [
    "NEVER",
    "clean_max_range_m",
    "farthest_detected_m",
    "first_below_index",
    "measured_max_range",
    "predicted_max_range",
    "target_degradation",
]


#: ``degraded_from_n_active`` / ``lost_from_n_active`` of a target that stays above its threshold
#: up to the last step (in the curves dataset; metrics.json says null, the report "never").
NEVER = -1


def farthest_detected_m(rates: np.ndarray, ranges_m: np.ndarray, fraction: float) -> np.ndarray:
    """Range (m) of the farthest target whose rate is at least ``fraction``: ``rates`` (..., step,
    target) fractions, ``ranges_m`` (target,); NaN where no target is (or its rate is NaN)."""
    ok = np.asarray(rates) >= fraction
    r = np.where(ok, np.asarray(ranges_m, dtype=float), -np.inf).max(axis=-1)
    return np.where(np.isfinite(r), r, np.nan)


def first_below_index(rates: np.ndarray, level: float, *, stays: bool) -> np.ndarray:
    """Per target, the index of the first step whose rate is below ``level`` (``stays``: below
    from there to the last step); ``rates`` (..., step, target); n_steps where that never
    happens (int array (..., target))."""
    below = np.asarray(rates) < level
    if stays:  # below from this step on: reverse cumulative AND
        below = np.flip(np.logical_and.accumulate(np.flip(below, axis=-2), axis=-2), axis=-2)
    idx = np.argmax(below, axis=-2)
    return np.where(below.any(axis=-2), idx, below.shape[-2]).astype(np.int64)


def predicted_max_range(loss_db: xr.DataArray, clean_range_m: float) -> xr.DataArray:
    """R_max per step from a floor rise / SNR loss in dB and the interference-free R_max, m."""
    if not np.isfinite(clean_range_m) or clean_range_m <= 0:
        raise ValueError(f"clean_range_m must be a positive range in m, got {clean_range_m!r}")
    scale = xr.apply_ufunc(max_range_scale, loss_db.fillna(0.0)).where(loss_db.notnull())
    return (clean_range_m * scale).assign_attrs(units="m", long_name="predicted maximum detection range")


def clean_max_range_m(target_range_m: float, clean_snr_db: float, snr_min_db: float) -> float:
    """Interference-free R_max from one reference target: a target of SNR ``clean_snr_db`` at
    ``target_range_m`` stays above ``snr_min_db`` out to R * 10^((SNR - SNR_min)/40), m."""
    if not np.isfinite(clean_snr_db):
        raise ValueError("clean_snr_db must be finite (the reference target was never seen)")
    return float(target_range_m * 10.0 ** ((clean_snr_db - snr_min_db) / 40.0))


def _target_ranges(rate: xr.DataArray, target_dim: str) -> np.ndarray:
    for name in ("target_range_m", "range_m"):
        if name in rate.coords and rate.coords[name].dims == (target_dim,):
            return np.asarray(rate.coords[name].values, dtype=float)
    raise ValueError(f"the detection rate needs a coordinate 'target_range_m' on dim {target_dim!r}")


def measured_max_range(
    detection_rate: xr.DataArray, *, fraction: float = 0.5, target_dim: str = "target"
) -> xr.DataArray:
    """Per step, the range of the farthest reference target detected in at least
    ``fraction`` of the step's frames, m (NaN where none is).

    ``detection_rate``: (step, target) fractions in [0, 1] with coordinate ``target_range_m``.
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction!r}")
    ranges = xr.DataArray(_target_ranges(detection_rate, target_dim), dims=target_dim)
    ok = detection_rate >= fraction
    out = ranges.where(ok).max(target_dim, skipna=True)
    return out.assign_attrs(units="m", long_name=f"farthest target detected in >= {fraction:g} of frames")


def target_degradation(
    detection_rate: xr.DataArray,
    *,
    degraded_fraction: float = 0.9,
    fraction: float = 0.5,
    target_dim: str = "target",
) -> xr.Dataset:
    """When each reference target degrades and when it is lost.

    ``degraded_from_n_active``: the first step (by ``n_active``) whose detection rate drops
    below ``degraded_fraction``; ``lost_from_n_active``: the first step from which the rate stays
    below ``fraction`` for every step with more interferers; :data:`NEVER` (-1) where that never
    happens (attribute ``never``). Also
    ``clean_rate`` (the rate in the first step)."""
    if not 0 < fraction <= degraded_fraction <= 1:
        raise ValueError("need 0 < fraction <= degraded_fraction <= 1")
    rate = detection_rate.transpose("step", target_dim)
    n_active = np.asarray(rate["n_active"].values)

    def first_below(level: float, stays: bool) -> np.ndarray:
        idx = first_below_index(rate.values, level, stays=stays)
        padded = np.append(n_active, NEVER)
        return padded[idx].astype(np.int64)

    coords = {k: v for k, v in rate.coords.items() if v.dims == (target_dim,)}
    return xr.Dataset(
        {
            "degraded_from_n_active": (
                target_dim,
                first_below(degraded_fraction, False),
                {
                    "units": "1",
                    "threshold_fraction": degraded_fraction,
                    "never": NEVER,
                    "long_name": f"first step with a detection rate below {degraded_fraction:.0%}",
                },
            ),
            "lost_from_n_active": (
                target_dim,
                first_below(fraction, True),
                {
                    "units": "1",
                    "threshold_fraction": fraction,
                    "never": NEVER,
                    "long_name": f"first step from which the detection rate stays below {fraction:.0%}",
                },
            ),
            "clean_rate": (target_dim, rate.values[0], {"units": "1"}),
        },
        coords=coords,
    )
