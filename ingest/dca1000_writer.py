"""Writers of raw ADC captures in TI's formats, the exact inverses of radarlab's readers.

Used by the tests (every layout is checked both ways) and by fixture generators:

* :func:`write_dca1000` -- a DCA1000 ``.bin`` in any layout, optionally split into size-rollover
  files (``*_Raw_0.bin``, ``*_Raw_1.bin`` ...) or keeping the card's per-packet headers;
* :func:`write_pcap` -- a libpcap (or pcapng) capture of the card's UDP streams: data on port
  4098 (10-byte header: uint32 sequence number, 48-bit byte count), configuration traffic on
  port 4096, with chosen packets dropped or reordered;
* :func:`write_mmwcas` -- the four data files and ``_idx.bin`` index files of a TI MMWCAS
  cascade capture.

The cube passed in is laid out like the ``adc`` variable of an ADC dataset: (frame, chirp,
channel, sample), with ``n_tx`` TX slots folded into the channels (channel = tx * n_rx + rx);
values are integers in the int16 range (complex, real for real layouts, or int16 with a last
axis of length 2 holding I and Q).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ingest.adclayout import Layout, encode_chirps

__all__ = ["HEADER_BYTES", "encode_stream", "packetize", "write_dca1000", "write_mmwcas", "write_pcap"]

HEADER_BYTES = 10
DATA_PORT = 4098
CONFIG_PORT = 4096


def _as_cube(adc: Any) -> np.ndarray:
    a = np.asarray(adc)
    if a.dtype == np.int16 and a.ndim == 5 and a.shape[-1] == 2:
        return a[..., 0].astype(np.float64) + 1j * a[..., 1].astype(np.float64)
    if a.ndim != 4:
        raise ValueError(f"adc must be (frame, chirp, channel, sample), got shape {a.shape}")
    return a


def encode_stream(
    adc: Any, *, n_tx: int = 1, layout: Layout | None = None, quantize: bool = False, **layout_options: Any
) -> bytes:
    """The raw byte stream of a (frame, chirp, channel, sample) cube in ``layout`` (or a layout
    built from ``layout_options``, the keys of ``[recording.layout]``). With ``quantize`` the
    samples are rounded to the nearest integer and clipped to the int16 range (e.g. simulator
    output); otherwise they must already be int16 integers."""
    cube = _as_cube(adc)
    if quantize:
        parts = np.clip(np.round(np.real(cube)), -32768, 32767)
        if np.iscomplexobj(cube):
            parts = parts + 1j * np.clip(np.round(np.imag(cube)), -32768, 32767)
        cube = parts
    n_frames, n_loops, n_channels, n_samples = cube.shape
    if n_channels % n_tx:
        raise ValueError(f"{n_channels} channels do not split into n_tx = {n_tx} TX slots")
    n_rx = n_channels // n_tx
    if layout is None:
        opts = dict(layout_options)
        opts.setdefault("rx_mask", list(range(n_rx)))
        layout = Layout.from_options(opts)
    if layout.n_rx != n_rx:
        raise ValueError(f"layout enables {layout.n_rx} RX but the cube has {n_rx} RX per TX slot")
    raw = cube.reshape(n_frames * n_loops * n_tx, n_rx, n_samples)
    if not layout.is_complex:
        if np.iscomplexobj(raw) and np.any(np.imag(raw)):
            raise ValueError("a real layout (complex = false) cannot store a cube with imaginary parts")
        raw = np.real(raw)
    return encode_chirps(raw, layout).tobytes()


def write_dca1000(
    path: str | Path,
    adc: Any,
    *,
    n_tx: int = 1,
    rollover_bytes: int | None = None,
    packet_headers: bool = False,
    payload_bytes: int = 1456,
    drop_packets: Iterable[int] = (),
    trailing_bytes: int = 0,
    quantize: bool = False,
    **layout_options: Any,
) -> list[Path]:
    """Write a DCA1000 capture of ``adc`` (see the module docstring) and return the files.

    ``rollover_bytes`` splits the stream into files of that size named ``<stem>_Raw_<k>.bin``
    (``path`` should end in ``_Raw_0.bin``); ``packet_headers`` keeps a 10-byte header before
    each ``payload_bytes`` packet (as mmWave Studio's raw dump), ``drop_packets`` omits those
    packets (lost); ``trailing_bytes`` appends that many bytes of a next, partial frame;
    ``quantize`` rounds and clips float samples to int16 first.
    """
    target = Path(path)
    data = encode_stream(adc, n_tx=n_tx, quantize=quantize, **layout_options)
    if trailing_bytes:
        data += bytes(np.arange(trailing_bytes, dtype=np.uint8))
    if packet_headers:
        drop = set(drop_packets)
        chunks = [
            struct.pack("<I", seq) + bc.to_bytes(6, "little") + payload
            for i, (seq, bc, payload) in enumerate(packetize(data, payload_bytes))
            if i not in drop
        ]
        data = b"".join(chunks)
    if rollover_bytes is None:
        target.write_bytes(data)
        return [target]
    name = target.name
    stem = name[: name.lower().rfind("_raw_")] if "_raw_" in name.lower() else target.stem
    out = []
    for k, start in enumerate(range(0, max(len(data), 1), rollover_bytes)):
        p = target.with_name(f"{stem}_Raw_{k}.bin")
        p.write_bytes(data[start : start + rollover_bytes])
        out.append(p)
    return out


def packetize(data: bytes, payload_bytes: int = 1456, start_seq: int = 1) -> list[tuple[int, int, bytes]]:
    """Split a stream into DCA1000 packets: (sequence number, byte count before it, payload)."""
    return [
        (start_seq + i, off, data[off : off + payload_bytes])
        for i, off in enumerate(range(0, len(data), payload_bytes))
    ]


# --- pcap ------------------------------------------------------------------------------------
def _udp_frame(payload: bytes, src_port: int, dst_port: int, linktype: int = 1) -> bytes:
    """A link-layer frame (Ethernet 1, Linux cooked 113, raw IPv4 101) carrying one UDP datagram."""
    udp = struct.pack("!HHHH", src_port, dst_port, 8 + len(payload), 0) + payload
    ip = (
        struct.pack(
            "!BBHHHBBH4s4s",
            0x45,
            0,
            20 + len(udp),
            0,
            0x4000,
            64,
            17,
            0,
            bytes([192, 168, 33, 180]),
            bytes([192, 168, 33, 30]),
        )
        + udp
    )
    if linktype == 101:
        return ip
    if linktype == 113:
        return struct.pack("!HHH8sH", 0, 1, 6, bytes.fromhex("1234567890120000"), 0x0800) + ip
    if linktype != 1:
        raise ValueError(f"linktype must be 1 (Ethernet), 113 (Linux cooked) or 101 (raw IP), got {linktype}")
    eth = bytes.fromhex("ffffffffffff") + bytes.fromhex("123456789012") + b"\x08\x00"
    return eth + ip


def write_pcap(
    path: str | Path,
    adc: Any = None,
    *,
    data: bytes | None = None,
    n_tx: int = 1,
    payload_bytes: int = 1456,
    drop: Iterable[int] = (),
    order: Sequence[int] | None = None,
    config_packets: int = 2,
    pcapng: bool = False,
    start_seq: int = 1,
    start_time_s: float = 1.7e9,
    packet_interval_s: float = 1e-5,
    linktype: int = 1,
    **layout_options: Any,
) -> Path:
    """Write a capture of the DCA1000 UDP stream of ``adc`` (or of raw stream bytes ``data``).

    ``drop`` lists packet indices that are lost, ``order`` a permutation of the kept packets'
    indices in capture order (out-of-order delivery); ``config_packets`` configuration
    datagrams to port 4096 come first. ``pcapng`` writes the pcapng block format instead;
    ``linktype`` is 1 (Ethernet), 113 (Linux cooked) or 101 (raw IPv4).
    """
    stream = data if data is not None else encode_stream(adc, n_tx=n_tx, **layout_options)
    packets = packetize(stream, payload_bytes, start_seq)
    lost = set(drop)
    kept = [i for i in range(len(packets)) if i not in lost]
    if order is not None:
        if sorted(order) != kept:
            raise ValueError("order must be a permutation of the kept packet indices")
        kept = list(order)
    frames = [_udp_frame(b"\x5a\xa5" + bytes(8), 4096, CONFIG_PORT, linktype) for _ in range(config_packets)]
    for i in kept:
        seq, bc, payload = packets[i]
        header = struct.pack("<I", seq) + bc.to_bytes(6, "little")
        frames.append(_udp_frame(header + payload, 4098, DATA_PORT, linktype))
    target = Path(path)

    def block(btype: int, body: bytes) -> bytes:
        return struct.pack("<II", btype, 12 + len(body)) + body + struct.pack("<I", 12 + len(body))

    with open(target, "wb") as fh:
        if pcapng:
            fh.write(block(0x0A0D0D0A, struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1)))
            fh.write(block(1, struct.pack("<HHI", linktype, 0, 65535)))
        else:
            fh.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, linktype))
        for k, frame in enumerate(frames):
            t = start_time_s + k * packet_interval_s
            if pcapng:
                ts = int(round(t * 1e6))
                head = struct.pack("<IIIII", 0, ts >> 32, ts & 0xFFFFFFFF, len(frame), len(frame))
                fh.write(block(6, head + frame + bytes((-len(frame)) % 4)))
            else:
                sec = int(t)
                usec = int(round((t - sec) * 1e6))
                fh.write(struct.pack("<IIII", sec, usec, len(frame), len(frame)) + frame)
    return target


# --- MMWCAS cascade --------------------------------------------------------------------------
def write_mmwcas(
    folder: str | Path,
    adc: Any,
    *,
    n_tx: int,
    rx_order: Sequence[int] | None = None,
    frame_period_us: int = 100_000,
    prefix: str = "0000",
    timestamp_unit: str = "us",
) -> list[Path]:
    """Write a 4-device cascade capture of ``adc`` (frame, loop, n_tx * 16, sample) whose 16
    channels per TX slot are in ``rx_order`` (device RX numbers 0..15, device d holding
    4d..4d+3; default :data:`ingest.mmwcas.MMWCAS_RX_ORDER`). Each device file holds, per
    frame, loop, chirp and sample, its 4 RX as I,Q pairs; each index file a 24-byte header
    (tag, version, flags, number of frames as uint32, data file size as uint64) and one 48-byte
    record per frame (size, timestamp as uint64 in ``timestamp_unit`` "us" or "ns", offset).
    Returns all files written."""
    from ingest.mmwcas import DEVICE_NAMES, MMWCAS_RX_ORDER

    ticks_per_us = {"us": 1, "ns": 1000}[timestamp_unit]
    order = list(MMWCAS_RX_ORDER if rx_order is None else rx_order)
    cube = _as_cube(adc)
    n_frames, n_loops, n_channels, n_samples = cube.shape
    if n_channels != 16 * n_tx:
        raise ValueError(f"a cascade cube has 16 * n_tx = {16 * n_tx} channels, got {n_channels}")
    dev_rx = np.empty((n_frames, n_loops, n_tx, 16, n_samples), cube.dtype)
    dev_rx[:, :, :, order] = cube.reshape(n_frames, n_loops, n_tx, 16, n_samples)
    out_dir = Path(folder)
    out_dir.mkdir(parents=True, exist_ok=True)
    layout = Layout.from_options({"scheme": "iq_pairs", "rx_mask": [0, 1, 2, 3]})
    written = []
    for d, name in enumerate(DEVICE_NAMES):
        part = dev_rx[:, :, :, 4 * d : 4 * d + 4].reshape(n_frames * n_loops * n_tx, 4, n_samples)
        data = encode_chirps(part, layout).tobytes()
        data_path = out_dir / f"{name}_{prefix}_data.bin"
        data_path.write_bytes(data)
        frame_bytes = len(data) // max(n_frames, 1)
        header = struct.pack("<IIIIQ", 0x01, 1, 0, n_frames, len(data))
        records = b"".join(
            struct.pack(
                "<HHIHH4IIQQ",
                0,
                1,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                frame_bytes,
                f * frame_period_us * ticks_per_us,
                f * frame_bytes,
            )
            for f in range(n_frames)
        )
        idx_path = out_dir / f"{name}_{prefix}_idx.bin"
        idx_path.write_bytes(header + records)
        written += [data_path, idx_path]
    return written
