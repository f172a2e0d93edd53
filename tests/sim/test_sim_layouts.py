"""Presets, session twins, bad input, reproducibility, the output schema and the command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from ingest.manifest import load_session, open_experiment, write_session
from radarlab.datasets import validate_adc, validate_detections
from radarlab.errors import InputError
from radarlab.io import read_netcdf, write_netcdf
from radarlab.physics import dbm_to_w, friis_received_power_w
from radarlab.session import ActivationStep, Interferer, Receiver, Session, Target
from radarlab.sim.host import Host
from radarlab.sim.ifsim import Scene, simulate_adc, simulate_detections
from radarlab.sim.presets import USRR_EIRP_DBM, preset_session
from radarlab.sim.scenes import (
    build_scene,
    host_of,
    placed_range_power,
    received_power_w,
    scene_activation,
    simulation_frames,
    validate_for_simulation,
    with_activation,
    with_chirps,
)
from radarlab.sim.targets import PointTarget
from radarlab.waveform import RADAR_A


def test_anechoic_preset_matches_the_paper():
    lay = preset_session("anechoic")
    assert len(lay.interferers) == 30
    arrays = {p.array for p in lay.interferers}
    assert len(arrays) == 6 and all(sum(p.array == a for p in lay.interferers) == 5 for a in arrays)
    assert {p.range_m for p in lay.interferers} == {7.0}
    assert {p.erp_dbm for p in lay.interferers} == {USRR_EIRP_DBM}
    assert [t.rcs_dbsm for t in lay.targets] == [10.0]
    assert [len(s.active) for s in lay.activation] == [0, 5, 15, 30]
    assert host_of(lay).waveform == RADAR_A and host_of(lay).noise_figure_db == 14.0


def test_field_a_emulates_35_dbm_lrrs():
    lay = preset_session("field-a")
    assert sorted({p.range_m for p in lay.interferers}) == [5.0, 10.0, 15.0]
    assert len(lay.interferers) == 15 and len(lay.targets) == 3
    assert all(t.rcs_dbsm == 10.0 for t in lay.targets)
    host = host_of(lay)
    lam = host.waveform.wavelength_m
    for p in lay.interferers:
        r_sim, p_sim = p.emulates.range_m, p.emulates.erp_dbm
        assert r_sim == pytest.approx(11 * p.range_m) and p_sim == 35.0
        assert p.erp_dbm == pytest.approx(35.0 + 20 * math.log10(5 / 55), abs=1e-9)  # 14.17 dBm
        # same power at the host as the 35 dBm radar at 55/110/165 m
        far = friis_received_power_w(dbm_to_w(35.0), 10**1.4, lam, r_sim)
        assert received_power_w(host, p) == pytest.approx(far, rel=1e-9)
    assert [len(s.active) for s in lay.activation] == list(range(16))


def test_field_b_preset():
    lay = preset_session("field-b")
    assert len(lay.interferers) == 30
    ranges = [t.range_m for t in lay.targets]
    assert 60.0 in ranges and 180.0 in ranges and max(ranges) == 200.0
    assert lay.waveform.max_range_m > 200.0
    host_wf = lay.waveform
    last = [p.waveform for p in lay.interferers[20:]]
    assert all(abs(w.slope_hz_per_s / host_wf.slope_hz_per_s - 1) < 0.05 for w in last)
    assert all(isinstance(p.waveform, str) for p in lay.interferers[:20])


def _itf(iid: int, range_m: float, erp_dbm: float, waveform: str) -> Interferer:
    return Interferer(iid, range_m, 0.0, erp_dbm, waveform)


def _small_layout(**changes) -> Session:
    base = dict(
        name="t",
        environment="field",
        radar="A",
        waveform=RADAR_A.replace(n_chirps=8),
        receiver=Receiver(),
        targets=(Target("t", 10.0, 10.0),),
        interferers=(_itf(1, 7.0, 16.5, "USRR"), _itf(2, 9.0, 16.5, "SRR")),
        activation=(ActivationStep((), start_frame=0), ActivationStep((1, 2), start_frame=2)),
        simulation={"n_frames": 4},
    )
    base.update(changes)
    return Session(**base)


@pytest.mark.parametrize(
    "changes, field",
    [
        (dict(interferers=(_itf(1, 0.1, 16.5, "USRR"),)), "interferers[0].range_m"),
        (dict(interferers=(_itf(1, -3.0, 16.5, "USRR"),)), "interferers[0].range_m"),
        (dict(activation=(ActivationStep((1, 9), start_frame=0),)), "activation[0].active"),
        (dict(interferers=(_itf(1, 5.0, 16.5, "XRR"),)), "interferers[0].waveform"),
    ],
)
def test_bad_layouts_name_the_field(changes, field):
    with pytest.raises(InputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        validate_for_simulation(_small_layout(**changes))


def _session(tmp_path: Path, **over) -> Path:
    data = {
        "name": "twin",
        "environment": "field",
        "radar": "A",
        "waveform": dict(RADAR_A.to_attrs() | {"n_chirps": 16, "complex_if": True}),
        "receiver": {"tx_power_dbm": 10.0, "tx_gain_dbi": 14.0, "rx_gain_dbi": 14.0, "noise_figure_db": 12.0},
        "simulation": {"n_frames": 5},
        "targets": [{"name": "cr20", "rcs_dbsm": 10.0, "range_m": 20.0, "azimuth_deg": 0.0}],
        "interferers": [
            {
                "id": 1,
                "array": 1,
                "range_m": 5.0,
                "azimuth_deg": -10.0,
                "erp_dbm": 14.17,
                "waveform": "LRR",
                "emulates": {"range_m": 55.0, "erp_dbm": 35.0},
            },
            {
                "id": 2,
                "array": 1,
                "range_m": 10.0,
                "azimuth_deg": 5.0,
                "erp_dbm": 14.17,
                "waveform": {
                    "carrier_hz": 77.0e9,
                    "slope_hz_per_s": 10e12,
                    "sample_rate_hz": 25e6,
                    "n_samples": 300,
                    "chirp_duration_s": 15e-6,
                    "pri_s": 19e-6,
                    "n_chirps": 256,
                    "frame_rate_hz": 25.0,
                },
            },
        ],
        "activation": [{"start_frame": 0, "active": []}, {"start_frame": 2, "active": [1, 2]}],
    }
    data["waveform"].pop("waveform_name", None)
    for key, value in over.items():
        data[key] = value
    if "interferers" in over and "activation" not in over:
        data["activation"] = [{"start_frame": 0, "active": [i["id"] for i in over["interferers"]]}]
    path = tmp_path / "session.toml"
    write_session(data, path)
    return path


def test_session_twin(tmp_path):
    lay = open_experiment(_session(tmp_path))
    host = host_of(lay)
    assert simulation_frames(lay) == 5 and host.waveform.n_chirps == 16 and host.noise_figure_db == 12.0
    assert scene_activation(lay) == ((0, frozenset()), (2, frozenset({1, 2})))
    emu, field = lay.interferers
    assert placed_range_power(emu, "emulated") == (55.0, 35.0)  # simulated where it emulates
    scene = build_scene(lay, np.random.default_rng(1))
    assert scene.interferers[1].waveform.slope_hz_per_s == 10e12
    ds = simulate_adc(host, scene, n_frames=simulation_frames(lay), rng=np.random.default_rng(2))
    assert ds["active_interferers"].values.tolist() == [0, 0, 2, 2, 2]
    assert ds.attrs["source"] == "simulation"
    # the field placement gives the same received power
    assert placed_range_power(emu, "field") == (5.0, 14.17)
    assert received_power_w(host, emu, placement="field") == pytest.approx(
        received_power_w(host, emu, placement="emulated"), rel=1e-3
    )


@pytest.mark.parametrize(
    "over, field",
    [
        (
            {"interferers": [{"id": 1, "range_m": -2.0, "azimuth_deg": 0.0, "erp_dbm": 14.0}]},
            "interferers[0].range_m",
        ),
        (
            {"interferers": [{"id": 1, "range_m": 0.0, "azimuth_deg": 0.0, "erp_dbm": 14.0}]},
            "interferers[0].range_m",
        ),
        (
            {"interferers": [{"id": 1, "range_m": 0.05, "azimuth_deg": 0.0, "erp_dbm": 14.0}]},
            "interferers[0].range_m",
        ),
        (
            {
                "waveform": dict(
                    RADAR_A.to_attrs() | {"chirp_duration_s": 30e-6, "pri_s": 27.4e-6, "complex_if": True}
                )
            },
            "waveform",
        ),
        (
            {
                "interferers": [
                    {
                        "id": 1,
                        "range_m": 5.0,
                        "azimuth_deg": 0.0,
                        "erp_dbm": 14.0,
                        "waveform": {
                            "carrier_hz": 77e9,
                            "slope_hz_per_s": 10e12,
                            "sample_rate_hz": 25e6,
                            "n_samples": 300,
                            "chirp_duration_s": 25e-6,
                            "pri_s": 19e-6,
                            "n_chirps": 256,
                            "frame_rate_hz": 25.0,
                        },
                    }
                ]
            },
            "interferers[0].waveform",
        ),
        ({"activation": [{"start_frame": 0, "active": [1, 42]}]}, "activation[0].active"),
    ],
)
def test_bad_sessions_name_the_field(tmp_path, over, field):
    path = _session(tmp_path, **over)
    with pytest.raises(InputError) as err:
        validate_for_simulation(open_experiment(path))
    assert field in str(err.value) and len(str(err.value).splitlines()) == 1


def test_seeded_reproducibility():
    lay = with_activation(with_chirps(preset_session("anechoic"), 8), ((0, frozenset(range(1, 31))),))

    def run(seed):
        scene = build_scene(lay, np.random.default_rng(seed))
        return simulate_adc(host_of(lay), scene, n_frames=2, rng=np.random.default_rng(seed + 1))[
            "adc"
        ].values

    a, b, c = run(4), run(4), run(5)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_output_schema_matches_ingest(tmp_path, realdata):
    from ingest.recording import open_recording

    rec = open_recording(
        realdata / "mmwave-capture-std/tests/pcaps/test_one_frame.pcap",
        config=realdata / "mmwave-capture-std/tests/configs/xwr18xx_profile_2023_01_01T00_00_00_000.cfg",
        partial=True,
    )
    wf = RADAR_A.replace(n_chirps=16, n_tx=2)
    host = Host(wf)
    sim = simulate_adc(
        host, Scene(targets=(PointTarget(5.0, 10.0, 20.0),)), n_frames=2, rng=np.random.default_rng(0)
    )
    validate_adc(sim)
    assert sim["adc"].dims == rec["adc"].dims and sim["adc"].dtype == rec["adc"].dtype
    # the schema's coordinates (a format may add its own, e.g. packet times of a capture)
    core = {
        "frame",
        "frame_time_s",
        "chirp",
        "chirp_time_s",
        "sample",
        "fast_time_s",
        "channel",
        "tx",
        "rx",
        "active_interferers",
        "valid",
    }
    assert core <= set(rec.coords) and set(sim.coords) == core
    for name in core:
        assert sim[name].dims == rec[name].dims and sim[name].attrs.get("units") == rec[name].attrs.get(
            "units"
        )
    for key in ("radar", "source", "format", "source_files", "iq_order", *RADAR_A.to_attrs()):
        assert key in sim.attrs
    assert sim.sizes["chirp"] == 8 and sim.sizes["channel"] == 8  # TDM: loops x virtual channels
    assert sim["chirp_time_s"].values[1] == pytest.approx(2 * wf.pri_s)
    path = write_netcdf(sim, tmp_path / "sim.nc")
    back = read_netcdf(path)
    assert np.array_equal(back["adc"].values, sim["adc"].values)


def test_tdm_target_phase_across_virtual_channels():
    wf = RADAR_A.replace(n_chirps=8, n_tx=2)
    host = Host(wf)
    ds = simulate_adc(
        host,
        Scene(targets=(PointTarget(10.0, 10.0, 30.0),)),
        n_frames=1,
        rng=np.random.default_rng(0),
        noise=False,
    )
    x = ds["adc"].values[0, 0]  # (channel, sample)
    phase = np.angle(x[:, 0] / x[0, 0])
    expected = -np.pi * np.arange(8) * math.sin(math.radians(30.0))  # half-wavelength virtual ULA
    assert np.allclose(np.angle(np.exp(1j * (phase - expected))), 0.0, atol=0.02)


def test_detection_level_twin_finds_the_reflector():
    host = Host(RADAR_A.replace(n_chirps=32), radar="B")
    target = PointTarget(30.0, 10.0, 0.0, 0.0, "cr30")
    det = simulate_detections(host, Scene(targets=(target,)), n_frames=2, rng=np.random.default_rng(3))
    validate_detections(det)
    assert det.attrs["source"] == "simulation" and det.attrs["detector"] == "ca_cfar"
    assert np.all(det["n_detections"].values >= 1)
    assert np.min(np.abs(det["range_m"].values - 30.0)) < 0.5


def test_simulate_command(tmp_path):
    from radarlab.cli import cli

    out = tmp_path / "a.nc"
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            "field-a",
            "-o",
            str(out),
            "--frames",
            "8",
            "--chirps",
            "8",
            "--seed",
            "3",
            "--realisations",
            "2",
            "--frames-per-step",
            "1",
            "--compress",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout.strip().splitlines()[-1])
    # the rise estimate covers every step of the plan, with its Monte Carlo error
    assert [s["n_active"] for s in report["steps"]] == list(range(16))
    assert report["steps"][0]["rise_db"] == 0.0 and report["realisations"] == 2
    assert all(np.isfinite(s["se_db"]) for s in report["steps"])
    ds = read_netcdf(out)
    validate_adc(ds)
    assert ds.sizes["frame"] == 8 and ds.attrs["seed"] == 3 and ds.attrs["layout"] == "field-a"
    bad = CliRunner().invoke(cli, ["simulate", "nowhere", "-o", str(tmp_path / "x.nc")])
    assert bad.exit_code != 0 and "neither a preset layout nor a session" in str(bad.exception or bad.output)


def test_receiver_extras_filter_adc_and_patterns(tmp_path):
    receiver = {
        "tx_power_dbm": 10.0,
        "tx_gain_dbi": 14.0,
        "rx_gain_dbi": 14.0,
        "noise_figure_db": 12.0,
        "lpf_shape": "butterworth",
        "lpf_order": 6,
        "adc_bits": 12,
        "adc_full_scale": 2e-6,
        "rx_beamwidth_deg": 40.0,
    }
    host = host_of(open_experiment(_session(tmp_path, receiver=receiver)))
    assert host.if_filter.shape == "butterworth" and host.if_filter.order == 6 and host.adc_bits == 12
    # Butterworth: -3 dB at the band edges, the centre passes
    assert host.if_filter.response(np.array([12.5e6]))[0] == pytest.approx(1.0)
    assert host.if_filter.response(np.array([0.0]))[0] ** 2 == pytest.approx(0.5)
    # the pattern: 20 deg off boresight is half the 40 deg beamwidth, -3 dB
    assert float(host.rx_gain_dbi_toward(20.0)) == pytest.approx(14.0 - 3.0)
    # the ADC clips at full scale and quantises to 12 bits
    x = np.array([3e-6 + 0.5e-6j, -5e-6 - 1e-9j], dtype=np.complex64)
    y = host.digitise(x)
    step = 2 * 2e-6 / 2**12
    assert y.real.max() <= 2e-6 and y.real.min() >= -2e-6
    assert np.allclose(np.round(y.real / step) * step, y.real, atol=1e-12)
    with pytest.raises(InputError, match="receiver.lpf_shap"):
        host_of(
            open_experiment(_session(tmp_path, receiver={"tx_power_dbm": 10.0, "lpf_shap": "butterworth"}))
        )


def test_simulate_command_on_a_session(tmp_path):
    from radarlab.cli import cli

    session = _session(tmp_path)
    out = tmp_path / "twin.nc"
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            str(session.parent),
            "-o",
            str(out),
            "--carriers",
            "fixed",
            "--realisations",
            "2",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["n_frames"] == 5 and [s["n_active"] for s in report["steps"]] == [0, 2]
    ds = read_netcdf(out)
    assert ds.attrs["carrier_policy"] == "fixed" and ds.attrs["session"] == "twin"
    assert ds["active_interferers"].values.tolist() == [0, 0, 2, 2, 2]
    again = tmp_path / "twin2.nc"
    CliRunner().invoke(
        cli, ["simulate", str(session), "-o", str(again), "--carriers", "fixed", "--realisations", "2"]
    )
    assert np.array_equal(read_netcdf(again)["adc"].values, ds["adc"].values)  # same seed, same samples


def test_session_twin_takes_the_recordings_frame_count_and_timed_plan(tmp_path):
    rec = simulate_adc(Host(RADAR_A.replace(n_chirps=16)), Scene(), n_frames=7, rng=np.random.default_rng(0))
    write_netcdf(rec, tmp_path / "rec.nc")
    path = _session(
        tmp_path,
        simulation={},
        recording={"format": "netcdf", "files": ["rec.nc"]},
        activation=[{"start_time_s": 0.0, "active": []}, {"start_time_s": 0.2, "active": [1]}],
    )
    from ingest.recording import recording_frames

    lay = load_session(path)
    assert simulation_frames(lay, recording_frames(lay)) == 7  # the recording's frames
    assert scene_activation(lay) == ((0, frozenset()), (3, frozenset({1})))  # 0.2 s at 15 FPS = frame 3


def test_simulate_command_lazy_run_equals_eager(tmp_path, monkeypatch):
    """Past LAZY_BYTES the command simulates frame by frame while writing: same samples."""
    from radarlab.cli import cli
    from radarlab.commands import simulate_cmd

    args = [
        "simulate",
        "anechoic",
        "--frames",
        "3",
        "--chirps",
        "8",
        "--seed",
        "5",
        "--realisations",
        "2",
        "-o",
    ]
    assert CliRunner().invoke(cli, [*args, str(tmp_path / "eager.nc")]).exit_code == 0
    monkeypatch.setattr(simulate_cmd, "LAZY_BYTES", 1)
    res = CliRunner().invoke(cli, [*args, str(tmp_path / "lazy.nc")])
    assert res.exit_code == 0, res.output
    eager, lazy = read_netcdf(tmp_path / "eager.nc"), read_netcdf(tmp_path / "lazy.nc")
    assert np.array_equal(eager["adc"].values, lazy["adc"].values)


def test_simulate_refuses_a_run_the_disk_cannot_hold(tmp_path, capsys):
    """10^9 frames once grew the output without end; now the size is checked first, in one line."""
    from radarlab.cli import main

    assert main(["simulate", "anechoic", "--frames", "1000000000", "-o", str(tmp_path / "x.nc")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB" in err and "--frames" in err
    assert not any(tmp_path.iterdir())
