"""Attribution of missed dwells to the interferer path that dominated the host's frame."""

from __future__ import annotations

import numpy as np

from radarlab.sim.highway.attribution import explain_misses
from radarlab.sim.highway.dwell import simulate_batch
from radarlab.sim.highway.sweep import quick_spec

QUICK = quick_spec(0, drops=6).settings
LOW_FULL_LRR = 8  # low density, full topology, LRR host


def test_attribution_leaves_the_detections_alone_and_names_every_miss():
    plain = [simulate_batch(LOW_FULL_LRR, "none", 1.0, b, QUICK) for b in range(QUICK.n_batches)]
    ds = explain_misses(LOW_FULL_LRR, "none", 1.0, QUICK)
    n_dwells = sum(r["n_dwells"] for r in plain)
    n_missed = sum(r["n_dwells"] - r["n_detected"] for r in plain)
    assert ds.attrs["n_dwells"] == n_dwells
    assert ds.sizes["miss"] == n_missed > 0
    assert ds.attrs["pd"] == 1 - n_missed / n_dwells
    # the dominant path's share never exceeds the total of all paths
    assert np.all(ds["inr_db"].values <= ds["total_inr_db"].values + 1e-9)
    assert set(ds["path"].values) <= {"direct", "left_wall", "right_wall"}
    # the record names the right vehicle: a direct path's length differs from the distance
    # between the two body centres by at most the two mounts' offsets from their centres
    # (host LRR at the front centre of a 5-m car: 2.5 m; a truck corner: hypot(6.5, 1.3) m)
    direct = ds["path"].values == "direct"
    centre = np.hypot(ds["x_m"].values, ds["y_m"].values - 6.0)[direct]
    assert np.all(np.abs(ds["length_m"].values[direct] - centre) <= 2.5 + np.hypot(6.5, 1.3) + 1e-6)


def test_misses_without_interferers_are_noise_misses():
    ds = explain_misses(LOW_FULL_LRR, "none", 0.0, QUICK)
    assert ds.attrs["n_dwells"] == 48
    assert np.all(ds["n_paths"].values == 0) and np.all(np.isneginf(ds["inr_db"].values))


def test_the_targets_are_masked_by_near_neighbours():
    """What docs/highway.md states about the model: missed dwells are caused by
    radars within a few tens of metres, strong per sample, not by far ones."""
    ds = explain_misses(LOW_FULL_LRR, "none", 1.0, QUICK)
    assert np.median(ds["length_m"].values) < 60.0
    assert np.median(ds["inr_db"].values) > 5.0


def test_highway_misses_command(tmp_path):
    import json

    import xarray as xr
    from click.testing import CliRunner

    from radarlab.cli import cli

    out = tmp_path / "misses.nc"
    res = CliRunner().invoke(
        cli, ["highway-misses", "8", "--quick", "--drops", "6", "-o", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["n_dwells"] == 48 and summary["n_missed"] == len(summary["misses"]) > 0
    assert sum(summary["by_mount"].values()) + summary["noise_misses"] == summary["n_missed"]
    with xr.open_dataset(out) as ds:
        assert ds.sizes["miss"] == summary["n_missed"] and ds["length_m"].attrs["units"] == "m"
    text = CliRunner().invoke(cli, ["highway-misses", "8", "--quick", "--drops", "6"])
    assert text.exit_code == 0 and "of 48 dwells missed" in text.output and "direct path" in text.output
    bad = CliRunner().invoke(cli, ["highway-misses", "27", "--quick"])
    assert bad.exit_code != 0 and "27" in bad.output
    bad = CliRunner().invoke(cli, ["highway-misses", "8", "--technique", "jamming", "--quick"])
    assert bad.exit_code != 0 and "jamming" in bad.output


def test_the_command_offers_every_technique():
    from radarlab.commands.highway_cmd import highway_misses
    from radarlab.sim.highway.mosarim import TECHNIQUES

    (option,) = [p for p in highway_misses.params if p.name == "technique"]
    assert tuple(option.type.choices) == TECHNIQUES
