"""Packet captures of the DCA1000 UDP stream (libpcap ``.pcap`` and ``.pcapng``) as lazy ADC
datasets.

The card sends raw ADC data to UDP port 4098, each datagram a 10-byte header (uint32
little-endian sequence number, 48-bit little-endian count of the payload bytes sent before
this packet) and the payload; port 4096 carries configuration traffic, which is ignored, as is
everything else. Packets are placed by their byte count, so frames need not align to packets,
out-of-order packets land where they belong and lost packets leave zero-filled holes that are
flagged in ``valid`` and reported (``lost_packets``, ``lost_bytes`` attributes); ``packet_time_s``
gives the capture time of each frame's first packet. Link types:
Ethernet (with VLAN tags), Linux cooked (SLL, SLL2), raw IP, BSD loopback; IPv4 and IPv6.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.dca1000 import HEADER_BYTES, open_adc_stream, resolve_waveform_layout
from ingest.stream import stream_from_packets
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["DATA_PORT", "CONFIG_PORT", "DcaPackets", "open_pcap", "read_dca_packets"]

DATA_PORT = 4098
CONFIG_PORT = 4096
_PCAP_MAGIC = {
    b"\xd4\xc3\xb2\xa1": ("<", 1e-6),
    b"\xa1\xb2\xc3\xd4": (">", 1e-6),
    b"\x4d\x3c\xb2\xa1": ("<", 1e-9),
    b"\xa1\xb2\x3c\x4d": (">", 1e-9),
}


class DcaPackets:
    """The DCA1000 data packets of one capture: arrays of sequence numbers, byte counts,
    payload lengths, payload file offsets and capture times (s since the epoch)."""

    def __init__(self) -> None:
        self.seq: list[int] = []
        self.byte_count: list[int] = []
        self.length: list[int] = []
        self.offset: list[int] = []
        self.time_s: list[float] = []
        self.other = 0  # packets that are not DCA1000 data

    def add(
        self,
        index: int,
        frame: memoryview,
        file_offset: int,
        linktype: int,
        t: float,
        truncated: bool,
        path: Path,
        port: int,
    ) -> None:
        """Parse one captured link-layer frame; data packets are kept, others counted."""
        payload = _udp_payload(frame, linktype, port, index, path)
        if payload is None:
            self.other += 1
            return
        start, length = payload
        if truncated:
            raise InputError(
                f"packet {index} (UDP port {port}) was cut short by the capture's snap length; "
                "its ADC bytes are incomplete",
                path=path,
                fix="capture with a larger snaplen (-s 0)",
            )
        if length < HEADER_BYTES:
            raise InputError(
                f"packet {index} on UDP port {port} holds {length} bytes, fewer than the "
                f"{HEADER_BYTES}-byte DCA1000 header: the capture is corrupted",
                path=path,
            )
        seq = struct.unpack_from("<I", frame, start)[0]
        bc = int.from_bytes(frame[start + 4 : start + 10], "little")
        if bc % 2:
            raise InputError(
                f"packet {index} (sequence {seq}) has an odd byte count {bc}: not DCA1000 "
                "data or a corrupted capture",
                path=path,
            )
        self.seq.append(seq)
        self.byte_count.append(bc)
        self.length.append(length - HEADER_BYTES)
        self.offset.append(file_offset + start + HEADER_BYTES)
        self.time_s.append(t)


def _udp_payload(
    frame: memoryview, linktype: int, port: int, index: int, path: Path
) -> tuple[int, int] | None:
    """(offset, length) of the UDP payload of a datagram to ``port``, else None."""
    n = len(frame)
    if linktype == 1:  # Ethernet
        if n < 14:
            return None
        pos, ethertype = 14, struct.unpack_from("!H", frame, 12)[0]
        while ethertype in (0x8100, 0x88A8) and n >= pos + 4:
            ethertype = struct.unpack_from("!H", frame, pos + 2)[0]
            pos += 4
    elif linktype == 113:  # Linux cooked v1
        if n < 16:
            return None
        pos, ethertype = 16, struct.unpack_from("!H", frame, 14)[0]
    elif linktype == 276:  # Linux cooked v2
        if n < 20:
            return None
        pos, ethertype = 20, struct.unpack_from("!H", frame, 0)[0]
    elif linktype in (101, 228, 229, 12, 14):  # raw IP
        if n < 1:
            return None
        pos, ethertype = 0, 0x0800 if frame[0] >> 4 == 4 else 0x86DD
    elif linktype in (0, 108):  # BSD loopback: 4-byte family
        if n < 4:
            return None
        family = struct.unpack_from("<I", frame, 0)[0]
        if family > 0xFFFF:
            family = struct.unpack_from(">I", frame, 0)[0]
        pos, ethertype = 4, 0x0800 if family == 2 else 0x86DD
    else:
        raise InputError(
            f"packet {index} uses link type {linktype}, which radarlab cannot parse",
            path=path,
            fix="capture on an Ethernet interface",
        )
    if ethertype == 0x0800:
        if n < pos + 20:
            return None
        ihl = (frame[pos] & 0x0F) * 4
        proto = frame[pos + 9]
        total = struct.unpack_from("!H", frame, pos + 2)[0]
        frag = struct.unpack_from("!H", frame, pos + 6)[0]
        if proto != 17:
            return None
        udp = pos + ihl
        if frag & 0x3FFF:
            dst = struct.unpack_from("!H", frame, udp + 2)[0] if frag & 0x1FFF == 0 and n >= udp + 4 else None
            if dst in (None, port):
                raise InputError(
                    f"packet {index} is an IP fragment of a UDP datagram; radarlab does not "
                    "reassemble IP fragments",
                    path=path,
                    fix="set the DCA1000 packet size below the MTU",
                )
            return None
        ip_end = pos + total
    elif ethertype == 0x86DD:
        if n < pos + 40 or frame[pos + 6] != 17:
            return None
        udp = pos + 40
        ip_end = udp + struct.unpack_from("!H", frame, pos + 4)[0]
    else:
        return None
    if n < udp + 8:
        return None
    dst = struct.unpack_from("!H", frame, udp + 2)[0]
    if dst != port:
        return None
    udp_len = struct.unpack_from("!H", frame, udp + 4)[0]
    if udp_len < 8 or udp + udp_len > max(n, ip_end) or udp_len > ip_end - udp + 1:
        raise InputError(
            f"packet {index} has a UDP length of {udp_len} bytes that does not fit its "
            f"{n - udp}-byte datagram: the capture is corrupted",
            path=path,
        )
    return udp + 8, min(udp_len - 8, n - udp - 8)


def read_dca_packets(path: str | Path, port: int = DATA_PORT) -> DcaPackets:
    """All DCA1000 data packets of a pcap/pcapng capture (others are counted and ignored).
    Raises :class:`InputError` naming the packet for a corrupted capture."""
    p = Path(path)
    data = np.memmap(p, dtype=np.uint8, mode="r") if p.stat().st_size else np.zeros(0, np.uint8)
    mv = memoryview(data)
    out = DcaPackets()
    if len(mv) < 4:
        raise InputError("too short to be a packet capture", path=p)
    magic = bytes(mv[:4])
    if magic in _PCAP_MAGIC:
        _read_pcap(mv, p, magic, out, port)
    elif magic == b"\x0a\x0d\x0d\x0a":
        _read_pcapng(mv, p, out, port)
    else:
        raise InputError(
            f"not a pcap or pcapng capture (magic {magic.hex()})",
            path=p,
            fix="record the DCA1000 stream with tcpdump/Wireshark, or pick the right --format",
        )
    return out


def _read_pcap(mv: memoryview, path: Path, magic: bytes, out: DcaPackets, port: int) -> None:
    endian, tick = _PCAP_MAGIC[magic]
    if len(mv) < 24:
        raise InputError("the pcap global header is truncated", path=path)
    linktype = struct.unpack_from(endian + "I", mv, 20)[0] & 0x0FFFFFFF
    pos, index, n = 24, 0, len(mv)
    rec = struct.Struct(endian + "IIII")
    while pos < n:
        index += 1
        if pos + 16 > n:
            raise InputError(
                f"packet {index} (record at byte {pos}) has a truncated record header: the "
                "capture is corrupted or was cut off",
                path=path,
            )
        sec, frac, caplen, origlen = rec.unpack_from(mv, pos)
        if caplen > 0x4000000 or pos + 16 + caplen > n:
            raise InputError(
                f"packet {index} (record at byte {pos}) claims {caplen} bytes but only "
                f"{n - pos - 16} remain: the capture is corrupted or was cut off",
                path=path,
            )
        frame = mv[pos + 16 : pos + 16 + caplen]
        out.add(index, frame, pos + 16, linktype, sec + frac * tick, caplen < origlen, path, port)
        pos += 16 + caplen


def _read_pcapng(mv: memoryview, path: Path, out: DcaPackets, port: int) -> None:
    pos, index, n = 0, 0, len(mv)
    endian = "<"
    interfaces: list[tuple[int, float]] = []
    while pos < n:
        if pos + 12 > n:
            raise InputError(f"pcapng block at byte {pos} is truncated", path=path)
        btype = struct.unpack_from(endian + "I", mv, pos)[0]
        if btype == 0x0A0D0D0A:
            bom = bytes(mv[pos + 8 : pos + 12])
            endian = "<" if bom == b"\x4d\x3c\x2b\x1a" else ">"
            interfaces = []
        blen = struct.unpack_from(endian + "I", mv, pos + 4)[0]
        if blen < 12 or pos + blen > n:
            raise InputError(
                f"pcapng block at byte {pos} (after packet {index}) claims {blen} bytes but "
                f"{n - pos} remain: the capture is corrupted or was cut off",
                path=path,
            )
        body = pos + 8
        if btype == 1:  # interface description
            linktype = struct.unpack_from(endian + "H", mv, body)[0]
            tick = 1e-6
            opt = body + 8
            while opt + 4 <= pos + blen - 4:
                code, olen = struct.unpack_from(endian + "HH", mv, opt)
                if code == 0:
                    break
                if code == 9 and olen >= 1:  # if_tsresol
                    r = mv[opt + 4]
                    tick = 2.0 ** -(r & 0x7F) if r & 0x80 else 10.0**-r
                opt += 4 + olen + (-olen % 4)
            interfaces.append((linktype, tick))
        elif btype in (6, 3):
            index += 1
            if btype == 6:
                iface, hi, lo, caplen, origlen = struct.unpack_from(endian + "IIIII", mv, body)
                data_at = body + 20
            else:
                iface, hi, lo = 0, 0, 0
                origlen = struct.unpack_from(endian + "I", mv, body)[0]
                caplen = min(origlen, blen - 16)
                data_at = body + 4
            if iface >= len(interfaces):
                raise InputError(
                    f"packet {index} refers to interface {iface}, which the capture never "
                    "described: the capture is corrupted",
                    path=path,
                )
            if data_at + caplen > pos + blen:
                raise InputError(
                    f"packet {index} (block at byte {pos}) claims {caplen} captured bytes in a "
                    f"{blen}-byte block: the capture is corrupted",
                    path=path,
                )
            linktype, tick = interfaces[iface]
            frame = mv[data_at : data_at + caplen]
            out.add(index, frame, data_at, linktype, ((hi << 32) | lo) * tick, caplen < origlen, path, port)
        pos += blen


def open_pcap(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open packet capture(s) of the DCA1000 data stream as a lazy ADC dataset; ``options``
    may set ``data_port`` (default 4098) besides the layout keys."""
    files = [Path(p) for p in paths]
    if not files:
        raise InputError("no capture files given")
    opts = dict(options or {})
    port = int(opts.pop("data_port", DATA_PORT))
    wf, layout, cfg = resolve_waveform_layout(files[0], waveform, Path(config) if config else None, opts)
    cols: list[list[Any]] = [[], [], [], [], []]
    times: list[float] = []
    other = 0
    for i, f in enumerate(files):
        if not f.is_file():
            raise InputError("no such file", path=f)
        pk = read_dca_packets(f, port)
        cols[0] += pk.seq
        cols[1] += pk.byte_count
        cols[2] += pk.length
        cols[3] += [i] * len(pk.seq)
        cols[4] += pk.offset
        times += pk.time_s
        other += pk.other
    if not cols[0]:
        raise InputError(
            f"the capture holds no DCA1000 data packets on UDP port {port} ({other} other packets)",
            path=files[0],
            fix="capture the card's data port (4098), not only its configuration port (4096)",
        )
    arrays = [np.asarray(c, np.int64) for c in cols]
    stream, report = stream_from_packets(files, *arrays)
    attrs = {
        "config_file": str(cfg) if cfg else "",
        "data_port": port,
        "other_packets": other,
        "capture_start_unix_s": float(min(times)),
    }
    ds = open_adc_stream(
        stream,
        path=files[0],
        waveform=wf,
        layout=layout,
        partial=partial,
        format="pcap",
        source_files=files,
        report=report,
        attrs=attrs,
        always_valid=True,
    )
    return ds.assign_coords(
        packet_time_s=(
            "frame",
            _frame_capture_times(ds, arrays[1], arrays[2], times),
            {
                "units": "s",
                "long_name": "capture time of the packet holding "
                "the frame's first byte (s since 1970; NaN where lost)",
            },
        )
    )


def _frame_capture_times(
    ds: xr.Dataset, byte_count: np.ndarray, length: np.ndarray, times: list[float]
) -> np.ndarray:
    """Capture time of the packet whose payload holds each frame's first byte."""
    order = np.argsort(byte_count, kind="stable")
    bc, ln, t = byte_count[order], length[order], np.asarray(times, float)[order]
    first = ds["frame"].values.astype(np.int64) * int(ds.attrs["frame_bytes"])
    i = np.searchsorted(bc, first, side="right") - 1
    ok = (i >= 0) & (first < bc[np.clip(i, 0, None)] + ln[np.clip(i, 0, None)])
    return np.where(ok, t[np.clip(i, 0, None)], np.nan)
