"""Live DCA1000 reception on loopback: a replayed capture is written byte-identical; injected
losses (1 %, a 50-packet burst) are counted exactly, leave later bytes in place and mark
exactly the chirps they touch invalid; late packets fill their holes; a full disk leaves a
capture that is valid up to its last whole packet.

The sender holds back until the receiver has counted what was sent (a window of packets), so
the kernel never drops on loopback and every loss in these tests is an injected one."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from ingest.dca1000_udp import (
    DcaReceiver,
    LossLedger,
    RawCaptureWriter,
    chirp_valid,
    open_live_capture,
    read_sidecar,
    sidecar_path,
)
from ingest.recording import open_recording
from ingest.replay import load_replay_source, parse_destination, replay
from radarlab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
FIELD = ROOT / "fixtures" / "field-radar-a"


def round_trip(source, out: Path, *, drop=(), drop_p=0.0, seed=0, quota_bytes=None, rollover_bytes=None):
    """Replay ``source`` to a receiver on an ephemeral loopback port; return (receiver, report)."""
    writer = RawCaptureWriter(
        out / "adc_data_Raw_0.bin", quota_bytes=quota_bytes, rollover_bytes=rollover_bytes
    )
    rx = DcaReceiver(writer, port=0, batch=32).start()
    try:
        rep = replay(
            source,
            rx.address,
            rate=None,
            drop=drop,
            drop_p=drop_p,
            seed=seed,
            window=256,
            acked=lambda: rx.packets_seen,
            stop=lambda: not rx.running,
        )
        # every datagram sent was counted: nothing is still in flight
        for _ in range(200):
            if rx.packets_seen >= rep.sent or not rx.running:
                break
            rx.wait(0.01)
    finally:
        rx.stop()
    return rx, rep


@pytest.fixture(scope="module")
def field_source():
    return load_replay_source(FIELD)


def test_bundled_capture_round_trip_is_byte_identical(field_source, tmp_path):
    rx, rep = round_trip(field_source, tmp_path)
    src = field_source.payload_stream()  # the fixture keeps packet headers: its payload, reassembled
    got = (tmp_path / "adc_data_Raw_0.bin").read_bytes()
    assert got == src
    assert rep.sent == field_source.n_packets == rx.ledger.packets > 0
    side = read_sidecar(tmp_path / "adc_data_Raw_0.bin")
    # the fixture lost three packets when it was recorded; the replay carries those losses
    assert side["lost_packets"] == 3 and side["complete"] is True
    # compare level: the same arrays through the readers
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = open_recording(FIELD)
        b = open_live_capture(
            tmp_path / "adc_data_Raw_0.bin",
            config=FIELD / "profile.cfg",
            options={"layout": {"scheme": "two_lane", "iq_order": "IQ"}},
        )
    np.testing.assert_array_equal(a["adc"].values, b["adc"].values)
    np.testing.assert_array_equal(a["valid"].values, b["valid"].values)
    assert b.attrs["lost_packets"] == a.attrs["lost_packets"] == 3


def test_rollover_files_join_to_the_same_stream(field_source, tmp_path):
    round_trip(field_source, tmp_path, rollover_bytes=1 << 20)
    parts = sorted(tmp_path.glob("adc_data_Raw_*.bin"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    n_parts = -(-len(field_source.payload_stream()) // (1 << 20))
    assert len(parts) == n_parts > 1 and all(p.stat().st_size == 1 << 20 for p in parts[:-1])
    assert b"".join(p.read_bytes() for p in parts) == field_source.payload_stream()


@pytest.mark.realdata
def test_real_pcap_round_trip_is_byte_identical(realdata, tmp_path):
    base = realdata / "mmwave-capture-std" / "tests"
    pcap = base / "pcaps" / "test_one_frame.pcap"
    cfg = next((base / "configs").glob("xwr18xx_profile_*.cfg"))
    source = load_replay_source(pcap, config=cfg)
    assert source.n_packets == 12
    rx, _ = round_trip(source, tmp_path)
    got = (tmp_path / "adc_data_Raw_0.bin").read_bytes()
    assert len(got) == 16384 and got == source.payload_stream()
    from ingest.pcap import open_pcap

    a = open_pcap([pcap], config=cfg, partial=True)
    b = open_live_capture(tmp_path / "adc_data_Raw_0.bin", config=cfg, partial=True)
    np.testing.assert_array_equal(a["adc"].values, b["adc"].values)
    np.testing.assert_array_equal(a["valid"].values, b["valid"].values)


def _expected_valid(source, dropped, frame_bytes, chirp_bytes, n_frames):
    """Chirps touched by the dropped packets, computed from the packets themselves."""
    ok = np.ones(n_frames * (frame_bytes // chirp_bytes), bool)
    for i in dropped:
        a = int(source.byte_count[i])
        b = a + len(source.payloads[i])
        ok[a // chirp_bytes : -(-b // chirp_bytes)] = False
    return ok.reshape(n_frames, -1)


@pytest.mark.parametrize("kind", ["one_percent", "burst_of_50"])
def test_losses_are_counted_exactly_and_mark_their_chirps(field_source, tmp_path, kind):
    n = field_source.n_packets
    if kind == "one_percent":
        rng = np.random.default_rng(7)
        dropped = sorted(rng.choice(np.arange(1, n - 1), size=n // 100, replace=False).tolist())
    else:
        dropped = list(range(700, 750))
    rx, rep = round_trip(field_source, tmp_path, drop=dropped)
    assert rep.dropped == dropped
    side = read_sidecar(tmp_path / "adc_data_Raw_0.bin")
    # the source's own three losses (sequence gaps of the fixture) plus the injected ones
    seqs = field_source.seq
    own = sorted(set(range(int(seqs[0]), int(seqs[-1]) + 1)) - set(seqs.tolist()))
    assert len(own) == 3
    assert side["lost_packets"] == len(dropped) + 3 == rx.ledger.lost_packets
    lost_seq = sorted(s for r in side["lost"] for s in range(r["first_seq"], r["last_seq"] + 1))
    assert lost_seq == sorted(own + [int(seqs[i]) for i in dropped])
    lost_bytes = sum(len(field_source.payloads[i]) for i in dropped) + 3 * 1456
    assert side["lost_bytes"] == lost_bytes
    # frames aligned: every received byte sits at its source offset, lost bytes are zeros
    src = np.frombuffer(field_source.payload_stream(), np.uint8)
    got = np.frombuffer((tmp_path / "adc_data_Raw_0.bin").read_bytes(), np.uint8)
    assert got.size == src.size
    hole = np.zeros(src.size, bool)
    for r in side["lost"]:
        hole[r["start_byte"] : r["stop_byte"]] = True
    np.testing.assert_array_equal(got[~hole], src[~hole])
    assert not got[hole].any()
    # the dataset marks exactly the chirps the lost packets touched
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_live_capture(
            tmp_path / "adc_data_Raw_0.bin",
            config=FIELD / "profile.cfg",
            options={"layout": {"scheme": "two_lane", "iq_order": "IQ"}},
        )
    fb, n_frames = int(ds.attrs["frame_bytes"]), ds.sizes["frame"]
    expected = _expected_valid(field_source, dropped, fb, fb // ds.sizes["chirp"], n_frames)
    reference = open_recording(FIELD)
    expected &= reference["valid"].values  # and the chirps the source itself lost
    assert (~expected).sum() > (~reference["valid"].values).sum()
    np.testing.assert_array_equal(ds["valid"].values, expected)
    assert ds.attrs["lost_packets"] == len(dropped) + 3
    keep = expected.all(axis=1)
    np.testing.assert_array_equal(ds["adc"].values[keep], reference["adc"].values[keep])


def test_seeded_drop_probability_is_reproducible(field_source, tmp_path):
    a = replay.__globals__["drop_indices"](field_source.n_packets, 0.01, 3)
    b = replay.__globals__["drop_indices"](field_source.n_packets, 0.01, 3)
    assert a == b and 0 < len(a) < 0.03 * field_source.n_packets


def test_ledger_late_packets_fill_holes_and_duplicates_are_counted():
    led = LossLedger()
    for seq, bc in [(1, 0), (2, 100), (5, 400), (3, 200), (6, 500), (6, 500)]:
        led.add(seq, bc, 100)
    assert led.holes == [[300, 400, 4, 4]]
    assert led.lost_packets == 1 and led.lost_bytes == 100
    assert led.out_of_order == 1 and led.duplicates == 1
    assert led.end == 600


def test_ledger_counts_a_start_that_was_missed():
    led = LossLedger()
    led.add(4, 300, 100)
    led.add(5, 400, 100)
    assert led.holes == [[0, 300, 1, 3]] and led.lost_packets == 3


def test_chirp_valid_marks_only_touched_chirps():
    ok = chirp_valid([(150, 160)], 0, 2, 400, 100, 1)
    assert ok.tolist() == [[True, False, True, True], [True, True, True, True]]
    ok2 = chirp_valid([(150, 160)], 0, 2, 400, 100, 2)  # TDM: the loop of both TX slots
    assert ok2.tolist() == [[False, True], [True, True]]


def test_full_disk_leaves_a_valid_capture_up_to_the_last_whole_packet(field_source, tmp_path):
    quota = 1_000_000
    rx, _ = round_trip(field_source, tmp_path, quota_bytes=quota)
    got = (tmp_path / "adc_data_Raw_0.bin").read_bytes()
    src = field_source.payload_stream()
    assert rx.status.stopped_by == "disk full"
    assert 0 < len(got) <= quota and len(got) % 1456 == 0  # whole packets only
    assert got == src[: len(got)]
    side = json.loads(sidecar_path(tmp_path / "adc_data_Raw_0.bin").read_text())
    assert side["complete"] is False and side["stream_bytes"] == len(got)
    assert not rx._thread.is_alive()


def test_replay_refuses_a_non_loopback_destination():
    with pytest.raises(InputError, match="not a loopback address"):
        parse_destination("192.168.33.30:4098")
    assert parse_destination("127.0.0.1:4098") == ("127.0.0.1", 4098)


def test_receiver_port_in_use_is_one_line(tmp_path):
    w = RawCaptureWriter(tmp_path / "a_Raw_0.bin")
    rx = DcaReceiver(w, port=0)
    try:
        with pytest.raises(InputError, match="cannot listen on UDP 127.0.0.1"):
            DcaReceiver(RawCaptureWriter(tmp_path / "b_Raw_0.bin"), port=rx.address[1])
    finally:
        rx.stop()
