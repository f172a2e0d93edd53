"""The result written as it goes: the streamed file is the in-memory result, ``radarlab process``
keeps its memory flat on multi-GiB captures (under a hard limit), says how far it is in a log,
and gives the same file on a loopback dask cluster."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from _chain_signals import complex_noise, point_target
from _limits import run_cli_limited
from click.testing import CliRunner

from radarlab.chain.pipeline import ChainConfig, open_processed, process, process_to_netcdf
from radarlab.cli import cli
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.io import write_netcdf
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=32, n_samples=128)
N_FRAMES = 7


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    tgt = point_target(
        WF, range_m=30.0, velocity_mps=3.0, azimuth_deg=10.0, n_channels=4, n_frames=N_FRAMES, amplitude=0.5
    )
    x = tgt + complex_noise(np.random.default_rng(3), (N_FRAMES, WF.n_chirps, 4, WF.n_samples))
    return adc_dataset(x, WF, active_interferers=[0, 0, 0, 1, 1, 2, 2], source="simulation")


def _assert_same_tree(a: xr.DataTree, b: xr.DataTree) -> None:
    for group in ("maps", "detections"):
        xr.testing.assert_identical(a[group].to_dataset(), b[group].to_dataset())
        assert a[group].attrs == b[group].attrs
    assert a.attrs == b.attrs


@pytest.mark.parametrize("detector", ["ca_cfar", "fixed"])
def test_streamed_file_is_the_in_memory_result(tmp_path, ds, detector):
    cfg = ChainConfig(block_frames=2, pfa=1e-3, detector=detector)
    kw = {"target_ranges_m": [30.0], "keep_range_profile": True}
    memory = process(ds, cfg, **kw)
    streamed = process_to_netcdf(ds, tmp_path / "out.nc", cfg, **kw).load()
    _assert_same_tree(memory, streamed)
    det = memory["detections"]
    assert det.sizes["detection"] >= N_FRAMES  # the target in every frame, at least
    np.testing.assert_array_equal(
        det["n_detections"].values, np.bincount(det["detection_frame"].values, minlength=N_FRAMES)
    )
    if detector == "fixed":  # set once, on the first frame's floor, like a deployed radar
        floor0 = float(memory["maps"]["noise_floor_db"].values[0])
        assert streamed.attrs["fixed_level_db"] == pytest.approx(floor0 + cfg.fixed_margin_db)
    assert [p.name for p in tmp_path.iterdir()] == ["out.nc"]  # no temporary left behind


def test_failed_stream_leaves_no_file(tmp_path, ds):
    bad = ds.copy(deep=True)
    bad["adc"][5, 0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="adc frame 5 contains NaN"):
        process_to_netcdf(bad, tmp_path / "out.nc", ChainConfig(block_frames=2))
    assert list(tmp_path.iterdir()) == []


def test_open_processed_names_a_file_of_another_kind(tmp_path, ds):
    plain = write_netcdf(ds, tmp_path / "adc.nc")
    with pytest.raises(InputError, match=r"adc\.nc: has no /maps and /detections groups"):
        open_processed(plain)


def test_progress_is_printed_as_lines_when_not_on_a_terminal(tmp_path, ds):
    src = write_netcdf(ds, tmp_path / "in.nc")
    res = CliRunner().invoke(cli, ["process", str(src), "-o", str(tmp_path / "o.nc"), "--block-frames", "2"])
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("process: frame blocks:")]
    assert lines[0].startswith("process: frame blocks: 0/4 (0 %)")
    assert lines[-1].startswith("process: frame blocks: 4/4 (100 %)")


# --- a capture of several GiB, made on the fly as a sparse DCA1000 file ---------------------------
PROFILE = (
    "channelCfg 15 5 0\nadcCfg 2 1\nadcbufCfg -1 0 0 1 1\n"
    "profileCfg 0 77 10 6 60 0 0 30 1 256 10000 0 0 30\n"
    "chirpCfg 0 0 0 0 0 0 0 1\nchirpCfg 1 1 0 0 0 0 0 4\nframeCfg 0 1 64 0 100 1 0\n"
)
FRAME_BYTES = 128 * 4 * 256 * 4  # 128 raw chirps x 4 RX x 256 complex int16 samples: 512 KiB
LIMIT_BYTES = 600 * 2**20


def _sparse_capture(folder: Path, gib: float) -> Path:
    """A DCA1000 capture of ``gib`` GiB (2 frames of data, then zeros that take no disk space)
    with its profile.cfg beside it (64 chirps x 8 virtual channels x 256 samples per frame)."""
    from ingest.dca1000_writer import write_dca1000

    folder.mkdir()
    (folder / "profile.cfg").write_text(PROFILE)
    rng = np.random.default_rng(1)
    head = rng.integers(-300, 300, (2, 128, 4, 256)) + 1j * rng.integers(-300, 300, (2, 128, 4, 256))
    (path,) = write_dca1000(folder / "adc_data.bin", head, n_tx=1)
    with open(path, "r+b") as fh:
        fh.truncate(int(gib * 2**30) // FRAME_BYTES * FRAME_BYTES)
    return path


def _process_limited(capture: Path, out: Path) -> tuple[int, str]:
    """``radarlab process`` on ``capture`` in a child under a 600 MiB data limit: (peak private
    resident memory in bytes, sampled every 20 ms, and stderr). Private memory is what grows
    with a chain that keeps every frame; the pages of the memory-mapped capture that the
    kernel leaves resident are shared file pages and are not counted."""
    args = ["process", str(capture), "--config", str(capture.parent / "profile.cfg"), "-o", str(out)]
    return run_cli_limited(args, LIMIT_BYTES)


def test_process_keeps_memory_flat_as_the_capture_grows_4x_to_2_gib(tmp_path):
    """0.5 GiB and 2 GiB captures both go through under a hard 600 MiB data limit (the old
    chain needed 0.9 GB + 0.23 GB per GB), and the max RSS does not grow with the capture."""
    small = _sparse_capture(tmp_path / "small", 0.5)
    large = _sparse_capture(tmp_path / "large", 2.0)
    rss_small, _ = _process_limited(small, tmp_path / "small.nc")
    rss_large, err = _process_limited(large, tmp_path / "large.nc")
    assert rss_large < 500 * 2**20
    assert rss_large - rss_small < 40 * 2**20  # 1.5 GiB more capture: no more memory
    out = open_processed(tmp_path / "large.nc")
    assert out["maps"].sizes["frame"] == 2 * 2**30 // FRAME_BYTES
    assert "process: frame blocks: 0/" in err
    floor = out["maps"]["noise_floor_db"]
    assert np.isfinite(floor.values[:2]).all() and np.isneginf(floor.values[2:]).all()  # zeros after


# --- the same on a dask.distributed cluster --------------------------------------------------


def test_scheduler_gives_the_local_result(tmp_path, ds, loopback_cluster):
    src = write_netcdf(ds, tmp_path / "in.nc")
    args = ["process", str(src), "--block-frames", "2", "--pfa", "1e-3", "--json"]
    local = CliRunner().invoke(cli, [*args, "-o", str(tmp_path / "local.nc")])
    assert local.exit_code == 0, local.output
    remote = CliRunner().invoke(
        cli, [*args, "-o", str(tmp_path / "remote.nc"), "--scheduler", loopback_cluster.scheduler_address]
    )
    assert remote.exit_code == 0, remote.output
    _assert_same_tree(
        open_processed(tmp_path / "local.nc").load(), open_processed(tmp_path / "remote.nc").load()
    )
    steps = [json.loads(r.stdout.strip().splitlines()[-1])["steps"] for r in (local, remote)]
    assert steps[0] == steps[1] and [s["active_interferers"] for s in steps[0]] == [0, 1, 2]


def test_scheduler_fixed_level_is_set_on_the_first_block(tmp_path, ds, loopback_cluster):
    import functools

    from distributed import Client

    from radarlab.io import read_netcdf

    src = write_netcdf(ds, tmp_path / "in.nc")
    cfg = ChainConfig(block_frames=2, detector="fixed")
    with Client(loopback_cluster.scheduler_address) as client:
        remote = process_to_netcdf(
            ds,
            tmp_path / "r.nc",
            cfg,
            client=client,
            opener=functools.partial(read_netcdf, src),
            max_in_flight=1,
        ).load()
    _assert_same_tree(process(ds, cfg), remote)


def test_unreachable_scheduler_is_named(tmp_path, ds):
    src = write_netcdf(ds, tmp_path / "in.nc")
    res = CliRunner().invoke(
        cli, ["process", str(src), "-o", str(tmp_path / "o.nc"), "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert res.exit_code != 0
    assert "no dask scheduler answers at tcp://127.0.0.1:9" in str(res.exception or res.output)
