"""TI DCA1000 raw ADC captures (``adc_data.bin``, ``*_Raw_0.bin`` + rollover files) as lazy
ADC datasets.

The capture is one stream of little-endian 16-bit words: frame after frame, each frame
``n_chirps`` chirps (TDM-MIMO: loop after loop, one chirp per TX slot), each chirp in the
sample layout of :mod:`ingest.adclayout`. Size-rollover files (``*_Raw_0.bin``,
``*_Raw_1.bin`` ...) are one stream. A file that still holds the card's 10-byte packet headers
(uint32 sequence number, 48-bit byte count; mmWave Studio's dump before its packet reorder and
zero fill) is detected and reassembled by byte count like a packet capture; bytes of lost
packets read as zeros and their chirps are flagged in ``valid``.

The waveform comes from ``waveform`` (a manifest's ``[waveform]``) or ``config`` (SDK .cfg,
Studio .lua/.json; searched beside the file when neither is given); the layout from
``options`` (``[recording.layout]``, or the same keys at top level) merged with what the
configuration implies. A trailing partial frame is dropped with a warning that says how many
bytes; with ``partial=True`` its whole chirps are kept and the rest marked invalid.
"""

from __future__ import annotations

import re
import struct
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.adclayout import LAYOUT_KEYS, Layout, decode_chirps, merge_layout_options
from ingest.lazy import lazy_variable
from ingest.stream import ByteStream, stream_from_packets
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = [
    "AdcStreamReader",
    "detect_packet_headers",
    "open_dca1000",
    "open_adc_stream",
    "resolve_waveform_layout",
    "rollover_files",
    "size_diagnosis",
]

HEADER_BYTES = 10  # uint32 sequence number + 48-bit byte count
_CONFIG_SUFFIXES = (".cfg", ".lua", ".json")


# --- configuration ---------------------------------------------------------------------------
def _layout_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    opts = dict(options or {})
    out = dict(opts.pop("layout", {}) or {})
    for key in list(opts):
        if key in LAYOUT_KEYS:
            out[key] = opts.pop(key)
    return out


def find_config_beside(path: Path) -> Path | None:
    """The one waveform configuration file in ``path``'s folder, if there is exactly one."""
    found = [
        p
        for p in sorted(path.parent.iterdir())
        if p.is_file() and p.suffix.lower() in _CONFIG_SUFFIXES and p != path
    ]
    return found[0] if len(found) == 1 else None


def resolve_waveform_layout(
    path: Path, waveform: Waveform | None, config: Path | None, options: Mapping[str, Any] | None
) -> tuple[Waveform, Layout, Path | None]:
    """The waveform and layout of a recording from its manifest waveform, configuration file
    and layout options (contradictions between file and options name the option)."""
    from ingest.tiprofile import read_waveform_config

    given = _layout_options(options)
    stated: dict[str, Any] = {}
    if config is None and waveform is None:
        config = find_config_beside(path)
        if config is None:
            raise InputError(
                "no waveform: the raw samples need the waveform they were recorded with",
                path=path,
                fix="pass --config profile.cfg/.lua/.json or use a session.toml with a [waveform] table",
            )
    if config is not None:
        cfg_wf, stated = read_waveform_config(config)
        waveform = waveform or cfg_wf
    assert waveform is not None
    merged = merge_layout_options(stated, given, source=config or path, path=path)
    if "rx_mask" not in merged:
        merged["rx_mask"] = list(range(waveform.n_rx))
    layout = Layout.from_options(merged, path=path)
    if layout.tx_order is None:
        layout = layout.with_changes(tx_order=tuple(range(waveform.n_tx)))
    elif len(layout.tx_order) != waveform.n_tx:
        raise InputError(
            f"contradictory layout: tx_order={list(layout.tx_order)} names "
            f"{len(layout.tx_order)} TX slots but the waveform has n_tx = {waveform.n_tx}",
            path=path,
        )
    if layout.is_complex != waveform.complex_if:
        if "complex" in given or "complex_mode" in given:
            waveform = waveform.replace(complex_if=layout.is_complex)
        else:
            layout = layout.with_changes(complex_mode="complex1x" if waveform.complex_if else "real")
    if waveform.n_rx != layout.n_rx:
        waveform = waveform.replace(n_rx=layout.n_rx)
    layout.check(waveform.n_samples, path)
    return waveform, layout, config


# --- files -----------------------------------------------------------------------------------
_RAW_RE = re.compile(r"^(.*_Raw_)(\d+)(\.bin)$", re.IGNORECASE)


def rollover_files(path: Path) -> list[Path]:
    """``x_Raw_0.bin`` and its existing successors ``x_Raw_1.bin`` ... (else just ``path``)."""
    m = _RAW_RE.match(path.name)
    if not m or int(m.group(2)) != 0:
        return [path]
    out = [path]
    k = 1
    while True:
        nxt = path.with_name(f"{m.group(1)}{k}{m.group(3)}")
        if not nxt.exists():
            break
        out.append(nxt)
        k += 1
    _check_rollover_sizes(out)
    return out


def _check_rollover_sizes(files: list[Path]) -> None:
    """Rollover files are filled to one size before the next begins: refuse a set where a
    file before the last is smaller than a later one (an unrelated ``_Raw_1.bin`` lying
    beside a short ``_Raw_0.bin``)."""
    if len(files) < 2:
        return
    sizes = [f.stat().st_size for f in files]
    for i in range(len(files) - 1):
        if sizes[i] < max(sizes[i + 1 :]) or sizes[i] != sizes[0]:
            j = i + 1 + int(np.argmax(sizes[i + 1 :])) if sizes[i] < max(sizes[i + 1 :]) else i
            raise InputError(
                f"{files[i + 1].name} is not this recording's continuation: {files[i].name} before "
                f"it holds {sizes[i]} bytes, {files[j].name} {sizes[j]} (rollover files are filled "
                "to one size in turn)",
                path=files[0],
                fix="move the unrelated files away, or list the files in a session's [recording] files",
            )


def _u48(b: bytes) -> int:
    return int.from_bytes(b[:6], "little")


def detect_packet_headers(path: Path, max_payload: int = 8192) -> int | None:
    """The payload size of the packets if ``path`` keeps DCA1000 packet headers (the first
    two headers read sequence n, n+1 with byte counts c, c + payload), else ``None``."""
    with open(path, "rb") as fh:
        head = fh.read(HEADER_BYTES * 2 + max_payload)
    if len(head) < 2 * HEADER_BYTES + 2:
        return None
    seq0 = struct.unpack_from("<I", head, 0)[0]
    bc0 = _u48(head[4:10])
    if seq0 > 1 << 20 or bc0 % 2:
        return None
    for payload in range(2, min(max_payload, len(head) - 2 * HEADER_BYTES) + 1, 2):
        p = HEADER_BYTES + payload
        if struct.unpack_from("<I", head, p)[0] == seq0 + 1 and _u48(head[p + 4 : p + 10]) == bc0 + payload:
            return payload
    return None


def _packets_in_stream(cat: ByteStream, payload: int, path: Path) -> tuple[np.ndarray, ...]:
    """Sequence numbers, byte counts, payload lengths and stream offsets of the fixed-size
    packets of a raw dump (the last one may be shorter)."""
    size = cat.size
    step = payload + HEADER_BYTES
    n_full = size // step
    positions = np.arange(n_full, dtype=np.int64) * step
    tail = size - n_full * step
    if tail > HEADER_BYTES:
        positions = np.append(positions, n_full * step)
    elif tail:
        raise InputError(
            f"the file keeps packet headers ({payload}-byte payloads) but ends with a "
            f"{tail}-byte fragment after packet {n_full}",
            path=path,
        )
    rows = cat.gather(positions, HEADER_BYTES)
    seq = rows[:, :4].copy().view("<u4").ravel().astype(np.int64)
    bc8 = np.zeros((len(rows), 8), np.uint8)
    bc8[:, :6] = rows[:, 4:10]
    bc = bc8.view("<u8").ravel().astype(np.int64)
    lengths = np.full(len(rows), payload, np.int64)
    if tail > HEADER_BYTES:
        lengths[-1] = tail - HEADER_BYTES
    if len(seq) > 1:
        jumps = np.diff(seq)
        bad = np.nonzero((jumps < -(1 << 16)) | (jumps > (1 << 24)) | (np.diff(bc) % 2 != 0))[0]
        if len(bad):
            k = int(bad[0]) + 1
            raise InputError(
                f"packet {k} at byte {k * step} has an implausible header (sequence "
                f"{int(seq[k])} after {int(seq[k - 1])}); the packets are not all "
                f"{payload} bytes or the file is corrupted",
                path=path,
            )
    return seq, bc, lengths, np.zeros(len(seq), np.int64), positions + HEADER_BYTES


def open_stream(paths: Sequence[Path], layout: Layout) -> tuple[ByteStream, dict[str, int] | None]:
    """The byte stream of raw DCA1000 files (rollover files concatenated; packet headers
    detected and reassembled)."""
    use_headers = layout.packet_headers
    payload = None
    if use_headers != "no":
        payload = detect_packet_headers(paths[0])
        if payload is None and use_headers == "yes":
            raise InputError(
                "layout option packet_headers = true but the file does not start with "
                "DCA1000 packet headers (sequence n, n+1 with consistent byte counts)",
                path=paths[0],
            )
    if payload is None:
        return ByteStream.concatenated(paths), None
    cat = ByteStream.concatenated(paths)
    return stream_from_packets([cat], *_packets_in_stream(cat, payload, paths[0]))


# --- decoding --------------------------------------------------------------------------------
@dataclass
class AdcStreamReader:
    """Decodes frames of a raw ADC stream into (frame, loop, tx*rx, sample) complex64."""

    stream: ByteStream
    layout: Layout
    n_samples: int
    n_chirps: int  # raw chirps per frame (all TX)
    n_tx: int
    n_frames: int
    base_offset: int = 0  # stream offset of frame 0

    @property
    def chirp_bytes(self) -> int:
        return self.layout.chirp_bytes(self.n_samples)

    @property
    def frame_bytes(self) -> int:
        return self.chirp_bytes * self.n_chirps

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (self.n_frames, self.n_chirps // self.n_tx, self.n_tx * self.layout.n_rx, self.n_samples)

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        n = stop - start
        fb = self.frame_bytes
        a = self.base_offset + start * fb
        raw = self.stream.read(a, a + n * fb)
        if raw.shape[0] < n * fb:  # beyond the end of the data: zeros (marked invalid)
            raw = np.concatenate([raw, np.zeros(n * fb - raw.shape[0], np.uint8)])
        words = raw.view(np.int16).reshape(n * self.n_chirps, -1)
        cube = decode_chirps(words, self.layout, self.n_samples)
        return cube.reshape(n, *self.shape[1:])


def size_diagnosis(actual: int, waveform: Waveform, layout: Layout) -> str:
    """The most likely cause of a stream size that does not fit whole frames."""
    s, c, r = waveform.n_samples, waveform.n_chirps, layout.slots
    w = 2 if layout.is_complex else 1
    candidates = [
        (
            f"{'real' if layout.is_complex else 'complex'} samples, not "
            f"{'complex' if layout.is_complex else 'real'} (complex/real mode)",
            s * c * r * (3 - w) * 2,
        ),
    ]
    candidates += [
        (f"{k} RX channels instead of {r}", s * c * k * w * 2) for k in (1, 2, 3, 4, 8, 16) if k != r
    ]
    candidates += [
        (f"{k} samples, not {s}", k * c * r * w * 2)
        for k in sorted({s // 2, s * 2, 64, 128, 256, 512, 1024})
        if k != s and k > 0
    ]
    if waveform.n_tx > 1:
        candidates.append(
            (
                f"{c // waveform.n_tx} chirps, not {c} (TX count)",
                s * (c // waveform.n_tx) * r * w * 2,
            )
        )
    fits = [
        f"{cause}: {actual // fb} frames"
        for cause, fb in candidates
        if fb and actual >= fb and actual % fb == 0
    ]
    if fits:
        return "most likely cause: " + "; or ".join(fits[:3])
    return (
        "no single change of sample count, RX count or complex/real mode fits the size; "
        "check n_samples, n_chirps, the RX mask and the complex mode"
    )


def _valid_mask(reader: AdcStreamReader, data_end: int, holes: list[tuple[int, int]]) -> np.ndarray:
    """(frame, loop) True where every chirp of the loop was received."""
    cb = reader.chirp_bytes
    n_raw = reader.n_frames * reader.n_chirps
    ok = np.ones(n_raw, bool)
    first_missing = max(0, (data_end - reader.base_offset) // cb)  # first chirp not wholly received
    ok[min(first_missing, n_raw) :] = False
    for a, b in holes:
        lo = (a - reader.base_offset) // cb
        hi = -(-(b - reader.base_offset) // cb)
        ok[max(0, lo) : max(0, min(n_raw, hi))] = False
    per_loop = ok.reshape(reader.n_frames, reader.n_chirps // reader.n_tx, reader.n_tx)
    return per_loop.all(axis=-1)


def open_adc_stream(
    stream: ByteStream,
    *,
    path: Path,
    waveform: Waveform,
    layout: Layout,
    partial: bool,
    format: str,
    source_files: Sequence[Path],
    report: Mapping[str, int] | None = None,
    attrs: Mapping[str, Any] | None = None,
    always_valid: bool = False,
) -> xr.Dataset:
    """A lazy ADC dataset over a raw byte stream (shared by the file and packet readers)."""
    cb = layout.chirp_bytes(waveform.n_samples)
    fb = cb * waveform.n_chirps
    data_end = stream.size
    holes = stream.holes(data_end)
    # frames wholly missing at the start (a capture that began late) are skipped
    first_frame = 0
    if holes and holes[0][0] == 0:
        first_frame = holes[0][1] // fb
    base = first_frame * fb
    actual = data_end - base
    n_whole, tail = divmod(actual, fb)
    if actual < cb:
        raise InputError(
            f"the data hold {actual} bytes, less than one chirp of this configuration ({cb} bytes): "
            "there is nothing to read",
            path=path,
            fix="check the file and its configuration",
        )
    if n_whole == 0 and not partial:
        sample_bytes = 4 if layout.is_complex else 2
        raise InputError(
            f"the data hold {actual} bytes but one frame of this configuration needs {fb} "
            f"bytes ({waveform.n_chirps} chirps x {layout.slots} RX x {waveform.n_samples} "
            f"samples x {sample_bytes} bytes); {size_diagnosis(actual, waveform, layout)}",
            path=path,
            fix="fix the configuration, or pass --partial to keep the chirps there are",
        )
    if tail and not partial:
        hint = size_diagnosis(actual, waveform, layout)
        if hint.startswith("most likely"):
            # another configuration fits the size exactly: reading this one would be garbage
            raise InputError(
                f"{actual} bytes are not whole {fb}-byte frames of this configuration; {hint}",
                path=path,
                fix="fix the configuration, or pass --partial to read it as configured",
            )
        warnings.warn(
            f"{path}: dropping a trailing partial frame of {tail} bytes "
            f"({tail // cb} whole chirps); pass --partial to keep it",
            stacklevel=3,
        )
        n_frames = n_whole
    else:
        n_frames = n_whole + (1 if tail else 0)
    reader = AdcStreamReader(
        stream, layout, waveform.n_samples, waveform.n_chirps, waveform.n_tx, n_frames, base
    )
    valid = _valid_mask(reader, data_end, holes)
    tx = np.repeat(np.asarray(layout.tx_order), layout.n_rx)
    rx = np.tile(np.asarray(layout.rx_mask), waveform.n_tx)
    all_attrs: dict[str, Any] = {**layout.to_attrs(), "stream_bytes": int(data_end), "frame_bytes": int(fb)}
    if report:
        all_attrs.update({k: int(v) for k, v in report.items()})
    if attrs:
        all_attrs.update(attrs)
    return adc_dataset(
        lazy_variable(reader),
        waveform,
        frame=np.arange(first_frame, first_frame + n_frames),
        frame_time_s=np.arange(first_frame, first_frame + n_frames) / waveform.frame_rate_hz,
        valid=valid if (always_valid or not valid.all()) else None,
        tx=tx,
        rx=rx,
        format=format,
        source_files=[str(p) for p in source_files],
        iq_order=layout.iq_order,
        attrs=all_attrs,
    )


def open_dca1000(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open DCA1000 raw file(s) as a lazy ADC dataset (see the module docstring)."""
    files = [Path(p) for p in paths]
    if not files:
        raise InputError("no DCA1000 files given")
    for f in files:
        if not f.is_file():
            raise InputError("no such file", path=f)
    if len(files) == 1:
        files = rollover_files(files[0])
    from ingest.dca1000_udp import open_live_capture, sidecar_path

    if sidecar_path(files[0]).is_file():  # written by `radarlab live`: its lost ranges are holes
        return open_live_capture(files[0], waveform=waveform, config=config, options=options, partial=partial)
    wf, layout, cfg = resolve_waveform_layout(files[0], waveform, Path(config) if config else None, options)
    stream, report = open_stream(files, layout)
    layout = _auto_slots(stream, files[0], wf, layout, options)
    attrs = {"config_file": str(cfg) if cfg else "", "packet_headers": int(report is not None)}
    return open_adc_stream(
        stream,
        path=files[0],
        waveform=wf,
        layout=layout,
        partial=partial,
        format="dca1000",
        source_files=files,
        report=report,
        attrs=attrs,
    )


def _auto_slots(
    stream: ByteStream, path: Path, waveform: Waveform, layout: Layout, options: Mapping[str, Any] | None
) -> Layout:
    """A file that keeps all 4 channel slots while the RX mask enables fewer: accept it when
    the slots of the disabled receivers hold constant words (never mistaking them for data)."""
    given = _layout_options(options)
    if "rx_slots" in given or layout.slots >= 4 or max(layout.rx_mask) >= 4:
        return layout
    four = layout.with_changes(rx_slots=4)
    fb4 = four.chirp_bytes(waveform.n_samples) * waveform.n_chirps
    if stream.size < fb4 or stream.size % fb4 != 0:
        return layout
    first = stream.read(0, fb4).view(np.int16).reshape(waveform.n_chirps, -1)
    disabled = [s for s in range(4) if s not in layout.rx_mask]
    probe = Layout.from_options(
        {"scheme": four.scheme, "complex_mode": four.complex_mode, "rx_mask": disabled, "rx_slots": 4}
    )
    fill = decode_chirps(first, probe, waveform.n_samples)
    if np.all(fill == fill.flat[0]):
        return four
    return layout
