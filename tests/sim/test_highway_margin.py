"""The reference target stated as its clean margin over the CA-CFAR threshold."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.highway.detection import clean_margin_db, target_rcs_dbsm
from radarlab.sim.highway.dwell import simulate_dwells
from radarlab.sim.highway.stats import drop_mean
from radarlab.sim.highway.study import CONFIGS
from radarlab.sim.highway.sweep import SweepSpec, assemble_dataset, quick_spec, run_sweep, task_keys

DROPS = 12
FULL_TOPOLOGY = (6, 7, 8, 15, 16, 17, 24, 25, 26)


def test_the_margin_moves_db_for_db_with_the_rcs_and_is_what_the_target_gets():
    s = quick_spec(0, target_margin_db=9.0).settings
    for host in ("LRR", "SRR", "SBZA"):
        m0 = clean_margin_db(s, "medium", host, 2, 0.0)
        assert clean_margin_db(s, "medium", host, 2, 7.5) == pytest.approx(m0 + 7.5, abs=1e-9)
        rcs, margin = target_rcs_dbsm(s, "medium", host, 2)
        assert margin == 9.0
        assert clean_margin_db(s, "medium", host, 2, rcs) == pytest.approx(9.0, abs=1e-9)
    # as built (no margin set) the margins are the 6-8 dB the study reports
    built = quick_spec(0).settings
    margins = [target_rcs_dbsm(built, "low", c.host_radar, d)[1] for c in CONFIGS[:3] for d in range(6)]
    assert 4.0 < np.mean(margins) < 10.0


def _pd(configs, margin_db, penetration, drops=DROPS):
    spec = quick_spec(
        0,
        configs=configs,
        techniques=("none",),
        penetrations=(penetration,),
        drops=drops,
        target_margin_db=margin_db,
    )
    return assemble_dataset(spec, {k: _task(spec, k.config, k.batch) for k in task_keys(spec)})


def _task(spec: SweepSpec, config: int, batch: int):
    records = simulate_dwells(config, "none", spec.penetrations, batch, spec.settings)
    for r in records:
        r["rise_sum"] = float(np.sum(r.pop("rises")))
        r.pop("hits")
    return records


def test_without_interference_pd_follows_the_margin():
    """Known answers without interferers: 6 dB below the threshold the target is rarely seen,
    6 dB above it almost always (straddle loss of the off-bin target is at most ~1.4 dB)."""
    low = drop_mean(_pd((0, 1, 2), -6.0, 0.0, drops=4), "none", 0.0)
    high = drop_mean(_pd((0, 1, 2), 6.0, 0.0, drops=4), "none", 0.0)
    assert low.mean < 0.3
    assert high.mean > 0.97


@pytest.fixture(scope="module")
def by_margin(tmp_path_factory):
    out = {}
    for m in (0.0, 6.0, 12.0):
        spec = quick_spec(
            0,
            configs=FULL_TOPOLOGY,
            techniques=("none",),
            penetrations=(1.0,),
            drops=DROPS,
            target_margin_db=m,
        )
        tmp = tmp_path_factory.mktemp(f"margin{m:g}")
        out[m] = assemble_dataset(spec, run_sweep(spec, tmp / "cache", workers=2, local_directory=tmp))
    return out


def test_pd_rises_with_the_margin_at_full_penetration(by_margin):
    """Same drops, noise and interference at every margin (common random numbers): PD at full
    penetration rises with the margin, by at least 3 drop-level SE per 6 dB."""
    for lo, hi in ((0.0, 6.0), (6.0, 12.0)):
        a, b = by_margin[hi], by_margin[lo]
        diff = drop_mean(a, "none", 1.0).mean - drop_mean(b, "none", 1.0).mean
        per_drop = a["pd_drop"].sel(technique="none", penetration=1.0).mean("config") - b["pd_drop"].sel(
            technique="none", penetration=1.0
        ).mean("config")
        se = float(per_drop.std(ddof=1) / np.sqrt(DROPS))
        assert diff > 3 * se, (lo, hi, diff, se)
