"""Receiving the DCA1000 data stream live: UDP packets -> ``adc_data_Raw_0.bin`` + a lost-ranges
sidecar, and opening such a capture with its lost chirps marked invalid.

Packets (UDP port 4098): a uint32 little-endian sequence number, a 48-bit little-endian count
of the payload bytes the card sent before this packet, then the payload. The payload of every
packet is written at its byte count in the raw file (``os.pwrite``), exactly as the DCA1000
CLI writes ``adc_data_Raw_0.bin``: a lost packet leaves zeros of its length in place, so the
bytes after it keep their offsets and the frames stay aligned; a late (out-of-order) packet
fills its hole afterwards. Frames are therefore found from the byte count alone, never from
packet boundaries.

Sidecar (``<capture stem>.lost.json``, e.g. ``adc_data_Raw_0.lost.json``; written atomically,
refreshed about once a second while receiving)::

    {"format": "radarlab-dca1000-lost", "version": 1,
     "capture": "adc_data_Raw_0.bin", "stream_bytes": 3443712,
     "packets": 2365, "lost_packets": 50, "lost_bytes": 72800,
     "duplicate_packets": 0, "out_of_order_packets": 0,
     "complete": true, "stopped_by": "idle",
     "lost": [{"first_seq": 101, "last_seq": 150, "start_byte": 145600, "stop_byte": 218400}]}

``lost`` lists the missing sequence numbers ``first_seq..last_seq`` (inclusive) and the stream
bytes ``[start_byte, stop_byte)`` they would have carried; ``complete`` is false when the
capture was cut short (full disk, error). :func:`open_live_capture` reads the capture with the
sidecar's holes as holes, so the chirps they touch are ``valid = False`` in the dataset.

Receiving (:class:`DcaReceiver`) runs in one thread that calls ``socket.recv_into`` into a
preallocated batch buffer (no per-packet allocation, no per-packet header parsing in Python:
headers of a whole batch are decoded with one numpy view) and writes each run of contiguous
payloads with one ``os.pwritev``. A large ``SO_RCVBUF`` absorbs the pauses when the chain or
the viewer holds the interpreter. ``recvmmsg`` would cut the system calls further but is not in
Python's standard library; the loopback benchmark (``benchmarks/bench_live.py``) shows the
thread keeps up with the card's rates.

Over 500 lines because the receiver, the capture writer and the loss ledger share the packet
bookkeeping.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.errors import InputError
from radarlab.io import atomic_path
from radarlab.waveform import Waveform

__all__ = [
    "DATA_PORT",
    "HEADER_BYTES",
    "LOOPBACK",
    "DcaReceiver",
    "LossLedger",
    "RawCaptureWriter",
    "chirp_valid",
    "open_live_capture",
    "read_sidecar",
    "sidecar_path",
    "write_sidecar",
]

DATA_PORT = 4098
HEADER_BYTES = 10
LOOPBACK = "127.0.0.1"
SLOT_BYTES = 9000  # the largest datagram accepted (jumbo frames); the card sends <= 1466 bytes
SIDECAR_FORMAT = "radarlab-dca1000-lost"


# --- loss accounting -------------------------------------------------------------------------
class LossLedger:
    """Which stream bytes arrived: the end of the highest packet seen and the holes below it,
    each with the sequence numbers that would have carried it. Byte counts and lengths in
    bytes."""

    def __init__(self) -> None:
        self.end = 0  # stream offset just past the highest payload received
        self.last_seq: int | None = None
        self.first_seq: int | None = None
        self.holes: list[list[int]] = []  # [start_byte, stop_byte, first_seq, last_seq]
        self.packets = 0
        self.duplicates = 0
        self.out_of_order = 0

    def add(self, seq: int, byte_count: int, length: int) -> bool:
        """Account one packet; False when it is a duplicate (its bytes are already there)."""
        self.packets += 1
        if self.first_seq is None:
            self.first_seq = seq
            if byte_count > 0:  # the card counts from the start of the recording
                self.holes.append([0, byte_count, 1, seq - 1])
        if byte_count == self.end:
            self.end += length
            self.last_seq = seq
            return True
        if byte_count > self.end:
            if self.end or self.last_seq is not None:
                prev = self.last_seq if self.last_seq is not None else seq - 1
                self.holes.append([self.end, byte_count, prev + 1, seq - 1])
            self.end = byte_count + length
            self.last_seq = seq
            return True
        # below the end: a late packet fills (part of) a hole, or a duplicate
        self.out_of_order += 1
        stop = byte_count + length
        for k, (a, b, s0, s1) in enumerate(self.holes):
            if a < stop and byte_count < b:
                parts = []
                if a < byte_count:
                    parts.append([a, byte_count, s0, seq - 1])
                if stop < b:
                    parts.append([stop, b, seq + 1, s1])
                self.holes[k : k + 1] = parts
                return True
        self.out_of_order -= 1
        self.duplicates += 1
        return False

    @property
    def lost_packets(self) -> int:
        """Sequence numbers missing below the highest received."""
        return int(sum(max(0, s1 - s0 + 1) for _, _, s0, s1 in self.holes))

    @property
    def lost_bytes(self) -> int:
        """Stream bytes missing below the end."""
        return int(sum(b - a for a, b, _, _ in self.holes))

    def hole_ranges(self) -> list[tuple[int, int]]:
        """The holes as stream byte ranges ``[a, b)``."""
        return [(a, b) for a, b, _, _ in self.holes]

    def truncate(self, end: int) -> None:
        """Forget everything at or past ``end`` (a capture cut short there)."""
        self.end = min(self.end, end)
        self.holes = [[a, min(b, end), s0, s1] for a, b, s0, s1 in self.holes if a < end]


# --- the raw file ----------------------------------------------------------------------------
class DiskFullError(OSError):
    """The capture could not be written further (no space left)."""


class RawCaptureWriter:
    """Writes payloads at their stream offsets into ``adc_data_Raw_0.bin`` (and, with
    ``rollover_bytes``, ``adc_data_Raw_1.bin`` ... of that size, as the DCA1000 CLI's size
    rollover). ``quota_bytes`` limits the stream size (a full disk, for tests)."""

    def __init__(
        self, path: str | Path, *, rollover_bytes: int | None = None, quota_bytes: int | None = None
    ):
        self.path = Path(path)
        if rollover_bytes is not None and rollover_bytes <= 0:
            raise ValueError(f"rollover_bytes must be > 0, got {rollover_bytes}")
        self.rollover_bytes = rollover_bytes
        self.quota_bytes = quota_bytes
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fds: list[int] = []
        self._n_files = 0
        self.size = 0  # stream bytes on disk (the end of the highest write)
        self._open(0)

    def file_path(self, k: int) -> Path:
        """The k-th rollover file."""
        if k == 0:
            return self.path
        name = self.path.name
        low = name.lower()
        stem = name[: low.rfind("_raw_")] if "_raw_" in low else self.path.stem
        return self.path.with_name(f"{stem}_Raw_{k}.bin")

    @property
    def files(self) -> list[Path]:
        """The capture files written so far."""
        return [self.file_path(k) for k in range(self._n_files)]

    def _open(self, k: int) -> int:
        while len(self._fds) <= k:
            p = self.file_path(len(self._fds))
            self._fds.append(os.open(p, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o666))
            self._n_files = len(self._fds)
        return self._fds[k]

    def _pieces(self, start: int, n: int) -> list[tuple[int, int, int, int]]:
        """(file index, file offset, offset into the data, length) of stream bytes [start, start+n)."""
        if self.rollover_bytes is None:
            return [(0, start, 0, n)]
        out = []
        done = 0
        while done < n:
            k, off = divmod(start + done, self.rollover_bytes)
            m = min(n - done, self.rollover_bytes - off)
            out.append((k, off, done, m))
            done += m
        return out

    def write(self, start: int, buffers: list[memoryview]) -> None:
        """Write ``buffers`` one after the other from stream offset ``start``."""
        n = sum(len(b) for b in buffers)
        if self.quota_bytes is not None and start + n > self.quota_bytes:
            raise DiskFullError(errno.ENOSPC, "no space left on device (quota)", str(self.path))
        try:
            if self.rollover_bytes is None:
                fd = self._fds[0]
                got = os.pwritev(fd, buffers, start)
                if got != n:  # a short write: the device is full
                    raise DiskFullError(errno.ENOSPC, "short write", str(self.path))
            else:
                data = memoryview(b"".join(buffers))
                for k, off, at, m in self._pieces(start, n):
                    if os.pwrite(self._open(k), data[at : at + m], off) != m:
                        raise DiskFullError(errno.ENOSPC, "short write", str(self.file_path(k)))
        except OSError as err:
            if err.errno in (errno.ENOSPC, errno.EDQUOT):
                self._cut(start)
                raise DiskFullError(errno.ENOSPC, str(err), str(self.path)) from None
            raise
        self.size = max(self.size, start + n)

    def _cut(self, start: int) -> None:
        """After a failed write at ``start``: keep the capture valid up to the last whole packet."""
        if start >= self.size:
            self.truncate(self.size)

    def truncate(self, size: int) -> None:
        """Cut the stream to ``size`` bytes."""
        self.size = min(self.size, size)
        for k, fd in enumerate(self._fds):
            first = 0 if self.rollover_bytes is None else k * self.rollover_bytes
            keep = max(0, self.size - first)
            if self.rollover_bytes is not None:
                keep = min(keep, self.rollover_bytes)
            with contextlib.suppress(OSError):
                os.ftruncate(fd, keep)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Stream bytes ``[start, stop)`` (zeros past the end) as uint8."""
        out = np.zeros(max(0, stop - start), np.uint8)
        for k, off, at, m in self._pieces(start, stop - start):
            if k >= len(self._fds):
                break
            data = os.pread(self._fds[k], m, off)
            out[at : at + len(data)] = np.frombuffer(data, np.uint8)
        return out

    def close(self) -> None:
        """Flush to disk and close the files (idempotent)."""
        for fd in self._fds:
            with contextlib.suppress(OSError):
                os.fsync(fd)
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds = []


# --- the sidecar -----------------------------------------------------------------------------
def sidecar_path(capture: str | Path) -> Path:
    """``adc_data_Raw_0.bin`` -> ``adc_data_Raw_0.lost.json`` beside it."""
    p = Path(capture)
    return p.with_name(p.stem + ".lost.json")


def write_sidecar(
    capture: str | Path, ledger: LossLedger, *, complete: bool, stopped_by: str = "", stream_bytes: int
) -> Path:
    """Write the lost-ranges sidecar of ``capture`` atomically (format in the module docstring)."""
    doc = {
        "format": SIDECAR_FORMAT,
        "version": 1,
        "capture": Path(capture).name,
        "stream_bytes": int(stream_bytes),
        "packets": int(ledger.packets),
        "lost_packets": ledger.lost_packets,
        "lost_bytes": ledger.lost_bytes,
        "duplicate_packets": int(ledger.duplicates),
        "out_of_order_packets": int(ledger.out_of_order),
        "complete": bool(complete),
        "stopped_by": stopped_by,
        "lost": [
            {"first_seq": int(s0), "last_seq": int(s1), "start_byte": int(a), "stop_byte": int(b)}
            for a, b, s0, s1 in ledger.holes
        ],
    }
    target = sidecar_path(capture)
    with atomic_path(target, suffix=".json.part") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return target


def read_sidecar(capture: str | Path) -> dict[str, Any] | None:
    """The sidecar of ``capture`` as a dict, or None when there is none."""
    p = sidecar_path(capture)
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise InputError(
            f"unreadable lost-ranges sidecar ({err})", path=p, fix="delete it or re-record"
        ) from None
    if doc.get("format") != SIDECAR_FORMAT:
        raise InputError(f"not a {SIDECAR_FORMAT} sidecar", path=p)
    return doc


def chirp_valid(
    holes: list[tuple[int, int]],
    first_frame: int,
    n_frames: int,
    frame_bytes: int,
    chirp_bytes: int,
    n_tx: int,
) -> np.ndarray:
    """(frame, loop) True where no byte of the loop's chirps falls in a hole (stream bytes)."""
    n_chirps = frame_bytes // chirp_bytes
    ok = np.ones(n_frames * n_chirps, bool)
    base = first_frame * frame_bytes
    for a, b in holes:
        lo = max(0, (a - base) // chirp_bytes)
        hi = min(n_frames * n_chirps, -(-(b - base) // chirp_bytes))
        if hi > lo:
            ok[lo:hi] = False
    return ok.reshape(n_frames, n_chirps // n_tx, n_tx).all(axis=-1)


def open_live_capture(
    path: str | Path,
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open a capture written by :class:`RawCaptureWriter` (rollover files included) with its
    sidecar: lost bytes are holes, so their chirps are ``valid = False`` and the ``lost_*``
    counts are attributes. Without a sidecar it is a plain DCA1000 file."""
    from ingest.dca1000 import open_adc_stream, resolve_waveform_layout, rollover_files
    from ingest.stream import ByteStream

    p = Path(path)
    if not p.is_file():
        raise InputError("no such file", path=p)
    doc = read_sidecar(p)
    files = rollover_files(p)
    wf, layout, cfg = resolve_waveform_layout(p, waveform, Path(config) if config else None, options)
    cat = ByteStream.concatenated(files)
    report = None
    stream = cat
    if doc is not None:
        size = min(int(doc["stream_bytes"]), cat.size)
        holes = sorted((int(h["start_byte"]), min(size, int(h["stop_byte"]))) for h in doc["lost"])
        starts, stops, pos = [], [], 0
        for a, b in holes:
            if a > pos:
                starts.append(pos)
                stops.append(a)
            pos = max(pos, b)
        if pos < size:
            starts.append(pos)
            stops.append(size)
        s = np.asarray(starts, np.int64)
        stream = ByteStream(
            [cat], s, np.asarray(stops, np.int64) - s, np.zeros(len(s), np.int64), s, size=size
        )
        report = {
            k: int(doc[k])
            for k in ("packets", "lost_packets", "lost_bytes", "duplicate_packets", "out_of_order_packets")
        }
    return open_adc_stream(
        stream,
        path=p,
        waveform=wf,
        layout=layout,
        partial=partial,
        format="dca1000",
        source_files=files,
        report=report,
        attrs={
            "config_file": str(cfg) if cfg else "",
            "capture_complete": int(doc["complete"]) if doc else 1,
        },
        always_valid=doc is not None,
    )


# --- the receiver ----------------------------------------------------------------------------
@dataclass
class ReceiverStatus:
    """What the receiver thread reports: packets and bytes so far, why it stopped."""

    packets: int = 0
    stream_bytes: int = 0
    stopped_by: str = ""
    error: str = ""
    started_at_s: float = 0.0
    first_packet_s: float | None = None
    last_packet_s: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class DcaReceiver:
    """Receive the DCA1000 data stream on ``host:port`` into ``writer`` in a thread.

    It stops on :meth:`stop`, after ``idle_stop_s`` without a packet once data has flowed
    (the end of a replay), after ``duration_s``, or when the disk is full; ``bounded`` waits
    (``timeout_s`` per receive) keep every loop responsive. ``host`` is 127.0.0.1 unless the
    caller names the interface the card sends to (192.168.33.30 on a real set-up).
    ``packets_seen`` counts datagrams as they arrive (before they are written).
    """

    def __init__(
        self,
        writer: RawCaptureWriter,
        *,
        host: str = LOOPBACK,
        port: int = DATA_PORT,
        batch: int = 256,
        rcvbuf_bytes: int = 4 << 20,
        idle_stop_s: float | None = None,
        duration_s: float | None = None,
        sidecar_interval_s: float = 1.0,
        timeout_s: float = 0.05,
    ):
        self.writer = writer
        self.ledger = LossLedger()
        self.status = ReceiverStatus()
        self.batch = int(batch)
        self.idle_stop_s = idle_stop_s
        self.duration_s = duration_s
        self.sidecar_interval_s = sidecar_interval_s
        self.timeout_s = timeout_s
        self.packets_seen = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._done = threading.Event()
        self._buf = np.zeros((self.batch, SLOT_BYTES), np.uint8)
        self._views = [memoryview(self._buf[i]) for i in range(self.batch)]
        self._lens = np.zeros(self.batch, np.int64)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(rcvbuf_bytes))
            self.sock.bind((host, int(port)))
        except OSError as err:
            self.sock.close()
            raise InputError(
                f"cannot listen on UDP {host}:{port} ({err.strerror})",
                fix="stop the other program on that port or pass another --port",
            ) from None
        self.address = self.sock.getsockname()
        self.sock.settimeout(timeout_s)
        self.rcvbuf_bytes = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        self._thread = threading.Thread(target=self._run, name="radarlab-dca-receiver", daemon=True)

    # public ---------------------------------------------------------------------------------
    def start(self) -> DcaReceiver:
        """Start the receiving thread."""
        self.status.started_at_s = time.monotonic()
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 10.0) -> ReceiverStatus:
        """Ask the thread to stop, wait for it (bounded), close the socket and the files and
        write the final sidecar; returns the status."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        self._finish()
        return self.status

    @property
    def running(self) -> bool:
        """True while the thread receives."""
        return self._thread.is_alive() and not self._done.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the thread to end by itself; True if it has."""
        return self._done.wait(timeout_s)

    def snapshot(self) -> tuple[int, list[tuple[int, int]]]:
        """(stream bytes written, holes) as of the last written batch."""
        with self._lock:
            return self.ledger.end, self.ledger.hole_ranges()

    def read(self, start: int, stop: int) -> np.ndarray:
        """Stream bytes from the capture on disk (zeros where not received)."""
        return self.writer.read(start, stop)

    # thread ---------------------------------------------------------------------------------
    def _flush(self, n: int) -> None:
        if n == 0:
            return
        rows = self._buf[:n]
        seq = rows[:, 0:4].copy().view("<u4").ravel().astype(np.int64)
        bc8 = np.zeros((n, 8), np.uint8)
        bc8[:, :6] = rows[:, 4:10]
        bc = bc8.view("<u8").ravel().astype(np.int64)
        lengths = self._lens[:n] - HEADER_BYTES
        run_start, run_bufs, run_end = -1, [], -1
        try:
            with self._lock:
                for i in range(n):
                    ln = int(lengths[i])
                    if ln < 0:
                        self.status.extra["short_datagrams"] = self.status.extra.get("short_datagrams", 0) + 1
                        continue
                    b = int(bc[i])
                    if not self.ledger.add(int(seq[i]), b, ln):
                        continue
                    view = self._views[i][HEADER_BYTES : HEADER_BYTES + ln]
                    if b == run_end:
                        run_bufs.append(view)
                        run_end += ln
                    else:
                        if run_bufs:
                            self.writer.write(run_start, run_bufs)
                        run_start, run_bufs, run_end = b, [view], b + ln
                if run_bufs:
                    self.writer.write(run_start, run_bufs)
        except DiskFullError:
            with self._lock:
                self.ledger.truncate(self.writer.size)
            self.status.stopped_by = "disk full"
            self._stop.set()
        self.status.packets = self.ledger.packets
        self.status.stream_bytes = self.ledger.end

    def _run(self) -> None:
        sock, views, lens = self.sock, self._views, self._lens
        i = 0
        last_sidecar = time.monotonic()
        try:
            while not self._stop.is_set():
                try:
                    lens[i] = sock.recv_into(views[i], SLOT_BYTES)
                except TimeoutError:
                    now = time.monotonic()
                    self._flush(i)
                    i = 0
                    if self._should_stop(now):
                        break
                    continue
                self.packets_seen += 1
                i += 1
                if i == self.batch:
                    self._flush(i)
                    i = 0
                    now = time.monotonic()
                    self.status.last_packet_s = now
                    if self.status.first_packet_s is None:
                        self.status.first_packet_s = now
                    if self._should_stop(now):
                        break
                    if now - last_sidecar >= self.sidecar_interval_s:
                        self._write_sidecar(complete=True)
                        last_sidecar = now
                elif self.status.first_packet_s is None:
                    self.status.first_packet_s = self.status.last_packet_s = time.monotonic()
                elif i == 1:
                    self.status.last_packet_s = time.monotonic()
            self._flush(i)
            i = 0
            self._drain()
        except Exception as err:  # reported, never left hanging in a thread
            self.status.error = f"{type(err).__name__}: {err}"
            self.status.stopped_by = self.status.stopped_by or "error"
        finally:
            self._done.set()

    def _should_stop(self, now: float) -> bool:
        if self.duration_s is not None and now - self.status.started_at_s >= self.duration_s:
            self.status.stopped_by = self.status.stopped_by or "duration"
            return True
        last = self.status.last_packet_s
        if self.idle_stop_s is not None and last is not None and now - last >= self.idle_stop_s:
            self.status.stopped_by = self.status.stopped_by or "idle"
            return True
        return self._stop.is_set()

    def _drain(self) -> None:
        """What the kernel still holds after a stop (bounded: one buffer's worth)."""
        if self.status.stopped_by == "disk full":
            return
        self.sock.setblocking(False)
        for _ in range(max(1, self.rcvbuf_bytes // 1024 // self.batch + 1)):
            n = 0
            while n < self.batch:
                try:
                    self._lens[n] = self.sock.recv_into(self._views[n], SLOT_BYTES)
                except (BlockingIOError, InterruptedError):
                    break
                n += 1
            self._flush(n)
            if n < self.batch:
                return

    def _write_sidecar(self, complete: bool) -> None:
        with self._lock:
            write_sidecar(
                self.writer.path,
                self.ledger,
                complete=complete,
                stopped_by=self.status.stopped_by,
                stream_bytes=self.ledger.end,
            )

    def _finish(self) -> None:
        if getattr(self, "_finished", False):
            return
        self._finished = True
        if not self.status.stopped_by:
            self.status.stopped_by = "stopped"
        with contextlib.suppress(OSError):
            self.sock.close()
        complete = self.status.stopped_by not in ("disk full", "error") and not self.status.error
        if self.writer.size > self.ledger.end:
            self.writer.truncate(self.ledger.end)
        self.writer.close()
        self._write_sidecar(complete=complete)
        self.status.packets = self.ledger.packets
        self.status.stream_bytes = self.ledger.end
