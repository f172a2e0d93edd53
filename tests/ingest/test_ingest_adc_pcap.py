"""DCA1000 packet captures: the real IWR1843 capture decodes to its known range peak; packets
are reassembled by byte count (frames not aligned to packets, loss, reordering, duplicates);
configuration traffic is ignored; a corrupted capture names the packet."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from _adc_waveforms import SMALL_MIMO

from ingest.dca1000_writer import encode_stream, write_pcap
from ingest.pcap import open_pcap, read_dca_packets
from radarlab.errors import InputError

WF = SMALL_MIMO
CHIRP_BYTES = 4 * 64 * 4


def _cube(rng, frames=3):
    shape = (frames, 4, 8, 64)
    return rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)


@pytest.fixture()
def capture(realdata):
    base = realdata / "mmwave-capture-std" / "tests"
    return base / "pcaps" / "test_one_frame.pcap", next((base / "configs").glob("xwr18xx_profile_*.cfg"))


@pytest.mark.realdata
def test_real_iwr1843_capture_decodes_to_its_range_peak(capture):
    pcap, cfg = capture
    with pytest.raises(InputError, match="16384 bytes but one frame of this configuration needs 131072"):
        open_pcap([pcap], config=cfg)
    ds = open_pcap([pcap], config=cfg, partial=True)
    # 16 loops of TX0, TX2 x 4 RX x 256 samples; the capture holds the first 4 chirps = 2 loops
    assert ds.sizes == {"frame": 1, "chirp": 16, "channel": 8, "sample": 256}
    assert ds["valid"].values[0].tolist() == [True, True] + [False] * 14
    assert ds["tx"].values.tolist() == [0] * 4 + [2] * 4
    assert ds.attrs["packets"] == 12 and ds.attrs["lost_packets"] == 0 and ds.attrs["iq_order"] == "QI"
    x = ds["adc"].isel(frame=0, chirp=slice(0, 2)).values
    power = (np.abs(np.fft.fft(x, axis=-1)) ** 2).mean(axis=(0, 1))
    peak = int(np.argmax(power[1:128])) + 1
    assert peak == 59
    # slope 70 MHz/us (profileCfg's 8th argument) over 256 samples at 5.209 MHz: 4.36 cm bins
    assert ds.attrs["slope_hz_per_s"] == 70e12
    dr = 3e8 / (2 * 70e12 * 256 / 5.209e6)
    assert abs(peak * dr - 2.57) < 0.01
    mirror_db = 10 * np.log10(power[peak] / power[256 - peak])
    assert mirror_db > 25  # the image of the target is far weaker: Q-before-I is right


@pytest.mark.realdata
def test_wrong_iq_order_moves_the_peak_to_the_mirror(capture, tmp_path):
    pcap, cfg = capture
    text = cfg.read_text().replace("adcbufCfg -1 0 1 1 1", "adcbufCfg -1 0 0 1 1")
    swapped_cfg = tmp_path / "swapped.cfg"
    swapped_cfg.write_text(text)
    ds = open_pcap([pcap], config=swapped_cfg, partial=True)
    x = ds["adc"].isel(frame=0, chirp=slice(0, 2)).values
    power = (np.abs(np.fft.fft(x, axis=-1)) ** 2).mean(axis=(0, 1))
    assert int(np.argmax(power)) == 256 - 59


@pytest.mark.realdata
def test_configuration_only_capture_is_a_clear_error(capture, realdata):
    _, cfg = capture
    cmd = realdata / "mmwave-capture-std" / "tests" / "pcaps" / "test_cmd.pcap"
    with pytest.raises(InputError, match="no DCA1000 data packets on UDP port 4098"):
        open_pcap([cmd], config=cfg)


@pytest.mark.parametrize("pcapng, linktype", [(False, 1), (True, 1), (False, 113), (True, 101)])
def test_frames_need_not_align_to_packets(tmp_path, rng, pcapng, linktype):
    cube = _cube(rng)
    path = write_pcap(
        tmp_path / "cap.pcap", cube, n_tx=2, payload_bytes=1000, pcapng=pcapng, linktype=linktype
    )
    ds = open_pcap([path], waveform=WF)
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds["valid"].values.all() and ds.attrs["other_packets"] == 2


def test_lost_packets_are_zero_filled_flagged_and_reported(tmp_path, rng):
    cube = _cube(rng)
    path = write_pcap(tmp_path / "cap.pcap", cube, n_tx=2, payload_bytes=1000, drop=[5, 6, 20])
    ds = open_pcap([path], waveform=WF)
    assert ds.attrs["lost_packets"] == 3 and ds.attrs["lost_bytes"] == 3000
    lost_bytes = np.zeros(3 * 8 * CHIRP_BYTES, bool)
    for k in (5, 6, 20):
        lost_bytes[k * 1000 : (k + 1) * 1000] = True
    raw_bad = lost_bytes.reshape(-1, CHIRP_BYTES).any(axis=1).reshape(3, 4, 2).any(axis=2)
    np.testing.assert_array_equal(ds["valid"].values, ~raw_bad)
    expected = cube.astype(np.complex64)
    got = ds["adc"].values
    np.testing.assert_array_equal(got[~raw_bad], expected[~raw_bad])
    # the lost bytes themselves read as zeros, the rest of those chirps as sent
    words = np.frombuffer(encode_stream(cube, n_tx=2), np.int16).copy()
    words[lost_bytes[::2]] = 0
    sent = open_pcap([write_pcap(tmp_path / "zero.pcap", data=words.tobytes())], waveform=WF)
    np.testing.assert_array_equal(got, sent["adc"].values)


def test_out_of_order_and_duplicate_packets_are_placed_by_byte_count(tmp_path, rng):
    cube = _cube(rng)
    n_packets = -(-3 * 8 * CHIRP_BYTES // 1456)
    order = list(range(n_packets))
    order[3], order[9] = order[9], order[3]
    order = order[::-1]
    path = write_pcap(tmp_path / "cap.pcap", cube, n_tx=2, order=order)
    ds = open_pcap([path], waveform=WF)
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds.attrs["out_of_order_packets"] > 0 and ds.attrs["lost_packets"] == 0


def test_capture_that_starts_late_skips_missing_frames(tmp_path, rng):
    cube = _cube(rng, frames=4)
    frame_bytes = 8 * CHIRP_BYTES
    per_frame = frame_bytes // 1024
    path = write_pcap(tmp_path / "cap.pcap", cube, n_tx=2, payload_bytes=1024, drop=range(0, per_frame + 3))
    ds = open_pcap([path], waveform=WF)
    assert ds["frame"].values.tolist() == [1, 2, 3]
    # capture time of each frame's first packet (frame 1's first packet was lost)
    t = ds["packet_time_s"].values
    assert np.isnan(t[0]) and t[1] == pytest.approx(1.7e9 + (2 + 2 * per_frame - per_frame - 3) * 1e-5)
    assert not ds["valid"].values[0, 0] and ds["valid"].values[1:].all()
    np.testing.assert_array_equal(ds["adc"].values[1:], cube[2:].astype(np.complex64))


def test_truncated_capture_names_the_packet(tmp_path, rng):
    path = write_pcap(tmp_path / "cap.pcap", _cube(rng, frames=1), n_tx=2)
    data = path.read_bytes()
    cut = tmp_path / "cut.pcap"
    cut.write_bytes(data[:-100])
    n_records = 2 + -(-8 * CHIRP_BYTES // 1456)
    with pytest.raises(InputError, match=f"packet {n_records} .*corrupted or was cut off") as err:
        read_dca_packets(cut)
    assert "\n" not in str(err.value)


def test_snaplen_cut_and_runt_packets_are_named(tmp_path, rng):
    path = write_pcap(tmp_path / "cap.pcap", _cube(rng, frames=1), n_tx=2)
    data = bytearray(path.read_bytes())
    # record 3 (the first data packet): claim a larger original length than captured
    pos = 24
    for _ in range(2):
        pos += 16 + struct.unpack_from("<I", data, pos + 8)[0]
    caplen = struct.unpack_from("<I", data, pos + 8)[0]
    struct.pack_into("<I", data, pos + 12, caplen + 500)
    bad = tmp_path / "snap.pcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError, match="packet 3 .*snap length"):
        read_dca_packets(bad)
    with pytest.raises(InputError, match="not a pcap"):
        (tmp_path / "x.pcap").write_bytes(b"hello world, not a capture")
        read_dca_packets(tmp_path / "x.pcap")
