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
    "claims",
    "default_fixtures_dir",
    "expected_rise_db",
    "markdown_table",
    "run_sessions",
]

#: The bundled sessions the claims are reproduced from.
CLAIMS_SESSIONS = ("field-radar-a", "anechoic-radar-a", "field-radar-b")


def default_fixtures_dir() -> Path:
    """The repository's ``fixtures/`` folder."""
    return Path(__file__).resolve().parents[1] / "fixtures"


def run_sessions(
    root: str | Path,
    *,
    seed: int | None = None,
    cache: Cache | None = None,
    names: Sequence[str] = CLAIMS_SESSIONS,
    each: Callable[[str], None] | None = None,
) -> dict[str, ComparisonResult]:
    """Run the comparison (no report written) of every session in ``names`` under ``root``."""
    out: dict[str, ComparisonResult] = {}
    for name in names:
        if each is not None:
            each(name)
        out[name] = run_comparison(Path(root) / name, seed=seed, cache=cache)
    return out


def expected_rise_db(
    session_path: str | Path, counts: Sequence[int], *, seed: int | None = None
) -> list[float]:
    """Closed-form expected noise-floor rise (dB) of the twin of the session at
    ``session_path`` for each interferer count in ``counts`` (see
    :func:`analyses.comparison.expected_rise_db`)."""
    from analyses.comparison import expected_rise_db as expected
    from analyses.comparison import twin_seed
    from ingest.session import load_session

    session = load_session(session_path)
    return expected(session, counts, seed=twin_seed(session, seed))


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


def _row(claim: str, paper: float, value: float, unit: str, source: str) -> dict[str, Any]:
    diff = value - paper if np.isfinite(value) and np.isfinite(paper) else float("nan")
    return {
        "claim": claim,
        "paper": paper,
        "radarlab": value,
        "difference": diff,
        "unit": unit,
        "source": source,
    }


def claims(
    results: Mapping[str, ComparisonResult], expected: Mapping[str, Sequence[float]] | None = None
) -> list[dict[str, Any]]:
    """The table rows: one per claim of the paper's Experiment section that a bundled session
    speaks to. ``expected``: closed-form rises per session (``{name: [rise at each count]}``,
    counts as in the claim)."""
    rows: list[dict[str, Any]] = []
    expected = expected or {}
    fa = results.get("field-radar-a")
    if fa is not None:
        m = fa.metrics["measured"]
        rise = _at(m, "noise_rise_db", 15)
        rows.append(
            _row(
                "Radar A field: noise-floor rise with 15 interferers",
                6.5,
                rise,
                "dB",
                "field-radar-a, measured",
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
                    "field-radar-a vs its twin (noise-floor rise)",
                )
            )
    an = results.get("anechoic-radar-a")
    if an is not None:
        m = an.metrics["measured"]
        exp = expected.get("anechoic-radar-a")
        for k, (n, paper) in enumerate(((5, 2.5), (15, 5.0), (30, 8.0))):
            rows.append(
                _row(
                    f"Radar A anechoic: noise-floor rise with {n} interferers",
                    paper,
                    _at(m, "noise_rise_db", n),
                    "dB",
                    "anechoic-radar-a, measured",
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
    return rows


def _cell(v: float, unit: str) -> str:
    if not np.isfinite(v):
        return "–"
    return f"{v:.0f}" if unit in ("interferers", "m", "%") else f"{v:.2f}"


def markdown_table(rows: Sequence[Mapping[str, Any]], *, seed: int | None = None) -> str:
    """The rows as a Markdown section for the README."""
    lines = [
        "## Reproduction of the paper's claims",
        "",
        "Generated by `radarlab reproduce -o reports/reproduction.md` from the bundled sessions in "
        "`fixtures/` (simulated recordings with impairments the twin does not model; see "
        "`fixtures/make_fixtures.py`). *Measured* values come from the session's data through the chain "
        "and the analyses; *closed form* values are the simulator's expected noise-floor rise for the "
        "session's set-up (what a long recording averages to).",
        "",
        "Read the *measured* rows with care: an interferer's ramps overlap the host's in time and RF in only "
        "a few per cent of the host's frames (its frame duty is 10-30 % and its carrier is redrawn every "
        "frame), and each bundled session has only 4-6 short frames per activation step, so a step sees "
        "a handful of strong hits or none and its measured value scatters widely around the closed form. "
        "The simulated twin replays the same interference events (the session records their seed), which "
        "is why measurement and twin agree within the tolerance while both can differ from the paper. "
        "The closed-form rows are the like-for-like comparison with the paper's long recordings.",
        "",
        "| claim | paper | radarlab | difference | unit | source |",
        "|---|---:|---:|---:|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['claim']} | {_cell(r['paper'], r['unit'])} | {_cell(r['radarlab'], r['unit'])} | "
            f"{_cell(r['difference'], r['unit'])} | {r['unit']} | {r['source']} |"
        )
    if seed is not None:
        lines += ["", f"Simulated twins drawn with seed {seed}."]
    return "\n".join(lines) + "\n"
