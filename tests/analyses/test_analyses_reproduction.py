"""The reproduction table's verdicts and reasons, on hand-made metrics."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from analyses.reproduction import claims, judge, markdown_table


def test_judge_reproduces_within_tolerance_and_says_why_not():
    assert judge(6.5, 7.4, 0.3, "dB") == ("reproduced", "")
    verdict, reason = judge(6.5, 9.0, 0.6, "dB")  # 2.5 dB off, 1.5 + 2 x 0.6 = 2.7: the error decides
    assert verdict == "inconclusive" and "more frames needed" in reason
    verdict, reason = judge(6.5, 12.0, 0.5, "dB")
    assert verdict == "not reproduced" and "+5.5 dB" in reason and "tolerance" in reason
    assert judge(float("nan"), 1.0, 0.1, "1/frame")[0] == "no paper value"
    verdict, reason = judge(7.0, float("nan"), float("nan"), "interferers", "never degraded up to 30 active")
    assert verdict == "not reproduced" and reason == "never degraded up to 30 active"


def _field_b(degraded, lost, twin_degraded=None):
    head = {
        "max_n_active": 30,
        "degraded_from_n_active[cr180]": degraded,
        "degraded_from_n_active_lo[cr180]": None if degraded is None else degraded - 2,
        "degraded_from_n_active_hi[cr180]": None if degraded is None else degraded + 2,
        "lost_from_n_active[cr180]": lost,
        "lost_from_n_active_lo[cr180]": lost,
        "lost_from_n_active_hi[cr180]": lost,
        "max_range_clean_m": 200.0,
        "max_range_at_max_m": 80.0,
        "max_range_at_max_se_m": 10.0,
    }
    measured = {"n_active": [0, 30], "n_frames": [20, 20], "snr_db": {"cr60": [19.0, 15.0]}}
    metrics = {"measured": measured, "simulated": None, "headline": {"measured": head}}
    if twin_degraded is not None:
        metrics["headline"]["simulated"] = {**head, "degraded_from_n_active[cr180]": twin_degraded}
    return {"field-radar-b": SimpleNamespace(metrics=metrics)}


def test_field_b_rows_carry_errors_and_a_never_says_so():
    rows = claims(_field_b(degraded=8, lost=None, twin_degraded=5))
    deg = [r for r in rows if "180 m reflector degraded" in r["claim"]]
    assert [r["radarlab"] for r in deg] == [8.0, 5.0]
    assert deg[0]["error"] == pytest.approx(4 / 3.92) and deg[0]["verdict"] == "reproduced"
    lost = next(r for r in rows if "180 m reflector lost" in r["claim"])
    assert lost["verdict"] == "not reproduced" and "never lost up to 30 active" in lost["reason"]
    rng = next(r for r in rows if r["claim"] == "Radar B field: maximum detection range, 30 interferers")
    assert rng["radarlab"] == 80.0 and rng["error"] == 10.0 and rng["verdict"] == "reproduced"
    table = markdown_table(rows)
    assert "| reproduced? | why not |" in table
    assert table.count("\n| ") == len(rows) + 1
