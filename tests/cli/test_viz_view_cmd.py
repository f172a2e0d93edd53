"""``radarlab view``: --rrd on a session, the no-display fallback, --frames, and a bounded smoke
test of --serve (web viewer on 127.0.0.1 only)."""

from __future__ import annotations

import json
import urllib.request

import numpy as np
import pytest
from _viz_rrd import open_store, points, scalars, table, tensors
from _viz_synth import SMALL, synth_adc
from click.testing import CliRunner

from ingest.dca1000_writer import write_dca1000
from ingest.manifest import write_session
from ingest.recording import open_recording
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.cli import cli, main
from radarlab.commands.view_cmd import parse_frames
from radarlab.viz import viewer
from radarlab.viz.rerun import write_rrd


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    """A DCA1000 session: 4 frames, interference from frame 2 on, one reference target."""
    root = tmp_path_factory.mktemp("tiny")
    ds, _ = synth_adc(np.random.default_rng(3), n_frames=4, interfered_frames=(2, 3))
    write_dca1000(root / "adc_data.bin", np.round(ds["adc"].values * 2000), rx_mask=(0, 1))
    waveform = {k: v for k, v in SMALL.to_attrs().items() if k != "waveform_name"}
    write_session(
        {
            "name": "tiny",
            "environment": "anechoic",
            "radar": "A",
            "recording": {
                "format": "dca1000",
                "files": ["adc_data.bin"],
                "layout": {"scheme": "two_lane", "rx_mask": [0, 1]},
            },
            "waveform": waveform,
            "targets": [{"name": "cr10", "rcs_dbsm": 10.0, "range_m": 10.0}],
            "interferers": [
                {"id": 1, "array": 1, "range_m": 7.0, "azimuth_deg": 0.0, "erp_dbm": 10.0, "waveform": "USRR"}
            ],
            "activation": [{"start_frame": 0, "active": []}, {"start_frame": 2, "active": [1]}],
        },
        root / "session.toml",
    )
    return root


def test_view_rrd_json_on_session(session_dir, tmp_path):
    out = tmp_path / "sub" / "tiny.rrd"
    res = CliRunner().invoke(cli, ["view", str(session_dir), "--rrd", str(out), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout.strip().splitlines()[-1])
    assert info["rrd"] == str(out) and info["kind"] == "adc"
    assert info["map_frames"] == [0, 1, 2, 3]
    _, store = open_store(out)
    ds = open_recording(session_dir)
    chain = process(ds, ChainConfig(), target_ranges_m=[10.0])["maps"]
    nf = chain["noise_floor_db"].values
    assert (info["clean_frame"], info["interfered_frame"]) == (0, 2 + int(np.argmax(nf[2:])))
    logged = tensors(table(store, "/data/range_doppler_db"))
    np.testing.assert_array_equal(logged[2], chain["range_doppler"].values[2])
    np.testing.assert_array_equal(
        scalars(table(store, "/series/db/snr/cr10")), chain["reference_snr_db"].values[:, 0]
    )
    assert table(store, "/series/db/noise_floor").column("active_interferers").to_pylist() == [0, 0, 1, 1]
    assert "/top_view/targets" in store.schema().entity_paths()


def test_view_without_display_writes_rrd_in_cwd(session_dir, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(
        cli, ["view", str(session_dir / "session.toml"), "--max-frames", "2", "--frames", "1:"]
    )
    assert res.exit_code == 0, res.output
    assert "no display" in res.stderr
    assert "one frame in every 2" in res.stderr  # 3 frames selected, maps for 2: decimated, and said so
    assert (tmp_path / "tiny.rrd").is_file()
    assert not (session_dir / "tiny.rrd").exists()  # never written into the source folder
    _, store = open_store(tmp_path / "tiny.rrd")
    assert table(store, "/data/range_doppler_db").column("frame").to_pylist() == [1, 3]
    assert table(store, "/series/db/noise_floor").column("frame").to_pylist() == [1, 2, 3]


def test_view_with_mitigation(session_dir, tmp_path, capsys):
    out = tmp_path / "ar.rrd"
    assert main(["view", str(session_dir), "--rrd", str(out), "--mitigate", "ar"]) == 0
    _, store = open_store(out)
    ds = open_recording(session_dir)
    mitigated = process(ds, ChainConfig(mitigation="ar"), target_ranges_m=[10.0])["maps"]
    plain = process(ds, ChainConfig(), target_ranges_m=[10.0])["maps"]
    logged = tensors(table(store, "/data/range_doppler_db"))
    np.testing.assert_array_equal(logged[3], mitigated["range_doppler"].values[3])
    nf = scalars(table(store, "/series/db/noise_floor"))
    np.testing.assert_array_equal(nf, mitigated["noise_floor_db"].values)
    assert nf[3] < plain["noise_floor_db"].values[3] - 6.0  # the bursts were repaired before the FFT
    assert main(["view", str(session_dir), "--rrd", str(out), "--mitigate", "magic"]) == 1
    assert "use one of zero, taper, ar" in capsys.readouterr().err


def test_view_with_display_spawns_native_viewer(session_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.chdir(tmp_path)
    spawned = []
    monkeypatch.setattr(viewer, "spawn_viewer", lambda path: spawned.append(path))
    res = CliRunner().invoke(cli, ["view", str(session_dir), "--frames", "0:1"])
    assert res.exit_code == 0, res.output
    assert spawned == [tmp_path / "tiny.rrd"] and spawned[0].is_file()
    assert "native viewer started" in res.stderr


def test_view_simulated_file_finds_its_layout(tmp_path):
    from radarlab.io import write_netcdf

    ds, _ = synth_adc(np.random.default_rng(4), n_frames=2, interfered_frames=(1,))
    ds.attrs.update(layout="field-a", layout_source="preset")  # as `radarlab simulate field-a` writes
    write_netcdf(ds, tmp_path / "sim.nc")
    out = tmp_path / "sim.rrd"
    assert main(["view", str(tmp_path / "sim.nc"), "--rrd", str(out)]) == 0
    _, store = open_store(out)
    targets = points(table(store, "/top_view/targets", static=True))[0]
    np.testing.assert_allclose(sorted(np.hypot(targets[:, 0], targets[:, 1])), [20.0, 40.0, 60.0], rtol=1e-6)
    assert table(store, "/top_view/interferers").column("Points2D:positions").to_pylist()[0]


def test_frames_argument(session_dir, capsys):
    assert parse_frames("10:50") == (10, 50)
    assert parse_frames(":20") == (None, 20)
    assert parse_frames("7") == (7, 8)
    assert parse_frames(None) == (None, None)
    assert main(["view", str(session_dir), "--frames", "5:3", "--rrd", "x.rrd"]) == 1
    assert "--frames '5:3' selects nothing" in capsys.readouterr().err
    assert main(["view", str(session_dir), "--frames", "a:b", "--rrd", "x.rrd"]) == 1
    assert "not A:B" in capsys.readouterr().err


def _listen_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (from /proc/net/tcp)."""
    out = set()
    with open("/proc/net/tcp") as fh:
        lines = fh.read().splitlines()[1:]
    for line in lines:
        local, _, state = line.split()[1:4]
        addr_hex, port_hex = local.split(":")
        if int(port_hex, 16) == port and state == "0A":  # LISTEN
            out.add(".".join(str(int(addr_hex[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return out


def test_serve_binds_loopback_only(session_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("CI", "1")  # rerun analytics off
    ds = open_recording(session_dir)
    rrd = tmp_path / "s.rrd"
    write_rrd(ds.isel(frame=[0, 2]), rrd)
    served = viewer.serve_rrd(rrd)
    try:
        assert served.process.poll() is None
        with urllib.request.urlopen(f"http://127.0.0.1:{served.web_port}/", timeout=10) as resp:
            assert resp.status == 200
        assert _listen_addresses(served.web_port) == {"127.0.0.1"}
        assert _listen_addresses(served.grpc_port) == {"127.0.0.1"}
        assert served.url.startswith(f"http://127.0.0.1:{served.web_port}/?url=rerun%2Bhttp")
    finally:
        served.stop()
    assert served.process.poll() is not None


def test_view_serve_command_is_bounded(session_dir, monkeypatch):
    monkeypatch.setenv("CI", "1")
    seen = {}

    def wait(served, **_):  # stands in for "until Ctrl-C": check the server, then stop it
        with urllib.request.urlopen(f"http://127.0.0.1:{served.web_port}/", timeout=10) as resp:
            seen["status"] = resp.status
        served.stop()

    monkeypatch.setattr(viewer, "wait_until_interrupted", wait)
    res = CliRunner().invoke(cli, ["view", str(session_dir), "--serve", "--frames", "0:2", "--json"])
    assert res.exit_code == 0, res.output
    assert seen["status"] == 200
    info = json.loads(res.stdout.strip().splitlines()[-1])
    assert info["url"].startswith("http://127.0.0.1:") and info["rrd"] is None
    assert "127.0.0.1 only" in res.stderr


FIXTURES = __import__("pathlib").Path(__file__).resolve().parents[2] / "fixtures"


@pytest.mark.parametrize("name", ["anechoic-radar-a", "field-radar-b"])
def test_view_bundled_sessions(name, tmp_path):
    session = FIXTURES / name
    if not (session / "session.toml").is_file():
        pytest.skip(f"bundled session {name} not present in {FIXTURES}")
    out = tmp_path / f"{name}.rrd"
    res = CliRunner().invoke(cli, ["view", str(session), "--rrd", str(out), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout.strip().splitlines()[-1])
    ds = open_recording(session)
    _, store = open_store(out)
    paths = set(store.schema().entity_paths())
    assert {"/top_view/targets", "/top_view/interferers", "/series/count/detections"} <= paths
    if info["kind"] == "adc":
        complete = (
            ds["valid"].all("chirp").values if "valid" in ds.variables else np.ones(ds.sizes["frame"], bool)
        )
        # the pinned frames have every chirp (frames with lost packets would show zero-filled stripes)
        assert complete[info["clean_frame"]] and complete[info["interfered_frame"]]
        assert ds["active_interferers"].values[info["clean_frame"]] == 0
        assert "/compare/interfered/range_doppler/image" in paths
    else:
        assert not any(p.startswith(("/frame", "/compare")) for p in paths)
        assert info["n_detections"] == ds.sizes["detection"]
