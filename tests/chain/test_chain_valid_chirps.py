"""Partial frames (lost chirps, the ADC's ``valid`` mask) are not processed into garbage:
invalid chirps are zeroed with the Doppler gain corrected, detections of frames with too few
valid chirps are withheld and counted, complete frames give the numbers they always gave."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from _chain_signals import complex_noise, point_target
from click.testing import CliRunner

from radarlab.chain.pipeline import ChainConfig, doppler_gain_correction, plan_chain, process
from radarlab.cli import cli
from radarlab.datasets import adc_dataset
from radarlab.waveform import RADAR_A

ROOT = Path(__file__).resolve().parents[2]
WF = RADAR_A.replace(n_chirps=64)


def _pcap(realdata: Path) -> tuple[Path, Path]:
    root = realdata / "mmwave-capture-std" / "tests"
    return (
        root / "pcaps" / "test_one_frame.pcap",
        root / "configs" / "xwr18xx_profile_2023_01_01T00_00_00_000.cfg",
    )


@pytest.mark.realdata
def test_valid_pcap_partial_frame_withholds_its_detections(realdata):
    from ingest.recording import open_recording

    pcap, cfg = _pcap(realdata)
    ds = open_recording(pcap, config=cfg, partial=True)
    assert int(ds["valid"].values.sum()) == 2  # 2 of 16 chirps received
    tree = process(ds, ChainConfig(pfa=1e-3))
    assert tree["detections"].sizes["detection"] == 0
    assert tree["detections"]["n_detections"].values.tolist() == [0]
    assert tree.attrs["withheld_frames"] == 1 and tree.attrs["invalid_chirps"] == 14
    assert "fewer than min_valid_chirp_fraction" in tree.attrs["withheld_reason"]
    maps = tree["maps"]
    assert maps["valid_chirps"].values.tolist() == [2]
    assert maps["detections_withheld"].values.tolist() == [True]
    # opting out (fraction 0) processes it anyway: the old smeared detections come back
    assert (
        process(ds, ChainConfig(pfa=1e-3, min_valid_chirp_fraction=0.0))["detections"].sizes["detection"] > 0
    )


@pytest.mark.realdata
def test_valid_pcap_process_command_warns_and_reports_in_json(realdata, tmp_path):
    pcap, cfg = _pcap(realdata)
    out = tmp_path / "p.nc"
    res = CliRunner().invoke(
        cli, ["process", str(pcap), "--config", str(cfg), "--partial", "-o", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    stdout = res.stdout
    summary = json.loads(stdout)
    assert summary["n_detections"] == 0
    assert summary["withheld_frames"] == 1 and summary["invalid_chirps"] == 14
    assert "min_valid_chirp_fraction" in summary["withheld_reason"]
    assert summary["warnings"] and "withheld" in summary["warnings"][0]
    warn = [line for line in res.stderr.splitlines() if line.startswith("Warning:")]
    assert len(warn) == 1 and "withheld in 1 of 1 frames" in warn[0]
    from radarlab.chain.result import open_processed

    back = open_processed(out)
    assert back["maps"]["detections_withheld"].values.tolist() == [True]
    assert back.attrs["withheld_frames"] == 1


def _tone_frames(valid_second: np.ndarray) -> tuple[object, object]:
    """Two frames of the same noise + a 35 m target on Doppler bin 10 (no scalloping to tell
    the apertures apart); the second with ``valid_second``."""
    rng = np.random.default_rng(5)
    probe = adc_dataset(np.zeros((1, WF.n_chirps, 1, WF.n_samples), np.complex64), WF)
    plan = plan_chain(probe)
    v = float(plan.velocity_mps[np.flatnonzero(plan.doppler_bins == 10)[0]])
    x = point_target(WF, range_m=35.0, velocity_mps=v, n_channels=4, n_frames=1, amplitude=0.5)
    x = x + complex_noise(rng, (1, WF.n_chirps, 4, WF.n_samples))
    x = np.concatenate([x, x]).astype(np.complex64)
    x[1][~valid_second] = 0
    valid = np.stack([np.ones(WF.n_chirps, bool), valid_second])
    return adc_dataset(x, WF, valid=valid, source="simulation"), x


@pytest.mark.parametrize("lost", ["alternate", "second_half"])
def test_valid_half_chirps_zeroed_keep_floor_and_expected_tone_snr(lost):
    valid = np.ones(WF.n_chirps, bool)
    if lost == "alternate":
        valid[1::2] = False
    else:
        valid[WF.n_chirps // 2 :] = False
    ds, _ = _tone_frames(valid)
    cfg = ChainConfig(detector="none")
    tree = process(ds, cfg, target_ranges_m=[35.0])  # 35 m kept out of the floor
    floor = tree["maps"]["noise_floor_db"].values
    assert abs(floor[1] - floor[0]) < 0.3  # gain corrected: same calibrated floor
    uncorrected = process(ds.drop_vars("valid"), cfg)["maps"]["noise_floor_db"].values
    assert floor[1] - uncorrected[1] > 1.5  # the correction did something (3 dB on pure noise)
    # a target's coherent gain drops with the lost chirps (that is physics, not calibration):
    # its SNR is the complete frame's less the window's coherent-over-noise gain ratio
    w = np.asarray(plan_chain(ds).window_doppler, dtype=float)
    loss_db = 10 * np.log10((w.sum() ** 2 / (w**2).sum()) / (w[valid].sum() ** 2 / (w[valid] ** 2).sum()))
    rd = tree["maps"]["range_doppler"]
    near = np.abs(rd["range_m"].values - 35.0) < 1.0
    snr = rd.values[:, :, near].max(axis=(1, 2)) - floor  # the moving tone's peak over the floor
    assert abs((snr[0] - snr[1]) - loss_db) < 0.5
    assert tree.attrs["withheld_frames"] == 0  # half the chirps: at the default fraction, kept
    assert "sum(w_doppler^2)" in tree.attrs["doppler_gain_correction"]


def test_valid_gain_correction_is_one_on_complete_frames():
    w = np.hanning(16) + 0.1
    valid = np.ones((3, 16), bool)
    valid[1, :8] = False
    valid[2] = False
    g = doppler_gain_correction(valid, w)
    assert g[0] == 1.0 and g[2] == 1.0
    assert g[1] == pytest.approx((w**2).sum() / (w[8:] ** 2).sum())


def test_valid_below_fraction_withholds_synthetic_frame():
    valid = np.zeros(WF.n_chirps, bool)
    valid[:10] = True
    ds, _ = _tone_frames(valid)
    tree = process(ds, ChainConfig(pfa=1e-4))
    n = tree["detections"]["n_detections"].values
    assert n[0] > 0 and n[1] == 0
    assert tree["maps"]["detections_withheld"].values.tolist() == [False, True]
    assert tree["maps"]["valid_chirps"].values.tolist() == [WF.n_chirps, 10]
    floor = tree["maps"]["noise_floor_db"].values  # a withheld frame's floor is no estimate
    assert np.isfinite(floor[0]) and np.isnan(floor[1])


@pytest.mark.parametrize("session", ["field-radar-a", "anechoic-radar-a"])
def test_valid_bundled_complete_frames_unchanged_bit_for_bit(session):
    from ingest.recording import open_recording

    ds = open_recording(ROOT / "fixtures" / session / "session.toml")
    new = process(ds)
    old = process(ds.drop_vars("valid")) if "valid" in ds.variables else new  # the chain before
    complete = ds["valid"].values.all(axis=1) if "valid" in ds.variables else np.ones(ds.sizes["frame"], bool)
    a, b = new["maps"].to_dataset(), old["maps"].to_dataset()
    np.testing.assert_array_equal(a["range_doppler"].values[complete], b["range_doppler"].values[complete])
    np.testing.assert_array_equal(a["noise_floor_db"].values[complete], b["noise_floor_db"].values[complete])
    da, db = new["detections"].to_dataset(), old["detections"].to_dataset()
    frames = ds["frame"].values[complete]
    ka, kb = np.isin(da["detection_frame"].values, frames), np.isin(db["detection_frame"].values, frames)
    for col in ("detection_frame", "range_m", "velocity_mps", "snr_db", "power_db", "noise_db"):
        np.testing.assert_array_equal(da[col].values[ka], db[col].values[kb])
    if session == "field-radar-a":  # its 2 partial frames (lost packets): floors corrected, intended
        assert new.attrs["partial_frames"] == 2 and new.attrs["withheld_frames"] == 0
        assert (a["noise_floor_db"].values[~complete] > b["noise_floor_db"].values[~complete]).all()


def test_valid_map_scales_ignore_zero_filled_chirps():
    from radarlab.viz.maps import frame_maps, map_scales

    valid = np.ones(WF.n_chirps, bool)
    valid[WF.n_chirps // 2 :] = False
    ds, _ = _tone_frames(valid)
    full, part = frame_maps(ds)
    assert part.valid_chirps is not None and not part.valid_chirps.all()
    a, b = map_scales(full), map_scales(part)
    for stage in ("range_chirp_db", "range_doppler_db"):
        assert abs(getattr(a, stage)[0] - getattr(b, stage)[0]) < 3.0, stage
    assert b.time_chirp[1] == pytest.approx(a.time_chirp[1], rel=0.1)
    # without the mask the zero-filled chirps drag the range-chirp limits towards the -300 dB clamp
    blind = map_scales(dataclasses.replace(part, valid_chirps=None))
    assert blind.range_chirp_db[0] < a.range_chirp_db[0] - 100


@pytest.mark.realdata
def test_valid_pcap_colour_limits_show_the_reflector(realdata):
    from ingest.recording import open_recording
    from radarlab.viz.maps import frame_maps, map_scales

    pcap, cfg = _pcap(realdata)
    fm = frame_maps(open_recording(pcap, config=cfg, partial=True))[0]
    s = map_scales(fm)
    assert s.range_chirp_db[0] > -200 and s.range_doppler_db[0] > -200
    rc = fm.range_chirp_db.values[fm.valid_chirps]
    near = np.abs(fm.range_chirp_db["range_m"].values - 2.57) < 0.2
    assert rc[:, near].max() > s.range_chirp_db[0] + 20  # the 2.57 m reflector stands out
