"""A byte stream assembled from pieces of files, read lazily (pread; memory maps for header scans).

A DCA1000 recording is one logical stream of bytes: a single file, size-rollover files
(``*_Raw_0.bin``, ``*_Raw_1.bin`` ...) read one after the other, the payloads of packets kept in
a file with their headers, or the UDP payloads of a packet capture. A :class:`ByteStream` maps
stream offsets to ``(file, file offset, length)`` segments; bytes no segment covers (lost
packets) read as zeros and are reported by :meth:`ByteStream.holes`. Files are opened
read-only and only the requested ranges are read (``pread``), so a 20 GB capture costs nothing
until read and reading it block by block keeps memory bounded.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["MAX_HOLE_FACTOR", "ByteStream", "stream_from_packets"]

#: the bytes of lost packets (holes after the first packet received) may be at most this many
#: times the bytes received; a byte count beyond that is a corrupted header, not packet loss
MAX_HOLE_FACTOR = 4


class ByteStream:
    """Stream offsets -> file segments. ``starts``/``lengths`` are stream offsets and sizes,
    ``file_index``/``file_offsets`` where each segment's bytes live; segments are sorted by
    stream offset and do not overlap."""

    def __init__(
        self,
        paths: Sequence[str | Path | ByteStream],
        starts: np.ndarray,
        lengths: np.ndarray,
        file_index: np.ndarray,
        file_offsets: np.ndarray,
        size: int | None = None,
    ):
        # a source is a file, or another stream (packets laid over concatenated rollover files)
        self.paths = [p if isinstance(p, ByteStream) else Path(p) for p in paths]
        order = np.argsort(starts, kind="stable")
        self.starts = np.asarray(starts, np.int64)[order]
        self.lengths = np.asarray(lengths, np.int64)[order]
        self.file_index = np.asarray(file_index, np.int64)[order]
        self.file_offsets = np.asarray(file_offsets, np.int64)[order]
        self.ends = self.starts + self.lengths
        data_end = int(self.ends.max()) if len(self.ends) else 0
        self.size = data_end if size is None else int(size)
        self._maps: dict[int, np.memmap] = {}

    # memory maps are re-opened after unpickling (dask workers), never pickled with their data
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_maps"] = {}
        return state

    @classmethod
    def concatenated(cls, paths: Sequence[str | Path]) -> ByteStream:
        """The files one after the other (size rollover files read as one stream)."""
        sizes = np.array([Path(p).stat().st_size for p in paths], np.int64)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        keep = sizes > 0
        return cls(
            paths,
            starts[keep],
            sizes[keep],
            np.arange(len(paths))[keep],
            np.zeros(int(keep.sum()), np.int64),
            size=int(sizes.sum()),
        )

    def _source(self, i: int, offset: int, n: int) -> np.ndarray:
        """``n`` bytes of source ``i`` from ``offset``, read with ``pread`` so that only the
        block asked for occupies memory (no mapped pages pile up over a long file)."""
        src = self.paths[i]
        if isinstance(src, ByteStream):
            return src.read(offset, offset + n)
        # opened per read (a few microseconds against a frame block's read): no descriptor
        # outlives the call, whoever forgets to close the dataset
        with open(src, "rb", buffering=0) as fh:
            data = os.pread(fh.fileno(), n, offset)
            if len(data) < n:
                parts = [data]
                got = len(data)
                while got < n:
                    more = os.pread(fh.fileno(), n - got, offset + got)
                    if not more:
                        break
                    parts.append(more)
                    got += len(more)
                data = b"".join(parts)
        return np.frombuffer(data, np.uint8)

    def _map(self, i: int) -> np.memmap:
        m = self._maps.get(i)
        if m is None:
            m = np.memmap(self.paths[i], dtype=np.uint8, mode="r")
            self._maps[i] = m
        return m

    @property
    def contiguous(self) -> bool:
        """True if the stream has no holes and lives in one file."""
        return len(self.starts) == 1 and self.starts[0] == 0

    def read(self, start: int, stop: int) -> np.ndarray:
        """Bytes ``[start, stop)`` as a uint8 array (a read-only view of the memory map where
        one segment covers them; zeros where no segment does)."""
        start, stop = int(start), int(stop)
        if stop <= start:
            return np.zeros(0, np.uint8)
        i0 = int(np.searchsorted(self.ends, start, side="right"))
        if i0 < len(self.starts) and self.starts[i0] <= start and self.ends[i0] >= stop:
            off = int(self.file_offsets[i0] + start - self.starts[i0])
            return self._source(int(self.file_index[i0]), off, stop - start)
        out = np.zeros(stop - start, np.uint8)
        i1 = int(np.searchsorted(self.starts, stop, side="left"))
        for i in range(i0, i1):
            a = max(start, int(self.starts[i]))
            b = min(stop, int(self.ends[i]))
            if b <= a:
                continue
            off = int(self.file_offsets[i] + a - self.starts[i])
            out[a - start : b - start] = self._source(int(self.file_index[i]), off, b - a)
        return out

    def gather(self, positions: np.ndarray, width: int, block: int = 1 << 20) -> np.ndarray:
        """``width`` bytes at each stream position, as a (n, width) uint8 array (vectorised
        per file; rows that straddle two segments are read one by one)."""
        positions = np.asarray(positions, np.int64)
        out = np.zeros((len(positions), width), np.uint8)
        done = np.zeros(len(positions), bool)
        for i in range(len(self.starts)):
            src = self.paths[int(self.file_index[i])]
            if isinstance(src, ByteStream):
                continue
            inside = np.nonzero((positions >= self.starts[i]) & (positions + width <= self.ends[i]))[0]
            mm = self._map(int(self.file_index[i]))
            for b0 in range(0, len(inside), block):
                rows = inside[b0 : b0 + block]
                offs = positions[rows] - self.starts[i] + self.file_offsets[i]
                for j in range(width):
                    out[rows, j] = mm[offs + j]
            done[inside] = True
        for k in np.nonzero(~done)[0]:
            out[k] = self.read(int(positions[k]), int(positions[k]) + width)
        return out

    def holes(self, stop: int | None = None) -> list[tuple[int, int]]:
        """Stream ranges ``[a, b)`` below ``stop`` (default: the stream size) that no segment covers."""
        stop = self.size if stop is None else int(stop)
        out: list[tuple[int, int]] = []
        pos = 0
        # vectorised gap search: a gap precedes segment i where its start exceeds the running end
        if len(self.starts):
            run_end = np.maximum.accumulate(self.ends)
            prev_end = np.concatenate([[0], run_end[:-1]])
            gaps = np.nonzero(self.starts > prev_end)[0]
            for i in gaps:
                a, b = int(prev_end[i]), int(self.starts[i])
                if a < stop:
                    out.append((a, min(b, stop)))
            pos = int(run_end[-1])
        if pos < stop:
            out.append((pos, stop))
        return out


def stream_from_packets(
    paths: Sequence[str | Path],
    seq: np.ndarray,
    byte_count: np.ndarray,
    length: np.ndarray,
    file_index: np.ndarray,
    file_offset: np.ndarray,
    *,
    name: str | Path | None = None,
) -> tuple[ByteStream, dict[str, int]]:
    """Reassemble DCA1000 packets by their byte count (the 48-bit count of payload bytes sent
    before each packet), not by their order or by assuming frames align to packets.

    Duplicates (same byte count) are kept once; out-of-order packets land where their byte
    count says; bytes of lost packets are holes that read as zeros. Returns the stream and a
    report: ``packets``, ``lost_packets`` (gaps in the sequence numbers), ``lost_bytes``,
    ``out_of_order_packets``, ``duplicate_packets``.

    Bytes missing before the first packet are a capture that began late and cost nothing; the
    holes after it may total at most :data:`MAX_HOLE_FACTOR` times the bytes received, else the
    capture is refused (a corrupted byte count would otherwise claim terabytes of zeros).
    ``name`` is the file named in that error (default: the first path).
    """
    seq = np.asarray(seq, np.int64)
    bc = np.asarray(byte_count, np.int64)
    length = np.asarray(length, np.int64)
    n = len(seq)
    out_of_order = int(np.count_nonzero(np.diff(bc) < 0)) if n > 1 else 0
    order = np.argsort(bc, kind="stable")
    bc_s = bc[order]
    keep = np.ones(n, bool)
    if n > 1:
        keep[1:] = bc_s[1:] != bc_s[:-1]
    sel = order[keep]
    duplicates = n - len(sel)
    # overlapping packets that are not exact duplicates: trim the later one's start
    starts = bc[sel]
    lengths = length[sel]
    offs = np.asarray(file_offset, np.int64)[sel]
    if len(starts) > 1:
        prev_end = np.concatenate([[starts[0]], np.maximum.accumulate(starts + lengths)[:-1]])
        cut = np.clip(prev_end - starts, 0, None)
        cut[0] = 0
        starts, offs, lengths = starts + cut, offs + cut, np.clip(lengths - cut, 0, None)
    _check_holes(starts, lengths, seq[sel], name if name is not None else _first_path(paths))
    stream = ByteStream(paths, starts, lengths, np.asarray(file_index, np.int64)[sel], offs)
    useq = np.unique(seq)
    lost_packets = int(useq[-1] - useq[0] + 1 - len(useq)) if len(useq) else 0
    lost_bytes = sum(b - a for a, b in stream.holes())
    report = {
        "packets": int(n),
        "lost_packets": lost_packets,
        "lost_bytes": int(lost_bytes),
        "out_of_order_packets": out_of_order,
        "duplicate_packets": int(duplicates),
    }
    return stream, report


def _first_path(paths: Sequence[str | Path | ByteStream]) -> Path | None:
    """The first file behind ``paths`` (through nested streams)."""
    for p in paths:
        if isinstance(p, ByteStream):
            return _first_path(p.paths)
        return Path(p)
    return None


def _check_holes(starts: np.ndarray, lengths: np.ndarray, seq: np.ndarray, name: str | Path | None) -> None:
    """Refuse packets whose byte counts leave more than ``MAX_HOLE_FACTOR`` x the received
    bytes unfilled after the first packet (``starts`` sorted, ``seq`` their sequence numbers)."""
    from radarlab.errors import InputError

    if len(starts) < 2:
        return
    received = int(lengths.sum())
    ends = starts + lengths
    run_end = np.maximum.accumulate(ends)
    gaps = np.clip(starts[1:] - run_end[:-1], 0, None)
    holes = int(gaps.sum())
    if holes <= MAX_HOLE_FACTOR * max(received, 1):
        return
    k = int(np.argmax(gaps)) + 1
    raise InputError(
        f"packet with sequence number {int(seq[k])} claims byte count {int(starts[k])}, "
        f"{int(gaps[k - 1])} bytes past the data before it: the lost bytes would be "
        f"{holes / max(received, 1):.3g}x the {received} bytes received (at most "
        f"{MAX_HOLE_FACTOR}x is taken for packet loss); the packet header is corrupted",
        path=name,
        fix="the recording cannot be reassembled by byte count; re-record, or cut the "
        "capture before the corrupted packet",
    )
