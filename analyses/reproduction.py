"""The paper's experimental claims, reproduced from the bundled sessions: paper value, radarlab
value, difference (``radarlab reproduce``).

Every radarlab value comes from running the comparison (:func:`analyses.comparison.run_comparison`)
on one bundled session in ``fixtures/``, or, marked *closed form*, from the simulator's
expected noise-floor rise of that session's twin
(:func:`radarlab.sim.interference.expected_noise_rise_db`, the expectation over interferer
timing and carriers that a long recording would average to). The bundled sessions are small
simulated recordings (see ``fixtures/make_fixtures.py``), so the table checks that radarlab's
chain, analyses and simulator reproduce the paper's *kind* of result; it is not an independent
measurement.

Over 500 lines because one row builder per claim of the paper, each with its error and reason.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from analyses.cache import Cache
from analyses.comparison import ComparisonResult, run_comparison
from radarlab.physics import range_loss_fraction

__all__ = [
    "CLAIMS_SESSIONS",
    "DEFAULT_MC_FRAMES",
    "SIMULATOR_CLAIMS",
    "simulator_rises",
    "claims",
    "default_fixtures_dir",
    "expected_rise_db",
    "judge",
    "markdown_table",
    "reproduce",
]

#: The bundled sessions the claims are reproduced from.
CLAIMS_SESSIONS = ("field-radar-a", "anechoic-radar-a", "field-radar-b", "anechoic-radar-b")
#: The paper's simulator-validation claims (Radar A noise-floor rise, dB) by (preset, n active).
SIMULATOR_CLAIMS = {("anechoic", 5): 2.5, ("anechoic", 15): 5.0, ("anechoic", 30): 8.0, ("field-a", 15): 6.5}
#: Interferer counts whose closed-form rise is tabled, by bundled session.
CLOSED_FORM_COUNTS = {"field-radar-a": [15], "anechoic-radar-a": [5, 15, 30]}
#: Frames of every step, in all realisations, of the simulator presets' Monte Carlo in
#: ``radarlab reproduce`` (200 anechoic hardware realisations of 4 frames: MC error ~0.35 dB).
DEFAULT_MC_FRAMES = 800


def default_fixtures_dir() -> Path:
    """The repository's ``fixtures/`` folder."""
    return Path(__file__).resolve().parents[1] / "fixtures"


def expected_rise_db(
    session_path: str | Path, counts: Sequence[int], *, seed: int | None = None
) -> list[float]:
    """Closed-form expected noise-floor rise (dB) of the twin of the session at
    ``session_path`` for each interferer count in ``counts`` (see
    :func:`radarlab.sim.twin.expected_rise_db`)."""
    from ingest.manifest import load_session
    from radarlab.sim.twin import expected_rise_db as expected
    from radarlab.sim.twin import twin_seed

    return expected(load_session(session_path), counts, seed=twin_seed(seed))


def simulator_rises(
    frames_per_step: int = DEFAULT_MC_FRAMES, *, seed: int = 7, scene_seed: int = 2026
) -> dict[tuple[str, int], tuple[float, float, float]]:
    """The simulator presets' noise-floor rise at the claims' interferer counts as an
    expectation over hardware: ``{(preset, n): (rise_db, mc_se_db, closed_form_db)}``.

    ``frames_per_step`` frames of every step in all, split into hardware realisations of the
    preset's ``[simulation] frames_per_step`` full frames each
    (:func:`radarlab.sim.rise.realisation_rises`: realisations from
    ``SeedSequence(scene_seed)``, frame noise from ``seed``); the rise is the mean over the
    realisations, its error their spread over sqrt(R), the closed form the mean of each
    realisation's own."""
    from radarlab.sim.presets import preset_session
    from radarlab.sim.rise import realisation_rises
    from radarlab.sim.scenes import draw_realisations, frames_per_step_of, host_of

    counts: dict[str, list[int]] = {}
    for preset, n in SIMULATOR_CLAIMS:
        counts.setdefault(preset, []).append(n)
    out: dict[tuple[str, int], tuple[float, float, float]] = {}
    for preset, ns in counts.items():
        session = preset_session(preset)
        fps = frames_per_step_of(session)
        n_real = max(2, int(frames_per_step) // fps)
        order = [p.id for p in session.interferers]
        plan = [frozenset(order[:c]) for c in ns]
        scenes = draw_realisations(session, scene_seed, n_real)
        est = realisation_rises(host_of(session), scenes, plan, frames_per_step=fps, seed=seed)
        for st in est["steps"]:
            out[(preset, int(st["n_active"]))] = (
                float(st["rise_db"]),
                float(st["se_db"]),
                float(st["closed_form_db"]),
            )
    return out


def _step_value(
    metrics: Mapping[str, Any], curve: str, n: int, target: str | None = None
) -> tuple[float, float]:
    """(value, standard error) of a curve at ``n`` active from a metrics source dict."""
    v = _at(metrics, f"{curve}_db", n, target)
    e = _at(metrics, f"{curve}_se_db", n, target)
    return v, e


def _at(curves: Mapping[str, Any], name: str, n: int, target: str | None = None) -> float:
    values = curves.get(name)
    if values is None:
        return float("nan")
    if target is not None:
        values = values.get(target) if isinstance(values, Mapping) else None
        if values is None:
            return float("nan")
    n_active = curves["n_active"]
    if n not in n_active:
        return float("nan")
    v = values[n_active.index(n)]
    return float("nan") if v is None else float(v)


#: How close a radarlab value must come to the paper's to reproduce it, by unit (besides two
#: standard errors): the paper's own 1.5 dB agreement criterion for dB, one activation-plan
#: step of 2 interferers, 20 m (the spacing of the field's reflectors), 5 percentage points of
#: range loss, 0.1 false detections per frame.
TOLERANCE = {"dB": 1.5, "interferers": 2.0, "m": 20.0, "%": 5.0, "1/frame": 0.1}


def judge(paper: float, value: float, error: float, unit: str, why_missing: str = "") -> tuple[str, str]:
    """(verdict, reason) of one row: "reproduced" when |radarlab - paper| <= tolerance + 2 SE
    (:data:`TOLERANCE`), "inconclusive" when that holds only because the error exceeds the
    tolerance, "not reproduced" otherwise, "no paper value" for qualitative claims; the reason
    says why a row does not reproduce."""
    tol = TOLERANCE.get(unit, 0.0)
    err = float(error) if error is not None and np.isfinite(error) else 0.0
    if not np.isfinite(paper):
        return "no paper value", "the paper states this claim in words only"
    if not np.isfinite(value):
        return "not reproduced", why_missing or "radarlab has no value for it (step or curve missing)"
    diff = value - paper
    if abs(diff) <= tol:
        return "reproduced", ""
    if abs(diff) <= tol + 2 * err:
        return "inconclusive", (
            f"off by {diff:+.3g} {unit}: beyond the {tol:g} {unit} tolerance, within it + 2 SE "
            f"({tol + 2 * err:.3g} {unit}); more frames needed"
        )
    return "not reproduced", f"off by {diff:+.3g} {unit}, beyond the {tol:g} {unit} tolerance + 2 SE"


def _row(
    claim: str,
    paper: float,
    value: float,
    unit: str,
    source: str,
    error: float = float("nan"),
    *,
    why_missing: str = "",
) -> dict[str, Any]:
    """One table row. ``error``: the value's standard error (0 for a closed form, which has no
    sampling error; NaN where none is known)."""
    diff = value - paper if np.isfinite(value) and np.isfinite(paper) else float("nan")
    verdict, reason = judge(paper, value, error, unit, why_missing)
    return {
        "claim": claim,
        "paper": paper,
        "radarlab": value,
        "error": error,
        "difference": diff,
        "unit": unit,
        "verdict": verdict,
        "reason": reason,
        "source": source,
    }


def claims(
    results: Mapping[str, ComparisonResult],
    expected: Mapping[str, Sequence[float]] | None = None,
    simulator: Mapping[tuple[str, int], tuple[float, float, float]] | None = None,
) -> list[dict[str, Any]]:
    """The table rows: the simulator presets' rises (``simulator``, from :func:`simulator_rises`:
    Monte Carlo with its error, and the closed form), then one row per claim of the paper's
    Experiment section that a bundled session speaks to, measured with its bootstrap standard
    error and the twin with its Monte Carlo error. ``expected``: closed-form rises per session
    (``{name: [rise at each count]}``, counts as in the claim)."""
    rows: list[dict[str, Any]] = []
    expected = expected or {}
    for (preset, n), (rise, se, closed) in (simulator or {}).items():
        paper = SIMULATOR_CLAIMS.get((preset, n), float("nan"))
        where = "anechoic" if preset == "anechoic" else "field"
        claim = f"Radar A {where}: noise-floor rise with {n} interferers"
        rows.append(
            _row(claim, paper, rise, "dB", f"simulator preset {preset}, Monte Carlo (± MC error)", se)
        )
        rows.append(_row(claim, paper, closed, "dB", f"simulator preset {preset}, closed form", 0.0))
    fa = results.get("field-radar-a")
    if fa is not None:
        m = fa.metrics["measured"]
        rise, rise_se = _step_value(m, "noise_rise", 15)
        rows.append(
            _row(
                "Radar A field: noise-floor rise with 15 interferers",
                6.5,
                rise,
                "dB",
                f"field-radar-a, measured ({_frames(m, 15)} frames, ± bootstrap SE)",
                rise_se,
            )
        )
        if fa.metrics.get("simulated"):
            tw, tw_se = _step_value(fa.metrics["simulated"], "noise_rise", 15)
            rows.append(
                _row(
                    "Radar A field: noise-floor rise with 15 interferers",
                    6.5,
                    tw,
                    "dB",
                    f"field-radar-a twin ({_frames(fa.metrics['simulated'], 15)} frames, ± MC SE)",
                    tw_se,
                )
            )
        if "field-radar-a" in expected:
            rows.append(
                _row(
                    "Radar A field: noise-floor rise with 15 interferers",
                    6.5,
                    expected["field-radar-a"][0],
                    "dB",
                    "field-radar-a twin, closed form",
                    0.0,
                )
            )
        loss = 100 * float(range_loss_fraction(rise)) if np.isfinite(rise) else float("nan")
        loss_se = 100 * np.log(10) / 40 * 10 ** (-rise / 40) * rise_se if np.isfinite(rise) else float("nan")
        rows.append(
            _row(
                "Radar A field: loss of maximum range with 15 interferers",
                31.0,
                loss,
                "%",
                "field-radar-a, measured rise in the radar equation (error: delta method)",
                loss_se,
            )
        )
        if "field-radar-a" in expected:
            closed = float(expected["field-radar-a"][0])
            rows.append(
                _row(
                    "Radar A field: loss of maximum range with 15 interferers",
                    31.0,
                    100 * float(range_loss_fraction(closed)),
                    "%",
                    "field-radar-a twin, closed-form rise in the radar equation",
                    0.0,
                )
            )
        if fa.metrics.get("max_abs_difference_db") is not None:
            rows.append(
                _row(
                    "Radar A field: largest measured-vs-simulated difference",
                    1.5,
                    float(fa.metrics["max_abs_difference_db"]),
                    "dB",
                    f"field-radar-a vs its twin (noise-floor rise; verdict {fa.metrics.get('verdict')}; "
                    "error: the combined SE of the step with the largest difference)",
                    _largest_difference_se(fa.metrics),
                )
            )
    an = results.get("anechoic-radar-a")
    if an is not None:
        m = an.metrics["measured"]
        exp = expected.get("anechoic-radar-a")
        for k, (n, paper) in enumerate(((5, 2.5), (15, 5.0), (30, 8.0))):
            v, e = _step_value(m, "noise_rise", n)
            rows.append(
                _row(
                    f"Radar A anechoic: noise-floor rise with {n} interferers",
                    paper,
                    v,
                    "dB",
                    f"anechoic-radar-a, measured ({_frames(m, n)} frames, ± bootstrap SE)",
                    e,
                )
            )
            if an.metrics.get("simulated"):
                tv, te = _step_value(an.metrics["simulated"], "noise_rise", n)
                rows.append(
                    _row(
                        f"Radar A anechoic: noise-floor rise with {n} interferers",
                        paper,
                        tv,
                        "dB",
                        f"anechoic-radar-a twin ({_frames(an.metrics['simulated'], n)} frames, ± MC SE)",
                        te,
                    )
                )
            if exp is not None:
                rows.append(
                    _row(
                        f"Radar A anechoic: noise-floor rise with {n} interferers",
                        paper,
                        exp[k],
                        "dB",
                        "anechoic-radar-a twin, closed form",
                        0.0,
                    )
                )
        det = m.get("det_false_per_frame", {})
        if det:
            rows.append(
                _row(
                    "Anechoic: false detections per frame, fixed threshold, 30 interferers "
                    "(paper: 'multiple false detections')",
                    float("nan"),
                    _at({**det, "n_active": m["n_active"]}, "fixed", 30),
                    "1/frame",
                    "anechoic-radar-a, fixed threshold calibrated on the clean frames",
                    _at({**m.get("det_false_per_frame_se", {}), "n_active": m["n_active"]}, "fixed", 30),
                )
            )
            rows.append(
                _row(
                    "Anechoic: false detections per frame, CA-CFAR, 30 interferers "
                    "(paper: 'devoid of the false alarms')",
                    0.0,
                    _at({**det, "n_active": m["n_active"]}, "ca_cfar", 30),
                    "1/frame",
                    f"anechoic-radar-a, CA-CFAR ({_at({**det, 'n_active': m['n_active']}, 'ca_cfar', 0):.2f} "
                    "per frame without interference)",
                    _at({**m.get("det_false_per_frame_se", {}), "n_active": m["n_active"]}, "ca_cfar", 30),
                )
            )
    ab = results.get("anechoic-radar-b")
    if ab is not None:
        m = ab.metrics["measured"]
        for n, paper in ((5, 1.0), (15, 2.5), (30, 4.0)):
            v, e = _step_value(m, "snr_loss", n, "cr")
            rows.append(
                _row(
                    f"Radar B anechoic: reference-target SNR drop with {n} interferers",
                    paper,
                    v,
                    "dB",
                    f"anechoic-radar-b, measured from the log ({_frames(m, n)} frames, ± bootstrap SE)",
                    e,
                )
            )
            if ab.metrics.get("simulated"):
                tv, te = _step_value(ab.metrics["simulated"], "snr_loss", n, "cr")
                rows.append(
                    _row(
                        f"Radar B anechoic: reference-target SNR drop with {n} interferers",
                        paper,
                        tv,
                        "dB",
                        f"anechoic-radar-b twin ({_frames(ab.metrics['simulated'], n)} frames, ± MC SE)",
                        te,
                    )
                )
    fb = results.get("field-radar-b")
    if fb is not None:
        m = fb.metrics["measured"]
        rows.append(
            _row(
                "Radar B field: SNR of the 60 m reflector without interference",
                19.5,
                _at(m, "snr_db", 0, "cr60"),
                "dB",
                "field-radar-b, measured (± SE of the step's mean)",
                _at(m, "snr_se_db", 0, "cr60"),
            )
        )
        head = fb.metrics["headline"]["measured"]
        rows.append(
            _row(
                "Radar B field: extra SNR loss once similar waveforms are on (radars 21-30)",
                float("nan"),
                float(head.get("mean_extra_loss_similar_db", float("nan"))),
                "dB",
                f"field-radar-b: first similar at n = {head.get('first_similar_n_active')}",
                float(m.get("attrs", {}).get("mean_extra_loss_se_db", float("nan"))),
            )
        )
        top = int(head.get("max_n_active", 30))
        for label, name, paper, rule in (
            ("degraded", "degraded_from_n_active", 7.0, "detection rate < 90 %"),
            ("lost", "lost_from_n_active", 12.0, "detection rate < 50 % from there on"),
        ):
            for who, src in (("measured", head), ("twin", fb.metrics["headline"].get("simulated") or {})):
                key = f"{name}[cr180]"
                if key not in src:
                    continue
                v, lo, hi = (src.get(f"{name}{end}[cr180]") for end in ("", "_lo", "_hi"))
                err = (hi - lo) / (2 * 1.96) if lo is not None and hi is not None else float("nan")
                interval = f"95 % interval {'never' if lo is None else lo}–{'never' if hi is None else hi}"
                rows.append(
                    _row(
                        f"Radar B field: 180 m reflector {label} from n active",
                        paper,
                        float("nan") if v is None else float(v),
                        "interferers",
                        f"field-radar-b {who}, {rule} ({interval}; error: its width / 3.92)",
                        err,
                        why_missing=f"never {label} up to {top} active (paper: from {paper:g})",
                    )
                )
        rows.append(
            _row(
                "Radar B field: maximum detection range, no interference",
                200.0,
                _num(head.get("max_range_clean_m")),
                "m",
                "field-radar-b, farthest reflector detected in >= 50 % of frames (± bootstrap SE)",
                _at(m, "max_range_measured_se_m", 0),
            )
        )
        rows.append(
            _row(
                "Radar B field: maximum detection range, 30 interferers",
                80.0,
                _num(head.get("max_range_at_max_m")),
                "m",
                "field-radar-b, farthest reflector detected in >= 50 % of frames (± bootstrap SE)",
                _num(head.get("max_range_at_max_se_m")),
            )
        )
        for label, src in (("measured", m), ("twin", fb.metrics.get("simulated") or {})):
            if "max_range_predicted_m" in src:
                rows.append(
                    _row(
                        "Radar B field: maximum detection range, 30 interferers",
                        80.0,
                        _at(src, "max_range_predicted_m", 30),
                        "m",
                        f"field-radar-b {label}: radar equation, the clean range scaled by the "
                        f"{src.get('attrs', {}).get('max_range_predicted_basis', 'noise-floor rise')}",
                        _at(src, "max_range_predicted_se_m", 30),
                    )
                )
    return rows


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _largest_difference_se(metrics: Mapping[str, Any]) -> float:
    """Combined standard error of the step with the largest |measured - simulated| of the primary curve."""
    steps = (metrics.get("agreement") or [{}])[0].get("steps") or []
    steps = [s for s in steps if s.get("difference_db") is not None]
    if not steps:
        return float("nan")
    worst = max(steps, key=lambda s: abs(s["difference_db"]))
    return _num(worst.get("combined_se_db"))


def _frames(curves: Mapping[str, Any], n: int) -> int:
    """Frames of the step with ``n`` active in a metrics source dict (0 when absent)."""
    if n not in curves.get("n_active", []):
        return 0
    return int(curves["n_frames"][curves["n_active"].index(n)])


def _cell(v: float, unit: str) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.0f}" if unit in ("interferers", "m", "%") else f"{v:.2f}"


def _error_cell(err: float | None, unit: str) -> str:
    """A standard error: two decimals below 10 whatever the unit (an interval of 4-5 interferers
    has an SE of 0.26, not 0), else as the value."""
    if err is None or not np.isfinite(err):
        return "–"
    return f"{err:.2f}" if 0 < abs(err) < 10 else _cell(err, unit)


def markdown_table(rows: Sequence[Mapping[str, Any]], *, seed: int | None = None) -> str:
    """The rows as a Markdown section for the README."""
    lines = [
        "## Reproduction of the paper's claims",
        "",
        "Generated by `radarlab reproduce -o reports/reproduction.md`. Three kinds of radarlab value: the "
        "*simulator presets* (`radarlab.sim.presets`, the paper's set-ups) run as a Monte Carlo over many "
        "frames, with its standard error, and the same model's *closed form* expectation; the bundled "
        "sessions in `fixtures/` (simulated recordings with impairments the twin does not model, see "
        "`fixtures/make_fixtures.py`) *measured* through the chain and the analyses, with the bootstrap "
        "standard error over the frames of the step; and each session's simulated *twin* (its own seed, "
        "independent of the recording's draws, many more frames per step) with its Monte Carlo error.",
        "",
        "Read the measured rows with their error: a step of a few tens of frames sees few interference "
        "hits, so its power average scatters; the frame bootstrap treats the frames as independent, while "
        "in a recording the interferers' timing drifts slowly and frames of one step are correlated, so "
        "the error shown is, if anything, too small. Closed forms have no sampling error (± 0).",
        "",
        "A row *reproduces* when radarlab is within the tolerance of its unit (1.5 dB, 2 interferers, "
        "20 m, 5 % of range, 0.1 false detections per frame) plus two standard errors of the radarlab "
        "value; *inconclusive* when only its error lets it; the last column says why a row does not.",
        "",
        "| claim | paper | radarlab | ± (1 SE) | difference | unit | reproduced? | why not | source |",
        "|---|---:|---:|---:|---:|---|---|---|---|",
    ]
    for r in rows:
        err = r.get("error", float("nan"))
        lines.append(
            f"| {r['claim']} | {_cell(r['paper'], r['unit'])} | {_cell(r['radarlab'], r['unit'])} | "
            f"{_error_cell(err, r['unit'])} | "
            f"{_cell(r['difference'], r['unit'])} | {r['unit']} | {r.get('verdict', '')} | "
            f"{r.get('reason', '') or ''} | {r['source']} |"
        )
    if seed is not None:
        lines += ["", f"Simulated twins drawn with seed {seed}."]
    return "\n".join(lines) + "\n"


def reproduce(
    root: str | Path | None = None,
    *,
    seed: int | None = None,
    cache: Cache | None = None,
    mc_frames: int = DEFAULT_MC_FRAMES,
    each: Callable[[str], None] | None = None,
) -> tuple[list[dict[str, Any]], str]:
    """The claims table: every session of :data:`CLAIMS_SESSIONS` under ``root`` (default
    :func:`default_fixtures_dir`) compared with its twin (no report written), the closed forms
    of :data:`CLOSED_FORM_COUNTS` and the presets' Monte Carlo. ``each(label)`` is called as each
    part starts. Returns the rows and the Markdown table."""
    from radarlab.sim.twin import twin_seed

    root = Path(root) if root is not None else default_fixtures_dir()
    results: dict[str, ComparisonResult] = {}
    expected: dict[str, list[float]] = {}
    for name in CLAIMS_SESSIONS:
        if each is not None:
            each(name)
        results[name] = run_comparison(root / name, seed=seed, cache=cache)
        if name in CLOSED_FORM_COUNTS:
            expected[name] = expected_rise_db(root / name, CLOSED_FORM_COUNTS[name], seed=seed)
    if each is not None:
        each("simulator presets")
    rows = claims(results, expected, simulator_rises(mc_frames))
    table = markdown_table(rows, seed=twin_seed(seed))
    table += (
        f"\nSimulator presets: {mc_frames} frames per step in all, as hardware realisations of the "
        "preset's frames per step (realisation seed 2026, frame seed 7).\n"
    )
    return rows, table
