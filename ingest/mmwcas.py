"""TI MMWCAS 4-chip cascade captures (``master_0000_data.bin``, ``slave1_0000_data.bin`` ...
``slave3``, each with an ``_idx.bin`` index) as lazy ADC datasets.

Each device file holds, frame after frame, ``n_loops`` loops of ``n_tx`` chirps (TDM-MIMO over
up to 12 TX), each chirp ``n_samples`` samples of the device's 4 RX as I,Q int16 pairs (TI's
``readBinFile``: per sample RX0 I,Q .. RX3 I,Q). The 16 receivers are numbered by device
(master RX0-3 = 0-3, slave1 = 4-7, slave2 = 8-11, slave3 = 12-15) and the virtual array is
assembled in TI's documented processing order ``RxForMIMOProcess`` (one-based
13..16 1..4 9..12 5..8), i.e. :data:`MMWCAS_RX_ORDER`; channel = tx slot * 16 + position.

The index file (TI ``getValidNumFrames``) starts with a 24-byte header: uint32 tag, version,
flags, number of frames, then uint64 data file size; then one 48-byte record per frame
(uint16 tag, version; uint32 flags; uint16 width, height; 4 x uint32 pitch/meta size;
uint32 size; uint64 timestamp; uint64 offset). Frames are read at their offsets. Several
capture sets (``_0000``, ``_0001`` ...) are one recording.

Timestamp unit: TI's struct comment says nanoseconds, while user tools that checked the
frame times against the wall clock (the RWU-RADAR repack scripts) read them as
microseconds. The unit is therefore taken from the recording: of ns and us, the one whose
median frame interval is nearer (in ratio) to the configured frame period 1 / frame_rate_hz;
``options={"timestamp_unit": "us" | "ns"}`` states it instead. When the chosen unit's interval
is more than 20 % from the configured period, the frame times are still taken from the index,
and the dataset's ``frame_time_source`` attribute says so.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.adclayout import Layout, decode_chirps
from ingest.dca1000 import _layout_options, size_diagnosis
from ingest.lazy import lazy_variable
from ingest.stream import ByteStream
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["DEVICE_NAMES", "MMWCAS_RX_ORDER", "open_mmwcas", "read_idx"]

DEVICE_NAMES = ("master", "slave1", "slave2", "slave3")
#: TI's RxForMIMOProcess (zero-based): the device RX numbers in virtual-array order
MMWCAS_RX_ORDER = (12, 13, 14, 15, 0, 1, 2, 3, 8, 9, 10, 11, 4, 5, 6, 7)
_IDX_HEADER = np.dtype(
    [("tag", "<u4"), ("version", "<u4"), ("flags", "<u4"), ("num_idx", "<u4"), ("data_file_size", "<u8")]
)
_IDX_RECORD = np.dtype(
    [
        ("tag", "<u2"),
        ("version", "<u2"),
        ("flags", "<u4"),
        ("width", "<u2"),
        ("height", "<u2"),
        ("pitch", "<u4", (4,)),
        ("size", "<u4"),
        ("timestamp", "<u8"),
        ("offset", "<u8"),
    ]
)
#: seconds per timestamp tick
TIMESTAMP_UNITS = {"us": 1e-6, "ns": 1e-9}
_NAME_RE = re.compile(r"^(master|slave[123])_(\d+)_(data|idx)\.bin$", re.IGNORECASE)


def read_idx(path: str | Path) -> tuple[np.ndarray, int]:
    """The per-frame records of a cascade index file and the data file size it states."""
    p = Path(path)
    raw = p.read_bytes()
    if len(raw) < _IDX_HEADER.itemsize:
        raise InputError(
            f"an index file needs a {_IDX_HEADER.itemsize}-byte header, it has {len(raw)} bytes", path=p
        )
    head = np.frombuffer(raw, _IDX_HEADER, count=1)[0]
    n = int(head["num_idx"])
    need = _IDX_HEADER.itemsize + n * _IDX_RECORD.itemsize
    if len(raw) < need:
        raise InputError(
            f"the index header lists {n} frames ({need} bytes) but the file has {len(raw)} bytes", path=p
        )
    recs = np.frombuffer(raw, _IDX_RECORD, count=n, offset=_IDX_HEADER.itemsize)
    stored = np.nonzero(recs["size"] > 0)[0]
    off = recs["offset"][stored].astype(np.int64)
    if len(off) > 1:
        step = np.diff(off)
        back = np.nonzero(step < recs["size"][stored[:-1]].astype(np.int64))[0]
        if len(back):
            k = int(back[0])
            i, j = int(stored[k]), int(stored[k + 1])
            word = "repeats" if off[k + 1] == off[k] else "overlaps"
            raise InputError(
                f"frame {j} of the index {word} frame {i} (data offsets {int(off[k])} and "
                f"{int(off[k + 1])}, frames of {int(recs['size'][i])} bytes): a frame would be "
                "read twice",
                path=p,
                fix="the index file is corrupted; re-export the capture",
            )
    return recs, int(head["data_file_size"])


def _capture_sets(paths: Sequence[Path]) -> list[dict[str, Path]]:
    """{device: data file} per capture index, from any of the cascade's files or folder."""
    folders = {p if p.is_dir() else p.parent for p in paths}
    indices: set[str] = set()
    for p in paths:
        m = _NAME_RE.match(p.name)
        if m:
            indices.add(m.group(2))
    out = []
    for folder in sorted(folders):
        if not indices:
            indices = {m.group(2) for f in folder.iterdir() if (m := _NAME_RE.match(f.name))}
        for idx in sorted(indices):
            files = {d: folder / f"{d}_{idx}_data.bin" for d in DEVICE_NAMES}
            missing = [f.name for f in files.values() if not f.exists()]
            missing += [
                f.name.replace("_data", "_idx")
                for f in files.values()
                if not f.with_name(f.name.replace("_data", "_idx")).exists()
            ]
            if missing:
                raise InputError(
                    f"the cascade capture {idx} lacks {', '.join(missing)}",
                    path=folder,
                    fix="copy all four devices' _data.bin and _idx.bin files",
                )
            out.append(files)
    if not out:
        raise InputError("no MMWCAS capture files (master_0000_data.bin ...)", path=next(iter(folders)))
    return out


@dataclass
class MmwcasReader:
    """Decodes frames of the four device files into (frame, loop, tx*16, sample)."""

    streams: list[list[ByteStream]]  # [capture set][device]
    offsets: list[np.ndarray]  # per capture set: frame offsets (same for the 4 devices)
    layout: Layout
    n_samples: int
    n_chirps: int
    n_tx: int
    rx_order: tuple[int, ...]

    @property
    def frame_bytes(self) -> int:
        return self.layout.chirp_bytes(self.n_samples) * self.n_chirps

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (sum(len(o) for o in self.offsets), self.n_chirps // self.n_tx, self.n_tx * 16, self.n_samples)

    def _locate(self, f: int) -> tuple[int, int]:
        for s, off in enumerate(self.offsets):
            if f < len(off):
                return s, f
            f -= len(off)
        raise IndexError(f)

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        n = stop - start
        fb = self.frame_bytes
        dev = np.empty((n, self.n_chirps, 16, self.n_samples), np.complex64)
        for k in range(n):
            s, f = self._locate(start + k)
            off = int(self.offsets[s][f])
            for d in range(4):
                raw = self.streams[s][d].read(off, off + fb)
                if raw.shape[0] < fb:
                    raw = np.concatenate([raw, np.zeros(fb - raw.shape[0], np.uint8)])
                decode_chirps(
                    raw.view(np.int16).reshape(self.n_chirps, -1),
                    self.layout,
                    self.n_samples,
                    out=dev[k, :, 4 * d : 4 * d + 4],
                )
        out = dev[:, :, list(self.rx_order)]
        n_loops = self.n_chirps // self.n_tx
        return out.reshape(n, n_loops, self.n_tx, 16, self.n_samples).reshape(n, n_loops, -1, self.n_samples)


def open_mmwcas(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open a cascade capture (any of its files, or its folder) as a lazy ADC dataset.

    The waveform gives samples, chirps per loop (``n_tx``) and loops; a configuration file
    (Studio .json/.lua) may state it instead. Layout options: ``iq_order``, ``offset_binary``,
    ``tx_order`` (the TX fired by each chirp of a loop, default 0..n_tx-1), ``rx_order``
    (default :data:`MMWCAS_RX_ORDER`). ``partial`` keeps frames the index lists but the data
    file holds only in part (their missing chirps marked invalid).
    """
    from ingest.tiprofile import read_waveform_config

    files = [Path(p) for p in paths]
    if not files:
        raise InputError("no cascade files given")
    sets = _capture_sets(files)
    first = sets[0]["master"]
    opts = _layout_options(options)
    extra = dict(options or {})
    rx_order = tuple(int(r) for r in extra.get("rx_order", opts.pop("rx_order", MMWCAS_RX_ORDER)))
    if sorted(rx_order) != list(range(16)):
        raise InputError(
            f"option rx_order must order the 16 cascade receivers 0..15, got {list(rx_order)}", path=first
        )
    if waveform is None:
        if config is None:
            raise InputError(
                "no waveform: the cascade samples need the waveform they were recorded with",
                path=first,
                fix="pass --config (the Studio .json/.lua) or a session [waveform]",
            )
        waveform, _ = read_waveform_config(config)
    tx_order = opts.pop("tx_order", list(range(waveform.n_tx)))
    if len(tx_order) != waveform.n_tx:
        raise InputError(
            f"option tx_order names {len(tx_order)} TX but the waveform has n_tx = {waveform.n_tx}",
            path=first,
        )
    for key in ("scheme", "rx_mask", "rx_slots"):
        opts.pop(key, None)
    layout = Layout.from_options({**opts, "scheme": "iq_pairs", "rx_mask": [0, 1, 2, 3]}, path=first)
    if not layout.is_complex:
        raise InputError(
            "cascade captures are complex; layout option complex = false does not apply", path=first
        )
    waveform = waveform.replace(n_rx=16)
    fb = layout.chirp_bytes(waveform.n_samples) * waveform.n_chirps
    streams, offsets, times, valid_frames = [], [], [], []
    for files_of_set in sets:
        master = files_of_set["master"]
        recs, _ = read_idx(master.with_name(master.name.replace("_data", "_idx")))
        dev_streams = []
        n_ok = len(recs)
        for d in DEVICE_NAMES:
            data = files_of_set[d]
            size = data.stat().st_size
            sizes = recs["size"].astype(np.int64)
            if len(recs) and np.any((sizes != fb) & (sizes != 0)):
                bad = int(sizes[sizes != fb][0])
                raise InputError(
                    f"the index lists frames of {bad} bytes but this configuration's frame is "
                    f"{fb} "
                    f"bytes; {size_diagnosis(bad, waveform.replace(n_rx=4), layout)}",
                    path=data,
                )
            fits = int(np.count_nonzero(recs["offset"].astype(np.int64) + fb <= size))
            n_ok = min(n_ok, fits)
            dev_streams.append(ByteStream.concatenated([data]))
        n_keep = len(recs) if partial else n_ok
        if n_ok < len(recs):
            import warnings

            short = [d for d in DEVICE_NAMES if files_of_set[d].stat().st_size < int(recs["offset"][-1]) + fb]
            warnings.warn(
                f"{files_of_set['master']}: the index lists {len(recs)} frames but "
                f"{', '.join(short) or 'a device'} data file(s) hold only {n_ok} whole frames; "
                + (
                    "the missing frames are marked invalid"
                    if partial
                    else f"dropping the last {len(recs) - n_ok} (pass --partial to keep them, marked invalid)"
                ),
                stacklevel=3,
            )
        if n_keep == 0 and len(recs):
            raise InputError(
                f"the index lists {len(recs)} frames of {fb} bytes but the data file holds "
                f"{sets[0]['master'].stat().st_size} bytes",
                path=files_of_set["master"],
                fix="check the waveform, or pass --partial",
            )
        streams.append(dev_streams)
        offsets.append(recs["offset"][:n_keep].astype(np.int64))
        times.append(recs["timestamp"][:n_keep].astype(np.float64))
        valid_frames.append(np.arange(n_keep) < n_ok)
    reader = MmwcasReader(
        streams, offsets, layout, waveform.n_samples, waveform.n_chirps, waveform.n_tx, rx_order
    )
    t = np.concatenate(times)
    unit, time_note = timestamp_unit(
        t, waveform.frame_period_s, (options or {}).get("timestamp_unit"), path=sets[0]["master"]
    )
    t = (t - t[0]) * TIMESTAMP_UNITS[unit] if len(t) else t
    vf = np.concatenate(valid_frames)
    valid = np.repeat(vf[:, None], reader.shape[1], axis=1)
    tx = np.repeat(np.asarray(tx_order), 16)
    rx = np.tile(np.asarray(rx_order), waveform.n_tx)
    all_files = [str(f) for s in sets for f in s.values()]
    return adc_dataset(
        lazy_variable(reader),
        waveform,
        frame_time_s=t,
        valid=None if vf.all() else valid,
        tx=tx,
        rx=rx,
        format="mmwcas",
        source_files=all_files,
        iq_order=layout.iq_order,
        attrs={
            **layout.to_attrs(),
            "n_devices": 4,
            "rx_order": list(rx_order),
            "config_file": str(config) if config else "",
            "frame_time_source": f"index file timestamps ({unit}{time_note})",
        },
    )


def timestamp_unit(
    ticks: np.ndarray, frame_period_s: float, stated: str | None = None, *, path: Path | None = None
) -> tuple[str, str]:
    """The unit ("us" or "ns") of cascade index timestamps ``ticks`` (one per frame, in
    order), and a note for the dataset: ``stated`` when given, else the unit whose median
    frame interval is nearer in ratio to ``frame_period_s``."""
    if stated is not None:
        if stated not in TIMESTAMP_UNITS:
            raise InputError(
                f"timestamp_unit must be one of {sorted(TIMESTAMP_UNITS)}, got {stated!r}", path=path
            )
        return stated, ", as stated"
    steps = np.diff(np.asarray(ticks, dtype=np.float64))
    if steps.size == 0 or frame_period_s <= 0:
        return "us", ", assumed: too few frames to tell"
    if not np.all(np.isfinite(steps)) or np.any(steps <= 0):
        raise InputError(
            "the index timestamps do not increase from frame to frame",
            path=path,
            fix="check that the index file belongs to this capture",
        )
    step = float(np.median(steps))
    unit = min(TIMESTAMP_UNITS, key=lambda u: abs(np.log(step * TIMESTAMP_UNITS[u] / frame_period_s)))
    ratio = step * TIMESTAMP_UNITS[unit] / frame_period_s
    note = f", the unit whose frame interval matches the configured {frame_period_s * 1e3:.3g} ms"
    if abs(ratio - 1.0) > 0.2:
        note = (
            f", nearest unit: frame interval {step * TIMESTAMP_UNITS[unit] * 1e3:.4g} ms against the "
            f"configured {frame_period_s * 1e3:.4g} ms"
        )
    return unit, note
