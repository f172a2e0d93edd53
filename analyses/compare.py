"""Agreement of a measured curve with its simulated twin.

Both curves are per-step (dim ``step`` with coordinate ``n_active``, see :mod:`analyses.steps`)
and in dB (a noise-floor rise, an SNR loss). They are matched on ``n_active``; the difference
is measured minus simulated, dB. The verdict passes when the largest absolute difference is at
most the tolerance (default 1.5 dB, the paper's figure for its field validation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

__all__ = ["DEFAULT_TOLERANCE_DB", "Agreement", "agreement"]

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
    passed: bool
    missing_in_simulation: tuple[int, ...] = field(default=())
    missing_in_measurement: tuple[int, ...] = field(default=())

    def summary(self) -> dict[str, object]:
        """The summary numbers as a plain dict (JSON-ready), with the per-step rows."""
        rows = [
            {"n_active": int(n), "measured_db": float(m), "simulated_db": float(s), "difference_db": float(d)}
            for n, m, s, d in zip(self.table["n_active"].values, self.table["measured_db"].values,
                                  self.table["simulated_db"].values, self.table["difference_db"].values)
        ]
        return {
            "name": self.name,
            "max_abs_difference_db": self.max_abs_difference_db,
            "mean_difference_db": self.mean_difference_db,
            "mean_abs_difference_db": self.mean_abs_difference_db,
            "tolerance_db": self.tolerance_db,
            "passed": self.passed,
            "missing_in_simulation": list(self.missing_in_simulation),
            "missing_in_measurement": list(self.missing_in_measurement),
            "steps": rows,
        }


def _by_n_active(curve: xr.DataArray, label: str) -> xr.DataArray:
    if curve.dims != ("step",) or "n_active" not in curve.coords:
        raise ValueError(f"the {label} curve must have the single dim 'step' with coordinate 'n_active', "
                         f"got dims {curve.dims}")
    out = curve.swap_dims(step="n_active").drop_vars("step", errors="ignore")
    if np.unique(out["n_active"].values).size != out.sizes["n_active"]:
        raise ValueError(f"the {label} curve has repeated n_active values")
    return out.reset_coords(drop=True)


def agreement(
    measured_db: xr.DataArray,
    simulated_db: xr.DataArray,
    *,
    tolerance_db: float = DEFAULT_TOLERANCE_DB,
    name: str = "",
) -> Agreement:
    """Per step, measured minus simulated (dB), its maximum absolute value and its mean, and
    pass/fail against ``tolerance_db``. Steps present in only one curve are listed and left out
    of the numbers; NaN steps are left out too. Raises ``ValueError`` when no step is shared."""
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
    table = xr.Dataset(
        {
            "measured_db": m.assign_attrs(units="dB"),
            "simulated_db": s.assign_attrs(units="dB"),
            "difference_db": diff.assign_attrs(units="dB", long_name="measured minus simulated"),
        }
    ).swap_dims(n_active="step")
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
        passed=bool(max_abs <= tolerance_db),
        missing_in_simulation=tuple(int(v) for v in m_only),
        missing_in_measurement=tuple(int(v) for v in s_only),
    )
