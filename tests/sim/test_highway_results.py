"""The paper's qualitative results on --quick-sized runs (reduced dwells, 6 drops x 8 dwells,
root seed 0: exactly the tasks ``radarlab highway --quick`` runs for these cells).

Two sweeps, shared by the tests: (a) no mitigation, all 27 configurations, penetration 0,
0.5 and 1; (b) every technique at penetration 1 on the nine full-topology configurations (where the
interference, and so the difference between techniques, is largest).

Two of the paper's density results are not reproduced by the model; the tests state what it
shows instead, and :mod:`radarlab.sim.highway.study` explains why (one-way interference from any radar
in line of sight is far above the CFAR margin, and blockage leaves a similar number of such
radars at every density): the low density keeps PD above 95 % only up to half penetration, and
the medium density is not worse than the high one -- blockage does cut what reaches the host in
dense traffic, but the few radars left are the nearest ones.
"""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.highway.mosarim import TECHNIQUES
from radarlab.sim.highway.sweep import assemble_dataset, quick_spec, run_sweep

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


def _mean(ds, technique, penetration, var="pd", **where):
    values = ds[var].sel(technique=technique, penetration=penetration).values
    mask = np.ones(values.shape, dtype=bool)
    for coord, value in where.items():
        mask &= ds[coord].values == value
    return float(values[mask].mean())


def test_pd_falls_with_penetration_without_mitigation(baseline):
    clean = _mean(baseline, "none", 0.0)
    half = _mean(baseline, "none", 0.5)
    loaded = _mean(baseline, "none", 1.0)
    assert clean > 0.97  # the reference target is reliably detected without interference
    assert half < clean - 0.02
    assert loaded < half - 0.03
    for topology in ("partial", "full"):
        assert (
            _mean(baseline, "none", 1.0, topology=topology)
            < _mean(baseline, "none", 0.0, topology=topology) - 0.05
        )


def test_full_topology_falls_most_then_partial_then_front(baseline):
    front, partial, full = (_mean(baseline, "none", 1.0, topology=t) for t in ("front", "partial", "full"))
    assert full < partial - 0.05
    assert partial < front - 0.03


def test_low_density_keeps_pd_above_95_percent_up_to_half_penetration(baseline):
    """The paper: low density keeps PD above 95 %. The model does up to half penetration;
    at full penetration it does not (about 0.88-0.91, like the other densities; see the
    module docstring of :mod:`radarlab.sim.highway.study`)."""
    assert _mean(baseline, "none", 0.5, scenario="low") > 0.95
    assert _mean(baseline, "none", 0.5, scenario="low", topology="front") > 0.98
    assert _mean(baseline, "none", 1.0, scenario="low") < 0.95


def test_blockage_cuts_what_reaches_the_host_in_dense_traffic(baseline):
    """The paper's explanation of 'medium worse than high': the high density hides more
    interferers. In the model it does (fewer LOS vehicles, half the interferer paths per
    dwell), yet its PD is not higher: every radar left in line of sight is strong enough to
    mask the target, and the radars left are the nearest ones. Density moves PD little."""
    los = baseline["los_count"].values.mean(axis=1)
    scen = baseline["scenario"].values
    assert los[scen == "high"].mean() < los[scen == "medium"].mean()
    paths = {s: _mean(baseline, "none", 1.0, var="interferer_paths", scenario=s) for s in ("medium", "high")}
    assert paths["high"] < 0.7 * paths["medium"]
    pd = {s: _mean(baseline, "none", 1.0, scenario=s) for s in ("low", "medium", "high")}
    assert pd["high"] < pd["medium"] + 0.02  # the paper's medium < high is not reproduced
    assert max(pd.values()) - min(pd.values()) < 0.12


def test_time_frequency_coding_is_best(techniques):
    tf = _mean(techniques, "time_frequency_coding", 1.0)
    assert tf > 0.95
    for other in TECHNIQUES[:-1]:
        assert tf > _mean(techniques, other, 1.0) + 0.03


def test_time_dithering_gives_little(techniques):
    none = _mean(techniques, "none", 1.0)
    assert abs(_mean(techniques, "time_dithering", 1.0) - none) < 0.04
    # while the real techniques give a clear gain
    assert _mean(techniques, "predefined_frequency", 1.0) > none + 0.08


def test_polarization_helps_less_than_predefined_frequency(techniques):
    none = _mean(techniques, "none", 1.0)
    pol = _mean(techniques, "predefined_polarization", 1.0)
    freq = _mean(techniques, "predefined_frequency", 1.0)
    assert none + 0.04 < pol < freq - 0.02
