"""Replaying a capture as the DCA1000's UDP data stream (what ``radarlab replay`` sends).

Any capture radarlab reads as raw ADC bytes is a source: a DCA1000 ``.bin`` (with its
rollover files; a file that keeps packet headers is reassembled first), a packet capture
(``.pcap``/``.pcapng``: its data packets are sent as captured, same sequence numbers, byte
counts and payloads, so a capture with losses replays its losses; likewise a ``.bin`` that
keeps the card's packet headers), or a session whose recording is one of those. A plain
``.bin`` is packetised into 1456-byte payloads (the card's default) with sequence numbers from
1 and byte counts from 0.

Pacing: packet ``i`` leaves at ``t0 + byte_count_i / (rate * bytes_per_s)`` where
``bytes_per_s`` is the frame size times the frame rate of the capture's waveform (its real
rate); ``rate=None`` sends as fast as the socket takes them. ``drop_p`` loses each packet
with that probability (a seeded :class:`numpy.random.Generator`), ``drop`` loses the given
packet indices. ``window``/``acked`` let a caller hold the sender until the receiver has
counted what was sent (flow control for tests: the kernel then never drops on loopback).
Only loopback destinations are accepted.
"""

from __future__ import annotations

import ipaddress
import socket
import struct
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radarlab.errors import InputError

__all__ = ["ReplayReport", "ReplaySource", "load_replay_source", "parse_destination", "replay"]

DEFAULT_PAYLOAD_BYTES = 1456


@dataclass
class ReplaySource:
    """Packets to send: sequence numbers, byte counts and payloads (bytes), with the real
    stream rate (bytes/s; None when the waveform is unknown) and the frame size (bytes)."""

    seq: np.ndarray
    byte_count: np.ndarray
    payloads: list[bytes]
    bytes_per_s: float | None
    frame_bytes: int | None
    frame_rate_hz: float | None
    path: Path
    kind: str

    @property
    def n_packets(self) -> int:
        """How many packets."""
        return len(self.payloads)

    def payload_stream(self) -> bytes:
        """The payload bytes laid at their byte counts (zeros where the source lost packets)."""
        end = int(max((b + len(p) for b, p in zip(self.byte_count, self.payloads)), default=0))
        out = bytearray(end)
        for b, p in zip(self.byte_count, self.payloads):
            out[int(b) : int(b) + len(p)] = p
        return bytes(out)


def _packetize(data: bytes, payload_bytes: int) -> tuple[np.ndarray, np.ndarray, list[bytes]]:
    offsets = np.arange(0, len(data), payload_bytes, dtype=np.int64)
    payloads = [data[o : o + payload_bytes] for o in offsets]
    return np.arange(1, len(offsets) + 1, dtype=np.int64), offsets, payloads


def _rate(path: Path, config: Path | None, options: Mapping[str, Any] | None, waveform: Any = None):
    from ingest.dca1000 import resolve_waveform_layout

    try:
        wf, layout, _ = resolve_waveform_layout(path, waveform, config, options)
    except InputError:
        return None, None, None
    fb = layout.chirp_bytes(wf.n_samples) * wf.n_chirps
    return fb * wf.frame_rate_hz, fb, wf.frame_rate_hz


def load_replay_source(
    path: str | Path,
    *,
    config: str | Path | None = None,
    options: Mapping[str, Any] | None = None,
    payload_bytes: int = DEFAULT_PAYLOAD_BYTES,
) -> ReplaySource:
    """The packets of a capture (see the module docstring)."""
    from ingest.dca1000 import rollover_files
    from ingest.manifest import is_session, load_session
    from ingest.pcap import read_dca_packets

    p = Path(path)
    if not p.exists():
        raise InputError("no such file or folder", path=p)
    waveform = None
    opts = dict(options or {})
    cfg = Path(config) if config else None
    if is_session(p):
        session = load_session(p)
        rec = session.recording
        if rec is None or rec.format not in ("dca1000", "pcap"):
            raise InputError(
                "the session's recording is not a DCA1000 capture or a packet capture",
                path=session.manifest,
                fix="replay a session whose [recording] format is dca1000 or pcap",
            )
        p = rec.files[0]
        cfg = cfg or rec.waveform_file
        waveform = session.waveform
        opts = {**dict(rec.options), **opts}
    suffix = p.suffix.lower()
    layout_opts = dict(opts.pop("layout", {}) or {})
    port = int(opts.pop("data_port", 4098))
    if suffix in (".pcap", ".pcapng", ".cap"):
        pk = read_dca_packets(p, port)
        if not pk.seq:
            raise InputError(
                f"the capture holds no DCA1000 data packets on UDP port {port}",
                path=p,
                fix="replay a capture of the card's data port (4098)",
            )
        raw = p.read_bytes()
        payloads = [raw[o : o + n] for o, n in zip(pk.offset, pk.length)]
        seq = np.asarray(pk.seq, np.int64)
        bc = np.asarray(pk.byte_count, np.int64)
        kind = "pcap"
    elif suffix == ".bin":
        from ingest.dca1000 import _packets_in_stream, detect_packet_headers
        from ingest.stream import ByteStream

        files = rollover_files(p)
        header_payload = (
            None if layout_opts.get("packet_headers") == "no" else detect_packet_headers(files[0])
        )
        cat = ByteStream.concatenated(files)
        if header_payload is not None:  # a dump that keeps the card's headers: its own packets
            seq, bc, lengths, _, offsets = _packets_in_stream(cat, header_payload, files[0])
            payloads = [cat.read(int(o), int(o) + int(n)).tobytes() for o, n in zip(offsets, lengths)]
        else:
            seq, bc, payloads = _packetize(cat.read(0, cat.size).tobytes(), payload_bytes)
        kind = "dca1000"
    else:
        raise InputError(
            f"cannot replay a {suffix or 'suffix-less'} file",
            path=p,
            fix="replay a DCA1000 .bin, a .pcap/.pcapng of the card's stream or a session of one",
        )
    bps, fb, fr = _rate(p, cfg, {"layout": layout_opts, **opts} if layout_opts else opts, waveform)
    return ReplaySource(seq, bc, payloads, bps, fb, fr, p, kind)


def parse_destination(text: str) -> tuple[str, int]:
    """``"127.0.0.1:4098"`` -> (host, port); only loopback addresses are accepted."""
    host, _, port = text.rpartition(":")
    try:
        port_n = int(port)
        addr = ipaddress.ip_address(host.strip("[]") or "127.0.0.1")
    except ValueError:
        raise InputError(f"--to {text!r} is not HOST:PORT", fix="e.g. --to 127.0.0.1:4098") from None
    if not addr.is_loopback:
        raise InputError(
            f"--to {text!r} is not a loopback address: replay sends on this machine only",
            fix="use --to 127.0.0.1:4098",
        )
    if not 0 < port_n < 65536:
        raise InputError(f"--to {text!r}: port must be 1..65535")
    return str(addr), port_n


@dataclass
class ReplayReport:
    """What was sent: packets, dropped packet indices, payload bytes, elapsed seconds."""

    sent: int = 0
    dropped: list[int] = field(default_factory=list)
    payload_bytes: int = 0
    elapsed_s: float = 0.0
    rate: float | None = None

    @property
    def payload_rate_bytes_per_s(self) -> float:
        """Payload bytes sent per second of the run."""
        return self.payload_bytes / self.elapsed_s if self.elapsed_s > 0 else float("nan")


def drop_indices(n_packets: int, drop_p: float, seed: int | None) -> set[int]:
    """Packet indices lost with probability ``drop_p`` each (seeded Generator)."""
    if not 0.0 <= drop_p < 1.0:
        raise InputError(f"--drop {drop_p} must be a probability in [0, 1)")
    if drop_p == 0.0:
        return set()
    rng = np.random.default_rng(seed)
    return set(np.nonzero(rng.random(n_packets) < drop_p)[0].tolist())


def replay(
    source: ReplaySource,
    destination: tuple[str, int],
    *,
    rate: float | None = 1.0,
    drop_p: float = 0.0,
    drop: Iterable[int] = (),
    seed: int | None = 0,
    window: int | None = None,
    acked: Callable[[], int] | None = None,
    ack_timeout_s: float = 10.0,
    bytes_per_s: float | None = None,
    stop: Callable[[], bool] | None = None,
    sndbuf_bytes: int = 4 << 20,
) -> ReplayReport:
    """Send ``source``'s packets to ``destination`` (loopback) as DCA1000 datagrams.

    ``rate`` multiplies the real rate (``bytes_per_s`` overrides the source's); None sends
    unpaced. With ``window`` and ``acked``, at most ``window`` packets are in flight: the
    sender waits (up to ``ack_timeout_s``, then raises) until ``acked()`` has counted them.
    ``stop()`` returning True ends the replay early.
    """
    host, port = destination
    if not ipaddress.ip_address(host).is_loopback:
        raise InputError(f"{host} is not a loopback address: replay sends on this machine only")
    lost = set(drop) | drop_indices(source.n_packets, drop_p, seed)
    bps = bytes_per_s or source.bytes_per_s
    if rate is not None and bps is None:
        raise InputError(
            "the capture's frame rate is unknown, so it cannot be replayed at its real rate",
            path=source.path,
            fix="pass --config profile.cfg, or --rate max",
        )
    report = ReplayReport(dropped=sorted(lost), rate=rate)
    speed = None if rate is None else float(rate) * float(bps)  # type: ignore[arg-type]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, int(sndbuf_bytes))
        sock.connect((host, port))
        t0 = time.monotonic()
        base_bc = int(source.byte_count[0]) if source.n_packets else 0
        pack = struct.Struct("<I").pack
        stopped = False
        for i in range(source.n_packets):
            if stop is not None and i % 64 == 0 and stop():
                break
            if i in lost:
                continue
            b = int(source.byte_count[i])
            if speed is not None and i % 8 == 0:
                ahead = t0 + (b - base_bc) / speed - time.monotonic()
                if ahead > 0:
                    time.sleep(min(ahead, 0.05))
            if window is not None and acked is not None and report.sent - acked() >= window:
                deadline = time.monotonic() + ack_timeout_s
                while report.sent - acked() >= window // 2:
                    if stop is not None and stop():
                        stopped = True
                        break
                    if time.monotonic() > deadline:
                        raise RuntimeError(
                            f"the receiver counted {acked()} of {report.sent} packets "
                            f"within {ack_timeout_s} s"
                        )
                    time.sleep(0.0005)
                if stopped:
                    break
            payload = source.payloads[i]
            header = pack(int(source.seq[i]) & 0xFFFFFFFF) + b.to_bytes(6, "little")
            for _attempt in range(2000):  # bounded: about 1 s of a full buffer or no listener
                try:
                    sock.send(header + payload)
                    break
                except (BlockingIOError, ConnectionRefusedError):
                    time.sleep(0.0005)  # nobody listening yet / buffer full: the datagram is resent
            else:
                raise RuntimeError(f"{host}:{port} refused packet {i} for 1 s: is the receiver running?")
            report.sent += 1
            report.payload_bytes += len(payload)
        report.elapsed_s = time.monotonic() - t0
    finally:
        sock.close()
    return report
