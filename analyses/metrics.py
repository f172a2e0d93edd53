"""The one contract of ``radarlab compare``'s numbers: the :class:`Metrics` object behind
``metrics.json``, the report and ``--json``. ``analyses/metrics.schema.json`` is its JSON Schema
(the tests validate every written ``metrics.json`` against it); a change here changes both.

Units: every ``*_db`` value is in dB (rises and losses re the session's baseline step, SNRs re
the frame's noise floor), ``*_m`` in metres, ``*_fraction`` a ratio; ``None`` is "not
available" (JSON null) and, for the ``degraded_from_n_active`` / ``lost_from_n_active``
headline values, ``-1`` is "never up to the last step".
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import xarray as xr

from radarlab import __version__
from radarlab.jsonsafe import json_safe

__all__ = [
    "METRICS_SCHEMA",
    "AgreementSummary",
    "Metrics",
    "SessionInfo",
    "compare_json",
    "headline",
    "load_schema",
    "mitigation_to_json",
]

#: Where the JSON Schema of ``metrics.json`` lives (shipped with the package).
METRICS_SCHEMA = Path(__file__).with_name("metrics.schema.json")


class SessionInfo(TypedDict):
    """What was compared: the session and its data."""

    name: str
    environment: str
    radar: str
    manifest: str
    kind: str  # "adc" | "detections"
    format: str
    n_frames: int


class AgreementSummary(TypedDict):
    """:meth:`analyses.agreement.Agreement.summary` of one curve."""

    name: str
    max_abs_difference_db: float | None
    mean_difference_db: float | None
    mean_abs_difference_db: float | None
    tolerance_db: float
    verdict: str
    passed: bool
    missing_in_simulation: list[int]
    missing_in_measurement: list[int]
    steps: list[dict[str, Any]]


class Metrics(TypedDict):
    """Everything ``radarlab compare`` found about one session."""

    session: SessionInfo
    radarlab_version: str
    seed: int | None
    tolerance_db: float
    analysis: dict[str, Any]
    mitigation: str | None
    primary_curve: str | None
    passed: bool | None
    verdict: str | None
    twin_frames_per_step: int | None
    max_abs_difference_db: float | None
    mean_difference_db: float | None
    agreement: list[AgreementSummary]
    measured: dict[str, Any]
    simulated: dict[str, Any] | None
    headline: dict[str, dict[str, Any]]
    mitigation_eval: dict[str, Any] | None
    warnings: list[str]
    method: str


def load_schema() -> dict[str, Any]:
    """The JSON Schema of ``metrics.json``."""
    return json.loads(METRICS_SCHEMA.read_text(encoding="utf-8"))


def headline(curves: xr.Dataset) -> dict[str, Any]:
    """The headline numbers of one source's curves: at the last (most interferers) step and the
    clean one, per target and per detector (keys ``name[target]``)."""
    last = -1
    out: dict[str, Any] = {"max_n_active": int(curves["n_active"].values[last])}
    if "noise_rise_db" in curves:
        out["noise_rise_at_max_db"] = float(curves["noise_rise_db"].values[last])
    if "max_range_predicted_m" in curves:
        r = curves["max_range_predicted_m"].values
        ok = bool(np.isfinite(r[0]) and r[0])
        out["range_loss_at_max_fraction"] = float(1 - r[last] / r[0]) if ok else None
    if "max_range_measured_m" in curves:
        out["max_range_clean_m"] = float(curves["max_range_measured_m"].values[0])
        out["max_range_at_max_m"] = float(curves["max_range_measured_m"].values[last])
    if "snr_db" in curves:
        for t in curves["target"].values:
            out[f"snr_clean_db[{t}]"] = float(curves["snr_db"].sel(target=t).values[0])
            out[f"snr_loss_at_max_db[{t}]"] = float(curves["snr_loss_db"].sel(target=t).values[last])
    if "degraded_from_n_active" in curves:
        for t in curves["target"].values:
            out[f"degraded_from_n_active[{t}]"] = int(curves["degraded_from_n_active"].sel(target=t))
            out[f"lost_from_n_active[{t}]"] = int(curves["lost_from_n_active"].sel(target=t))
    if "det_false_per_frame" in curves:
        for d in curves["detector"].values:
            fa = curves["det_false_per_frame"].sel(detector=d).values
            out[f"false_per_frame_clean[{d}]"] = float(fa[0])
            out[f"false_per_frame_at_max[{d}]"] = float(fa[last])
    if "mean_extra_loss_db" in curves.attrs:
        out["first_similar_n_active"] = int(curves.attrs["first_similar_n_active"])
        out["mean_extra_loss_similar_db"] = float(curves.attrs["mean_extra_loss_db"])
    return out


def mitigation_to_json(ev: xr.Dataset) -> dict[str, Any]:
    """The mitigation evaluation as plain lists: per method the rise, its reduction and per
    target the SNR loss and the peak's range, over ``n_active``."""
    out: dict[str, Any] = {"n_active": [int(v) for v in ev["n_active"].values], "methods": {}}
    for m in ev["mitigation"].values:
        e = ev.sel(mitigation=m)
        out["methods"][str(m)] = {
            "noise_rise_db": [float(v) for v in e["noise_rise_db"].values],
            "rise_reduction_db": [float(v) for v in e["rise_reduction_db"].values],
            "snr_loss_db": {
                str(t): [float(v) for v in e["snr_loss_db"].sel(target=t).values] for t in ev["target"].values
            },
            "peak_range_m": {
                str(t): [float(v) for v in e["peak_range_m"].sel(target=t).values]
                for t in ev["target"].values
            },
            "hit_fraction": [float(v) for v in e["hit_fraction"].values],
        }
    return out


def method_text(
    measured: xr.Dataset,
    cfg: Any,
    *,
    seed: int | None,
    twin_fps: int | None,
    primary: str | None,
    tolerance_db: float,
) -> str:
    """One paragraph saying how every number was made."""
    return (
        f"Frames grouped by the number of active interferers; noise floor per frame "
        f"{measured.attrs.get('averaging', 'power')}-averaged within a step, reference-target SNR "
        f"{measured.attrs.get('snr_averaging', 'db')}-averaged over the frames where the target was "
        f"seen; rises and losses relative to the step with {measured.attrs.get('baseline_n_active')} "
        f"active; a target counts as detected in a step when seen in at least "
        f"{cfg.detect_fraction:.0%} of its frames; errors: bootstrap over the frames of each step "
        f"and of the reference step ({cfg.n_boot} resamples, seed {cfg.bootstrap_seed}, "
        f"{cfg.confidence:.0%} intervals); the twin (seed {seed}) simulates {twin_fps} frames per "
        f"step, so its bootstrap error is its Monte Carlo error; agreement = measured minus "
        f"simulated per step, judged on the {primary or 'primary'} curve: pass "
        f"when within {tolerance_db:g} dB, fail when beyond {tolerance_db:g} dB + 2 combined "
        f"standard errors, else inconclusive."
    )


def build_metrics(
    *,
    session_info: SessionInfo,
    seed: int | None,
    tolerance_db: float,
    cfg: Any,
    mitigate: str | None,
    agreements: Sequence[Any],
    measured: xr.Dataset,
    simulated: xr.Dataset | None,
    mitigation_eval: xr.Dataset | None,
    twin_frames_per_step: int | None,
    warnings: list[str],
) -> Metrics:
    """The metrics of one comparison (see :class:`Metrics`)."""
    from analyses.curves import curves_to_json

    primary = agreements[0] if agreements else None
    return Metrics(
        session=session_info,
        radarlab_version=__version__,
        seed=seed,
        tolerance_db=float(tolerance_db),
        analysis=cfg.to_dict(),
        mitigation=mitigate,
        primary_curve=primary.name if primary else None,
        passed=primary.passed if primary else None,
        verdict=primary.verdict if primary else None,
        twin_frames_per_step=twin_frames_per_step,
        max_abs_difference_db=primary.max_abs_difference_db if primary else None,
        mean_difference_db=primary.mean_difference_db if primary else None,
        agreement=[a.summary() for a in agreements],  # type: ignore[misc]
        measured=curves_to_json(measured),
        simulated=curves_to_json(simulated) if simulated is not None else None,
        headline={
            "measured": headline(measured),
            **({"simulated": headline(simulated)} if simulated is not None else {}),
        },
        mitigation_eval=mitigation_to_json(mitigation_eval) if mitigation_eval is not None else None,
        warnings=warnings,
        method=method_text(
            measured,
            cfg,
            seed=seed,
            twin_fps=twin_frames_per_step,
            primary=primary.name if primary else None,
            tolerance_db=tolerance_db,
        ),
    )


def compare_json(metrics: Mapping[str, Any], files: Mapping[str, Path], cache: Any) -> dict[str, Any]:
    """What ``radarlab compare --json`` prints: the verdict, the agreements without their
    per-step rows, the headline numbers, warnings, written files and cache use."""
    return json_safe(
        {
            "session": metrics["session"]["name"],
            "passed": metrics["passed"],
            "verdict": metrics["verdict"],
            "twin_frames_per_step": metrics["twin_frames_per_step"],
            "primary_curve": metrics["primary_curve"],
            "max_abs_difference_db": metrics["max_abs_difference_db"],
            "mean_difference_db": metrics["mean_difference_db"],
            "tolerance_db": metrics["tolerance_db"],
            "agreement": [{k: v for k, v in a.items() if k != "steps"} for a in metrics["agreement"]],
            "headline": metrics["headline"],
            "warnings": metrics["warnings"],
            "report": str(files.get("html", "")),
            "metrics": str(files.get("metrics", "")),
            "cache": {"hits": cache.hits, "misses": cache.misses},
        }
    )
