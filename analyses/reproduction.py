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
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from analyses.cache import Cache
from analyses.comparison import ComparisonResult, run_comparison

__all__ = [
    "CLAIMS_SESSIONS",
    "DEFAULT_MC_FRAMES",
    "SIMULATOR_CLAIMS",
    "simulator_rises",
    "claims",
    "default_fixtures_dir",
    "expected_rise_db",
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


def _row(
    claim: str, paper: float, value: float, unit: str, source: str, error: float = float("nan")
) -> dict[str, Any]:
    diff = value - paper if np.isfinite(value) and np.isfinite(paper) else float("nan")
    return {
        "claim": claim,
        "paper": paper,
        "radarlab": value,
        "error": error,
        "difference": diff,
        "unit": unit,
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
        rows.append(_row(claim, paper, closed, "dB", f"simulator preset {preset}, closed form"))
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
                )
            )
        loss = 100 * (1 - 10 ** (-rise / 40)) if np.isfinite(rise) else float("nan")
        rows.append(
            _row(
                "Radar A field: loss of maximum range with 15 interferers",
                31.0,
                loss,
                "%",
                "field-radar-a, measured rise in the radar equation",
            )
        )
        if "field-radar-a" in expected:
            closed = float(expected["field-radar-a"][0])
            rows.append(
                _row(
                    "Radar A field: loss of maximum range with 15 interferers",
                    31.0,
                    100 * (1 - 10 ** (-closed / 40)),
                    "%",
                    "field-radar-a twin, closed-form rise in the radar equation",
                )
            )
        if fa.metrics.get("max_abs_difference_db") is not None:
            rows.append(
                _row(
                    "Radar A field: largest measured-vs-simulated difference",
                    1.5,
                    float(fa.metrics["max_abs_difference_db"]),
                    "dB",
                    f"field-radar-a vs its twin (noise-floor rise; verdict {fa.metrics.get('verdict')})",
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
                "field-radar-b, measured",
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
            )
        )
        for label, key, paper, rule in (
            ("degraded", "degraded_from_n_active[cr180]", 7.0, "detection rate < 90 %"),
            ("lost", "lost_from_n_active[cr180]", 12.0, "detection rate < 50 % from there on"),
        ):
            n = float(head.get(key, float("nan")))
            never = n < 0
            note = " (never, up to 30 active)" if never else ""
            rows.append(
                _row(
                    f"Radar B field: 180 m reflector {label} from n active",
                    paper,
                    float("nan") if never else n,
                    "interferers",
                    f"field-radar-b, {rule}{note}",
                )
            )
        rows.append(
            _row(
                "Radar B field: maximum detection range, no interference",
                200.0,
                float(head.get("max_range_clean_m", float("nan"))),
                "m",
                "field-radar-b, farthest reflector detected in >= 50 % of frames",
            )
        )
        rows.append(
            _row(
                "Radar B field: maximum detection range, 30 interferers",
                80.0,
                float(head.get("max_range_at_max_m", float("nan"))),
                "m",
                "field-radar-b, farthest reflector detected in >= 50 % of frames",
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
                        f"field-radar-b {label}: radar equation, 200 m scaled by the noise-floor rise",
                    )
                )
    return rows


def _frames(curves: Mapping[str, Any], n: int) -> int:
    """Frames of the step with ``n`` active in a metrics source dict (0 when absent)."""
    if n not in curves.get("n_active", []):
        return 0
    return int(curves["n_frames"][curves["n_active"].index(n)])


def _cell(v: float, unit: str) -> str:
    if not np.isfinite(v):
        return "–"
    return f"{v:.0f}" if unit in ("interferers", "m", "%") else f"{v:.2f}"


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
        "Read the measured rows with their error: an interferer's ramps cross the host's sweep in only about "
        "one interferer-frame in ten (carriers redrawn every frame), so a step of a few tens of frames "
        "sees a "
        "few strong hits and its power average scatters by several dB. The frame bootstrap also assumes the "
        "frames are independent, while in a recording the interferers' timing relative to the host drifts "
        "slowly, so frames of one step are correlated and the error shown is, if anything, too small.",
        "",
        "| claim | paper | radarlab | ± (1 SE) | difference | unit | source |",
        "|---|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        err = r.get("error", float("nan"))
        lines.append(
            f"| {r['claim']} | {_cell(r['paper'], r['unit'])} | {_cell(r['radarlab'], r['unit'])} | "
            f"{_cell(err, r['unit']) if err is not None else '–'} | "
            f"{_cell(r['difference'], r['unit'])} | {r['unit']} | {r['source']} |"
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
