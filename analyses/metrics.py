"""The one contract of ``radarlab compare``'s numbers: the :class:`Metrics` object behind
``metrics.json``, the report and ``--json``. ``analyses/metrics.schema.json`` is its JSON Schema
(the tests validate every written ``metrics.json`` against it); a change here changes both.

Units: every ``*_db`` value is in dB (rises and losses re the session's baseline step, SNRs re
the frame's noise floor), ``*_m`` in metres, ``*_fraction`` a ratio; ``None`` is "not
available" (JSON null), except for the ``degraded_from_n_active`` / ``lost_from_n_active``
headline values and their interval ends, where null is "never up to the last step" (the curves
datasets store :data:`analyses.max_range.NEVER`, -1, there; ``curves_to_json`` turns it into
null too). The reference of every dB: rises re the clean-step floor, SNR losses re the
clean-step SNR, SNRs re the frame's noise floor, ADC floors re 1 ADC count squared per sample,
logged noise levels as the radar logs them.

``findings`` are the headline numbers as a reader gets them: one named row per finding with
its unit, the measured and the twin's value with standard error and unit count (frames; for
the twin: chunks, its independent scene draws), the same as text ("never" for never) and one
sentence. The report's headline table shows these rows, never a metric key.

Over 500 lines because the whole metrics contract (types, headline, findings sentences) in one
place.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import xarray as xr

from analyses.max_range import NEVER
from radarlab import __version__
from radarlab.jsonsafe import json_safe

__all__ = [
    "METRICS_SCHEMA",
    "AgreementSummary",
    "Finding",
    "Metrics",
    "SessionInfo",
    "compare_json",
    "findings",
    "headline",
    "range_disagreement",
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


class Finding(TypedDict):
    """One headline finding: a named quantity with its unit, measured and simulated. ``kind``:
    "noise", "snr", "range", "range_check" (radar equation against the detections),
    "degradation" (a target's degraded / lost step) or "false_alarms"."""

    kind: str
    quantity: str
    unit: str
    measured: float | None
    measured_se: float | None
    measured_n: int | None
    simulated: float | None
    simulated_se: float | None
    simulated_n: int | None
    measured_text: str
    simulated_text: str
    sentence: str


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
    findings: list[Finding]
    mitigation_eval: dict[str, Any] | None
    warnings: list[str]
    method: str


def load_schema() -> dict[str, Any]:
    """The JSON Schema of ``metrics.json``."""
    return json.loads(METRICS_SCHEMA.read_text(encoding="utf-8"))


def _never(v: int) -> int | None:
    return None if int(v) == NEVER else int(v)


def _f(v: Any) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def headline(curves: xr.Dataset) -> dict[str, Any]:
    """The headline numbers of one source's curves, machine-readable: at the last (most
    interferers) step and the clean one, per target and per detector (keys ``name[target]``),
    each with its standard error (``*_se_*``) where it has one. ``degraded_from_n_active`` /
    ``lost_from_n_active``: null = never up to ``max_n_active``."""
    last = -1
    out: dict[str, Any] = {"max_n_active": int(curves["n_active"].values[last])}
    if "noise_rise_db" in curves:
        out["noise_rise_at_max_db"] = _f(curves["noise_rise_db"].values[last])
        if "noise_rise_se_db" in curves:
            out["noise_rise_at_max_se_db"] = _f(curves["noise_rise_se_db"].values[last])
    if "max_range_predicted_m" in curves:
        r = curves["max_range_predicted_m"].values
        ok = bool(np.isfinite(r[0]) and r[0])
        out["range_loss_at_max_fraction"] = float(1 - r[last] / r[0]) if ok else None
        out["max_range_predicted_at_max_m"] = _f(r[last])
        if "max_range_predicted_se_m" in curves:
            out["max_range_predicted_at_max_se_m"] = _f(curves["max_range_predicted_se_m"].values[last])
        out["max_range_predicted_basis"] = str(curves["max_range_predicted_m"].attrs.get("basis", ""))
    if "max_range_measured_m" in curves:
        out["max_range_clean_m"] = _f(curves["max_range_measured_m"].values[0])
        out["max_range_at_max_m"] = _f(curves["max_range_measured_m"].values[last])
        if "max_range_measured_se_m" in curves:
            out["max_range_at_max_se_m"] = _f(curves["max_range_measured_se_m"].values[last])
    if "snr_db" in curves:
        for t in curves["target"].values:
            out[f"snr_clean_db[{t}]"] = _f(curves["snr_db"].sel(target=t).values[0])
            out[f"snr_loss_at_max_db[{t}]"] = _f(curves["snr_loss_db"].sel(target=t).values[last])
            if "snr_loss_se_db" in curves:
                out[f"snr_loss_at_max_se_db[{t}]"] = _f(curves["snr_loss_se_db"].sel(target=t).values[last])
    if "detection_rate" in curves:
        for t in curves["target"].values:
            out[f"detection_rate_at_max[{t}]"] = _f(curves["detection_rate"].sel(target=t).values[last])
            if "detection_rate_se" in curves:
                out[f"detection_rate_at_max_se[{t}]"] = _f(
                    curves["detection_rate_se"].sel(target=t).values[last]
                )
    if "degraded_from_n_active" in curves:
        for t in curves["target"].values:
            for name in ("degraded_from_n_active", "lost_from_n_active"):
                out[f"{name}[{t}]"] = _never(curves[name].sel(target=t))
                for end in ("lo", "hi"):
                    if f"{name}_{end}" in curves:
                        out[f"{name}_{end}[{t}]"] = _never(curves[f"{name}_{end}"].sel(target=t))
    if "det_false_per_frame" in curves:
        for d in curves["detector"].values:
            fa = curves["det_false_per_frame"].sel(detector=d).values
            out[f"false_per_frame_clean[{d}]"] = _f(fa[0])
            out[f"false_per_frame_at_max[{d}]"] = _f(fa[last])
    if "mean_extra_loss_db" in curves.attrs:
        out["first_similar_n_active"] = int(curves.attrs["first_similar_n_active"])
        out["mean_extra_loss_similar_db"] = _f(curves.attrs["mean_extra_loss_db"])
    return out


# --- findings: the headline as a reader gets it ------------------------------------------

_UNITS_OF = {"frame": "frames", "chunk": "chunks"}


def _units(curves: xr.Dataset, k: int) -> tuple[int | None, str]:
    """(count, name) of the independent units behind step ``k``: frames, or the twin's chunks."""
    if "n_units" in curves.coords:
        name = _UNITS_OF.get(str(curves.attrs.get("detection_units", "frame")), "units")
        return int(curves["n_units"].values[k]), name
    return int(curves["n_frames"].values[k]), "frames"


def _pm(v: float | None, se: float | None, digits: int, n: int | None, units: str) -> str:
    if v is None:
        return "–"
    text = f"{v:.{digits}f}"
    if se is not None:
        text += f" ± {se:.{digits}f}"
    return text + (f" ({n} {units})" if n is not None else "")


def _at_step(curves: xr.Dataset, name: str, k: int, target: str | None = None) -> float | None:
    if name not in curves:
        return None
    da = curves[name] if target is None else curves[name].sel(target=target)
    return _f(da.values[k])


def _step_of(curves: xr.Dataset, n: int) -> int | None:
    hits = np.flatnonzero(np.asarray(curves["n_active"].values) == n)
    return int(hits[0]) if hits.size else None


def _pair(
    kind: str,
    quantity: str,
    unit: str,
    measured: xr.Dataset,
    simulated: xr.Dataset | None,
    name: str,
    se_name: str,
    n: int,
    digits: int,
    sentence: Any,
    target: str | None = None,
    scale: float = 1.0,
) -> Finding | None:
    """A finding of one per-step variable at the step with ``n`` active, both sources."""
    vals: list[tuple[float | None, float | None, int | None, str]] = []
    for src in (measured, simulated):
        k = None if src is None else _step_of(src, n)
        if src is None or k is None or name not in src:
            vals.append((None, None, None, "–"))
            continue
        v, se = _at_step(src, name, k, target), _at_step(src, se_name, k, target)
        v = None if v is None else v * scale
        se = None if se is None else se * scale
        cnt, units = _units(src, k)
        d = 1 if unit == "m" and v is not None and abs(v) < 10 else digits
        vals.append((v, se, cnt, _pm(v, se, d, cnt, units)))
    if vals[0][0] is None and vals[1][0] is None:
        return None
    return Finding(
        kind=kind,
        quantity=quantity,
        unit=unit,
        measured=vals[0][0],
        measured_se=vals[0][1],
        measured_n=vals[0][2],
        simulated=vals[1][0],
        simulated_se=vals[1][1],
        simulated_n=vals[1][2],
        measured_text=vals[0][3],
        simulated_text=vals[1][3],
        sentence=sentence(vals[0], vals[1]),
    )


def _step_text(curves: xr.Dataset | None, name: str, target: str) -> tuple[int | None, str]:
    """(value, text) of a degraded / lost step: "7 (95 %: 5–9)", "never (up to 30)"."""
    if curves is None or name not in curves:
        return None, "–"
    v = _never(curves[name].sel(target=target))
    top = int(curves["n_active"].values[-1])
    text = f"never (up to {top})" if v is None else str(v)
    if f"{name}_lo" in curves:
        lo = _never(curves[f"{name}_lo"].sel(target=target))
        hi = _never(curves[f"{name}_hi"].sel(target=target))
        if lo != v or hi != v:
            ends = ["never" if e is None else str(e) for e in (lo, hi)]
            text += f" (95 %: {ends[0]}–{ends[1]})"
    return v, text


def _m(v: Any) -> str:
    """A range in metres for a sentence: 3 significant figures below 100 m, else whole metres."""
    v = float(v)
    return f"{v:.3g} m" if abs(v) < 100 else f"{v:.0f} m"


def range_disagreement(curves: xr.Dataset, fraction: float = 0.5) -> dict[str, Any] | None:
    """Where the radar-equation range and the detections of the same data disagree: steps in
    which a target beyond the predicted range is detected in at least ``fraction`` of the
    frames, or one inside it (detected when clean) is not. Returns ``{"steps": [n_active...],
    "sentence": ...}`` naming the most interfered such step, or None when they agree."""
    if "max_range_predicted_m" not in curves or "detection_rate" not in curves:
        return None
    pred = np.asarray(curves["max_range_predicted_m"].values, dtype=float)
    rate = curves["detection_rate"].transpose("step", "target").values
    se = (
        curves["detection_rate_se"].transpose("step", "target").values
        if "detection_rate_se" in curves
        else None
    )
    ranges = np.asarray(curves["target_range_m"].values, dtype=float)
    names = [str(t) for t in curves["target"].values]
    clean_ok = rate[0] >= fraction
    basis = str(curves["max_range_predicted_m"].attrs.get("basis", "loss"))
    steps, last = [], None
    for k, r in enumerate(pred):
        if not np.isfinite(r):
            continue
        beyond = [j for j in range(ranges.size) if ranges[j] > r and rate[k, j] >= fraction]
        inside = [j for j in range(ranges.size) if ranges[j] <= r and clean_ok[j] and rate[k, j] < fraction]
        if beyond or inside:
            steps.append(int(curves["n_active"].values[k]))
            last = (k, r, beyond, inside)
    if last is None:
        return None
    k, r, beyond, inside = last
    n = int(curves["n_active"].values[k])
    cnt, units = _units(curves, k)

    def rate_text(j: int) -> str:
        err = "" if se is None or not np.isfinite(se[k, j]) else f" ± {100 * se[k, j]:.0f}"
        return f"{100 * rate[k, j]:.0f}{err} % of {cnt} {units}"

    if beyond:
        j = max(beyond, key=lambda i: ranges[i])
        what = f"the {ranges[j]:g} m reflector ({names[j]}) is still detected in {rate_text(j)}"
    else:
        j = min(inside, key=lambda i: ranges[i])
        what = f"the {ranges[j]:g} m reflector ({names[j]}) is detected in only {rate_text(j)}"
    clean = curves["max_range_predicted_m"].attrs.get("clean_max_range_m")
    src = f"{basis}, clean range {_m(clean)}" if clean is not None else basis
    sentence = (
        f"The radar equation ({src}) gives {_m(r)} with {n} active, but {what}: "
        f"the detections disagree with it in {len(steps)} of {int(np.isfinite(pred).sum())} steps"
    )
    if beyond and clean is not None and r > 0:
        needed = ranges[j] * float(clean) / r
        sentence += (
            f"; either the clean maximum range exceeds {_m(needed)} (the clean range used is the farthest "
            f"target detected without interference, a lower bound) or the {basis} overstates the loss "
            "the detections see"
        )
    sentence += "."
    return {"steps": steps, "sentence": sentence}


def findings(measured: xr.Dataset, simulated: xr.Dataset | None, cfg: Any) -> list[Finding]:
    """The headline findings of one comparison (see :class:`Finding`), in reading order."""
    out: list[Finding | None] = []
    n = int(measured["n_active"].values[-1])
    frac = float(getattr(cfg, "detect_fraction", 0.5))
    deg = float(getattr(cfg, "degraded_fraction", 0.9))

    def said(m: tuple, s: tuple, subject: str, verb: str, unit: str, digits: int) -> str:
        def one(v: tuple) -> str:
            d = 1 if unit == "m" and abs(v[0]) < 10 else digits
            err = "" if v[1] is None else f" ± {v[1]:.{d}f}"
            return f"{v[0]:.{d}f}{err} {unit}"

        text = f"{subject} {verb} {'not available' if m[0] is None else one(m)} in the recording"
        return text + ("" if s[0] is None else f" and {one(s)} in the twin") + "."

    if "noise_rise_db" in measured:
        how = str(measured.attrs.get("averaging", "power"))
        out.append(
            _pair(
                "noise",
                f"Noise-floor rise with {n} interferers ({how}-averaged over the step's frames)",
                "dB re the clean-step floor",
                measured,
                simulated,
                "noise_rise_db",
                "noise_rise_se_db",
                n,
                2,
                lambda m, s: said(m, s, f"With {n} interferers on, the noise-floor rise", "is", "dB", 1),
            )
        )
    if "snr_loss_db" in measured:
        for t in measured["target"].values:
            r = float(measured["target_range_m"].sel(target=t))
            out.append(
                _pair(
                    "snr",
                    f"SNR loss of {t} ({r:g} m) with {n} interferers",
                    "dB re the clean-step SNR",
                    measured,
                    simulated,
                    "snr_loss_db",
                    "snr_loss_se_db",
                    n,
                    2,
                    lambda m, s, t=t: said(
                        m, s, f"With {n} interferers on, the SNR loss of {t}", "is", "dB", 1
                    ),
                    target=str(t),
                )
            )
    if "max_range_measured_m" in measured:
        for k_label, nn in (
            ("without interference", int(measured["n_active"].values[0])),
            (f"with {n} interferers", n),
        ):
            out.append(
                _pair(
                    "range",
                    f"Farthest reference target detected in ≥ {frac:.0%} of the frames, {k_label}",
                    "m",
                    measured,
                    simulated,
                    "max_range_measured_m",
                    "max_range_measured_se_m",
                    nn,
                    0,
                    lambda m, s, k_label=k_label: said(
                        m,
                        s,
                        f"{k_label.capitalize()}, the farthest reference target detected in at least "
                        f"{frac:.0%} of the frames",
                        "lies at",
                        "m",
                        0,
                    ),
                )
            )
    if "max_range_predicted_m" in measured:
        basis = str(measured["max_range_predicted_m"].attrs.get("basis", ""))
        out.append(
            _pair(
                "range",
                f"Maximum range from the radar equation with {n} interferers ({basis})",
                "m",
                measured,
                simulated,
                "max_range_predicted_m",
                "max_range_predicted_se_m",
                n,
                0,
                lambda m, s: said(
                    m,
                    s,
                    f"With {n} interferers on, the radar equation (from the {basis})",
                    "gives",
                    "m",
                    0,
                ),
            )
        )
        for label, src in (("recording", measured), ("twin", simulated)):
            dis = None if src is None else range_disagreement(src, frac)
            if dis is not None:
                out.append(
                    Finding(
                        kind="range_check",
                        quantity=f"Radar-equation range against the detections ({label})",
                        unit="steps",
                        measured=None,
                        measured_se=None,
                        measured_n=None,
                        simulated=None,
                        simulated_se=None,
                        simulated_n=None,
                        measured_text=f"disagree in {len(dis['steps'])} steps"
                        if label == "recording"
                        else "–",
                        simulated_text=f"disagree in {len(dis['steps'])} steps" if label == "twin" else "–",
                        sentence=f"In the {label}, {dis['sentence'][0].lower()}{dis['sentence'][1:]}",
                    )
                )
    if "degraded_from_n_active" in measured:
        for t in measured["target"].values:
            r = float(measured["target_range_m"].sel(target=t))
            for name, what, level in (
                ("degraded_from_n_active", "degraded", f"< {deg:.0%}"),
                ("lost_from_n_active", "lost", f"< {frac:.0%} from there on"),
            ):
                mv, mt = _step_text(measured, name, str(t))
                sv, st = _step_text(simulated, name, str(t)) if simulated is not None else (None, "–")

                def when(v: int | None) -> str:
                    return f"at no step up to {n} active" if v is None else f"from {v} active interferers"

                sentence = f"The {r:g} m reflector ({t}) is {what} (detection rate {level}) "
                sentence += f"{when(mv)} in the recording"
                if simulated is not None and name in simulated:
                    sentence += f" and {when(sv)} in the twin"
                sentence += "."
                out.append(
                    Finding(
                        kind="degradation",
                        quantity=f"{t} ({r:g} m) {what}: detection rate {level}",
                        unit="active interferers",
                        measured=None if mv is None else float(mv),
                        measured_se=None,
                        measured_n=_units(measured, 0)[0],
                        simulated=None if sv is None else float(sv),
                        simulated_se=None,
                        simulated_n=None if simulated is None else _units(simulated, 0)[0],
                        measured_text=mt,
                        simulated_text=st,
                        sentence=sentence,
                    )
                )
    if "det_false_per_frame" in measured:
        for d in measured["detector"].values:
            fa = measured["det_false_per_frame"].sel(detector=d).values
            label = "CA-CFAR" if d == "ca_cfar" else "fixed threshold" if d == "fixed" else str(d)
            cnt, units = _units(measured, len(fa) - 1)
            out.append(
                Finding(
                    kind="false_alarms",
                    quantity=f"False detections per frame, {label}, with {n} interferers",
                    unit="1/frame",
                    measured=_f(fa[-1]),
                    measured_se=None,
                    measured_n=cnt,
                    simulated=None,
                    simulated_se=None,
                    simulated_n=None,
                    measured_text=f"{fa[-1]:.2f} ({cnt} {units}; clean: {fa[0]:.2f})",
                    simulated_text="–",
                    sentence=f"The {label} detector gives {fa[-1]:.2f} false detections per frame with {n} "
                    f"interferers on, against {fa[0]:.2f} without interference.",
                )
            )
    return [f for f in out if f is not None]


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
        findings=findings(measured, simulated, cfg),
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
            "findings": [
                {k: f[k] for k in ("quantity", "unit", "measured_text", "simulated_text")}
                for f in metrics["findings"]
            ],
            "warnings": metrics["warnings"],
            "report": str(files.get("html", "")),
            "metrics": str(files.get("metrics", "")),
            "cache": {"hits": cache.hits, "misses": cache.misses},
        }
    )
