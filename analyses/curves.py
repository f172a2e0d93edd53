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

Over 500 lines because every per-step curve of one source is built from the same steps,
baseline and bootstrap.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any
from warnings import catch_warnings, simplefilter

import numpy as np
import xarray as xr

from analyses.detectors import detector_outcomes, detector_steps
from analyses.max_range import (
    NEVER,
    farthest_detected_m,
    first_below_index,
    predicted_max_range,
    target_degradation,
)
from analyses.noise_floor import noise_floor_steps
from analyses.pd import (
    binomial_se,
    cluster_rate_se,
    detection_rate_steps,
    false_detections_steps,
    wilson_interval,
)
from analyses.similarity import extra_loss, interferer_similarity, similarity_steps
from analyses.snr import snr_steps, target_snr_from_log
from analyses.steps import NoCleanStepError, baseline_step, frame_steps
from analyses.uncertainty import (
    DEFAULT_BOOTSTRAP,
    bootstrap_steps,
    mean_db_statistic,
    power_mean_db_statistic,
    unit_bootstrap_rates,
)
from radarlab.errors import InputError

__all__ = [
    "AnalysisConfig",
    "adc_curves",
    "curves_to_json",
    "detection_curves",
    "detection_statistics",
    "error_name",
    "missing_errors",
    "primary_loss",
]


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


def detection_statistics(
    curves: xr.Dataset, frame_detected: xr.DataArray, cfg: AnalysisConfig, warnings: list[str] | None = None
) -> xr.Dataset:
    """Per-frame detection analyses of one source, with their errors, added to ``curves``.

    ``frame_detected``: (frame, target) booleans, whether each reference target was detected in
    each frame (coords ``active_interferers`` and, optionally, ``chunk``: the id of the
    independent unit each frame belongs to; without it every frame is its own unit). Adds:

    * ``frame_detected`` (frame, target), the input (kept for re-analysis);
    * ``detection_rate`` (step, target, fraction of frames), its standard error
      ``detection_rate_se`` (binomial over frames; over chunks: the ratio-estimator error) and a
      95 % Wilson interval ``detection_rate_lo`` / ``detection_rate_hi``; coordinate ``n_units``
      (step): the independent units (frames or chunks) behind each step;
    * ``max_range_measured_m`` (step): the farthest target detected in at least
      ``cfg.detect_fraction`` of the frames, with ``max_range_measured_se_m`` and a 95 %
      interval ``max_range_measured_lo_m`` / ``_hi_m`` from a bootstrap over the units;
    * ``degraded_from_n_active`` / ``lost_from_n_active`` (target; -1 = never, see
      :data:`analyses.max_range.NEVER`) with their 95 % bootstrap intervals ``*_lo`` / ``*_hi``
      (a bound of -1: never in that share of the replicas), and ``clean_rate``.
    """
    flags = frame_detected.transpose("frame", "target")
    steps = frame_steps(flags)
    levels = np.asarray(curves["n_active"].values)
    flags = flags.sel(frame=steps["frame"].values)
    step_index = np.searchsorted(levels, steps.values)
    has_chunk = "chunk" in flags.coords
    unit = np.asarray(flags["chunk"].values) if has_chunk else np.arange(flags.sizes["frame"])
    x = np.asarray(flags.values, dtype=bool)
    n_steps, n_targets = levels.size, x.shape[1]
    hits = np.zeros((n_steps, n_targets))
    np.add.at(hits, step_index, x)
    n_frames = np.bincount(step_index, minlength=n_steps).astype(float)
    rate = hits / np.maximum(n_frames, 1)[:, None]
    rate[n_frames == 0] = np.nan
    n_units = np.array([np.unique(unit[step_index == k]).size for k in range(n_steps)])
    if has_chunk:
        se = np.full_like(rate, np.nan)
        for k in range(n_steps):
            rows = step_index == k
            ids, inv = np.unique(unit[rows], return_inverse=True)
            uh = np.zeros((ids.size, n_targets))
            np.add.at(uh, inv, x[rows])
            se[k] = cluster_rate_se(uh, np.bincount(inv, minlength=ids.size))
        with np.errstate(invalid="ignore", divide="ignore"):
            n_eff = np.where(se > 0, rate * (1 - rate) / se**2, n_units[:, None])
        n_eff = np.minimum(n_eff, n_frames[:, None])
    else:
        se = binomial_se(rate, n_frames[:, None])
        n_eff = np.broadcast_to(n_frames[:, None], rate.shape)
    lo, hi = wilson_interval(rate, n_eff)
    unit_name = "chunk" if has_chunk else "frame"
    sd = ("step", "target")
    tcoords = {k: v for k, v in curves.coords.items() if v.dims == ("target",)}
    curves = curves.assign_coords(
        n_units=("step", n_units.astype(np.int64), {"units": "1", "long_name": f"independent {unit_name}s"})
    )
    curves.attrs["detection_units"] = unit_name
    curves.attrs["detect_fraction"] = float(cfg.detect_fraction)
    curves.attrs["degraded_fraction"] = float(cfg.degraded_fraction)
    curves["frame_detected"] = xr.DataArray(
        x.astype(np.int8),
        dims=("frame", "target"),
        coords={
            "frame": flags["frame"].values,
            "active_interferers": ("frame", steps.values),
            **({"chunk": ("frame", unit)} if has_chunk else {}),
        },
        attrs={"units": "1", "long_name": "reference target detected in the frame (1) or not (0)"},
    )
    rate_da = xr.DataArray(rate, dims=sd, coords=curves["detection_rate"].coords)
    curves["detection_rate"] = rate_da.assign_attrs(
        units="1", long_name="fraction of the step's frames in which the target was detected"
    )
    curves["detection_rate_se"] = (
        sd,
        se,
        {"units": "1", "long_name": f"standard error of the detection rate ({unit_name}s as units)"},
    )
    curves["detection_rate_lo"] = (sd, lo, {"units": "1", "long_name": "95 % Wilson interval, low end"})
    curves["detection_rate_hi"] = (sd, hi, {"units": "1", "long_name": "95 % Wilson interval, high end"})
    ranges = np.asarray(curves["target_range_m"].values, dtype=float)
    frac = cfg.detect_fraction
    curves["max_range_measured_m"] = xr.DataArray(
        farthest_detected_m(rate, ranges, frac),
        dims="step",
        attrs={
            "units": "m",
            "long_name": f"farthest reference target detected in >= {frac:.0%} of the frames",
        },
    )
    deg = target_degradation(curves["detection_rate"], degraded_fraction=cfg.degraded_fraction, fraction=frac)
    for name in ("degraded_from_n_active", "lost_from_n_active", "clean_rate"):
        curves[name] = deg[name]
    rng = np.random.default_rng([int(cfg.bootstrap_seed), 14])
    boot = unit_bootstrap_rates(x, step_index, unit, n_steps=n_steps, rng=rng, n_boot=cfg.n_boot)
    far = farthest_detected_m(boot, ranges, frac)  # (boot, step)
    with catch_warnings():
        simplefilter("ignore", RuntimeWarning)
        curves["max_range_measured_se_m"] = (
            "step",
            np.nanstd(far, axis=0, ddof=1),
            {"units": "m", "long_name": f"bootstrap standard error over {unit_name}s"},
        )
        q = np.nanquantile(far, [0.025, 0.975], axis=0)
    curves["max_range_measured_lo_m"] = ("step", q[0], {"units": "m", "long_name": "95 % interval, low end"})
    curves["max_range_measured_hi_m"] = ("step", q[1], {"units": "m", "long_name": "95 % interval, high end"})
    padded = np.append(levels, NEVER)
    for name, level, stays in (
        ("degraded_from_n_active", cfg.degraded_fraction, False),
        ("lost_from_n_active", frac, True),
    ):
        idx = first_below_index(boot, level, stays=stays)  # (boot, target), n_steps = never
        qlo, qhi = (np.quantile(idx, p, axis=0, method="inverted_cdf") for p in (0.025, 0.975))
        for suffix, q_idx, end in (("lo", qlo, "low"), ("hi", qhi, "high")):
            curves[f"{name}_{suffix}"] = xr.DataArray(
                padded[q_idx].astype(np.int64),
                dims="target",
                coords=tcoords,
                attrs={"units": "1", "never": NEVER, "long_name": f"95 % bootstrap interval, {end} end"},
            )
    if warnings is not None:
        for name, r0 in zip(curves["target"].values, rate[0]):
            if r0 < frac:
                rng_m = float(curves["target_range_m"].sel(target=name))
                warnings.append(
                    f"reference target {name} at {rng_m:g} m was detected in only {r0:.0%} of the "
                    f"frames of the reference step: check its position and RCS in the manifest"
                )
    return curves


def _range_and_similarity(
    curves: xr.Dataset,
    session: Any,
    frames: xr.DataArray,
    loss: tuple[str, xr.DataArray] | None,
    cfg: AnalysisConfig,
    warnings: list[str],
    frame_detected: xr.DataArray | None = None,
) -> xr.Dataset:
    if frame_detected is not None and "detection_rate" in curves:
        curves = detection_statistics(curves, frame_detected, cfg, warnings)
    loss_name = None if loss is None else loss[0]
    loss = None if loss is None else loss[1]
    clean = cfg.clean_max_range_m
    if clean is None and "max_range_measured_m" in curves:
        clean = float(curves["max_range_measured_m"].isel(step=0))
    if loss is not None and clean is not None and np.isfinite(clean) and clean > 0:
        curves = _predicted_range(curves, loss_name or "", loss, float(clean), cfg)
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
        se_db = _loss_se(curves, loss_name or "")
        if se_db is not None:
            similar = curves["n_similar_active"] > 0
            curves["extra_loss_se_db"] = se_db.where(similar).assign_attrs(
                units="dB", long_name="standard error of the extra loss (the loss's; fit error left out)"
            )
            k = int(similar.sum())
            if k:
                curves.attrs["mean_extra_loss_se_db"] = float(np.sqrt((se_db.where(similar) ** 2).sum()) / k)
        curves.attrs["first_similar_n_active"] = marks.attrs["first_similar_n_active"]
        curves.attrs["mean_extra_loss_db"] = extra.attrs["mean_extra_loss_db"]
        curves.attrs["similar_interferers"] = ",".join(
            str(i) for i, s in sims.items() if s >= cfg.similarity_threshold
        )
    return curves


def _loss_se(curves: xr.Dataset, loss_name: str) -> xr.DataArray | None:
    """The standard error (dB) of the curve ``loss_name`` ("noise_rise_db", "snr_loss_db[t]")."""
    if loss_name == "noise_rise_db":
        return curves["noise_rise_se_db"] if "noise_rise_se_db" in curves else None
    if loss_name.startswith("snr_loss_db[") and "snr_loss_se_db" in curves:
        return curves["snr_loss_se_db"].sel(target=loss_name[len("snr_loss_db[") : -1], drop=True)
    return None


def _predicted_range(
    curves: xr.Dataset, loss_name: str, loss: xr.DataArray, clean_m: float, cfg: AnalysisConfig
) -> xr.Dataset:
    """The radar-equation range from ``loss`` (dB) and the clean range, with its delta-method
    error from the loss's standard error, and attributes saying which average it rests on."""
    pred = predicted_max_range(loss, clean_m)
    se_db = _loss_se(curves, loss_name)
    if loss_name == "noise_rise_db":
        basis = f"{cfg.noise_averaging}-averaged noise-floor rise"
    else:
        basis = f"{cfg.snr_averaging}-averaged SNR loss of {loss_name[len('snr_loss_db[') : -1]}"
    averaging = cfg.noise_averaging if loss_name == "noise_rise_db" else cfg.snr_averaging
    curves["max_range_predicted_m"] = pred.assign_attrs(
        units="m",
        long_name="maximum detection range from the radar equation",
        loss_curve=loss_name,
        averaging=averaging,
        basis=basis,
        clean_max_range_m=clean_m,
        comment="R_clean * 10^(-loss/40); R_clean taken as exact (the farthest target detected at the "
        "clean step, or [analysis] clean_max_range_m)",
    )
    if se_db is not None:
        curves["max_range_predicted_se_m"] = (pred * np.log(10.0) / 40.0 * se_db).assign_attrs(
            units="m", long_name="standard error from the loss's standard error (delta method)"
        )
    curves.attrs["clean_max_range_m"] = clean_m
    curves.attrs["max_range_predicted_basis"] = basis
    curves.attrs["max_range_predicted_averaging"] = averaging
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


def _expand_frames(outcomes: xr.Dataset, index: np.ndarray, like: xr.DataArray) -> xr.Dataset:
    """Per-frame ``outcomes`` of distinct maps laid out as the frames of ``like``: frame ``i``
    takes the row ``index[i]``, with the frame coordinates of ``like``."""
    out = outcomes.isel(frame=np.asarray(index))
    names = [k for k, v in out.coords.items() if v.dims == ("frame",) and k in like.coords]
    return out.assign_coords({k: like[k].variable for k in names})


def adc_curves(
    processed: xr.Dataset,
    session: Any,
    cfg: AnalysisConfig | None = None,
    *,
    maps: xr.DataArray | None = None,
    map_index: np.ndarray | None = None,
) -> tuple[xr.Dataset, list[str]]:
    """All per-step curves of a processed ADC session (the chain's output), and warnings.

    ``maps`` with ``map_index``: the range-Doppler maps (dB) of distinct frames only, frame ``i``
    of ``processed`` having the map ``maps[map_index[i]]`` (the twin, whose steps share many
    frames); ``processed`` then needs no ``range_doppler``. The detectors run on each distinct
    map once; every detector works frame by frame, so the curves are those of the full maps."""
    cfg = cfg or AnalysisConfig()
    if (maps is None) != (map_index is None):
        raise ValueError("adc_curves takes maps and map_index together")
    warnings: list[str] = []
    frame_det = None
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
            processed["range_doppler"] if maps is None else maps,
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
        if map_index is not None:
            outcomes = _expand_frames(outcomes, map_index, floor)
        frame_det = outcomes["detected"].sel(detector="ca_cfar", drop=True)
        det = detector_steps(outcomes)
        attrs["fixed_level_db"] = float(outcomes.attrs["fixed_level_db"])
        attrs["fixed_level_reference"] = "dB re 1 ADC count squared per sample, as the range-Doppler map"
        parts.append(det)
        parts.append(
            xr.Dataset(
                {
                    "detection_rate": det["det_detection_rate"].sel(detector="ca_cfar", drop=True),
                    "false_per_frame": det["det_false_per_frame"].sel(detector="ca_cfar", drop=True),
                    "false_per_frame_se": det["det_false_per_frame_se"].sel(detector="ca_cfar", drop=True),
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
    curves["noise_floor_db"].attrs["reference"] = "1 ADC count squared per sample"
    curves.attrs["n_boot"] = int(cfg.n_boot)
    curves.attrs["confidence"] = float(cfg.confidence)
    curves = _range_and_similarity(
        curves, session, floor, ("noise_rise_db", curves["noise_rise_db"]), cfg, warnings, frame_det
    )
    curves["frame_noise_floor_db"] = xr.DataArray(
        floor.values,
        dims="frame",
        coords={
            "frame": floor["frame"].values,
            "active_interferers": ("frame", floor["active_interferers"].values),
        },
        attrs={
            "units": "dB",
            "reference": "1 ADC count squared per sample (the chain's noise-scaled maps)",
            "long_name": "noise floor of every frame",
        },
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
        false_detections_steps(n_false)[["false_per_frame", "false_per_frame_se"]],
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
    if "noise_floor_db" in curves:
        curves["noise_floor_db"].attrs["reference"] = "the radar's logged noise level"
    loss = primary_loss(curves)
    curves = _range_and_similarity(curves, session, n_false, loss, cfg, warnings, detected.astype(bool))
    if noise_db is not None and "noise_rise_db" in curves:
        coords = {"frame": noise_db["frame"].values}
        if "active_interferers" in noise_db.coords:
            coords["active_interferers"] = ("frame", noise_db["active_interferers"].values)
        curves["frame_noise_floor_db"] = xr.DataArray(
            noise_db.values,
            dims="frame",
            coords=coords,
            attrs={
                "units": "dB",
                "reference": "the radar's own logged noise level (its reference unstated in the log)",
                "long_name": "logged noise level of every frame",
            },
        )
    return curves, warnings


#: Per-step variables that are not estimates needing an error: spreads, counts, closed forms and
#: the errors themselves (see :func:`missing_errors`).
_NOT_ESTIMATES = ("_std_db", "_min_db", "_max_db", "_recording_sd_db", "_expected_db")


def error_name(name: str) -> str:
    """The name of the standard error of a curve: ``x_db`` -> ``x_se_db``, ``x_m`` -> ``x_se_m``,
    else ``x_se``."""
    for unit in ("_db", "_m"):
        if name.endswith(unit):
            return f"{name[: -len(unit)]}_se{unit}"
    return f"{name}_se"


def missing_errors(curves: xr.Dataset) -> list[str]:
    """The per-step estimates of ``curves`` that lack their standard error (:func:`error_name`):
    empty when every per-step figure carries its error."""
    out = []
    for name, var in curves.data_vars.items():
        if "step" not in var.dims or var.dtype.kind not in "fc":
            continue
        if any(t in name for t in ("_se", "_lo", "_hi")) or name.endswith(_NOT_ESTIMATES):
            continue
        if name in ("n_seen", "n_similar_active", "predicted_loss_db"):
            continue
        if error_name(name) not in curves:
            out.append(name)
    return out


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
    ones as ``{target: list}``, per-detector ones as ``{detector: ...}``; ``n_units`` the
    independent units of every step (``attrs.detection_units``: frames, or the twin's chunks);
    a degraded / lost step of "never" is null. Per-frame variables are left out."""
    out: dict[str, Any] = {"n_active": _values(curves["n_active"]), "n_frames": _values(curves["n_frames"])}
    if "n_units" in curves.coords:
        out["n_units"] = _values(curves["n_units"])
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
            if "never" in var.attrs:  # -1 = never up to the last step: null in JSON
                out[name] = {t: (None if v == var.attrs["never"] else v) for t, v in out[name].items()}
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
