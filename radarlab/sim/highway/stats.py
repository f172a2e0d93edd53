"""Drop-level statistics of the highway PD dataset (:func:`radarlab.sim.highway.sweep.assemble_dataset`).

The independent unit is the drop: the nine configurations of a density share its drops (the
same vehicles, radars and carriers), so their PDs are correlated and must not be counted as
independent samples. Every aggregate here first averages the selected configurations within
each drop index, then takes the mean and standard error over the drop indices. Drop ``d`` of
two densities are independent draws, so a per-drop-index contrast between densities is an
arbitrary pairing of independent units and its standard error is still valid.

``where``: coordinate filters on the ``config`` dimension, e.g. ``scenario="low"``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import xarray as xr

__all__ = [
    "Estimate",
    "drop_contrast",
    "drop_mean",
    "drop_values",
    "ordering_share",
    "paper_orderings",
]


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n_drops`` drops with its drop-level standard error (NaN for one drop)."""

    mean: float
    se: float
    n_drops: int

    def __str__(self) -> str:
        return f"{self.mean:.3f} ± {self.se:.3f} (n={self.n_drops} drops)"

    def as_dict(self) -> dict[str, float | int]:
        return {"mean": self.mean, "se": self.se, "n_drops": self.n_drops}


def _estimate(values: np.ndarray) -> Estimate:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return Estimate(float("nan"), float("nan"), 0)
    se = float(v.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return Estimate(float(v.mean()), se, n)


def _config_mask(ds: xr.Dataset, where: Mapping[str, object]) -> np.ndarray:
    mask = np.ones(ds.sizes["config"], dtype=bool)
    for coord, value in where.items():
        if coord not in ds.coords:
            raise ValueError(
                f"unknown coordinate {coord!r}; the dataset has {', '.join(map(str, ds.coords))}"
            )
        mask &= ds[coord].values == value
    if not mask.any():
        raise ValueError(f"no configuration matches {dict(where)}")
    return mask


def drop_values(
    ds: xr.Dataset, technique: str, penetration: float, var: str = "pd_drop", **where: object
) -> np.ndarray:
    """Per drop index, the mean of ``var`` over the configurations selected by ``where``, (drop,)."""
    values = ds[var].sel(technique=technique, penetration=penetration).values  # (config, drop)
    return values[_config_mask(ds, where)].mean(axis=0)


def drop_mean(ds: xr.Dataset, technique: str, penetration: float, **where: object) -> Estimate:
    """Mean PD of the selected configurations with its drop-level standard error."""
    return _estimate(drop_values(ds, technique, penetration, **where))


def drop_contrast(
    ds: xr.Dataset,
    a: Mapping[str, object],
    b: Mapping[str, object],
    technique: str | tuple[str, str],
    penetration: float | tuple[float, float],
) -> Estimate:
    """PD(a) - PD(b) per drop index with its drop-level standard error; ``a`` and ``b`` are
    ``where`` filters, ``technique`` and ``penetration`` one value or one per side."""
    ta, tb = (technique, technique) if isinstance(technique, str) else technique
    pa, pb = (penetration, penetration) if np.ndim(penetration) == 0 else penetration
    return _estimate(drop_values(ds, ta, float(pa), **a) - drop_values(ds, tb, float(pb), **b))


def ordering_share(statement: Callable[[int], bool], n_drops: int) -> Estimate:
    """Share of drop indices ``d`` for which ``statement(d)`` holds, with its binomial standard
    error over the drops: how often a single-drop study (the paper's) would show it."""
    held = np.array([bool(statement(d)) for d in range(n_drops)], dtype=float)
    return _estimate(held)


def paper_orderings(ds: xr.Dataset) -> dict[str, Estimate]:
    """Share of drops showing each of the paper's orderings (needs technique "none" at the
    dataset's highest penetration; the technique orderings also need those techniques).
    A single drop per density, as in the paper, shows a statement with this probability."""
    top = float(ds["penetration"].max())
    n = int(ds.sizes["drop"])
    techs = set(ds["technique"].values.tolist())

    def pd(d: int, technique: str = "none", p: float = top, **where: object) -> float:
        return float(drop_values(ds, technique, p, **where)[d])

    out: dict[str, Estimate] = {}
    if "none" not in techs:
        return out
    scen = set(ds["scenario"].values.tolist())
    if {"medium", "high"} <= scen:
        out["medium below high"] = ordering_share(
            lambda d: pd(d, scenario="medium") < pd(d, scenario="high"), n
        )
    if "low" in scen:
        out["low above 95 %"] = ordering_share(lambda d: pd(d, scenario="low") > 0.95, n)
    if {"front", "partial", "full"} <= set(ds["topology"].values.tolist()):
        out["full below partial below front"] = ordering_share(
            lambda d: pd(d, topology="full") < pd(d, topology="partial") < pd(d, topology="front"), n
        )
    per_config = ds["pd_drop"].sel(technique="none", penetration=top).values  # (config, drop)
    out["some configuration below 20 %"] = ordering_share(lambda d: bool(per_config[:, d].min() < 0.2), n)
    if "time_frequency_coding" in techs and len(techs) > 1:
        others = sorted(techs - {"time_frequency_coding"})
        out["time-frequency coding best"] = ordering_share(
            lambda d: all(pd(d, "time_frequency_coding") > pd(d, t) for t in others), n
        )
    if {"predefined_polarization", "predefined_frequency"} <= techs:
        out["polarization between none and frequency"] = ordering_share(
            lambda d: pd(d) < pd(d, "predefined_polarization") < pd(d, "predefined_frequency"), n
        )
    return out
