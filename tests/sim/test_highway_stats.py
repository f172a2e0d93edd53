"""Drop-level statistics and the predefined-frequency band plans, on known inputs."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from radarlab.sim.highway.mosarim import FREQUENCY_PLANS, MitigationPlan, frequency_band
from radarlab.sim.highway.stats import drop_contrast, drop_mean, ordering_share, paper_orderings
from radarlab.sim.highway.topology import MOUNTS


def _dataset(pd_drop: np.ndarray, scenarios: list[str]) -> xr.Dataset:
    n_config, n_drop = pd_drop.shape
    return xr.Dataset(
        {"pd_drop": (("config", "technique", "penetration", "drop"), pd_drop[:, None, None, :])},
        coords={
            "config": np.arange(n_config),
            "scenario": ("config", np.array(scenarios)),
            "topology": ("config", np.array(["full"] * n_config)),
            "technique": ["none"],
            "penetration": [1.0],
            "drop": np.arange(n_drop),
        },
    )


def test_configurations_are_averaged_within_a_drop_before_the_error():
    # two configurations of one density that share drops and move together: the drop means
    # are 0.6, 0.8, 1.0 -> mean 0.8, SE = std([0.6, 0.8, 1.0], ddof=1) / sqrt(3) = 0.2 / sqrt(3)
    pd = np.array([[0.5, 0.7, 0.9], [0.7, 0.9, 1.1]])
    ds = _dataset(pd, ["low", "low"])
    e = drop_mean(ds, "none", 1.0, scenario="low")
    assert e.n_drops == 3
    assert e.mean == pytest.approx(0.8)
    assert e.se == pytest.approx(0.2 / np.sqrt(3))
    # treating the 6 values as independent would understate the error: not what drop_mean does
    assert e.se > np.std(pd, ddof=1) / np.sqrt(6)


def test_a_contrast_is_the_per_drop_difference():
    pd = np.array([[0.9, 0.8, 0.7, 0.6], [0.5, 0.6, 0.3, 0.4]])
    ds = _dataset(pd, ["medium", "high"])
    e = drop_contrast(ds, {"scenario": "medium"}, {"scenario": "high"}, "none", 1.0)
    d = pd[0] - pd[1]
    assert e.mean == pytest.approx(d.mean()) and e.se == pytest.approx(d.std(ddof=1) / 2)
    assert ordering_share(lambda k: d[k] > 0.25, 4).mean == pytest.approx(0.5)
    shares = paper_orderings(ds)
    assert shares["medium below high"].mean == 0.0  # medium above high in every drop here
    with pytest.raises(ValueError, match="no configuration"):
        drop_mean(ds, "none", 1.0, scenario="low")


def test_one_drop_has_no_standard_error():
    ds = _dataset(np.array([[0.9]]), ["low"])
    e = drop_mean(ds, "none", 1.0)
    assert e.mean == 0.9 and np.isnan(e.se) and e.n_drops == 1


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return a[0] < b[1] and b[0] < a[1]


def test_the_direction_plan_separates_radars_that_face_each_other():
    mounts = np.arange(len(MOUNTS))
    by_mount = MitigationPlan(frequency_plan="mount")
    by_direction = MitigationPlan(frequency_plan="direction")
    lrr = [i for i, m in enumerate(MOUNTS) if m.name == "front_lrr"]
    # the paper's plan: the host's front LRR and an oncoming front LRR share one band
    lo_up, hi_up = frequency_band(np.array(lrr), by_mount, np.array([1]))
    lo_dn, hi_dn = frequency_band(np.array(lrr), by_mount, np.array([-1]))
    assert lo_up[0] == lo_dn[0] and hi_up[0] == hi_dn[0]
    # the direction plan: the two carriageways use disjoint halves, every band 500 MHz wide
    # minus the guard, and the four position classes of one direction do not overlap
    up = frequency_band(mounts, by_direction, np.ones(len(mounts)))
    dn = frequency_band(mounts, by_direction, -np.ones(len(mounts)))
    assert up[1].max() <= 79e9 <= dn[0].min()
    np.testing.assert_allclose(up[1] - up[0], 500e6 - by_direction.subband_guard_hz)
    classes = {MOUNTS[i].position_class: (float(up[0][i]), float(up[1][i])) for i in mounts}
    bands = list(classes.values())
    assert len(bands) == 4
    assert not any(_overlap(a, b) for i, a in enumerate(bands) for b in bands[i + 1 :])
    assert FREQUENCY_PLANS == ("mount", "class", "direction")
    with pytest.raises(ValueError, match="frequency_plan"):
        MitigationPlan(frequency_plan="lane")
