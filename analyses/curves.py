"""Every per-step curve of one data source (a recording or its simulated twin), in one dataset.

:func:`adc_curves` takes the chain's output for an ADC session
(:func:`radarlab.chain.pipeline.process`: ``range_doppler``, ``noise_floor_db``,
``reference_snr_db``); :func:`detection_curves` takes a detection log (Radar B) with the
session's reference targets. Both return the same kind of dataset, so the comparison, the
report and the JSON treat measured and simulated data alike:

dims ``step`` (coords ``n_active``, ``n_frames``), ``frame`` (ADC data: ``frame_noise_floor_db``,
the floor of every frame), ``target`` (coords ``target`` = name,
``target_range_m``) and, for ADC data, ``detector`` (``ca_cfar``, ``fixed``). Variables, where
the data allow them: ``noise_floor_db``, ``noise_floor_std_db``, ``noise_rise_db`` (step);
``snr_db``, ``snr_std_db``, ``snr_loss_db``, ``seen_fraction``, ``detection_rate``
(step, target); ``false_per_frame`` (step); ``max_range_predicted_m``,
``max_range_measured_m`` (step); ``det_false_per_frame`` (detector, step),
``det_detection_rate`` (detector, step, target); ``n_similar_active``, ``extra_loss_db`` (step);
``degraded_from_n_active``, ``lost_from_n_active`` (target).

Problems that still let the analysis proceed (no interference-free step, a reference target
never seen when clean) are returned as warnings, not raised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
import xarray as xr

from analyses.detectors import detector_outcomes, detector_steps
from analyses.max_range import measured_max_range, predicted_max_range, target_degradation
from analyses.noise_floor import noise_floor_steps
from analyses.pd import detection_rate_steps, false_detections_steps
from analyses.similarity import extra_loss, interferer_similarity, similarity_steps
from analyses.snr import snr_steps, target_snr_from_log
from analyses.steps import NoCleanStepError, baseline_step, frame_steps
from analyses.uncertainty import (
    DEFAULT_BOOTSTRAP,
    bootstrap_steps,
    mean_db_statistic,
    power_mean_db_statistic,
)
from radarlab.errors import InputError

__all__ = ["AnalysisConfig", "adc_curves", "curves_to_json", "detection_curves", "primary_loss"]


@dataclass(frozen=True)
class AnalysisConfig:
    """Settings of the analyses (a session's ``[analysis]`` table overrides the defaults).

    ``noise_averaging`` / ``snr_averaging``: "power" or "db" across the frames of a step;
    ``detect_fraction``: a target counts as detected in a step when seen in at least this
    fraction of its frames; ``degraded_fraction``: below it a target counts as degraded;
    ``pfa``, ``guard``, ``train`` (doppler, range cells): the detectors; ``gate_m``: range gate
    of the target association; ``clean_max_range_m``: interference-free R_max for the predicted
    curve (default: the measured one of the clean step); ``n_boot``, ``bootstrap_seed``,
    ``confidence``: the frame bootstrap of the rises' and losses' errors
    (:mod:`analyses.uncertainty`).
    """

    noise_averaging: str = "power"
    snr_averaging: str = "db"
    baseline: str = "clean"
    detect_fraction: float = 0.5
    degraded_fraction: float = 0.9
    pfa: float = 1e-4
    guard: tuple[int, int] = (2, 2)
    train: tuple[int, int] = (4, 8)
    gate_m: float = 1.5
    doppler_gate_bins: int = 1
    similarity_threshold: float = 0.5
    clean_max_range_m: float | None = None
    n_boot: int = DEFAULT_BOOTSTRAP
    bootstrap_seed: int = 0
    confidence: float = 0.95

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> AnalysisConfig:
        """Defaults overridden by the known keys of ``values`` (unknown keys: InputError)."""
        values = dict(values or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise InputError(
                f"unknown [analysis] key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        for key in ("guard", "train"):
            if key in values:
                values[key] = tuple(int(v) for v in values[key])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for the cache key and metrics.json)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def _baseline(obj: xr.DataArray, cfg: AnalysisConfig, warnings: list[str]) -> str | int:
    try:
        baseline_step(obj, cfg.baseline)
        return cfg.baseline
    except NoCleanStepError as err:
        lowest = baseline_step(obj, "lowest")
        warnings.append(
            f"{err}; rises and losses are taken relative to the step with {lowest} active interferers instead"
        )
        return "lowest"


def _target_names(session: Any, n: int) -> list[str]:
    names = [t.name for t in getattr(session, "targets", ())]
    return names if len(names) == n else [f"target{i}" for i in range(n)]


def _range_and_similarity(
    curves: xr.Dataset,
    session: Any,
    frames: xr.DataArray,
    loss: xr.DataArray | None,
    cfg: AnalysisConfig,
    warnings: list[str],
) -> xr.Dataset:
    if "detection_rate" in curves:
        rate = curves["detection_rate"]
        curves["max_range_measured_m"] = measured_max_range(rate, fraction=cfg.detect_fraction)
        curves = curves.merge(
            target_degradation(rate, degraded_fraction=cfg.degraded_fraction, fraction=cfg.detect_fraction)
        )
        for name in rate["target"].values:
            r0 = float(rate.sel(target=name).isel(step=0))
            if r0 < cfg.detect_fraction:
                rng = float(rate["target_range_m"].sel(target=name))
                warnings.append(
                    f"reference target {name} at {rng:g} m was detected in only {r0:.0%} of the "
                    f"frames of the reference step: check its position and RCS in the manifest"
                )
    clean = cfg.clean_max_range_m
    if clean is None and "max_range_measured_m" in curves:
        clean = float(curves["max_range_measured_m"].isel(step=0))
    if loss is not None and clean is not None and np.isfinite(clean):
        curves["max_range_predicted_m"] = predicted_max_range(loss, clean)
        curves.attrs["clean_max_range_m"] = clean
    host = getattr(session, "waveform", None)
    interferers = getattr(session, "interferers", ())
    if host is not None and interferers and loss is not None:
        band = dict(getattr(session, "simulation", {}) or {}).get("carrier_band_hz")
        sims = interferer_similarity(host, interferers, carrier_band_hz=None if band is None else tuple(band))
        sets = session.active_sets(
            frames["frame"].values, frames["frame_time_s"].values if "frame_time_s" in frames.coords else None
        )
        act = frames["active_interferers"].values
        by_count: dict[int, tuple[int, ...]] = {}
        for n, s in zip(act, sets):
            by_count.setdefault(int(n), tuple(s))
        marks = similarity_steps(
            curves["n_active"].values, by_count, sims, threshold=cfg.similarity_threshold
        )
        curves["n_similar_active"] = marks["n_similar_active"].assign_coords(step=curves["step"])
        extra = extra_loss(loss, curves["n_similar_active"])
        curves["extra_loss_db"] = extra["extra_loss_db"].assign_coords(step=curves["step"])
        curves.attrs["first_similar_n_active"] = marks.attrs["first_similar_n_active"]
        curves.attrs["mean_extra_loss_db"] = extra.attrs["mean_extra_loss_db"]
        curves.attrs["similar_interferers"] = ",".join(
            str(i) for i, s in sims.items() if s >= cfg.similarity_threshold
        )
    return curves


def primary_loss(curves: xr.Dataset) -> tuple[str, xr.DataArray] | None:
    """The curve the comparison is judged on: the noise-floor rise where there is one, else the
    SNR loss of the reference target seen most often (the nearest, usually)."""
    if "noise_rise_db" in curves:
        return "noise_rise_db", curves["noise_rise_db"]
    if "snr_loss_db" in curves:
        seen = curves["seen_fraction"].mean("step")
        name = str(curves["target"].values[int(seen.argmax())])
        return f"snr_loss_db[{name}]", curves["snr_loss_db"].sel(target=name, drop=True)
    return None


def _statistic(how: str) -> Any:
    return power_mean_db_statistic if how == "power" else mean_db_statistic


def _errors(
    cfg: AnalysisConfig, ref: int, floor_db: xr.DataArray | None, snr_db: xr.DataArray | None
) -> list[xr.Dataset]:
    """Bootstrap errors of the floor rise and the SNR losses (one seeded Generator, floor first)."""
    rng = np.random.default_rng(cfg.bootstrap_seed)
    out = []
    common = {"baseline_n_active": ref, "rng": rng, "n_boot": cfg.n_boot, "confidence": cfg.confidence}
    if floor_db is not None:
        out.append(
            bootstrap_steps(floor_db, statistic=_statistic(cfg.noise_averaging), name="noise_rise", **common)
        )
    if snr_db is not None:
        out.append(
            bootstrap_steps(
                snr_db.transpose("frame", ...),
                statistic=_statistic(cfg.snr_averaging),
                sign=-1.0,
                name="snr_loss",
                **common,
            )
        )
    for ds in out:
        ds.attrs = {}
    return out


def _common(curves: list[xr.Dataset]) -> xr.Dataset:
    return xr.merge(curves, compat="override", join="outer", combine_attrs="drop_conflicts")


def adc_curves(
    processed: xr.Dataset, session: Any, cfg: AnalysisConfig | None = None
) -> tuple[xr.Dataset, list[str]]:
    """All per-step curves of a processed ADC session (the chain's output), and warnings."""
    cfg = cfg or AnalysisConfig()
    warnings: list[str] = []
    floor = processed["noise_floor_db"]
    frame_steps(floor)
    base = _baseline(floor, cfg, warnings)
    parts = [noise_floor_steps(floor, how=cfg.noise_averaging, baseline=base)]
    attrs: dict[str, Any] = {
        "averaging": cfg.noise_averaging,
        "snr_averaging": cfg.snr_averaging,
        "baseline_n_active": parts[0].attrs["baseline_n_active"],
        "kind": "adc",
    }
    if "reference_snr_db" in processed:
        snr = processed["reference_snr_db"]
        names = _target_names(session, snr.sizes["target"])
        snr = snr.assign_coords(target=names)
        parts.append(snr_steps(snr, how=cfg.snr_averaging, baseline=base))
        outcomes = detector_outcomes(
            processed["range_doppler"],
            floor,
            snr["target_range_m"].values,
            target_names=names,
            pfa=cfg.pfa,
            guard=cfg.guard,
            train=cfg.train,
            n_looks=int(processed.attrs.get("n_looks_count", 1)),
            gate_m=cfg.gate_m,
            doppler_gate_bins=cfg.doppler_gate_bins,
            baseline=base,
        )
        det = detector_steps(outcomes)
        attrs["fixed_level_db"] = float(outcomes.attrs["fixed_level_db"])
        parts.append(det)
        parts.append(
            xr.Dataset(
                {
                    "detection_rate": det["det_detection_rate"].sel(detector="ca_cfar", drop=True),
                    "false_per_frame": det["det_false_per_frame"].sel(detector="ca_cfar", drop=True),
                }
            )
        )
    else:
        warnings.append("the session lists no reference target: SNR, detection and range curves are left out")
    snr_frames = None
    if "reference_snr_db" in processed:
        snr_frames = processed["reference_snr_db"].assign_coords(
            target=_target_names(session, processed["reference_snr_db"].sizes["target"])
        )
    parts += _errors(cfg, int(attrs["baseline_n_active"]), floor, snr_frames)
    curves = _common(parts)
    curves.attrs = attrs
    curves.attrs["n_boot"] = int(cfg.n_boot)
    curves.attrs["confidence"] = float(cfg.confidence)
    curves = _range_and_similarity(curves, session, floor, curves["noise_rise_db"], cfg, warnings)
    curves["frame_noise_floor_db"] = xr.DataArray(
        floor.values,
        dims="frame",
        coords={
            "frame": floor["frame"].values,
            "active_interferers": ("frame", floor["active_interferers"].values),
        },
        attrs={"units": "dB", "long_name": "noise floor of every frame"},
    )
    return curves, warnings


def detection_curves(
    detected: xr.DataArray,
    snr_db: xr.DataArray,
    n_false: xr.DataArray,
    session: Any,
    cfg: AnalysisConfig | None = None,
    *,
    noise_db: xr.DataArray | None = None,
) -> tuple[xr.Dataset, list[str]]:
    """All per-step curves of a detection log, from its association with the reference
    targets: ``detected`` and ``snr_db`` (frame, target; coords ``target``,
    ``target_range_m``), ``n_false`` (frame); optionally the logged per-frame noise level
    ``noise_db`` (frame), which gives a noise-floor rise. Returns the curves and warnings."""
    cfg = cfg or AnalysisConfig()
    warnings: list[str] = []
    base = _baseline(n_false, cfg, warnings)
    snr = target_snr_from_log(detected, snr_db)
    parts = [
        snr_steps(snr, how=cfg.snr_averaging, baseline=base),
        xr.Dataset({"detection_rate": detection_rate_steps(detected)}),
        false_detections_steps(n_false)[["false_per_frame"]],
    ]
    has_noise = noise_db is not None and bool(np.isfinite(noise_db.values).any())
    if has_noise:
        parts.insert(0, noise_floor_steps(noise_db, how=cfg.noise_averaging, baseline=base))
    ref = int(parts[0].attrs["baseline_n_active"])
    parts += _errors(cfg, ref, noise_db if has_noise else None, snr)
    curves = _common(parts)
    curves.attrs = {
        "snr_averaging": cfg.snr_averaging,
        "averaging": cfg.noise_averaging,
        "kind": "detections",
        "baseline_n_active": ref,
        "n_boot": int(cfg.n_boot),
        "confidence": float(cfg.confidence),
    }
    loss = primary_loss(curves)
    curves = _range_and_similarity(curves, session, n_false, None if loss is None else loss[1], cfg, warnings)
    if noise_db is not None and "noise_rise_db" in curves:
        coords = {"frame": noise_db["frame"].values}
        if "active_interferers" in noise_db.coords:
            coords["active_interferers"] = ("frame", noise_db["active_interferers"].values)
        curves["frame_noise_floor_db"] = xr.DataArray(
            noise_db.values,
            dims="frame",
            coords=coords,
            attrs={"units": "dB", "long_name": "logged noise level of every frame"},
        )
    return curves, warnings


def _values(da: xr.DataArray) -> Any:
    arr = np.asarray(da.values)
    if arr.dtype.kind == "b":
        return arr.tolist()
    if arr.dtype.kind in "iu":
        return arr.astype(int).tolist()
    return (
        [None if not np.isfinite(v) else float(v) for v in arr.ravel()]
        if arr.ndim <= 1
        else [_values(da[{da.dims[0]: i}]) for i in range(arr.shape[0])]
    )


def curves_to_json(curves: xr.Dataset) -> dict[str, Any]:
    """The curves as plain lists: per-step variables as lists over ``n_active``, per-target
    ones as ``{target: list}``, per-detector ones as ``{detector: ...}``."""
    out: dict[str, Any] = {"n_active": _values(curves["n_active"]), "n_frames": _values(curves["n_frames"])}
    if "target" in curves.dims:
        out["targets"] = {
            str(t): float(r) for t, r in zip(curves["target"].values, curves["target_range_m"].values)
        }
    for name, var in curves.data_vars.items():
        dims = var.dims
        if dims == ("step",):
            out[name] = _values(var)
        elif set(dims) == {"step", "target"}:
            out[name] = {str(t): _values(var.sel(target=t)) for t in curves["target"].values}
        elif dims == ("target",):
            out[name] = {
                str(t): _values(var.sel(target=t).expand_dims("x"))[0] for t in curves["target"].values
            }
        elif "detector" in dims:
            sub = {}
            for d in curves["detector"].values:
                v = var.sel(detector=d)
                sub[str(d)] = (
                    _values(v)
                    if v.dims == ("step",)
                    else {str(t): _values(v.sel(target=t)) for t in curves["target"].values}
                )
            out[name] = sub
    out["attrs"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in curves.attrs.items()}
    return out
