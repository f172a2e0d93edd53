"""Detector behaviour under interference: CA-CFAR against a fixed threshold (the paper's Radar
B against Radar C).

Both detectors run on the same channel-integrated range-Doppler maps (frame, doppler, range) in
dB, as the chain writes them (``range_doppler``):

* **CA-CFAR** (:func:`radarlab.chain.cfar.ca_cfar`, 2-D over Doppler and range) adapts its
  threshold to the local noise, so a raised floor costs SNR but raises few false alarms;
* **fixed threshold** (:mod:`radarlab.chain.threshold`) is calibrated once on the
  interference-free frames: their power-averaged floor plus ``margin_db``, which defaults to
  the level at which a Gamma(n_looks) noise cell exceeds it with the CFAR's design P_fa. When
  interference raises the floor, noise crosses it everywhere.

Detected cells are grouped into peaks (those :func:`radarlab.chain.peaks.group_peaks` keeps,
found by :func:`radarlab.chain.peaks.peak_cells` on the detected cells only). A peak
within ``gate_m`` of a reference target's range belongs to that target (it is *detected* when
such a peak lies within ``doppler_gate_bins`` of zero Doppler, the targets being static);
every other peak is a false detection.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.special as sps
import xarray as xr

from analyses.pd import binomial_se
from analyses.steps import baseline_step, frame_steps, per_step
from radarlab.chain.cfar import ca_cfar
from radarlab.chain.peaks import peak_cells
from radarlab.chain.threshold import calibrate_fixed_threshold, fixed_threshold

__all__ = ["DETECTORS", "detector_outcomes", "detector_steps", "fixed_margin_db"]

#: cells of the range-Doppler map processed at a time (bounds memory: ~50 MB of float64 at 2 M cells)
_BLOCK_CELLS = 2_000_000

DETECTORS = ("ca_cfar", "fixed")


def fixed_margin_db(pfa: float, n_looks: int = 1) -> float:
    """Margin over the mean noise power at which one Gamma(n_looks) noise cell (the mean of
    ``n_looks`` exponential powers) exceeds the threshold with probability ``pfa``, dB."""
    if not 0 < pfa < 1:
        raise ValueError(f"pfa must lie in (0, 1), got {pfa!r}")
    looks = int(n_looks)
    return float(10.0 * np.log10(sps.gammaincinv(looks, 1.0 - pfa) / looks))


def _doppler_offsets(rd: xr.DataArray) -> np.ndarray:
    if "velocity_mps" in rd.coords:
        v = np.asarray(rd["velocity_mps"].values, dtype=float)
        return np.arange(v.size) - int(np.argmin(np.abs(v)))
    n = rd.sizes["doppler"]
    return np.arange(n) - n // 2


def detector_outcomes(
    range_doppler_db: xr.DataArray,
    noise_floor_db: xr.DataArray,
    target_range_m: Sequence[float],
    *,
    target_names: Sequence[str] | None = None,
    pfa: float = 1e-4,
    guard: tuple[int, int] = (2, 2),
    train: tuple[int, int] = (4, 8),
    n_looks: int | None = None,
    margin_db: float | None = None,
    gate_m: float = 1.5,
    doppler_gate_bins: int = 1,
    baseline: str | int = "clean",
) -> xr.Dataset:
    """Per frame and detector: false detections (``n_false``, (detector, frame)) and whether
    each reference target was detected (``detected``, (detector, frame, target)).

    ``range_doppler_db``: (frame, doppler, range) dB with coords ``range_m`` and
    ``velocity_mps`` and the ``active_interferers`` coordinate; ``noise_floor_db``: its
    per-frame floor (the fixed threshold is calibrated on the frames of the ``baseline`` step).
    ``n_looks`` defaults to the map's ``n_looks`` attribute (channels integrated), else 1.
    The CA-CFAR takes the map's cell correlation from its ``cell_correlation_doppler`` /
    ``cell_correlation_range`` attributes (written by :func:`radarlab.chain.pipeline.process`;
    absent: independent cells).
    The attribute ``fixed_level_db`` records the calibrated fixed threshold.
    """
    rd = range_doppler_db.transpose("frame", "doppler", "range")
    looks = int(n_looks if n_looks is not None else rd.attrs.get("n_looks", 1))
    ref = baseline_step(noise_floor_db, baseline)
    steps = frame_steps(noise_floor_db)
    ref_frames = steps.frame.values[steps.values == ref]
    margin = fixed_margin_db(pfa, looks) if margin_db is None else float(margin_db)
    level = calibrate_fixed_threshold(noise_floor_db.sel(frame=ref_frames).values, margin)
    ranges = np.asarray(rd["range_m"].values, dtype=float)
    t_ranges = np.asarray(target_range_m, dtype=float)
    names = [
        str(n) for n in (target_names if target_names is not None else [f"target_{r:g}m" for r in t_ranges])
    ]
    near = np.abs(ranges[None, :] - t_ranges[:, None]) <= gate_m  # (target, range)
    on_target = near.any(axis=0)  # (range,)
    slow = np.abs(_doppler_offsets(rd)) <= doppler_gate_bins  # (doppler,)
    corr = [rd.attrs.get(f"cell_correlation_{axis}") for axis in ("doppler", "range")]
    cell_correlation = None if any(c is None for c in corr) else [np.ravel(c) for c in corr]
    n_false = np.zeros((len(DETECTORS), rd.sizes["frame"]), dtype=np.int64)
    detected = np.zeros((len(DETECTORS), rd.sizes["frame"], t_ranges.size), dtype=bool)
    # every step works frame by frame: take the map in blocks of frames, so that memory stays
    # bounded by the block (float64 power of the whole map is 8 bytes per cell)
    block = max(1, _BLOCK_CELLS // max(1, rd.sizes["doppler"] * rd.sizes["range"]))
    off_target = ~on_target
    for lo in range(0, rd.sizes["frame"], block):
        sl = slice(lo, min(lo + block, rd.sizes["frame"]))
        n_block = sl.stop - sl.start
        power_db = np.asarray(rd.isel(frame=sl).values, dtype=np.float64)
        power = np.divide(power_db, 10.0)
        np.power(10.0, power, out=power)  # the same ufunc as 10.0 ** (power_db / 10.0)
        masks = {
            "ca_cfar": ca_cfar(
                power,
                guard=guard,
                train=train,
                pfa=pfa,
                axes=(-2, -1),
                n_looks=looks,
                cell_correlation=cell_correlation,
            )[0],
            "fixed": fixed_threshold(power_db, level),
        }
        for i, name in enumerate(DETECTORS):
            f, d, r = peak_cells(masks[name], power)  # the peaks group_peaks would keep
            n_false[i, sl] = np.bincount(f[off_target[r]], minlength=n_block)
            hit = np.zeros((n_block, ranges.size), dtype=bool)  # (frame, range)
            low = slow[d]
            hit[f[low], r[low]] = True
            detected[i, sl] = (hit[:, None, :] & near[None, :, :]).any(axis=2)  # (frame, target)
    frame_coords = {k: v for k, v in rd.coords.items() if v.dims == ("frame",)}
    return xr.Dataset(
        {
            "n_false": (
                ("detector", "frame"),
                n_false,
                {"units": "1", "long_name": "false detections"},
            ),
            "detected": (
                ("detector", "frame", "target"),
                detected,
                {"units": "1", "long_name": "reference target detected"},
            ),
        },
        coords={
            **frame_coords,
            "detector": list(DETECTORS),
            "target": names,
            "target_range_m": ("target", t_ranges, {"units": "m"}),
        },
        attrs={
            "fixed_level_db": level,
            "fixed_margin_db": margin,
            "pfa": pfa,
            "n_looks": looks,
            "gate_m": gate_m,
            "baseline_n_active": int(ref),
        },
    )


def detector_steps(outcomes: xr.Dataset) -> xr.Dataset:
    """Per detector and step: ``det_false_per_frame`` (detector, step) with its standard error
    ``det_false_per_frame_se`` and ``det_detection_rate`` (detector, step, target) with its
    binomial standard error ``det_detection_rate_se``, from :func:`detector_outcomes`."""

    def stats(x: xr.Dataset) -> xr.Dataset:
        # the reductions of false_detections_steps and detection_rate_steps, for every detector
        # at once; the SD row by row, as a 2-D reduction may sum in another order
        n_false = x["n_false"].astype(float)
        sd = xr.concat([row.std("frame", ddof=1) for row in n_false], dim="detector")
        return xr.Dataset(
            {
                "det_false_per_frame": n_false.mean("frame"),
                "det_false_per_frame_se": sd / np.sqrt(n_false.sizes["frame"]),
                "det_detection_rate": x["detected"].astype(float).mean("frame"),
            }
        )

    fields = outcomes[["n_false", "detected"]].transpose("detector", "frame", "target")
    out = per_step(fields, stats)  # one pass over the steps for both detectors
    out = out.transpose("detector", "step", "target")
    out["det_false_per_frame"].attrs.update({"units": "1", "long_name": "false detections per frame"})
    out["det_false_per_frame_se"].attrs.update(
        {"units": "1", "long_name": "standard error of the false detections per frame"}
    )
    out["det_detection_rate"].attrs.update({"units": "1", "long_name": "reference-target detection rate"})
    out["det_detection_rate_se"] = binomial_se(out["det_detection_rate"], out["n_frames"]).assign_attrs(
        units="1", long_name="binomial standard error of the detection rate"
    )
    out = out.assign_coords(detector=list(outcomes["detector"].values))
    out.attrs = dict(outcomes.attrs)
    return out
