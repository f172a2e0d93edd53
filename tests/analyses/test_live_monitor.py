"""The live monitor end to end on loopback: a replayed bundled session becomes a complete
session folder (capture, sidecar, waveform file, session.toml with the marked plan and the
set-up) that opens like the source, the chain ran on every frame and rerun got the series;
a stop request mid-stream still finalises the session and leaves no thread running."""

from __future__ import annotations

import json
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

from analyses.live import (
    LiveConfig,
    LiveMonitor,
    Mark,
    activation_plan,
    detected_plan,
    frames_to_process,
    key_mark,
    parse_mark,
)
from ingest.manifest import load_session
from ingest.recording import open_recording
from ingest.replay import load_replay_source, replay
from radarlab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
FIELD = ROOT / "fixtures" / "field-radar-a"
LAYOUT = {"scheme": "two_lane", "iq_order": "IQ"}


def _fixture_facts() -> tuple[int, int, int, list[int]]:
    """(packets, lost packets, frames, first frames of the interfered steps) of the bundled
    capture, read from the capture and its manifest."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(FIELD)
    starts = [st.start_frame for st in load_session(FIELD).activation if st.active]
    return int(ds.attrs["packets"]), int(ds.attrs["lost_packets"]), int(ds.sizes["frame"]), starts


def _feed(mon: LiveMonitor, address, *, stop_after: int | None = None):
    source = load_replay_source(FIELD)
    rx = mon.receiver

    def send():
        replay(
            source,
            address,
            rate=None,
            window=256,
            acked=lambda: rx.packets_seen,
            stop=lambda: not rx.running or (stop_after is not None and rx.packets_seen >= stop_after),
        )
        if stop_after is not None:
            mon.request_stop()

    t = threading.Thread(target=send, daemon=True)
    t.start()
    return t


def _plan_lines(session_path: Path) -> str:
    s = load_session(session_path)
    return "".join(
        f"{st.start_frame} on {' '.join(map(str, st.active))}\n" for st in s.activation if st.active
    )


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("live")
    marks = tmp_path / "marks.txt"
    marks.write_text("# the fixture's plan, as the operator marked it\n" + _plan_lines(FIELD))
    cfg = LiveConfig(
        config=FIELD / "profile.cfg",
        out_dir=tmp_path / "session",
        port=0,
        idle_stop_s=0.5,
        rrd=tmp_path / "live.rrd",
        setup=FIELD / "session.toml",
        marks_file=marks,
        layout=LAYOUT,
        name="field-live",
        max_lag_frames=10**6,  # never skip: the test sends faster than real time
    )
    mon = LiveMonitor(cfg, echo=lambda s: None)
    address = mon.start()
    sender = _feed(mon, address)
    summary = mon.run()
    sender.join(10)
    return mon, summary, tmp_path


def test_live_session_is_complete_and_opens_like_the_source(live_run):
    mon, summary, tmp = live_run
    out = tmp / "session"
    assert {p.name for p in out.iterdir()} >= {
        "session.toml",
        "profile.cfg",
        "adc_data_Raw_0.bin",
        "adc_data_Raw_0.lost.json",
        "activation.json",
    }
    assert summary.stopped_by == "idle" and not summary.partial
    packets, lost, _, starts = _fixture_facts()
    assert summary.packets == packets and summary.lost_packets == lost and lost > 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = open_recording(FIELD)
        got = open_recording(out)
    np.testing.assert_array_equal(got["adc"].values, src["adc"].values)
    np.testing.assert_array_equal(got["active_interferers"].values, src["active_interferers"].values)
    # the three packets the fixture lost are marked in the live session's valid flags too
    np.testing.assert_array_equal(got["valid"].values, src["valid"].values)
    assert not got["valid"].values.all()
    doc = json.loads((out / "activation.json").read_text())
    assert [s["source"] for s in doc["steps"]] == ["marked"] * len(starts)
    assert [s["start_frame"] for s in doc["steps"]] == starts
    s = load_session(out)
    assert s.name == "field-live" and len(s.interferers) == 15 and len(s.targets) == 3
    # session.toml says how each step is known: the five marked ones after the clean start
    assert [st.source for st in s.activation] == ["planned"] + ["marked"] * len(starts)


def test_live_chain_ran_on_every_frame_and_rerun_got_the_series(live_run):
    mon, summary, tmp = live_run
    assert (
        summary.frames_processed == summary.frames_received == _fixture_facts()[2]
        and summary.frames_skipped == 0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = open_recording(FIELD)
    hit = ~src["valid"].values.all(axis=1)  # frames the fixture's three lost packets touch
    assert summary.frames_with_lost_chirps == hit.sum() > 0
    assert len(mon.floors) == summary.frames_processed
    assert all(np.isnan(mon.floors[f]) for f in np.nonzero(hit)[0])
    # a frame with every chirp has the floor the offline chain gives
    from radarlab.chain.pipeline import process

    offline = process(src, target_ranges_m=[20.0, 40.0, 60.0])["maps"]["noise_floor_db"].values
    done = [f for f in mon.floors if np.isfinite(mon.floors[f])]
    np.testing.assert_allclose([mon.floors[f] for f in done], offline[done], rtol=0, atol=1e-9)
    # the collision evidence is the offline burst detector's, frame for frame, so the live
    # proposals are what `radarlab steps` finds on the source
    from analyses.changepoints import recording_evidence, steps_of_recording

    floor, bursts = recording_evidence(src, target_ranges_m=[20.0, 40.0, 60.0])
    assert [mon.bursts[f] for f in range(src.sizes["frame"])] == bursts.tolist() and bursts.any()
    assert summary.proposals == steps_of_recording(floor, bursts)
    assert [p["kind"] for p in summary.proposals] == ["collisions"]
    rrd = tmp / "live.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 10_000
    from _viz_rrd import open_store, scalars, table

    _, store = open_store(rrd)
    ents = set(store.schema().entity_paths())
    for e in (
        "/series/db/noise_floor",
        "/data/range_doppler_db",
        "/frame/range_doppler/image",
        "/frame/range_doppler/detections",
        "/frame/range_profile/plot/zero_doppler",
        "/frame/range_profile/plot/noise_floor",
        "/series/db/noise_floor_step",
        "/series/db/snr/cr20",
        "/series/count/burst_samples",
    ):
        assert e in ents, ents
    logged = scalars(table(store, "/series/db/noise_floor"))
    assert logged.size == summary.frames_processed


def test_live_rrd_places_the_map_physically_and_averages_the_floor_over_each_marked_step(live_run):
    """Read back from the live .rrd: the range–Doppler image's transform puts pixel (j, i)'s
    centre on the chain's (range_m[j], velocity_mps[i]); the detections sit on their cells; the
    blueprint's 2-D views are the entities the map and the profile are logged at; and
    ``series/db/noise_floor_step`` at frame f is, by hand, 10 log10 of the mean power of the
    floors of the frames with every chirp from the start of f's marked step to f."""
    from _viz_rrd import blueprint_views, open_store, points, scalars, table
    from rerun.chunk import RrdReader

    from radarlab.chain.pipeline import process

    mon, summary, tmp = live_run
    rrd = tmp / "live.rrd"
    _, store = open_store(rrd)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = open_recording(FIELD)
    maps = process(src.isel(frame=[0]), target_ranges_m=[20.0, 40.0, 60.0])["maps"]
    range_m, velocity_mps = maps["range_m"].values, maps["velocity_mps"].values
    placed = table(store, "/frame/range_doppler/image", static=True)
    assert placed.num_rows == 1  # placed once: the bins and the colour limits never changed
    t = np.asarray(placed.column("Transform3D:translation").to_pylist()[0][0])
    s = np.asarray(placed.column("Transform3D:scale").to_pylist()[0][0])
    j, i = np.arange(range_m.size), np.arange(velocity_mps.size)
    np.testing.assert_allclose(t[0] + (j + 0.5) * s[0], range_m, rtol=0, atol=1e-4 * s[0])
    np.testing.assert_allclose(t[1] + (i + 0.5) * s[1], velocity_mps, rtol=0, atol=1e-4 * abs(s[1]))
    assert s[0] > 0 and velocity_mps[0] < 0 < velocity_mps[-1]
    # every detection lands inside the map, on the pixel of its (range, velocity) cell
    det = table(store, "/frame/range_doppler/detections")
    xy = np.concatenate(points(det))
    assert xy.shape[0] == int(scalars(table(store, "/series/count/detections")).sum()) > 0
    col, row = np.floor((xy[:, 0] - t[0]) / s[0]), np.floor((xy[:, 1] - t[1]) / s[1])
    assert ((col >= 0) & (col < range_m.size) & (row >= 0) & (row < velocity_mps.size)).all()
    np.testing.assert_allclose(range_m[col.astype(int)], xy[:, 0], atol=0.5 * s[0])
    views = blueprint_views(RrdReader(str(rrd)))
    assert views["/frame/range_doppler"][0] == "2D" and views["/frame/range_profile"][0] == "2D"
    # the step floor, by hand over the marked steps (frame 0 up to the first mark is a step)
    step = table(store, "/series/db/noise_floor_step")
    frames = np.asarray(step.column("frame").to_pylist())
    got = scalars(step)
    starts = [0] + _fixture_facts()[3]
    assert frames.tolist() == [f for f in sorted(mon.floors)]  # every frame has a whole-chirp one before it
    for f, v in zip(frames, got):
        s0 = max(x for x in starts if x <= f)
        x = np.array([mon.floors[g] for g in range(s0, f + 1)])
        x = x[np.isfinite(x)]
        assert abs(v - 10.0 * np.log10(np.mean(10.0 ** (x / 10.0)))) < 1e-9, (f, s0)
    # the power mean is not the mean of the dB: over the last step they differ measurably
    last = np.array([mon.floors[g] for g in range(starts[-1], frames[-1] + 1)])
    last = last[np.isfinite(last)]
    assert got[-1] - last.mean() > 1e-3
    ref = "dB re 1 ADC unit^2, the scale of range_doppler"
    name = table(store, "/series/db/noise_floor_step", static=True).column("SeriesLines:names").to_pylist()[0]
    assert name == [f"noise floor, running power mean over the current step ({ref})"]


def test_step_floor_restarts_at_marks_skips_lost_frames_and_follows_a_mark_in_the_past(tmp_path):
    """The running step floor by hand: floors 0, 10, 20 dB -> power mean 10 log10((1 + 10 +
    100) / 3) = 15.68 dB; a frame with lost chirps (NaN) is left out; a mark restarts the
    mean; a mark read late, for a frame already processed, splits the step there."""
    mon = _monitor(tmp_path / "s")
    floors = {0: 0.0, 1: 10.0, 2: float("nan"), 3: 20.0, 4: 7.0, 5: 13.0, 6: 3.0, 7: 9.0}
    got = {}
    mon.marks.append(Mark(4, on=(1,)))
    for f in range(8):
        mon.floors[f] = floors[f]
        if f == 7:  # the operator's mark for frame 6 arrives while frame 7 is processed
            mon.marks.append(Mark(6, on=(2,)))
        got[f] = mon._step_floor(f)
    assert got[0] == 0.0
    assert abs(got[1] - 10 * np.log10((1 + 10) / 2)) < 1e-12
    assert abs(got[2] - got[1]) < 1e-12  # the lost frame leaves it as it was
    assert abs(got[3] - 10 * np.log10(111 / 3)) < 1e-12 and abs(got[3] - 15.682) < 1e-3
    assert got[4] == 7.0  # the mark at 4 starts a new step
    assert abs(got[5] - 10 * np.log10((10**0.7 + 10**1.3) / 2)) < 1e-12
    assert abs(got[7] - 10 * np.log10((10**0.3 + 10**0.9) / 2)) < 1e-12  # from the late mark's 6 on


def _monitor(out: Path, **options) -> LiveMonitor:
    """A monitor of the field fixture's profile and set-up on an ephemeral loopback port."""
    cfg = LiveConfig(
        config=FIELD / "profile.cfg",
        out_dir=out,
        port=0,
        layout=LAYOUT,
        setup=FIELD / "session.toml",
        **options,
    )
    return LiveMonitor(cfg, echo=lambda s: None)


def test_stop_request_midstream_finalises_and_leaves_no_thread(tmp_path):
    mon = _monitor(tmp_path / "s")
    address = mon.start()
    before = {t.name for t in threading.enumerate()}
    sender = _feed(mon, address, stop_after=800)
    summary = mon.run()
    sender.join(10)
    assert summary.stopped_by.startswith("SIGTERM")
    assert not [t for t in threading.enumerate() if t.name.startswith("radarlab-dca")]
    assert "radarlab-dca-receiver" in before  # it was running, and is gone now
    side = json.loads((tmp_path / "s" / "adc_data_Raw_0.lost.json").read_text())
    size = (tmp_path / "s" / "adc_data_Raw_0.bin").stat().st_size
    assert side["stream_bytes"] == size and size % 1456 == 0 and size > 0
    load_session(tmp_path / "s")  # a valid manifest


def test_scheduler_processes_every_frame_or_only_the_newest():
    assert frames_to_process(5, 7, 2) == ([5, 6], 0)
    assert frames_to_process(5, 5, 2) == ([], 0)
    assert frames_to_process(5, 10, 2) == ([8, 9], 3)
    assert frames_to_process(5, 10, 0) == ([9], 4)


def test_marks_from_lines_and_keys():
    assert parse_mark("19 on 1 2 3", 0) == Mark(19, on=(1, 2, 3))
    assert parse_mark("on 4", 33) == Mark(33, on=(4,))
    assert parse_mark("40 alloff", 0) == Mark(40, all_off=True)
    assert parse_mark("  # comment", 0) is None
    with pytest.raises(InputError, match="line 3: 'switch 4' is not a mark"):
        parse_mark("switch 4", 0, line_no=3)
    assert key_mark("3", 12, []) == Mark(12, on=(3,))
    assert key_mark("n", 12, [1, 2]) == Mark(12, on=(3,))
    plan = activation_plan([Mark(10, on=(1,)), Mark(20, on=(2,)), Mark(20, off=(1,)), Mark(30, all_off=True)])
    assert plan == [
        {"start_frame": 10, "active": [1], "source": "marked"},
        {"start_frame": 20, "active": [2], "source": "marked"},
        {"start_frame": 30, "active": [], "source": "marked"},
    ]
    det = detected_plan([{"start_frame": 5, "delta_db": 1.0}, {"start_frame": 9, "delta_db": 1.0}])
    assert det[-1] == {"start_frame": 9, "active": [1, 2], "source": "detected"}


def test_live_session_gives_the_compare_numbers_of_the_source(live_run):
    """The measurement half of `radarlab compare` (chain -> per-step curves) on the live
    session equals the one on the source session (the twin depends on the set-up only,
    which the live session copied)."""
    import xarray as xr

    from analyses.curves import adc_curves
    from radarlab.chain.pipeline import process

    _, _, tmp = live_run
    curves = []
    for path in (FIELD, tmp / "session"):
        s = load_session(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = open_recording(path)
        proc = process(ds, target_ranges_m=[t.range_m for t in s.targets])["maps"].to_dataset()
        curves.append(adc_curves(proc, s)[0])
    xr.testing.assert_allclose(curves[0], curves[1], rtol=0, atol=0)


def test_full_disk_ends_the_run_with_a_partial_session(tmp_path):
    mon = _monitor(tmp_path / "s", quota_bytes=1_000_000)
    sender = _feed(mon, mon.start())
    summary = mon.run()
    sender.join(10)
    assert summary.stopped_by == "disk full" and summary.partial
    out = tmp_path / "s"
    doc = json.loads((out / "activation.json").read_text())
    assert doc["partial"] is True
    assert "PARTIAL" in load_session(out).description
    size = (out / "adc_data_Raw_0.bin").stat().st_size
    assert 0 < size <= 1_000_000 and size % 1456 == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = open_recording(out)
        src = open_recording(FIELD)
    n = got.sizes["frame"]
    assert n == size // int(got.attrs["frame_bytes"])
    np.testing.assert_array_equal(got["adc"].values, src["adc"].values[:n])


def test_key_presses_are_read_from_a_terminal_and_the_terminal_restored():
    import os
    import termios

    from analyses.live import KeyReader

    master, slave = os.openpty()
    stream = os.fdopen(slave, "rb", buffering=0)
    before = termios.tcgetattr(slave)
    keys = KeyReader(stream).start()
    try:
        os.write(master, b"3n0")
        got: list[str] = []
        for _ in range(200):  # bounded wait for the thread to read them
            got += keys.take()
            if len(got) >= 3:
                break
            threading.Event().wait(0.01)
    finally:
        keys.stop()
    assert got == ["3", "n", "0"]
    assert termios.tcgetattr(slave) == before
    assert not keys._thread.is_alive()
    stream.close()
    os.close(master)
