"""The rerun view in physical coordinates, checked against numbers derived by hand: the
transform that places each map's pixels, the range profiles, the step-averaged floor and
the dB references, read back from the written .rrd (rerun.chunk.RrdReader)."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
from _viz_rrd import blueprint_views, open_store, scalars, table
from _viz_seg import seg_images
from _viz_synth import SMALL, synth_adc

from ingest.manifest import parse_session
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import adc_dataset
from radarlab.viz.maps import channel_range_profile, colour_index, colour_table, frame_maps
from radarlab.viz.rerun import (
    ViewOptions,
    log_range_doppler,
    log_range_profile,
    pixel_placement,
    range_profiles,
    step_floor_db,
    write_rrd,
)

C = 299_792_458.0
# SMALL by hand: range bin = c f_s / (2 S N) (complex IF: all 64 bins kept), velocity bin =
# lambda / (2 N_chirp T_chirp) with T_chirp = pri (one TX) and lambda at the middle of the
# sampled ramp (77 GHz + 26 MHz/us x 64 / 25 MHz / 2 = 77.03328 GHz), centred: bins -16 .. 15
DR_M = C * 25e6 / (2 * 26e12 * 64)  # 2.2520 m
DV_MPS = (C / (77e9 + 26e12 * 0.5 * 64 / 25e6)) / (2 * 32 * 4.0e-6)  # 15.2026 m/s
SESSION = {
    "name": "viz-physical",
    "environment": "anechoic",
    "radar": "A",
    "targets": [{"name": "cr10", "rcs_dbsm": 10.0, "range_m": 10.0, "azimuth_deg": 0.0}],
    "interferers": [
        {"id": 1, "array": 1, "range_m": 7.0, "azimuth_deg": -10.0, "erp_dbm": 10.0, "waveform": "USRR"},
    ],
    "activation": [{"start_frame": 0, "active": []}, {"start_frame": 3, "active": [1]}],
}


def _list(tbl, column, row=0):
    return tbl.column(column).to_pylist()[row]


def _transform(store, entity):
    tbl = table(store, entity, static=True)
    return np.asarray(_list(tbl, "Transform3D:translation")[0]), np.asarray(
        _list(tbl, "Transform3D:scale")[0]
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    ds, _ = synth_adc(np.random.default_rng(11), n_frames=6, interfered_frames=(3, 4, 5))
    path = tmp_path_factory.mktemp("phys") / "six.rrd"
    session = parse_session(SESSION, path.parent / "session.toml")
    summary = write_rrd(ds, path, session=session, options=ViewOptions(max_frames=6), strict=True)
    _, store = open_store(path)
    return ds, session, summary, store, path


def test_hand_derived_bin_spacing_matches_the_chain(written):
    ds = written[0]
    maps = process(ds.isel(frame=[0]))["maps"]
    np.testing.assert_allclose(maps["range_m"].values, np.arange(64) * DR_M, rtol=1e-9)
    np.testing.assert_allclose(maps["velocity_mps"].values, np.arange(-16, 16) * DV_MPS, rtol=1e-9)


def test_pixel_placement_known_answer():
    # centres 10, 12, 14 (x) and -1, 0, 1, 2 (y): pixel j spans [9 + 2j, 11 + 2j]
    t, s = pixel_placement([10.0, 12.0, 14.0], [-1.0, 0.0, 1.0, 2.0])
    np.testing.assert_array_equal(t, [9.0, -1.5, 0.0])
    np.testing.assert_array_equal(s, [2.0, 1.0, 1.0])
    assert np.all(pixel_placement([5.0], [3.0])[1] == 1.0)  # one bin: unit width
    with pytest.raises(ValueError, match="finite"):
        pixel_placement([0.0, np.nan], [0.0])


def test_range_doppler_pixel_centres_land_on_range_and_velocity(written):
    _, _, _, store, _ = written
    t, s = _transform(store, "/frame/range_doppler/image")
    j, i = np.meshgrid(np.arange(64), np.arange(32))  # column = range bin, row = Doppler row
    x = (j + 0.5) * s[0] + t[0]
    y = (i + 0.5) * s[1] + t[1]
    np.testing.assert_allclose(x, j * DR_M, atol=1e-4)  # float32 transform
    np.testing.assert_allclose(y, (i - 16) * DV_MPS, atol=1e-3)
    # range-chirp: x range, y chirp time in ms (chirp k at k * 4 us); time-chirp: x fast time in us
    t, s = _transform(store, "/frame/range_chirp/image")
    np.testing.assert_allclose([t[0] + 0.5 * s[0], t[1] + 3.5 * s[1]], [0.0, 3 * 4e-3], atol=1e-5)
    np.testing.assert_allclose(s[:2], [DR_M, 4e-3], rtol=1e-6)
    t, s = _transform(store, "/frame/time_chirp/image")
    np.testing.assert_allclose(s[:2], [1e6 / 25e6, 4e-3], rtol=1e-6)  # 0.04 us per sample


def test_image_pixels_are_the_chain_map_and_detections_sit_on_it(written):
    ds, session, summary, store, _ = written
    maps = frame_maps(
        ds.isel(frame=[1]), ChainConfig(), target_ranges_m=[t.range_m for t in session.targets]
    )[0]
    img = seg_images(table(store, "/frame/range_doppler/image"))[1]
    lo, hi = summary.scales.range_doppler_db
    np.testing.assert_array_equal(img, colour_index(maps.range_doppler_db.values, (lo, hi)))
    # the annotation context gives class k the colour map's colour k and the dB interval it stands for
    ctx = _list(table(store, "/frame/range_doppler", static=True), "AnnotationContext:context")[0]
    lut = colour_table("turbo")
    k = 100
    info = ctx[k]["class_description"]["info"]
    rgba = info["color"]
    assert [(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255] == lut[k].tolist()
    w = (hi - lo) / 256
    assert info["label"] == f"{lo + k * w:.4g} … {lo + (k + 1) * w:.4g} dB re 1 ADC unit^2"
    # a value in the middle of class k's interval gets class k
    assert colour_index(np.array([lo + (k + 0.5) * w]), (lo, hi))[0] == k
    # detections at (range m, velocity m/s), i.e. on the pixel of their cell under the transform
    det_xy = np.asarray(_list(table(store, "/frame/range_doppler/detections"), "Points2D:positions", 1))
    t, s = _transform(store, "/frame/range_doppler/image")
    col = np.floor((det_xy[:, 0] - t[0]) / s[0]).astype(int)
    row = np.floor((det_xy[:, 1] - t[1]) / s[1]).astype(int)
    rd = maps.range_doppler_db.values
    assert det_xy.shape[0] == maps.detections.sizes["detection"] > 0
    assert np.all(rd[row, col] > maps.noise_floor_db + 10.0)  # each lands on a bright cell
    np.testing.assert_allclose(det_xy[:, 0], maps.detections["range_m"].values, rtol=1e-6)


def test_range_profile_strip_is_range_against_db(written):
    ds, session, summary, store, _ = written
    chain = process(ds, ChainConfig(), target_ranges_m=[10.0])["maps"]
    strips = table(store, "/frame/range_profile/plot/zero_doppler")
    assert strips.column("frame").to_pylist() == list(range(6))
    xy = np.asarray(_list(strips, "LineStrips2D:strips", 2)[0])
    rd = chain["range_doppler"].sel(frame=2).values.astype(np.float64)
    np.testing.assert_allclose(xy[:, 0], np.arange(64) * DR_M, atol=1e-4)
    np.testing.assert_allclose(xy[:, 1], rd[16], atol=1e-4)  # row 16 = 0 m/s
    mean = np.asarray(
        _list(table(store, "/frame/range_profile/plot/doppler_mean"), "LineStrips2D:strips", 2)[0]
    )
    np.testing.assert_allclose(mean[:, 1], 10 * np.log10(np.mean(10 ** (rd / 10), axis=0)), atol=1e-4)
    floor = np.asarray(
        _list(table(store, "/frame/range_profile/plot/noise_floor"), "LineStrips2D:strips", 2)[0]
    )
    np.testing.assert_allclose(floor[:, 1], chain["noise_floor_db"].sel(frame=2).values, atol=1e-4)
    assert "dB re 1 ADC unit^2" in _list(strips, "LineStrips2D:labels")[0]
    # drawn with power upwards: the plot's parent flips rerun's downward y axis
    flip = _list(table(store, "/frame/range_profile/plot", static=True), "Transform3D:scale")[0]
    np.testing.assert_array_equal(flip, [1.0, -1.0, 1.0])


def test_step_floor_is_the_power_mean_over_each_step(written):
    _, _, _, store, _ = written
    nf = scalars(table(store, "/series/db/noise_floor"))
    step = scalars(table(store, "/series/db/noise_floor_step"))
    clean = 10 * np.log10(np.mean(10 ** (nf[:3] / 10)))  # frames 0-2: no interferer
    hit = 10 * np.log10(np.mean(10 ** (nf[3:] / 10)))  # frames 3-5: interferer 1
    np.testing.assert_allclose(step, [clean] * 3 + [hit] * 3, atol=1e-9)
    assert hit > clean + 3.0  # the burst raises the step's floor
    names = _list(table(store, "/series/db/noise_floor_step", static=True), "SeriesLines:names")
    assert "power mean over the step" in names[0] and "dB re 1 ADC unit^2" in names[0]


def test_step_floor_known_answers():
    # 0 dB and 10 dB: mean power (1 + 10) / 2 = 5.5 -> 7.4036 dB; a NaN frame is left out
    out = step_floor_db([0.0, 10.0, np.nan, 3.0], [0, 0, 0, 1])
    np.testing.assert_allclose(out, [10 * np.log10(5.5)] * 3 + [3.0], rtol=1e-12)
    # a step is every frame with the same count (as analyses.steps), not a run; -1 is unknown
    out = step_floor_db([0.0, 6.0, 10.0, 1.0], [0, 1, 0, -1])
    np.testing.assert_allclose(out[[0, 2]], 10 * np.log10(5.5), rtol=1e-12)
    assert out[1] == 6.0 and np.isnan(out[3])
    with pytest.raises(ValueError, match="shape"):
        step_floor_db([0.0, 1.0], [0])


def test_every_db_series_and_view_names_its_reference(written):
    _, _, summary, store, path = written
    for entity in ("/series/db/noise_floor", "/series/db/noise_floor_step", "/series/db/snr/cr10"):
        name = _list(table(store, entity, static=True), "SeriesLines:names")[0]
        assert "dB re " in name, (entity, name)
    from rerun.chunk import RrdReader

    views = blueprint_views(RrdReader(str(path)))
    assert views["/frame/range_doppler"][0] == "2D"
    assert "x range (m), y velocity (m/s" in views["/frame/range_doppler"][1]
    assert (
        views["/frame/range_profile"][0] == "2D" and "dB re 1 ADC unit^2" in views["/frame/range_profile"][1]
    )
    assert "dB re" in views["/series/db"][1]


def test_channel_range_profile_equals_the_chain(written):
    ds = written[0]
    cube = ds["adc"].values[:2].copy()
    valid = np.ones((2, 32), dtype=bool)
    valid[1, 20:] = False  # a partial frame: the chain zeroes the lost chirps
    part = adc_dataset(cube, SMALL, valid=valid)
    full = process(part, ChainConfig(), keep_range_profile=True)["maps"]["range_profile"]
    for ch in (0, 1):
        mine = channel_range_profile(part, ChainConfig(), channel=ch)
        np.testing.assert_allclose(mine, full.isel(channel=ch).values, rtol=1e-5, atol=1e-6)
    assert np.all(mine[1, 20:] == 0)
    with pytest.raises(ValueError, match="mitigat"):
        channel_range_profile(part, ChainConfig(mitigation="zero"))


def test_public_loggers_for_the_live_monitor():
    rec = rr.RecordingStream("radarlab-test", recording_id="live")
    mem = rec.memory_recording()
    rd = np.full((4, 3), -100.0, dtype=np.float32)
    rd[2, 1] = -40.0
    r, v = np.array([0.0, 0.5, 1.0]), np.array([-2.0, -1.0, 0.0, 1.0])
    log_range_doppler(
        rec,
        "live/rd",
        rd,
        r,
        v,
        limits_db=(-110.0, -30.0),
        detections={"range_m": [0.5], "velocity_mps": [0.0], "snr_db": [60.0]},
        strict=True,
    )
    prof = range_profiles(rd, v)
    np.testing.assert_array_equal(prof["zero_doppler"], rd[2])
    np.testing.assert_allclose(prof["doppler_mean"][0], -100.0, atol=1e-9)
    log_range_profile(rec, "live/profile", prof["zero_doppler"], r, noise_floor_db=-100.0, strict=True)
    rec.flush()
    assert mem.num_msgs() > 0
    with pytest.raises(ValueError, match="expected"):
        log_range_doppler(rec, "live/rd", rd.T, r, v, limits_db=(-110.0, -30.0), strict=True)


@pytest.mark.realdata
def test_real_pcap_reflector_lands_at_its_range(realdata, tmp_path):
    """The IWR1843 pcap (2 of 16 loops, opened with partial=True): the shared README puts its
    reflector at range bin 59 of 4.36 cm, about 2.57 m; the viewer's zero-Doppler profile
    peaks there, and the transform puts that range-Doppler column at the same range."""
    from ingest.recording import open_recording

    base = realdata / "mmwave-capture-std" / "tests"
    ds = open_recording(
        base / "pcaps" / "test_one_frame.pcap",
        config=base / "configs" / "xwr18xx_profile_2023_01_01T00_00_00_000.cfg",
        partial=True,
    )
    path = tmp_path / "pcap.rrd"
    write_rrd(ds, path, strict=True)
    _, store = open_store(path)
    xy = np.asarray(_list(table(store, "/frame/range_profile/plot/zero_doppler"), "LineStrips2D:strips")[0])
    peak = int(np.argmax(xy[:, 1]))
    assert peak == 59 and abs(xy[peak, 0] - 2.57) < 0.0436
    assert xy[peak, 1] > np.median(xy[:, 1]) + 20.0
    t, s = _transform(store, "/frame/range_doppler/image")
    assert abs((peak + 0.5) * s[0] + t[0] - xy[peak, 0]) < 1e-4
