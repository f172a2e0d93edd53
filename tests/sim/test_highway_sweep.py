"""The dask sweep: seeds independent of the worker count, resumable cache, dataset, command."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from radarlab.cli import cli
from radarlab.errors import InputError
from radarlab.sim.highway.study import CONFIGS, DwellSize, StudySettings, simulate_batch
from radarlab.sim.highway.sweep import SweepSpec, assemble_dataset, cache_dir_for, run_sweep, task_keys

TINY = StudySettings(root_seed=11, dwells=3, replicates=2, batch_dwells=2, size=DwellSize(16))
SPEC = SweepSpec(
    configs=(6, 17), techniques=("none", "time_dithering"), penetrations=(0.0, 1.0), settings=TINY
)


def test_config_table_matches_the_paper_order():
    assert len(CONFIGS) == 27
    assert [(c.scenario, c.topology, c.host_radar) for c in CONFIGS[:4]] == [
        ("low", "front", "SBZA"),
        ("low", "front", "SRR"),
        ("low", "front", "LRR"),
        ("low", "partial", "SBZA"),
    ]
    assert (CONFIGS[26].scenario, CONFIGS[26].topology, CONFIGS[26].host_radar) == ("high", "full", "LRR")
    assert (CONFIGS[13].scenario, CONFIGS[13].topology, CONFIGS[13].host_radar) == (
        "medium",
        "partial",
        "SRR",
    )


def test_a_task_is_a_pure_function_of_its_key():
    a = simulate_batch(17, "none", 1.0, 1, TINY)
    b = simulate_batch(17, "none", 1.0, 1, TINY)
    assert a == b
    assert a["n_dwells"] == 1 and a["replicate"] == 0  # 3 dwells in batches of 2: batch 1 holds one
    c = simulate_batch(17, "none", 1.0, 1, replace(TINY, root_seed=12))
    assert c["rises"] != a["rises"]


def test_same_seed_same_pd_on_one_and_two_workers(tmp_path):
    one = run_sweep(SPEC, tmp_path / "one", workers=1, processes=False, local_directory=tmp_path / "d1")
    two = run_sweep(SPEC, tmp_path / "two", workers=2, processes=True, local_directory=tmp_path / "d2")
    ds1, ds2 = assemble_dataset(SPEC, one), assemble_dataset(SPEC, two)
    xr.testing.assert_identical(ds1, ds2)
    assert ds1["n_dwells"].sum() == 2 * 2 * 2 * 2 * 3


def test_interrupted_run_resumes_from_the_cache(tmp_path):
    cache = tmp_path / "run.cache"
    first = run_sweep(SPEC, cache, workers=1, processes=False, local_directory=tmp_path / "d")
    files = sorted(cache.glob("*.json"))
    assert len(files) == len(task_keys(SPEC)) == 2 * 2 * 2 * 4
    # "interrupt": lose two finished tasks, corrupt a third; the rerun recomputes only those
    files[0].unlink()
    files[1].unlink()
    files[2].write_text("{not json")
    kept = {p.name: p.stat().st_mtime_ns for p in files[3:]}
    seen = []

    def progress(stream, total, done):
        seen.append((total, done))
        return stream

    again = run_sweep(
        SPEC, cache, workers=1, processes=False, progress=progress, local_directory=tmp_path / "d"
    )
    assert seen == [(32, 29)]
    assert {p.name: p.stat().st_mtime_ns for p in files[3:]} == kept
    assert again == first
    # other settings do not reuse these results
    other = replace(SPEC, settings=replace(TINY, pfa=1e-3))
    assert other.fingerprint() != SPEC.fingerprint()


def test_dataset_layout():
    results = {
        k: simulate_batch(k.config, k.technique, k.penetration, k.batch, TINY) for k in task_keys(SPEC)
    }
    for r in results.values():
        r["rise_sum"] = float(np.sum(r.pop("rises")))
        r.pop("hits")
    ds = assemble_dataset(SPEC, results)
    assert ds["pd"].dims == ("config", "technique", "penetration")
    assert ds["pd_replicate"].dims == ("config", "technique", "penetration", "replicate")
    assert ds["technique"].values.tolist() == ["none", "time_dithering"]
    assert ds["penetration"].values.tolist() == [0.0, 1.0]
    assert ds["scenario"].values.tolist() == ["low", "medium"]
    assert ds["topology"].values.tolist() == ["full", "full"]
    assert ds["host_radar"].values.tolist() == ["SBZA", "LRR"]
    assert ds["los_count"].dims == ("config", "replicate")
    assert np.all((ds["pd"] >= 0) & (ds["pd"] <= 1))
    # no interferer at penetration 0
    assert float(ds["interferer_paths"].sel(penetration=0.0).max()) == 0.0
    assert all("units" in ds[v].attrs for v in ds.variables)
    assert cache_dir_for("out/study.nc").name == "study.cache"


def test_bad_spec_is_named():
    with pytest.raises(ValueError, match="configs"):
        SweepSpec(configs=(27,))
    with pytest.raises(ValueError, match="technique"):
        SweepSpec(techniques=("notch",))
    with pytest.raises(ValueError, match="penetration"):
        SweepSpec(penetrations=(1.5,))


def test_highway_command(tmp_path):
    out = tmp_path / "hw.nc"
    args = [
        "highway",
        "--quick",
        "--configs",
        "2",
        "--techniques",
        "none,time_frequency_coding",
        "--penetration",
        "0,1",
        "--dwells",
        "2",
        "--workers",
        "1",
        "--seed",
        "3",
        "-o",
        str(out),
        "--json",
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["tasks"] == 1 * 2 * 2 * 6  # --quick: 6 drops of one task each
    assert out.exists() and out.with_suffix(".png").exists()
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["pd"].shape == (1, 2, 2)
        assert ds.attrs["root_seed"] == 3
    bad = CliRunner().invoke(cli, ["highway", "--configs", "30", "-o", str(out)])
    assert isinstance(bad.exception, InputError) and "0..26" in str(bad.exception)
    bad = CliRunner().invoke(cli, ["highway", "--penetration", "0,2000", "-o", str(out)])
    assert isinstance(bad.exception, InputError) and "fractions" in str(bad.exception)
