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
from radarlab.sim.highway.dwell import simulate_batch, simulate_dwells
from radarlab.sim.highway.study import CONFIGS, DwellSize, StudySettings
from radarlab.sim.highway.sweep import SweepSpec, assemble_dataset, cache_dir_for, run_sweep, task_keys

TINY = StudySettings(root_seed=11, dwells=3, drops=2, batch_dwells=2, size=DwellSize(16))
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
    assert a["n_dwells"] == 1 and a["drop"] == 0  # 3 dwells in batches of 2: batch 1 holds one
    c = simulate_batch(17, "none", 1.0, 1, replace(TINY, root_seed=12))
    assert c["rises"] != a["rises"]


def test_same_seed_same_pd_on_one_and_two_workers(tmp_path):
    one = run_sweep(SPEC, tmp_path / "one", workers=1, processes=False, local_directory=tmp_path / "d1")
    two = run_sweep(SPEC, tmp_path / "two", workers=2, processes=True, local_directory=tmp_path / "d2")
    ds1, ds2 = assemble_dataset(SPEC, one), assemble_dataset(SPEC, two)
    xr.testing.assert_identical(ds1, ds2)
    assert ds1["n_dwells"].sum() == 2 * 2 * 2 * 2 * 3


def test_one_rate_alone_gives_what_it_gives_among_others():
    """Penetrations share a task (nested fitting draws, common noise): a rate run alone has the
    same detections as in the multi-rate task, and a lower rate never has more paths."""
    rates = (0.0, 0.3, 0.7, 1.0)
    for config, technique in ((17, "none"), (24, "predefined_polarization"), (8, "time_dithering")):
        together = simulate_dwells(config, technique, rates, 0, TINY)
        for p, rec in zip(rates, together):
            alone = simulate_batch(config, technique, p, 0, TINY)
            assert alone["hits"] == rec["hits"]
            np.testing.assert_allclose(alone["rises"], rec["rises"], rtol=1e-5)
            assert alone["mean_interferers"] == rec["mean_interferers"]
        paths = [r["mean_interferers"] for r in together]
        assert paths == sorted(paths) and paths[0] == 0.0


def test_interrupted_run_resumes_from_the_cache(tmp_path):
    cache = tmp_path / "run.cache"
    first = run_sweep(SPEC, cache, workers=1, processes=False, local_directory=tmp_path / "d")
    files = sorted(cache.glob("*.json"))
    assert len(files) == len(task_keys(SPEC)) == 2 * 2 * 4  # configs x techniques x batches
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
    assert seen == [(16, 13)]
    assert {p.name: p.stat().st_mtime_ns for p in files[3:]} == kept
    assert again == first
    # other settings do not reuse these results
    other = replace(SPEC, settings=replace(TINY, pfa=1e-3))
    assert other.fingerprint() != SPEC.fingerprint()


def test_dataset_layout():
    results = {
        k: simulate_dwells(k.config, k.technique, SPEC.penetrations, k.batch, TINY) for k in task_keys(SPEC)
    }
    for records in results.values():
        for r in records:
            r["rise_sum"] = float(np.sum(r.pop("rises")))
            r.pop("hits")
    ds = assemble_dataset(SPEC, results)
    assert ds["pd"].dims == ds["pd_se"].dims == ("config", "technique", "penetration")
    assert ds["pd_drop"].dims == ("config", "technique", "penetration", "drop")
    # pd is the mean over drops and pd_se its standard error over the two drops
    np.testing.assert_allclose(ds["pd"], ds["pd_drop"].mean("drop"))
    np.testing.assert_allclose(ds["pd_se"], ds["pd_drop"].std("drop", ddof=1) / np.sqrt(2))
    assert ds["technique"].values.tolist() == ["none", "time_dithering"]
    assert ds["penetration"].values.tolist() == [0.0, 1.0]
    assert ds["scenario"].values.tolist() == ["low", "medium"]
    assert ds["topology"].values.tolist() == ["full", "full"]
    assert ds["host_radar"].values.tolist() == ["SBZA", "LRR"]
    assert ds["los_count"].dims == ds["target_margin_db"].dims == ("config", "drop")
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
        "--drops",
        "4",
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
    assert summary["tasks"] == 1 * 2 * 4  # --quick --drops 4: four drops of one task each
    assert out.exists() and out.with_suffix(".png").exists()
    assert (tmp_path / "hw_summary.png").exists()
    assert set(summary["pd_by_technique"]["none"]) == {"mean", "se", "n_drops"}
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["pd"].shape == (1, 2, 2) and ds.sizes["drop"] == 4
        assert ds.attrs["root_seed"] == 3
    bad = CliRunner().invoke(cli, ["highway", "--configs", "30", "-o", str(out)])
    assert isinstance(bad.exception, InputError) and "0..26" in str(bad.exception)
    bad = CliRunner().invoke(cli, ["highway", "--penetration", "0,2000", "-o", str(out)])
    assert isinstance(bad.exception, InputError) and "fractions" in str(bad.exception)


def test_the_power_map_is_the_chains_range_doppler_map():
    """The dwell's one-channel map equals :func:`radarlab.chain.pipeline.range_doppler_block`'s
    (which fft-shifts along Doppler: zero Doppler at row n // 2 there, row 0 here)."""
    import scipy.fft

    from radarlab.chain.fft import scaled_window
    from radarlab.chain.pipeline import range_doppler_block
    from radarlab.sim.highway.dwell import power_map

    rng = np.random.default_rng(4)
    for n_chirps, n_samples in ((32, 200), (25, 128)):
        cube = rng.standard_normal((n_chirps, 1, n_samples)) + 1j * rng.standard_normal(
            (n_chirps, 1, n_samples)
        )
        cube = cube.astype(np.complex64)
        w_r, w_d = scaled_window("hann", n_samples), scaled_window("hann", n_chirps)
        n_r, n_d = scipy.fft.next_fast_len(n_samples), scipy.fft.next_fast_len(n_chirps)
        _, ref = range_doppler_block(
            cube[None], w_r, w_d, range_n_fft=n_r, doppler_n_fft=n_d, n_range=n_r, workers=1
        )
        mine = power_map(cube, (w_d[:, None] * w_r[None, :]).astype(np.float32), n_d, n_r)
        np.testing.assert_allclose(scipy.fft.fftshift(mine, axes=0), ref[0], rtol=2e-5, atol=1e-6 * ref.max())
