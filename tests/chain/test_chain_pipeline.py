"""The chain end to end: the result tree (maps + the design's detections), lazy == eager with
bounded memory, the mitigation hook, bad input, and the ``radarlab process`` command."""

from __future__ import annotations

import json
import threading
import tracemalloc

import dask
import dask.array as dsa
import numpy as np
import pytest
import xarray as xr
from _chain_signals import complex_noise, point_target
from click.testing import CliRunner

from radarlab.chain import mitigation as mitigation_module
from radarlab.chain.pipeline import ChainConfig, open_processed, process
from radarlab.cli import cli
from radarlab.datasets import adc_dataset, validate_detections, validate_maps
from radarlab.io import write_netcdf
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=64)
N_FRAMES = 6


def scene(rng: np.random.Generator) -> np.ndarray:
    """Noise (unit power) plus a target at 35 m, receding at 4 m/s, from +20 deg, 4 RX."""
    tgt = point_target(
        WF, range_m=35.0, velocity_mps=4.0, azimuth_deg=20.0, n_channels=4, n_frames=N_FRAMES, amplitude=0.5
    )
    return tgt + complex_noise(rng, (N_FRAMES, WF.n_chirps, 4, WF.n_samples))


@pytest.fixture(scope="module")
def eager_ds():
    x = scene(np.random.default_rng(11))
    return adc_dataset(x, WF, active_interferers=[0, 0, 0, 3, 3, 3], source="simulation")


def test_process_returns_the_data_model_with_the_target(eager_ds):
    tree = process(eager_ds, ChainConfig(pfa=1e-4), target_ranges_m=[35.0])
    out = validate_maps(tree["maps"].to_dataset())
    det = validate_detections(tree["detections"].to_dataset())
    assert set(tree.children) == {"maps", "detections"}
    assert out["range_doppler"].dims == ("frame", "doppler", "range")
    assert out["range_doppler"].dtype == np.float32 and out["range_doppler"].attrs["units"] == "dB"
    assert out["noise_floor_db"].dims == ("frame",)
    assert out["reference_snr_db"].dims == ("frame", "target")
    np.testing.assert_array_equal(out["active_interferers"].values, [0, 0, 0, 3, 3, 3])
    np.testing.assert_array_equal(det["active_interferers"].values, [0, 0, 0, 3, 3, 3])
    assert tree.attrs["slope_hz_per_s"] == WF.slope_hz_per_s and tree.attrs["source"] == "simulation"
    assert det.attrs["source"] == "simulation"
    # every dB names its reference
    for var in (out["range_doppler"], out["noise_floor_db"], out["reference_snr_db"], det["snr_db"]):
        assert var.attrs["units"] == "dB" and var.attrs["reference"].startswith("dB re ")
    assert "noise floor" in det["snr_db"].attrs["reference"]
    np.testing.assert_allclose(out["noise_floor_db"].values, 0.0, atol=0.1)  # unit noise power
    strong = det.where(det.snr_db > 25, drop=True)
    assert strong.sizes["detection"] == N_FRAMES  # one grouped peak per frame
    np.testing.assert_allclose(strong.range_m, 35.0, atol=WF.range_resolution_m / 2)
    np.testing.assert_allclose(strong.velocity_mps, 4.0, atol=WF.velocity_resolution_mps / 2)
    np.testing.assert_allclose(strong.azimuth_deg, 20.0, atol=2.0)
    # a few false alarms at most: P_fa 1e-4 over 64 x 472 cells per frame
    assert det.sizes["detection"] - N_FRAMES <= 6 * 10


def test_frames_selection_and_range_profile(eager_ds):
    tree = process(eager_ds, frames=slice(2, 5), keep_range_profile=True, config=ChainConfig(detector="none"))
    out = tree["maps"].to_dataset()
    np.testing.assert_array_equal(out["frame"].values, [2, 3, 4])
    assert out["range_profile"].dims == ("frame", "chirp", "channel", "range")
    assert tree["detections"].sizes["detection"] == 0
    np.testing.assert_array_equal(tree["detections"]["n_detections"].values, [0, 0, 0])
    validate_maps(out)


def _lazy_recorded(x: np.ndarray, calls: list[int]) -> dsa.Array:
    lock = threading.Lock()

    def load(block: np.ndarray, block_info=None) -> np.ndarray:
        f0 = block_info[None]["array-location"][0][0]
        with lock:
            calls.append(f0)
        return x[f0 : f0 + 1]

    base = dsa.zeros((N_FRAMES, *x.shape[1:]), chunks=(1, *x.shape[1:]), dtype=np.complex64)
    return base.map_blocks(load, dtype=np.complex64)


def test_lazy_equals_eager_and_reads_each_frame_once(eager_ds):
    x = np.asarray(eager_ds["adc"].values)
    calls: list[int] = []
    lazy_ds = adc_dataset(
        _lazy_recorded(x, calls), WF, active_interferers=[0, 0, 0, 3, 3, 3], source="simulation"
    )
    cfg = ChainConfig(block_frames=2)
    eager = process(eager_ds, cfg, target_ranges_m=[35.0])
    with dask.config.set(scheduler="synchronous"):
        lazy = process(lazy_ds, cfg, target_ranges_m=[35.0])
    assert sorted(calls) == list(range(N_FRAMES))  # every frame read exactly once
    xr.testing.assert_identical(lazy, eager)


def _peak_bytes(n_frames: int) -> tuple[int, int]:
    x = complex_noise(np.random.default_rng(n_frames), (n_frames, WF.n_chirps, 4, WF.n_samples))
    lazy = adc_dataset(dsa.from_array(x, chunks=(1, *x.shape[1:])), WF)
    cfg = ChainConfig(block_frames=2)
    with dask.config.set(scheduler="synchronous"):
        process(lazy.isel(frame=slice(0, 2)), cfg)  # warm-up: imports, FFT plans
        tracemalloc.start()
        try:
            process(lazy, cfg)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    return peak, x.nbytes


def test_memory_grows_with_the_output_maps_not_the_input_cube():
    peak_small, cube_small = _peak_bytes(4)
    peak_large, cube_large = _peak_bytes(20)
    # 16 more frames: +11.6 MB of cube, +1.9 MB of float32 maps; the chain holds one block
    assert peak_large - peak_small < 0.3 * (cube_large - cube_small)
    assert peak_small < 2.0 * cube_small


def test_mitigation_runs_on_each_block_before_the_range_fft(eager_ds, monkeypatch):
    seen = []

    def fake(block, method):
        seen.append((method, block.sizes["frame"]))
        return block * 0  # nothing left: the maps must show it

    monkeypatch.setattr(mitigation_module, "mitigate", fake)
    out = process(eager_ds, ChainConfig(mitigation="zero", block_frames=4, detector="none"))
    assert seen == [("zero", 4), ("zero", 2)]
    assert float(out["maps"]["range_doppler"].max()) < -200


def test_chain_bad_input_names_the_problem(eager_ds):
    bad = eager_ds.copy(deep=True)
    bad["adc"][4, 3, 1, 7] = np.nan
    with pytest.raises(ValueError, match="adc frame 4 contains NaN"):
        process(bad)
    with pytest.raises(ValueError, match="pfa"):
        ChainConfig(pfa=2.0)
    with pytest.raises(ValueError, match="detector"):
        ChainConfig(detector="magic")
    with pytest.raises(ValueError, match="range_n_fft"):
        process(eager_ds, ChainConfig(range_n_fft=16))
    with pytest.raises(ValueError, match="frames"):
        process(eager_ds, frames=[99])
    with pytest.raises(ValueError, match="larger than the map"):
        process(eager_ds, ChainConfig(train=(40, 8)))
    with pytest.raises(ValueError, match="unknown chain setting"):
        ChainConfig.from_mapping({"pfa": 1e-3, "windw": "hann"})


def test_process_command_writes_netcdf_and_json_steps(tmp_path, eager_ds):
    raised = eager_ds.copy(deep=True)
    raised["adc"][3:] = raised["adc"][3:] * 2.0  # +6.02 dB from frame 3 on
    src = write_netcdf(raised, tmp_path / "in.nc")
    out_path = tmp_path / "out" / "chain.nc"
    res = CliRunner().invoke(cli, ["process", str(src), "-o", str(out_path), "--json", "--pfa", "1e-3"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    steps = summary["steps"]
    assert [s["active_interferers"] for s in steps] == [0, 3]
    assert [s["n_frames"] for s in steps] == [3, 3]
    assert steps[1]["rise_db"] == pytest.approx(20 * np.log10(2.0), abs=0.1)
    back = open_processed(out_path)
    validate_maps(back["maps"].to_dataset())
    assert validate_detections(back["detections"].to_dataset()).sizes["frame"] == N_FRAMES
    res = CliRunner().invoke(cli, ["process", str(src), "-o", str(tmp_path / "x.nc"), "--frames", "40:50"])
    assert res.exit_code != 0 and "selects no frame" in str(res.exception or res.output)


def test_detection_list_from_the_building_blocks(eager_ds):
    from radarlab.chain.cfar import ca_cfar
    from radarlab.chain.detections import detection_list
    from radarlab.chain.fft import doppler_fft, range_fft
    from radarlab.chain.integrate import noncoherent_integration
    from radarlab.chain.peaks import group_peaks
    from radarlab.datasets import validate_detections

    cube = doppler_fft(range_fft(eager_ds.isel(frame=slice(0, 2))))
    power = noncoherent_integration(cube)
    mask, _ = ca_cfar(power.values, guard=(2, 2), train=(4, 8), pfa=1e-4, axes=(-2, -1), n_looks=4)
    det = detection_list(power, group_peaks(mask, power.values), cube=cube)
    validate_detections(det)
    strong = det.where(det.snr_db > 25, drop=True)
    np.testing.assert_array_equal(strong.detection_frame, [0, 1])
    np.testing.assert_allclose(strong.range_m, 35.0, atol=WF.range_resolution_m / 2)
    np.testing.assert_allclose(strong.azimuth_deg, 20.0, atol=2.0)
    np.testing.assert_array_equal(det.active_interferers, [0, 0])


def test_whole_chain_false_alarm_rate_on_noise():
    """The chain's CA-CFAR runs at its design P_fa with rectangular windows (independent cells)
    and with its default Hann windows (the threshold accounts for the cell correlation)."""
    x = complex_noise(np.random.default_rng(21), (16, 128, 4, WF.n_samples))
    ds = adc_dataset(x, WF.replace(n_chirps=128))
    cells = 16 * 128 * WF.n_samples
    rect = ChainConfig(pfa=1e-3, group_peaks=False, range_window="none", doppler_window="none")
    assert process(ds, rect)["detections"].sizes["detection"] / cells == pytest.approx(1e-3, rel=0.2)
    hann = ChainConfig(pfa=1e-3, group_peaks=False)
    out = process(ds, hann)
    assert out["detections"].sizes["detection"] / cells == pytest.approx(1e-3, rel=0.2)
    # the map says how its cells are correlated, for CFARs run on it later (Hann: 4/9 at lag 1)
    attrs = out["maps"]["range_doppler"].attrs
    assert attrs["cell_correlation_range"][:2] == pytest.approx([1.0, 4 / 9], abs=1e-3)
    assert attrs["cell_correlation_doppler"][0] == pytest.approx(1.0)


def test_process_writes_the_range_profile_only_when_asked(tmp_path, eager_ds):
    src = write_netcdf(eager_ds, tmp_path / "in.nc")
    plain, full = tmp_path / "plain.nc", tmp_path / "full.nc"
    assert CliRunner().invoke(cli, ["process", str(src), "-o", str(plain)]).exit_code == 0
    res = CliRunner().invoke(cli, ["process", str(src), "-o", str(full), "--range-profile"])
    assert res.exit_code == 0, res.output
    assert "range_profile" not in open_processed(plain)["maps"]
    profile = open_processed(full)["maps"]["range_profile"]
    assert profile.dims == ("frame", "chirp", "channel", "range") and profile.dtype == np.complex64
    assert profile.sizes["frame"] == eager_ds.sizes["frame"]
