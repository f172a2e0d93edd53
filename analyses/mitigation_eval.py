"""What signal-level mitigation recovers: noise floor and reference-target SNR with and without
each method of :mod:`radarlab.chain.mitigation`, against the number of active interferers, and
how well the burst detector finds the interfered samples.

:func:`mitigation_frames` runs the chain's maps (range FFT, Doppler FFT, non-coherent channel
integration; :mod:`radarlab.chain.fft`, :mod:`radarlab.chain.integrate`) on every frame of an
ADC dataset once per method (``"none"`` = no mitigation) and measures the floor
(:func:`radarlab.chain.noise.noise_floor_db`, target ranges excluded), the SNR of the reference
targets (:func:`radarlab.chain.noise.reference_snr_db`) and where each target's peak sits (range
and velocity of the strongest cell near its range). :func:`mitigation_steps` averages them per
activation step (:mod:`analyses.steps`; floors power-averaged, SNR dB-averaged as in
:mod:`analyses.noise_floor` / :mod:`analyses.snr`) and takes every rise and loss against the
*unmitigated* interference-free step, so the numbers say how much of the interference-free
performance each method gets back. :func:`evaluate_mitigation` does both.

:func:`detection_scores` gives sample-level precision and recall of a burst mask against a
ground-truth mask, plus burst-level recall; :func:`truth_mask` builds the ground truth from an
interference-only simulation (samples where the interference power exceeds a fraction of the
noise power) and :func:`simulated_truth_mask` runs that simulation for a simulated scene.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import xarray as xr

from analyses.noise_floor import average_db
from analyses.steps import baseline_step, per_step
from radarlab.chain.bursts import DETECT_PARAMS, _adc_array, burst_runs, detect_bursts
from radarlab.chain.fft import doppler_fft, range_fft
from radarlab.chain.integrate import noncoherent_integration
from radarlab.chain.mitigation import MITIGATIONS, check_method, mitigate
from radarlab.chain.noise import noise_floor_db, reference_snr_db
from radarlab.chain.pipeline import ChainConfig, partial_frames
from radarlab.chain.windows import get_window
from radarlab.datasets import ADC_DIMS, waveform_of
from radarlab.errors import InputError

__all__ = [
    "EVAL_METHODS",
    "detection_scores",
    "evaluate_mitigation",
    "mitigation_frames",
    "mitigation_steps",
    "simulated_truth_mask",
    "truth_mask",
]

#: The methods compared by default: no mitigation, then every mitigation.
EVAL_METHODS = ("none", *MITIGATIONS)


def _methods(methods: Sequence[str]) -> tuple[str, ...]:
    out = tuple(methods)
    if not out:
        raise InputError("methods is empty", fix=f"pass some of {', '.join(EVAL_METHODS)}")
    for m in out:
        if m != "none":
            check_method(m)
    return out


def _peaks(
    power: np.ndarray, range_m: np.ndarray, velocity_mps: np.ndarray, targets_m: np.ndarray, search_bins: int
) -> tuple[np.ndarray, np.ndarray]:
    """Range and velocity of the strongest cell within ``search_bins`` of each target range
    (any Doppler): two (frame, target) arrays."""
    rng_out = np.empty((power.shape[0], targets_m.size))
    vel_out = np.empty_like(rng_out)
    for j, r in enumerate(targets_m):
        k = int(np.argmin(np.abs(range_m - r)))
        lo, hi = max(0, k - search_bins), min(range_m.size, k + search_bins + 1)
        sub = power[:, :, lo:hi].reshape(power.shape[0], -1)
        flat = np.argmax(sub, axis=1)
        d_idx, r_idx = np.unravel_index(flat, (power.shape[1], hi - lo))
        rng_out[:, j] = range_m[lo + r_idx]
        vel_out[:, j] = velocity_mps[d_idx]
    return rng_out, vel_out


def mitigation_frames(
    ds: xr.Dataset,
    *,
    target_ranges_m: Sequence[float],
    methods: Sequence[str] = EVAL_METHODS,
    frames: Any = None,
    frames_per_block: int = 1,
    window: str = "hann",
    noise_method: str = "mean",
    search_bins: int = 2,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    **params: Any,
) -> xr.Dataset:
    """Per-frame metrics of every method on an ADC dataset.

    ``target_ranges_m``: the reference targets' ranges, m (excluded from the floor, searched
    for the SNR within ``search_bins`` range bins). ``frames``: a frame selection (``isel``
    indexer) or None for all. ``params`` go to :func:`radarlab.chain.mitigation.mitigate`
    (method and detector parameters). The burst mask is detected once per block and shared by
    every method. ``progress`` wraps the iterable of block starts (e.g. a click bar).

    Returns dims (mitigation, frame[, target]): ``noise_floor_db``, ``reference_snr_db``,
    ``peak_range_m``, ``peak_velocity_mps`` and (frame) ``hit_fraction`` (share of samples the
    detector marked); coordinate ``active_interferers`` on frame.
    """
    methods = _methods(methods)
    arr = _adc_array(ds)
    wf = waveform_of(ds)
    targets = np.atleast_1d(np.asarray(target_ranges_m, dtype=np.float64))
    if targets.size == 0 or not np.all(np.isfinite(targets)):
        raise InputError(f"target_ranges_m must be finite ranges in m, got {target_ranges_m!r}")
    if frames is not None:
        arr = arr.isel(frame=frames)
    n_frame = arr.sizes["frame"]
    if n_frame == 0:
        raise InputError("no frames selected")
    step = max(1, int(frames_per_block))
    starts: Iterable[int] = range(0, n_frame, step)
    if progress is not None:
        starts = progress(starts)
    det_params = {k: v for k, v in params.items() if k in DETECT_PARAMS}
    floors, snrs, p_rng, p_vel, hits = [], [], [], [], []
    for f0 in starts:
        block = arr.isel(frame=slice(f0, min(n_frame, f0 + step))).load()
        gain = withheld = None
        if "valid" in block.coords and not bool(block["valid"].all()):
            # partial frames as the chain treats them: lost chirps zeroed, noise gain restored,
            # too-partial frames without a floor (radarlab.chain.pipeline.partial_frames)
            valid = block["valid"].transpose("frame", "chirp").values
            gain, withheld = partial_frames(
                valid, get_window(window, block.sizes["chirp"]), ChainConfig().min_valid_chirp_fraction
            )
            block = block.where(block["valid"], 0).astype(block.dtype)
        mask = detect_bursts(block, **det_params)
        hits.append(mask.mean(("chirp", "channel", "sample")).values)
        per_method_nf, per_method_snr, per_rng, per_vel = [], [], [], []
        for m in methods:
            x = block if m == "none" else mitigate(block, m, mask=mask, **params)
            rd = noncoherent_integration(doppler_fft(range_fft(x, wf, window=window), wf, window=window))
            rd = rd.transpose("frame", "doppler", "range").load()
            if gain is not None:
                rd = rd * xr.DataArray(gain, dims="frame")
            nf = noise_floor_db(rd, method=noise_method, exclude_range_m=tuple(targets))
            if withheld is not None and withheld.any():
                nf = nf.where(~xr.DataArray(withheld, dims="frame"))
            snr = reference_snr_db(rd, targets, noise_floor_db=nf, search_bins=search_bins)
            r_pk, v_pk = _peaks(
                rd.values, rd["range_m"].values, rd["velocity_mps"].values, targets, search_bins
            )
            per_method_nf.append(nf.values)
            per_method_snr.append(snr.values)
            per_rng.append(r_pk)
            per_vel.append(v_pk)
        floors.append(np.stack(per_method_nf))
        snrs.append(np.stack(per_method_snr))
        p_rng.append(np.stack(per_rng))
        p_vel.append(np.stack(per_vel))
    coords: dict[str, Any] = {
        "mitigation": (
            "mitigation",
            list(methods),
            {"units": "1", "long_name": "mitigation ('none': without)"},
        ),
        "frame": arr["frame"],
        "target": ("target", np.arange(targets.size), {"units": "1"}),
        "target_range_m": ("target", targets, {"units": "m", "long_name": "reference target range"}),
    }
    if "active_interferers" in arr.coords:
        coords["active_interferers"] = arr["active_interferers"]
    md = ("mitigation", "frame")
    mdt = ("mitigation", "frame", "target")
    return xr.Dataset(
        {
            "noise_floor_db": (
                md,
                np.concatenate(floors, axis=1),
                {"units": "dB", "long_name": f"noise floor ({noise_method})"},
            ),
            "reference_snr_db": (
                mdt,
                np.concatenate(snrs, axis=1),
                {"units": "dB", "long_name": "reference-target SNR"},
            ),
            "peak_range_m": (
                mdt,
                np.concatenate(p_rng, axis=1),
                {"units": "m", "long_name": "range of the target's peak cell"},
            ),
            "peak_velocity_mps": (
                mdt,
                np.concatenate(p_vel, axis=1),
                {"units": "m/s", "long_name": "velocity of the target's peak cell"},
            ),
            "hit_fraction": (
                "frame",
                np.concatenate(hits),
                {"units": "1", "long_name": "share of samples marked as interfered"},
            ),
        },
        coords=coords,
        attrs={
            "window": window,
            "noise_method": noise_method,
            "range_resolution_m": wf.range_resolution_m,
            "velocity_resolution_mps": wf.velocity_resolution_mps,
            **{f"param_{k}": (int(v) if isinstance(v, bool) else v) for k, v in params.items()},
        },
    )


def mitigation_steps(
    frames: xr.Dataset, *, baseline: str | int = "clean", how_floor: str = "power", how_snr: str = "db"
) -> xr.Dataset:
    """Per-step summary of :func:`mitigation_frames`: dims (mitigation, step[, target]).

    ``noise_floor_db`` (``how_floor``-averaged), ``noise_rise_db`` (over the *unmitigated*
    floor of the baseline step, :func:`analyses.steps.baseline_step`), ``rise_reduction_db``
    (the unmitigated rise minus the method's), ``reference_snr_db`` (``how_snr``-averaged),
    ``snr_loss_db`` (unmitigated baseline SNR minus the method's), ``snr_gain_db`` (method's
    SNR minus the unmitigated SNR of the same step), ``peak_range_m`` / ``peak_velocity_mps``
    (median over the step's frames), ``hit_fraction`` (step). Attributes: the baseline's
    ``n_active``.
    """
    if "none" not in frames["mitigation"].values:
        raise InputError(
            "the frame metrics have no 'none' method to take rises against", fix="include 'none' in methods"
        )
    ref = baseline_step(frames, baseline)

    def steps(da: xr.DataArray, reduce: Callable[[xr.DataArray], xr.DataArray]) -> xr.DataArray:
        return per_step(da, reduce)

    floor = steps(frames["noise_floor_db"], lambda x: average_db(x, "frame", how_floor))
    snr = steps(frames["reference_snr_db"], lambda x: average_db(x, "frame", how_snr))
    is_ref = floor["n_active"] == ref
    ref_floor = floor.sel(mitigation="none").where(is_ref, drop=True).squeeze("step", drop=True)
    ref_snr = snr.sel(mitigation="none").where(is_ref, drop=True).squeeze("step", drop=True)
    rise = floor - ref_floor
    out = xr.Dataset(
        {
            "noise_floor_db": floor.assign_attrs(units="dB", long_name=f"noise floor ({how_floor}-averaged)"),
            "noise_rise_db": rise.assign_attrs(
                units="dB", long_name=f"noise-floor rise over the unmitigated step with {ref} active"
            ),
            "rise_reduction_db": (rise.sel(mitigation="none") - rise).assign_attrs(
                units="dB", long_name="unmitigated rise minus the method's rise"
            ),
            "reference_snr_db": snr.assign_attrs(units="dB", long_name=f"reference-target SNR ({how_snr})"),
            "snr_loss_db": (ref_snr - snr).assign_attrs(
                units="dB", long_name=f"SNR loss against the unmitigated step with {ref} active"
            ),
            "snr_gain_db": (snr - snr.sel(mitigation="none")).assign_attrs(
                units="dB", long_name="SNR of the method minus the unmitigated SNR of the step"
            ),
            "peak_range_m": steps(frames["peak_range_m"], lambda x: x.median("frame")).assign_attrs(
                units="m", long_name="median range of the target's peak cell"
            ),
            "peak_velocity_mps": steps(frames["peak_velocity_mps"], lambda x: x.median("frame")).assign_attrs(
                units="m/s", long_name="median velocity of the target's peak cell"
            ),
            "hit_fraction": steps(frames["hit_fraction"], lambda x: x.mean("frame")).assign_attrs(
                units="1", long_name="share of samples marked as interfered"
            ),
        }
    )
    for name in ("target_range_m",):
        if name in frames.coords:
            out = out.assign_coords({name: frames[name]})
    out.attrs = {
        **frames.attrs,
        "baseline_n_active": int(ref),
        "floor_averaging": how_floor,
        "snr_averaging": how_snr,
    }
    return out


def evaluate_mitigation(
    ds: xr.Dataset,
    *,
    target_ranges_m: Sequence[float],
    methods: Sequence[str] = EVAL_METHODS,
    baseline: str | int = "clean",
    **kwargs: Any,
) -> xr.Dataset:
    """:func:`mitigation_frames` then :func:`mitigation_steps`: a (mitigation, step) dataset for the
    compare report. ``kwargs`` go to :func:`mitigation_frames`."""
    return mitigation_steps(
        mitigation_frames(ds, target_ranges_m=target_ranges_m, methods=methods, **kwargs), baseline=baseline
    )


# --- burst-detection scores -----------------------------------------------------------------
def _as_mask(m: Any, name: str) -> np.ndarray:
    arr = np.asarray(m.values if isinstance(m, xr.DataArray) else m)
    if arr.dtype != bool:
        raise InputError(f"{name} must be a boolean mask, got dtype {arr.dtype}")
    return arr


def truth_mask(interference: Any, noise_power: float, *, inr_db: float = 0.0) -> xr.DataArray:
    """Ground-truth burst mask from an interference-only ADC cube (no noise, no targets):
    True where the interference power, summed over channels, exceeds ``n_channel *
    noise_power * 10 ** (inr_db / 10)``; broadcast to every channel. ``noise_power`` is the
    thermal noise per complex sample in the same units (e.g. ``Host.noise_power_w``)."""
    arr = _adc_array(interference, "interference")
    if not noise_power > 0:
        raise InputError(f"noise_power must be positive, got {noise_power!r}")
    x = np.asarray(arr.values)
    p = (x.real**2 + x.imag**2).sum(axis=2, keepdims=True)
    hit = p > x.shape[2] * noise_power * 10.0 ** (inr_db / 10.0)
    return xr.DataArray(
        np.broadcast_to(hit, x.shape).copy(),
        dims=ADC_DIMS,
        coords={d: arr[d] for d in ADC_DIMS if d in arr.coords},
        name="truth_mask",
        attrs={"units": "1", "long_name": f"interference above {inr_db:g} dB INR per sample"},
    )


def simulated_truth_mask(
    host: Any, scene: Any, *, n_frames: int, rng: np.random.Generator, inr_db: float = 0.0
) -> xr.DataArray:
    """Ground-truth burst mask of a simulated run: the same scene with targets and noise off,
    simulated with a generator in the same state as the run's (the simulator gives every frame
    its own interference stream, so the interferers' carriers and timing are the same), passed
    through :func:`truth_mask` with the host's noise power. ``rng`` is consumed as by
    :func:`radarlab.sim.ifsim.simulate_adc`; pass a copy seeded like the run's."""
    from radarlab.sim.ifsim import Scene, simulate_adc

    only = Scene(
        interferers=scene.interferers, activation=scene.activation, name=f"{scene.name}-interference"
    )
    itf = simulate_adc(host, only, n_frames=n_frames, rng=rng, noise=False)
    return truth_mask(itf, host.noise_power_w, inr_db=inr_db)


def detection_scores(mask: Any, truth: Any, *, burst_cover: float = 0.5) -> xr.Dataset:
    """Sample-level ``precision`` and ``recall`` of a burst mask against ground truth (both
    boolean, same shape, channels collapsed with ``any``), their ``f1``, and
    ``burst_recall``: the share of true bursts (runs of the truth along samples) of which at
    least ``burst_cover`` of the samples were detected. Counts: ``n_true``, ``n_detected``,
    ``n_hit`` samples and ``n_true_bursts``."""
    m = _as_mask(mask, "mask")
    t = _as_mask(truth, "truth")
    if m.shape != t.shape:
        raise InputError(f"mask shape {m.shape} differs from the truth's {t.shape}")
    if m.ndim == 4:
        m, t = m.any(axis=2), t.any(axis=2)
    tp = int(np.count_nonzero(m & t))
    n_det = int(np.count_nonzero(m))
    n_true = int(np.count_nonzero(t))
    precision = tp / n_det if n_det else float("nan")
    recall = tp / n_true if n_true else float("nan")
    row, start, stop = burst_runs(t)
    flat = m.reshape(-1, m.shape[-1])
    cum = np.concatenate((np.zeros((flat.shape[0], 1), np.int64), np.cumsum(flat, axis=1)), axis=1)
    covered = (cum[row, stop] - cum[row, start]) / np.maximum(stop - start, 1)
    burst_recall = float(np.mean(covered >= burst_cover)) if row.size else float("nan")
    ok = n_det and n_true and (precision + recall) > 0
    f1 = 2 * precision * recall / (precision + recall) if ok else float("nan")
    scalars = {"precision": precision, "recall": recall, "f1": f1, "burst_recall": burst_recall}
    counts = {"n_true": n_true, "n_detected": n_det, "n_hit": tp, "n_true_bursts": int(row.size)}
    return xr.Dataset(
        {
            **{k: ((), v, {"units": "1"}) for k, v in scalars.items()},
            **{k: ((), v, {"units": "1"}) for k, v in counts.items()},
        },
        attrs={"burst_cover": float(burst_cover)},
    )
