"""The paper's qualitative results on --quick-sized runs (reduced dwells, 3 drops x 16 dwells,
root seed 0: exactly the tasks ``radarlab highway --quick`` runs for these cells).

Two sweeps, shared by the tests: (a) no mitigation, all 27 configurations, penetration 0,
0.5 and 1; (b) every technique at penetration 1 on the nine full-topology configurations (where the
interference, and so the difference between techniques, is largest).
"""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.mitigation import TECHNIQUES
from radarlab.sim.sweep import assemble_dataset, quick_spec, run_sweep

FULL_TOPOLOGY = (6, 7, 8, 15, 16, 17, 24, 25, 26)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    spec = quick_spec(0, techniques=("none",), penetrations=(0.0, 0.5, 1.0))
    tmp = tmp_path_factory.mktemp("hw_none")
    return assemble_dataset(spec, run_sweep(spec, tmp / "cache", workers=2, local_directory=tmp))


@pytest.fixture(scope="module")
def techniques(tmp_path_factory):
    spec = quick_spec(0, configs=FULL_TOPOLOGY, techniques=TECHNIQUES, penetrations=(1.0,))
    tmp = tmp_path_factory.mktemp("hw_tech")
    return assemble_dataset(spec, run_sweep(spec, tmp / "cache", workers=2, local_directory=tmp))


def _mean(ds, technique, penetration, **where):
    pd = ds["pd"].sel(technique=technique, penetration=penetration).values
    mask = np.ones(pd.shape, dtype=bool)
    for coord, value in where.items():
        mask &= ds[coord].values == value
    return float(pd[mask].mean())


def test_pd_falls_with_penetration_without_mitigation(baseline):
    clean = _mean(baseline, "none", 0.0)
    loaded = _mean(baseline, "none", 1.0)
    assert clean > 0.97  # the reference target is reliably detected without interference
    assert loaded < clean - 0.05
    for topology in ("partial", "full"):
        assert (
            _mean(baseline, "none", 1.0, topology=topology)
            < _mean(baseline, "none", 0.0, topology=topology) - 0.03
        )


def test_full_topology_falls_most_then_partial_then_front(baseline):
    front, partial, full = (_mean(baseline, "none", 1.0, topology=t) for t in ("front", "partial", "full"))
    assert full < partial - 0.03
    assert partial < front - 0.02


def test_low_density_keeps_pd_high(baseline):
    """The paper: low density keeps PD above 95 %. Here it does up to half penetration; at
    full penetration it is still the least affected density (about 0.90, see the report)."""
    assert _mean(baseline, "none", 0.5, scenario="low") > 0.95
    low = _mean(baseline, "none", 1.0, scenario="low")
    assert low > 0.88
    assert low > _mean(baseline, "none", 1.0, scenario="medium") + 0.01
    assert low > _mean(baseline, "none", 1.0, scenario="high")


def test_medium_density_is_worse_than_high_density(baseline):
    """Blockage: the high-density drop hides more interferers than the medium one."""
    assert (
        _mean(baseline, "none", 1.0, scenario="medium") < _mean(baseline, "none", 1.0, scenario="high") - 0.01
    )
    los = baseline["los_count"].values.mean(axis=1)
    scen = baseline["scenario"].values
    assert los[scen == "high"].mean() < los[scen == "medium"].mean()


def test_time_frequency_coding_is_best(techniques):
    tf = _mean(techniques, "time_frequency_coding", 1.0)
    assert tf > 0.98
    for other in TECHNIQUES[:-1]:
        assert tf > _mean(techniques, other, 1.0) + 0.02


def test_time_dithering_gives_little(techniques):
    none = _mean(techniques, "none", 1.0)
    assert abs(_mean(techniques, "time_dithering", 1.0) - none) < 0.04
    # while the real techniques give a clear gain
    assert _mean(techniques, "predefined_frequency", 1.0) > none + 0.05


def test_polarization_helps_less_than_predefined_frequency(techniques):
    none = _mean(techniques, "none", 1.0)
    pol = _mean(techniques, "predefined_polarization", 1.0)
    freq = _mean(techniques, "predefined_frequency", 1.0)
    assert none + 0.03 < pol < freq - 0.02
