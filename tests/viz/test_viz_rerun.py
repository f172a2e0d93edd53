"""The rerun view: write an .rrd, read it back with rerun.chunk.RrdReader and check entity
paths, timelines, and that the logged maps are the chain's output value for value."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
from _viz_rrd import blueprint_views, open_store, points, scalars, table, tensors
from _viz_seg import seg_images
from _viz_synth import synth_adc

from ingest.manifest import parse_session
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import detection_dataset
from radarlab.viz.maps import colour_index, frame_maps
from radarlab.viz.rerun import ViewOptions, default_blueprint, log_dataset, select_frames, write_rrd

SESSION = {
    "name": "viz-test",
    "environment": "anechoic",
    "radar": "A",
    "targets": [
        {"name": "cr10", "rcs_dbsm": 10.0, "range_m": 10.0, "azimuth_deg": 0.0},
        {"name": "cr25", "rcs_dbsm": 10.0, "range_m": 25.0, "azimuth_deg": 20.0},
    ],
    "interferers": [
        {"id": 1, "array": 1, "range_m": 7.0, "azimuth_deg": -10.0, "erp_dbm": 10.0, "waveform": "USRR"},
        {"id": 2, "array": 1, "range_m": 7.0, "azimuth_deg": 10.0, "erp_dbm": 10.0, "waveform": "USRR"},
    ],
    "activation": [{"start_frame": 0, "active": []}, {"start_frame": 3, "active": [1]}],
}


@pytest.fixture(scope="module")
def adc6():
    ds, hits = synth_adc(np.random.default_rng(7), n_frames=6, interfered_frames=(3, 4, 5))
    return ds, hits


@pytest.fixture(scope="module")
def written(adc6, tmp_path_factory):
    ds, _ = adc6
    path = tmp_path_factory.mktemp("rrd") / "six.rrd"
    session = parse_session(SESSION, path.parent / "session.toml")
    summary = write_rrd(ds, path, session=session, options=ViewOptions(max_frames=3), strict=True)
    reader, store = open_store(path)
    return ds, session, summary, reader, store


def test_entity_paths_and_timelines(written):
    _, _, summary, reader, store = written
    paths = set(store.schema().entity_paths())
    expected = {
        f"/{p}/{s}/{part}"
        for p in ("frame", "compare/clean", "compare/interfered")
        for s in ("time_chirp", "range_chirp", "range_doppler")
        for part in ("image", "axes")
    }
    expected |= {
        f"/{p}/range_profile/plot/{part}"
        for p in ("frame", "compare/clean", "compare/interfered")
        for part in ("zero_doppler", "doppler_mean", "noise_floor", "axes")
    }
    expected |= {
        "/series/db/noise_floor_step",
        "/frame/range_doppler/detections",
        "/compare/clean/range_doppler/detections",
        "/data/range_doppler_db",
        "/data/compare/clean/range_doppler_db",
        "/data/compare/interfered/range_doppler_db",
        "/series/db/noise_floor",
        "/series/db/snr/cr10",
        "/series/db/snr/cr25",
        "/series/count/detections",
        "/top_view/host",
        "/top_view/targets",
        "/top_view/interferers",
        "/top_view/detections",
        "/info",
    }
    assert expected <= paths, sorted(expected - paths)
    timelines = {c.name for c in store.schema().index_columns()}
    assert {"frame", "time", "active_interferers"} <= timelines
    assert summary.timelines == ["frame", "time", "active_interferers"]
    assert len(reader.blueprints()) == 1  # the default blueprint is stored in the file
    # 6 frames, at most 3 with maps: every 2nd frame
    assert summary.map_frames == [0, 2, 4] and summary.map_step == 2
    # pinned: the first clean frame; of the interfered ones (3, 4, 5) the one hit hardest
    nf = scalars(table(store, "/series/db/noise_floor"))
    assert (summary.clean_frame, summary.interfered_frame) == (0, 3 + int(np.argmax(nf[3:])))


def test_default_blueprint_lays_out_the_comparison(written):
    _, _, summary, reader, _ = written
    views = blueprint_views(reader)
    for kind, frame in (("clean", summary.clean_frame), ("interfered", summary.interfered_frame)):
        for stage in ("time_chirp", "range_chirp", "range_doppler"):
            cls, name = views[f"/compare/{kind}/{stage}"]
            assert cls == "2D" and f"(frame {frame})" in name
    assert views["/series/db"][0] == "TimeSeries" and views["/series/count"][0] == "TimeSeries"
    assert views["/top_view"][0] == "2D" and views["/data/range_doppler_db"][0] == "Tensor"
    assert {f"/frame/{s}" for s in ("time_chirp", "range_chirp", "range_doppler")} <= set(views)


def test_logged_range_doppler_equals_chain(written):
    ds, session, summary, _, store = written
    tbl = table(store, "/data/range_doppler_db")
    frames = tbl.column("frame").to_pylist()
    assert frames == [0, 2, 4]
    chain = process(ds, ChainConfig(), target_ranges_m=[t.range_m for t in session.targets])["maps"]
    for frame, logged in zip(frames, tensors(tbl)):
        expected = chain["range_doppler"].sel(frame=frame).values
        assert logged.dtype == np.float32 and logged.shape == expected.shape == (32, 64)
        np.testing.assert_array_equal(logged, expected)
    # the pinned interfered frame too, and its time / activation stamps
    pinned = tensors(table(store, "/data/compare/interfered/range_doppler_db", static=True))[0]
    np.testing.assert_array_equal(pinned, chain["range_doppler"].sel(frame=summary.interfered_frame).values)
    assert tbl.column("active_interferers").to_pylist() == [0, 0, 1]
    times_ns = tbl.column("time").cast("int64").to_pylist()
    np.testing.assert_allclose(np.asarray(times_ns) * 1e-9, ds["frame_time_s"].values[[0, 2, 4]], atol=1e-9)
    # series: every frame, equal to the chain's noise floor and reference SNR
    nf = table(store, "/series/db/noise_floor")
    assert nf.column("frame").to_pylist() == list(range(6))
    np.testing.assert_array_equal(scalars(nf), chain["noise_floor_db"].values)
    snr = table(store, "/series/db/snr/cr25")
    np.testing.assert_array_equal(scalars(snr), chain["reference_snr_db"].values[:, 1])
    # the interfered frames' floor is higher than the clean frames' (burst energy)
    assert scalars(nf)[3:].min() > scalars(nf)[:3].max() + 6.0


def test_images_and_detection_positions(written):
    ds, _, summary, _, store = written
    maps = frame_maps(ds.isel(frame=[2]), ChainConfig(), target_ranges_m=[10.0, 25.0])[0]
    img = seg_images(table(store, "/frame/range_chirp/image"))[1]  # second map frame = frame 2
    np.testing.assert_array_equal(
        img, colour_index(maps.range_chirp_db.values, summary.scales.range_chirp_db)
    )
    assert img.shape == (32, 64)  # chirps down the image, range across (placed by its transform)
    rd_img = seg_images(table(store, "/frame/range_doppler/image"))[1]
    np.testing.assert_array_equal(
        rd_img, colour_index(maps.range_doppler_db.values, summary.scales.range_doppler_db)
    )
    # CFAR detections of frame 2 are drawn at their (range m, velocity m/s): the map's own coordinates
    det_xy = points(table(store, "/frame/range_doppler/detections"))[1]
    det = maps.detections
    np.testing.assert_allclose(
        det_xy, np.stack([det["range_m"].values, det["velocity_mps"].values], axis=-1), rtol=1e-6
    )
    assert sorted(np.round(det["range_m"].values / 5) * 5) == [10.0, 25.0]
    # the top view puts each detection at its range from the host: |(-y, -x)| = range
    det = process(ds.isel(frame=[2]), ChainConfig())["detections"].to_dataset()
    top = points(table(store, "/top_view/detections"))[2]
    np.testing.assert_allclose(
        np.sort(np.hypot(top[:, 0], top[:, 1])), np.sort(det["range_m"].values), rtol=1e-5
    )


def test_interferer_activation_colours(written):
    _, _, _, _, store = written
    tbl = table(store, "/top_view/interferers")
    assert tbl.column("frame").to_pylist() == [0, 3]  # logged where the active set changes
    colours = tbl.column("Points2D:colors").to_pylist()
    red, grey = 0xE62828FF, 0x969696FF
    assert colours[0] == [grey, grey] and colours[1] == [red, grey]
    pos = points(tbl)[0]
    # interferer 1 at 7 m, azimuth -10 deg (to the right): drawn right of the host (x > 0), above it (y < 0)
    assert pos[0, 0] > 0 and pos[0, 1] < 0
    np.testing.assert_allclose(np.hypot(pos[:, 0], pos[:, 1]), [7.0, 7.0], rtol=1e-6)


def test_detection_only_session(tmp_path):
    session = parse_session(SESSION, tmp_path / "session.toml")
    # frame 0: the 10 m target at 20 dB and a clutter detection; frame 1: nothing; frame 2: the 25 m target
    ds = detection_dataset(
        [0, 0, 2],
        time_s=[0.0, 0.0, 0.2],
        range_m=[10.3, 40.0, 24.6],
        azimuth_deg=[0.0, 5.0, 20.0],
        velocity_mps=[0.0, 1.0, 0.0],
        snr_db=[20.0, 8.0, 15.0],
        frame=[0, 1, 2],
        frame_time_s=[0.0, 0.1, 0.2],
        active_interferers=[0, 0, 1],
    )
    path = tmp_path / "det.rrd"
    summary = write_rrd(ds, path, session=session, strict=True)
    assert summary.kind == "detections" and summary.n_detections == 3
    reader, store = open_store(path)
    assert set(blueprint_views(reader)) == {"/series/db", "/series/count", "/top_view", "/info"}
    paths = set(store.schema().entity_paths())
    assert not any(p.startswith(("/frame", "/compare", "/data")) for p in paths)
    assert {
        "/top_view/detections",
        "/top_view/targets",
        "/series/db/snr/cr10",
        "/series/count/detections",
    } <= paths
    counts = scalars(table(store, "/series/count/detections"))
    np.testing.assert_array_equal(counts, [2, 0, 1])
    snr10 = scalars(table(store, "/series/db/snr/cr10"))
    np.testing.assert_array_equal(snr10, [20.0, np.nan, np.nan])  # gated to within 1 m of 10 m
    snr25 = scalars(table(store, "/series/db/snr/cr25"))
    np.testing.assert_array_equal(snr25, [np.nan, np.nan, 15.0])
    assert "signal maps" in summary.describe()


def test_log_to_memory_stream_strict(adc6):
    ds, _ = adc6
    rec = rr.RecordingStream("radarlab-test", recording_id="mem")
    mem = rec.memory_recording()
    summary = log_dataset(rec, ds.isel(frame=[0, 4]), strict=True)
    rec.flush()
    assert mem.num_msgs() > 0
    assert summary.map_frames == [0, 4] and summary.interfered_frame == 4
    bp = default_blueprint(summary)
    assert bp is not None
    with pytest.raises(ValueError, match="ADC dataset"):
        log_dataset(rec, ds[["frame_time_s"]], strict=True)


def test_select_frames_bounds_and_decimation():
    nums = np.arange(100, 110)
    sel, maps, step = select_frames(nums, (102, 108), 2)
    assert list(nums[sel]) == list(range(102, 108)) and step == 3 and list(nums[maps]) == [102, 105]
    sel, maps, step = select_frames(nums, (None, None), 32)
    assert step == 1 and list(maps) == list(range(10))
    with pytest.raises(ValueError, match="no frames"):
        select_frames(nums, (0, 50), 4)
    with pytest.raises(ValueError, match="colour map"):
        ViewOptions(cmap="rainbowz")
    with pytest.raises(ValueError, match="max_frames"):
        ViewOptions(max_frames=0)


def test_simulator_layout_as_setup(tmp_path):
    from radarlab.sim.presets import preset_session

    layout = preset_session("field-a")  # 15 interferers at 5/10/15 m; one more on every 2 frames
    ds = detection_dataset(
        [0, 5],
        time_s=[0.0, 5 / 15],
        range_m=[20.1, 40.0],
        azimuth_deg=[0.0, 0.0],
        velocity_mps=[0.0, 0.0],
        snr_db=[30.0, 25.0],
        frame=np.arange(6),
        frame_time_s=np.arange(6) / 15,
        active_interferers=[0, 0, 0, 0, 1, 1],
    )
    write_rrd(ds, tmp_path / "layout.rrd", session=layout, strict=True)
    _, store = open_store(tmp_path / "layout.rrd")
    targets = points(table(store, "/top_view/targets", static=True))[0]
    np.testing.assert_allclose(sorted(np.hypot(targets[:, 0], targets[:, 1])), [20.0, 40.0, 60.0], rtol=1e-6)
    itf = table(store, "/top_view/interferers")
    assert itf.column("frame").to_pylist() == [0, 2, 4]  # the preset's plan: interferer 1 from 2, 2 from 4
    on = [sum(c == 0xE62828FF for c in row) for row in itf.column("Points2D:colors").to_pylist()]
    assert on == [0, 1, 2]
    np.testing.assert_array_equal(
        scalars(table(store, "/series/db/snr/" + layout.targets[0].name)),
        [30.0, np.nan, np.nan, np.nan, np.nan, np.nan],
    )


class _CountingReader:
    """A lazy recording that remembers which frames were read, and how many at a time."""

    def __init__(self, cube: np.ndarray):
        self.cube = cube
        self.shape = cube.shape
        self.reads: list[tuple[int, int]] = []

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        self.reads.append((start, stop))
        return self.cube[start:stop]


def test_long_lazy_session_reads_bounded_blocks(tmp_path):
    from _viz_synth import SMALL

    from ingest.lazy import lazy_variable
    from radarlab.datasets import adc_dataset

    small, _ = synth_adc(np.random.default_rng(5), n_frames=2, interfered_frames=(1,))
    cube = np.tile(small["adc"].values, (20, 1, 1, 1))  # 40 frames: clean, hit, clean, hit ...
    reader = _CountingReader(cube)
    ds = adc_dataset(lazy_variable(reader), SMALL, active_interferers=np.tile([0, 1], 20))
    summary = write_rrd(
        ds, tmp_path / "long.rrd", options=ViewOptions(max_frames=5, block_frames=4), strict=True
    )
    assert summary.map_frames == [0, 8, 16, 24, 32] and summary.map_step == 8
    sizes = [b - a for a, b in reader.reads]
    assert max(sizes) <= 4  # never more than one block of frames in memory
    # every frame exactly once: series, maps and the two pinned frames all come from one pass
    assert sum(sizes) == 40
    assert summary.clean_frame == 0 and summary.interfered_frame is not None
    _, store = open_store(tmp_path / "long.rrd")
    assert table(store, "/series/db/noise_floor").num_rows == 40
    assert table(store, "/data/range_doppler_db").num_rows == 5
