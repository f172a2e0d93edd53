"""The paper's qualitative results on --quick-sized runs (reduced dwells, 8 dwells per drop,
root seed 0), stated with drop-level standard errors.

Every ordering asserted here holds by at least 3 drop-level standard errors over the drops
these tests run (``radarlab.sim.highway.stats``: configurations are averaged within a drop
first, since the nine configurations of a density share their drops). The two density claims
of the paper the model does not give are asserted as what the model shows instead, also at 3
SE: low density at full penetration is below 95 %, and medium is not below high. Measured
numbers with more drops: ``reports/highway.md``.
"""

from __future__ import annotations

import pytest

from radarlab.sim.highway.mosarim import TECHNIQUES
from radarlab.sim.highway.stats import Estimate, drop_contrast, drop_mean
from radarlab.sim.highway.sweep import assemble_dataset, quick_spec, run_sweep

FULL_TOPOLOGY = (6, 7, 8, 15, 16, 17, 24, 25, 26)
DROPS = 12
Z = 3.0


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    spec = quick_spec(0, techniques=("none",), penetrations=(0.0, 0.5, 1.0), drops=DROPS)
    tmp = tmp_path_factory.mktemp("hw_none")
    return assemble_dataset(spec, run_sweep(spec, tmp / "cache", workers=2, local_directory=tmp))


@pytest.fixture(scope="module")
def techniques(tmp_path_factory):
    spec = quick_spec(0, configs=FULL_TOPOLOGY, techniques=TECHNIQUES, penetrations=(1.0,), drops=DROPS)
    tmp = tmp_path_factory.mktemp("hw_tech")
    return assemble_dataset(spec, run_sweep(spec, tmp / "cache", workers=2, local_directory=tmp))


def above(e: Estimate, z: float = Z) -> bool:
    """The contrast is positive by at least ``z`` drop-level standard errors."""
    return e.n_drops == DROPS and e.mean > z * e.se


def test_pd_falls_with_penetration_without_mitigation(baseline):
    assert drop_mean(baseline, "none", 0.0).mean > 0.97  # the target is reliably seen without interference
    for hi, lo in ((0.0, 0.5), (0.5, 1.0)):
        assert above(drop_contrast(baseline, {}, {}, "none", (hi, lo)))
    for topology in ("partial", "full"):
        t = {"topology": topology}
        assert above(drop_contrast(baseline, t, t, "none", (0.0, 1.0)))


def test_full_topology_falls_most_then_partial_then_front(baseline):
    front, partial, full = ({"topology": t} for t in ("front", "partial", "full"))
    assert above(drop_contrast(baseline, partial, full, "none", 1.0))
    assert above(drop_contrast(baseline, front, partial, "none", 1.0))


def test_low_density_is_not_above_95_percent_at_full_penetration(baseline):
    """The paper: low density keeps PD above 95 %. The model falls below 95 % at full
    penetration, by more than 3 SE (at half penetration it is about 0.95, within its error)."""
    full = drop_mean(baseline, "none", 1.0, scenario="low")
    assert full.n_drops == DROPS and 0.95 - full.mean > Z * full.se


def test_medium_is_not_below_high(baseline):
    """The paper: medium density below high (blockage). The model: high density does hide
    more interferers (fewer LOS vehicles, fewer paths per dwell), but medium - high is not
    negative by 3 SE -- the densities tie within their drop-level errors."""
    los = baseline["los_count"].values.mean(axis=1)
    scen = baseline["scenario"].values
    assert los[scen == "high"].mean() < los[scen == "medium"].mean()
    per_dwell = baseline["interferer_paths"].sel(technique="none", penetration=1.0).values
    assert per_dwell[scen == "high"].mean() < 0.7 * per_dwell[scen == "medium"].mean()
    diff = drop_contrast(baseline, {"scenario": "medium"}, {"scenario": "high"}, "none", 1.0)
    assert diff.mean > -Z * diff.se


def test_time_frequency_coding_is_best(techniques):
    assert drop_mean(techniques, "time_frequency_coding", 1.0).mean > 0.95
    for other in TECHNIQUES[:-1]:
        assert above(drop_contrast(techniques, {}, {}, ("time_frequency_coding", other), 1.0)), other


def test_real_techniques_beat_none_and_dithering_does_not(techniques):
    for tech in ("predefined_frequency", "predefined_polarization"):
        assert above(drop_contrast(techniques, {}, {}, (tech, "none"), 1.0))
        assert above(drop_contrast(techniques, {}, {}, (tech, "time_dithering"), 1.0))
