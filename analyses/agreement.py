"""Agreement of a measured curve with its simulated twin, judged against both curves' errors.

Both curves are per-step (dim ``step`` with coordinate ``n_active``, see :mod:`analyses.steps`)
and in dB (a noise-floor rise, an SNR loss). They are matched on ``n_active``; the difference
is measured minus simulated, dB. Each step carries a standard error per curve (the recording's
frame bootstrap, the twin's Monte Carlo error, :mod:`analyses.uncertainty`); their combination
``sqrt(se_m^2 + se_s^2)`` says how far apart two honest estimates of the same expectation may
land. The frame bootstrap treats the recording's frames as independent, but frames of one
recording share the interferers' timing draw (and a step where nothing happened to hit the host
bootstraps to a tiny error), so where the twin says how far a recording of this length scatters
(``recording_sd_db``: the spread over its recording-length pseudo-recordings) the measurement's
error is taken as the larger of the two. Per step the verdict is

* ``pass`` when |measured - simulated| <= tolerance (default 1.5 dB, the paper's figure);
* ``fail`` when it exceeds tolerance + 2 * combined standard error;
* ``inconclusive`` in between: the data are too few to tell (a short recording).

A curve fails when any step fails, passes when every step passes, and is inconclusive otherwise.
Without standard errors (None) the errors count as zero: pass or fail on the tolerance alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

__all__ = [
    "DEFAULT_TOLERANCE_DB",
    "VERDICTS",
    "Agreement",
    "agreement",
    "inconclusive_reason",
    "step_verdicts",
]

#: The verdicts, best first.
VERDICTS = ("pass", "inconclusive", "fail")

#: The paper's measured-versus-simulated agreement, dB.
DEFAULT_TOLERANCE_DB = 1.5


@dataclass(frozen=True)
class Agreement:
    """The agreement of one curve: the per-step table and its summary numbers (dB)."""

    name: str
    table: xr.Dataset
    max_abs_difference_db: float
    mean_difference_db: float
    mean_abs_difference_db: float
    tolerance_db: float
    verdict: str
    missing_in_simulation: tuple[int, ...] = field(default=())
    missing_in_measurement: tuple[int, ...] = field(default=())

    @property
    def passed(self) -> bool:
        """True when the verdict is ``pass``."""
        return self.verdict == "pass"

    def summary(self) -> dict[str, object]:
        """The summary numbers as a plain dict (JSON-ready), with the per-step rows."""
        t = self.table
        keys = [
            k
            for k in (
                "measured_db",
                "measured_se_db",
                "measured_lo_db",
                "measured_hi_db",
                "recording_sd_db",
                "simulated_db",
                "simulated_se_db",
                "expected_db",
                "difference_db",
                "combined_se_db",
            )
            if k in t
        ]
        rows = []
        for j in range(t.sizes["step"]):
            row: dict[str, object] = {"n_active": int(t["n_active"].values[j])}
            row.update({k: float(t[k].values[j]) for k in keys})
            row["verdict"] = str(t["verdict"].values[j])
            rows.append(row)
        return {
            "name": self.name,
            "max_abs_difference_db": self.max_abs_difference_db,
            "mean_difference_db": self.mean_difference_db,
            "mean_abs_difference_db": self.mean_abs_difference_db,
            "tolerance_db": self.tolerance_db,
            "verdict": self.verdict,
            "passed": self.passed,
            "missing_in_simulation": list(self.missing_in_simulation),
            "missing_in_measurement": list(self.missing_in_measurement),
            "steps": rows,
        }


def _by_n_active(curve: xr.DataArray, label: str) -> xr.DataArray:
    if curve.dims != ("step",) or "n_active" not in curve.coords:
        raise ValueError(
            f"the {label} curve must have the single dim 'step' with coordinate 'n_active', "
            f"got dims {curve.dims}"
        )
    out = curve.swap_dims(step="n_active").drop_vars("step", errors="ignore")
    if np.unique(out["n_active"].values).size != out.sizes["n_active"]:
        raise ValueError(f"the {label} curve has repeated n_active values")
    return out.reset_coords(drop=True)


def step_verdicts(difference_db: np.ndarray, combined_se_db: np.ndarray, tolerance_db: float) -> np.ndarray:
    """Per-step verdicts (see the module docstring); a NaN standard error counts as zero."""
    d = np.abs(np.asarray(difference_db, dtype=np.float64))
    se = np.nan_to_num(np.asarray(combined_se_db, dtype=np.float64), nan=0.0)
    return np.where(d <= tolerance_db, "pass", np.where(d > tolerance_db + 2.0 * se, "fail", "inconclusive"))


def _curve_verdict(steps: np.ndarray) -> str:
    if np.any(steps == "fail"):
        return "fail"
    return "pass" if np.all(steps == "pass") else "inconclusive"


def agreement(
    measured_db: xr.DataArray,
    simulated_db: xr.DataArray,
    *,
    tolerance_db: float = DEFAULT_TOLERANCE_DB,
    name: str = "",
    measured_se_db: xr.DataArray | None = None,
    simulated_se_db: xr.DataArray | None = None,
    measured_interval_db: tuple[xr.DataArray, xr.DataArray] | None = None,
    expected_db: xr.DataArray | None = None,
    recording_sd_db: xr.DataArray | None = None,
) -> Agreement:
    """Per step, measured minus simulated (dB), its maximum absolute value and its mean, and
    the verdicts against ``tolerance_db`` and the combined standard error of the two curves
    (``measured_se_db``, ``simulated_se_db``: per-step standard errors like the curves, None =
    0). ``measured_interval_db`` (low, high) and ``expected_db`` (e.g. the closed form) are
    carried into the table. ``recording_sd_db``: the twin's spread of a recording-length
    estimate (see the module docstring); the measurement's error is the larger of it and
    ``measured_se_db``. Steps present in only one curve are listed and left out of the numbers;
    NaN steps are left out too. Raises ``ValueError`` when no step is shared."""
    if not np.isfinite(tolerance_db) or tolerance_db < 0:
        raise ValueError(f"tolerance_db must be a non-negative number of dB, got {tolerance_db!r}")
    m = _by_n_active(measured_db, "measured")
    s = _by_n_active(simulated_db, "simulated")
    m_only = sorted(set(m["n_active"].values.tolist()) - set(s["n_active"].values.tolist()))
    s_only = sorted(set(s["n_active"].values.tolist()) - set(m["n_active"].values.tolist()))
    m, s = xr.align(m, s, join="inner")
    both = np.isfinite(m.values) & np.isfinite(s.values)
    if not np.any(both):
        raise ValueError(f"the measured and simulated {name or 'curves'} share no step with finite values")
    m, s = m[both], s[both]
    diff = m - s

    def on(curve: xr.DataArray | None, label: str) -> xr.DataArray:
        if curve is None:
            return xr.full_like(m, np.nan)
        return _by_n_active(curve, label).reindex(n_active=m["n_active"])

    se_m, se_s = on(measured_se_db, "measured error"), on(simulated_se_db, "simulated error")
    rec_sd = on(recording_sd_db, "recording spread")
    se_eff = np.fmax(se_m, rec_sd)
    combined = np.sqrt(se_eff.fillna(0.0) ** 2 + se_s.fillna(0.0) ** 2)
    verdicts = step_verdicts(diff.values, combined.values, float(tolerance_db))
    data = {
        "measured_db": m.assign_attrs(units="dB"),
        "measured_se_db": se_m.assign_attrs(units="dB", long_name="standard error of the measurement"),
        "recording_sd_db": rec_sd.assign_attrs(
            units="dB", long_name="twin's spread of one recording-length estimate"
        ),
        "simulated_db": s.assign_attrs(units="dB"),
        "simulated_se_db": se_s.assign_attrs(units="dB", long_name="Monte Carlo standard error of the twin"),
        "difference_db": diff.assign_attrs(units="dB", long_name="measured minus simulated"),
        "combined_se_db": combined.assign_attrs(
            units="dB", long_name="sqrt(max(se_measured, recording_sd)^2 + se_simulated^2)"
        ),
        "verdict": xr.DataArray(verdicts, dims="n_active", coords={"n_active": m["n_active"]}),
    }
    if measured_interval_db is not None:
        data["measured_lo_db"] = on(measured_interval_db[0], "measured interval").assign_attrs(units="dB")
        data["measured_hi_db"] = on(measured_interval_db[1], "measured interval").assign_attrs(units="dB")
    if expected_db is not None:
        data["expected_db"] = on(expected_db, "expected").assign_attrs(units="dB", long_name="closed form")
    table = xr.Dataset(data).swap_dims(n_active="step")
    table = table.assign_coords(step=np.arange(table.sizes["step"]))
    abs_diff = np.abs(diff.values)
    max_abs = float(abs_diff.max())
    return Agreement(
        name=name,
        table=table,
        max_abs_difference_db=max_abs,
        mean_difference_db=float(diff.values.mean()),
        mean_abs_difference_db=float(abs_diff.mean()),
        tolerance_db=float(tolerance_db),
        verdict=_curve_verdict(verdicts),
        missing_in_simulation=tuple(int(v) for v in m_only),
        missing_in_measurement=tuple(int(v) for v in s_only),
    )


def _join(values: list[float], fmt: str = "{:.2f}") -> str:
    return ", ".join(fmt.format(v) for v in values)


def inconclusive_reason(summary: Mapping) -> str | None:
    """One sentence on the inconclusive steps of a curve (``summary``: :meth:`Agreement.summary`,
    or a metrics.json agreement entry): where |difference| falls between the tolerance and the
    tolerance + 2 combined SE, and the two errors that make that band, the recording's own
    (``measured_se_db``, which more frames per step shrink) and the twin's scatter of one
    recording of this length (``recording_sd_db``: the interferers' timing draw, shared by a
    step's frames, which more frames of the same step shrink little). None when no step is
    inconclusive."""
    steps = [s for s in summary["steps"] if s.get("verdict") == "inconclusive"]
    if not steps:
        return None
    tol = float(summary["tolerance_db"])

    def col(key: str) -> str:
        vals = []
        for s in steps:
            v = s.get(key)
            vals.append(float(v) if v is not None and math.isfinite(float(v)) else float("nan"))
        return _join([abs(v) for v in vals])

    twin = [
        s["n_active"] for s in steps if (s.get("recording_sd_db") or 0.0) > (s.get("measured_se_db") or 0.0)
    ]
    own = [s["n_active"] for s in steps if s["n_active"] not in twin]
    larger = [
        f"at {_join(n, '{}')} the {who} is the larger"
        for n, who in ((own, "recording's"), (twin, "twin's"))
        if n
    ]
    return (
        f"inconclusive at {_join([s['n_active'] for s in steps], '{}')} active: |measured - twin| "
        f"{col('difference_db')} dB, beyond the {tol:g} dB tolerance but within it + 2 combined SE "
        f"({col('combined_se_db')} dB). That error is the larger of the recording's frame error "
        f"({col('measured_se_db')} dB; more frames per step shrink it) and the twin's scatter of one "
        f"recording this long ({col('recording_sd_db')} dB: the interferers' timing, shared by a step's "
        f"frames, which more frames of the same step shrink little); {', '.join(larger)}."
    )
