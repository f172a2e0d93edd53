"""The rerun view's fast paths give the same pixels and rows as the plain ones: colour indices
against their hand-derived classes, and a block's map frames sent as columns against the
same frames logged one by one (read back from the .rrd)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr
from _viz_rrd import open_store
from _viz_synth import synth_adc

from radarlab.chain.pipeline import ChainConfig
from radarlab.viz import rerun as view
from radarlab.viz.maps import colour_index, frame_maps, map_scales

MAP_ENTITIES = [
    "/frame/time_chirp/image",
    "/frame/range_chirp/image",
    "/frame/range_doppler/image",
    "/frame/range_doppler/detections",
    "/data/range_doppler_db",
    "/frame/range_profile/plot/zero_doppler",
    "/frame/range_profile/plot/doppler_mean",
    "/frame/range_profile/plot/noise_floor",
]


def test_colour_index_known_classes():
    # limits (-10, 60) dB in 256 classes of 70/256 dB: the middle of class k is -10 + (k + 1/2) w
    lo, hi, n = -10.0, 60.0, 256
    w = (hi - lo) / n
    k = np.arange(n)
    middles = (lo + (k + 0.5) * w).astype(np.float32)
    got = colour_index(middles, (lo, hi), n)
    assert got.dtype == np.uint8
    np.testing.assert_array_equal(got, k)
    # below / at lo -> 0, at / above hi -> the last class, NaN -> 0 (drawn as the lowest colour)
    edge = np.array([-1e30, -np.inf, lo, hi, 1e30, np.inf, np.nan], dtype=np.float32)
    np.testing.assert_array_equal(colour_index(edge, (lo, hi), n), [0, 0, 0, n - 1, n - 1, n - 1, 0])
    # a float64 map and more than 256 colours (uint16)
    big = colour_index(np.array([lo + 0.5 * (hi - lo) / 1000, hi]), (lo, hi), 1000)
    assert big.dtype == np.uint16 and big.tolist() == [0, 999]


def _rows(path, entity):
    """The temporal rows of ``entity`` as (frame, time ns, {component: value}), in frame order."""
    _, store = open_store(path)
    chunks = store.stream().filter(content=entity, is_static=False).to_chunks()
    assert chunks, entity
    out = []
    for chunk in chunks:
        tbl = pa.Table.from_batches([chunk.to_record_batch()])
        comps = [c for c in tbl.column_names if ":" in c]
        for row in tbl.to_pylist():
            time_ns = row["time"] // np.timedelta64(1, "ns") if hasattr(row["time"], "dtype") else row["time"]
            out.append((row["frame"], str(time_ns), row["active_interferers"], {c: row[c] for c in comps}))
    return sorted(out, key=lambda r: r[0])


def test_columns_equal_frame_by_frame_logging(tmp_path):
    ds, _ = synth_adc(np.random.default_rng(3), n_frames=4, interfered_frames=(2, 3))
    # frame times that are not whole ns (1/15 s): the columns must round them as set_time does
    assert not np.all(np.round(ds["frame_time_s"].values * 1e9) == ds["frame_time_s"].values * 1e9)
    maps = frame_maps(ds, ChainConfig(), target_ranges_m=[10.0])
    scales = map_scales(maps[0])
    options = view.ViewOptions()
    paths = {}
    for kind in ("one_by_one", "columns"):
        paths[kind] = tmp_path / f"{kind}.rrd"
        rec = rr.RecordingStream("radarlab-test", recording_id=kind)
        rec.save(paths[kind])
        log = view._Logger(rec, True)
        if kind == "one_by_one":
            for m in maps:
                log.at(m.frame, m.frame_time_s, m.active_interferers)
                view._log_maps(log, "frame", "data/range_doppler_db", m, scales, options, False, False)
        else:
            view._log_map_frames(log, maps, scales, options, False, {}, True)
        rec.flush()
        rec.disconnect()
    for entity in MAP_ENTITIES:
        one, cols = _rows(paths["one_by_one"], entity), _rows(paths["columns"], entity)
        assert [r[0] for r in one] == [0, 1, 2, 3], entity
        assert one == cols, entity
