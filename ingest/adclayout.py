"""Sample layouts of 16-bit raw ADC words (DCA1000 / TI LVDS) and their exact codec.

A *layout* says how the int16 words of one chirp are arranged; every scheme stores, per chirp,
``rx_slots`` receive channels of ``n_samples`` samples (two words, I and Q, per complex
sample, one word per real sample):

``two_lane``  (xWR16xx/18xx/68xx, TI ``readDCA1000``): all samples of RX0, then RX1 ...; within
              an RX, complex words come in groups of four ``I0 I1 Q0 Q1`` (two samples).
``four_lane`` (xWR12xx/14xx, TI ``readDCA1000``): per sample, I of RX0..RXn then Q of RX0..RXn.
``iq_pairs``  (RX-interleaved pairs, e.g. the MMWCAS cascade files): per sample, RX0 I,Q then
              RX1 I,Q ...

``iq_order = "QI"`` (TI "sample swap") exchanges the I and Q words; ``offset_binary`` stores
``value + 32768`` instead of two's complement; ``complex_mode`` is ``complex1x``, ``complex2x``
(same words, twice the IF bandwidth) or ``real``. ``rx_mask`` lists the enabled receivers;
when the file keeps more channel slots than enabled receivers (``rx_slots``), the slots of the
disabled ones hold constant fill words and are skipped. ``tx_order`` is the transmitter fired
by each chirp of a TDM-MIMO loop.

``decode_chirps`` / ``encode_chirps`` convert between ``(n_chirps, words_per_chirp)`` words and
a ``(n_chirps, n_rx, n_samples)`` cube; encode then decode is the identity.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from radarlab.errors import InputError

__all__ = [
    "COMPLEX_MODES",
    "IQ_ORDERS",
    "LAYOUT_KEYS",
    "SCHEMES",
    "Layout",
    "decode_chirps",
    "encode_chirps",
    "merge_layout_options",
]

SCHEMES = ("two_lane", "four_lane", "iq_pairs")
IQ_ORDERS = ("IQ", "QI")
COMPLEX_MODES = ("complex1x", "complex2x", "real")
#: every key a ``[recording.layout]`` table may hold
LAYOUT_KEYS = (
    "scheme",
    "iq_order",
    "complex",
    "complex_mode",
    "offset_binary",
    "rx_mask",
    "rx_slots",
    "tx_order",
    "packet_headers",
    "adc_bits",
    "fill_word",
)
_SCHEME_ALIASES = {
    "2lane": "two_lane",
    "two-lane": "two_lane",
    "4lane": "four_lane",
    "four-lane": "four_lane",
    "iq-pairs": "iq_pairs",
    "interleaved": "iq_pairs",
}


@dataclass(frozen=True)
class Layout:
    """How the 16-bit words of a raw capture are arranged (see the module docstring)."""

    scheme: str = "two_lane"
    iq_order: str = "IQ"
    complex_mode: str = "complex1x"
    offset_binary: bool = False
    rx_mask: tuple[int, ...] = (0, 1, 2, 3)
    rx_slots: int | None = None
    tx_order: tuple[int, ...] | None = None
    packet_headers: str = "auto"  # "auto" | "yes" | "no"
    adc_bits: int = 16
    fill_word: int = 0

    @property
    def is_complex(self) -> bool:
        return self.complex_mode != "real"

    @property
    def n_rx(self) -> int:
        """Enabled receivers (channels decoded per chirp)."""
        return len(self.rx_mask)

    @property
    def slots(self) -> int:
        """Channel slots stored per chirp."""
        return self.rx_slots if self.rx_slots is not None else len(self.rx_mask)

    @property
    def data_slots(self) -> tuple[int, ...]:
        """Which stored slots hold the enabled receivers."""
        if self.slots == len(self.rx_mask):
            return tuple(range(self.slots))
        return tuple(self.rx_mask)

    def words_per_chirp(self, n_samples: int) -> int:
        return self.slots * n_samples * (2 if self.is_complex else 1)

    def chirp_bytes(self, n_samples: int) -> int:
        return 2 * self.words_per_chirp(n_samples)

    def with_changes(self, **changes: Any) -> Layout:
        return replace(self, **changes)

    def to_attrs(self) -> dict[str, Any]:
        """The layout as dataset attributes."""
        return {
            "layout_scheme": self.scheme,
            "complex_mode": self.complex_mode,
            "offset_binary": int(self.offset_binary),
            "rx_mask": list(self.rx_mask),
            "adc_bits": self.adc_bits,
            "lanes": 4 if self.scheme == "four_lane" else 2,
        }

    def check(self, n_samples: int, path: str | Path | None = None) -> None:
        """Raise :class:`InputError` when the layout cannot hold ``n_samples`` samples."""
        if self.scheme == "two_lane" and self.is_complex and n_samples % 2:
            raise InputError(
                f"layout option scheme='two_lane' stores complex samples in pairs "
                f"(I0 I1 Q0 Q1) but the waveform has an odd n_samples = {n_samples}",
                path=path,
                fix="check n_samples or use scheme = 'iq_pairs'",
            )

    @classmethod
    def from_options(
        cls, options: Mapping[str, Any] | None, *, path: str | Path | None = None, base: Layout | None = None
    ) -> Layout:
        """Build a layout from a ``[recording.layout]`` table (unknown or contradictory
        options raise :class:`InputError` naming the option)."""
        opts = dict(options or {})
        unknown = sorted(set(opts) - set(LAYOUT_KEYS))
        if unknown:
            raise InputError(
                f"unknown layout option(s) {', '.join(unknown)}; known: {', '.join(LAYOUT_KEYS)}",
                path=path,
                fix="fix the [recording.layout] key names",
            )
        out = base or cls()
        changes: dict[str, Any] = {}
        if "scheme" in opts:
            scheme = str(opts["scheme"]).lower()
            scheme = _SCHEME_ALIASES.get(scheme, scheme)
            if scheme not in SCHEMES:
                raise InputError(
                    f"layout option scheme={opts['scheme']!r} is unknown; expected one of "
                    f"{', '.join(SCHEMES)}",
                    path=path,
                )
            changes["scheme"] = scheme
        if "iq_order" in opts:
            order = str(opts["iq_order"]).upper()
            if order not in IQ_ORDERS:
                raise InputError(
                    f"layout option iq_order={opts['iq_order']!r} is unknown; expected 'IQ' or 'QI'",
                    path=path,
                )
            changes["iq_order"] = order
        mode = None
        if "complex_mode" in opts:
            mode = str(opts["complex_mode"]).lower().replace("_", "").replace("-", "")
            mode = {"complex": "complex1x", "c1x": "complex1x", "c2x": "complex2x"}.get(mode, mode)
            if mode not in COMPLEX_MODES:
                raise InputError(
                    f"layout option complex_mode={opts['complex_mode']!r} is unknown; expected "
                    f"one of {', '.join(COMPLEX_MODES)}",
                    path=path,
                )
        if "complex" in opts:
            flag = opts["complex"]
            if not isinstance(flag, bool | np.bool_):
                raise InputError(f"layout option complex must be true or false, got {flag!r}", path=path)
            if mode is not None and (mode != "real") != bool(flag):
                raise InputError(
                    f"contradictory layout: complex={bool(flag)} but complex_mode={mode!r}",
                    path=path,
                    fix="drop one of the two options",
                )
            if mode is None:
                mode = "complex1x" if flag else "real"
                if flag and out.complex_mode == "complex2x":
                    mode = "complex2x"
        if mode is not None:
            changes["complex_mode"] = mode
        if "offset_binary" in opts:
            if not isinstance(opts["offset_binary"], bool | np.bool_):
                raise InputError(
                    f"layout option offset_binary must be true or false, got {opts['offset_binary']!r}",
                    path=path,
                )
            changes["offset_binary"] = bool(opts["offset_binary"])
        if "rx_mask" in opts:
            changes["rx_mask"] = _index_list("rx_mask", opts["rx_mask"], path)
        if "tx_order" in opts:
            changes["tx_order"] = _index_list("tx_order", opts["tx_order"], path, unique=False)
        if "rx_slots" in opts:
            slots = opts["rx_slots"]
            if isinstance(slots, bool) or not isinstance(slots, int | np.integer) or slots < 1:
                raise InputError(
                    f"layout option rx_slots must be a positive integer, got {slots!r}", path=path
                )
            changes["rx_slots"] = int(slots)
        if "packet_headers" in opts:
            ph = opts["packet_headers"]
            ph = {True: "yes", False: "no"}.get(ph, ph) if isinstance(ph, bool) else str(ph).lower()
            if ph not in ("auto", "yes", "no"):
                raise InputError(
                    f"layout option packet_headers={opts['packet_headers']!r} is unknown; "
                    "expected true, false or 'auto'",
                    path=path,
                )
            changes["packet_headers"] = ph
        if "adc_bits" in opts:
            bits = opts["adc_bits"]
            if bits not in (12, 14, 16):
                raise InputError(
                    f"layout option adc_bits={bits!r} is unsupported; expected 12, 14 or 16 "
                    "(samples are stored in 16-bit words)",
                    path=path,
                )
            changes["adc_bits"] = int(bits)
        if "fill_word" in opts:
            changes["fill_word"] = int(opts["fill_word"])
        out = replace(out, **changes)
        if out.rx_slots is not None:
            if out.rx_slots < len(out.rx_mask):
                raise InputError(
                    f"contradictory layout: rx_slots={out.rx_slots} is fewer than the "
                    f"{len(out.rx_mask)} receivers of rx_mask={list(out.rx_mask)}",
                    path=path,
                )
            if out.rx_slots != len(out.rx_mask) and max(out.rx_mask) >= out.rx_slots:
                raise InputError(
                    f"contradictory layout: rx_mask={list(out.rx_mask)} names a receiver beyond "
                    f"the {out.rx_slots} stored slots",
                    path=path,
                )
        if not out.is_complex and "iq_order" in opts and out.iq_order == "QI":
            raise InputError(
                "contradictory layout: iq_order='QI' (sample swap) but real samples "
                "(complex=false) have no Q word",
                path=path,
                fix="drop iq_order or set complex = true",
            )
        return out


def _index_list(name: str, value: Any, path: str | Path | None, unique: bool = True) -> tuple[int, ...]:
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str) or len(value) == 0:
        raise InputError(
            f"layout option {name} must be a non-empty list of channel numbers, got {value!r}", path=path
        )
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
            raise InputError(f"layout option {name} must hold channel numbers >= 0, got {v!r}", path=path)
        out.append(int(v))
    if unique and len(set(out)) != len(out):
        raise InputError(f"layout option {name} repeats a channel: {out}", path=path)
    if unique:
        out.sort()
    return tuple(out)


def merge_layout_options(
    stated: Mapping[str, Any], given: Mapping[str, Any], *, source: str | Path, path: str | Path | None = None
) -> dict[str, Any]:
    """Merge the layout a configuration file implies (``stated``) with the user's options
    (``given``); a key both state differently is a contradiction naming the option."""
    out = dict(stated)
    for key, value in given.items():
        if key in stated and _norm(stated[key]) != _norm(value):
            raise InputError(
                f"contradictory layout: option {key}={value!r} but {Path(source).name} "
                f"implies {key}={stated[key]!r}",
                path=path,
                fix=f"drop {key} from the options or fix the configuration file",
            )
        out[key] = value
    return out


def _norm(v: Any) -> Any:
    if isinstance(v, list | tuple | np.ndarray):
        return tuple(int(x) for x in v)
    if isinstance(v, str):
        return v.lower()
    return v


# --- codec ---------------------------------------------------------------------------------
def _word_view(words: np.ndarray, layout: Layout, n_samples: int) -> np.ndarray:
    """A (chirp, slot, sample, iq) view of (chirp, words_per_chirp) words (iq of length 1 for
    real samples); no copy."""
    n = words.shape[0]
    s, k = layout.slots, n_samples
    if not layout.is_complex:
        if layout.scheme == "two_lane":
            return words.reshape(n, s, k, 1)
        return words.reshape(n, k, s, 1).transpose(0, 2, 1, 3)
    if layout.scheme == "two_lane":
        # (chirp, slot, pair, iq, 2) -> (chirp, slot, pair, 2, iq) -> samples = pair * 2 + j
        v = words.reshape(n, s, k // 2, 2, 2).transpose(0, 1, 2, 4, 3)
        return v  # 5-D; caller reshapes the destination to match
    if layout.scheme == "four_lane":
        return words.reshape(n, k, 2, s).transpose(0, 3, 1, 2)
    return words.reshape(n, k, s, 2).transpose(0, 2, 1, 3)


_LANE0 = np.uint64(0x000000000000FFFF)
_LANE1 = np.uint64(0x00000000FFFF0000)
_LANE2 = np.uint64(0x0000FFFF00000000)
_LANE3 = np.uint64(0xFFFF000000000000)
_S16, _S32 = np.uint64(16), np.uint64(32)


def _two_lane_to_pairs(words: np.ndarray, iq_order: str) -> np.ndarray:
    """Reorder groups of four words ``I0 I1 Q0 Q1`` (``Q0 Q1 I0 I1`` for QI) into I,Q pairs
    ``I0 Q0 I1 Q1`` with 64-bit lane shuffles (one vectorised pass per lane)."""
    g = np.ascontiguousarray(words).view(np.uint64)
    if iq_order == "IQ":  # lanes I0 I1 Q0 Q1 -> I0 Q0 I1 Q1
        h = g & (_LANE0 | _LANE3)
        t = g >> _S16
        t &= _LANE1
        h |= t
        np.left_shift(g, _S16, out=t)
        t &= _LANE2
        h |= t
    else:  # lanes Q0 Q1 I0 I1 -> I0 Q0 I1 Q1
        h = g >> _S32
        h &= _LANE0
        t = g << _S16
        t &= _LANE1
        h |= t
        np.right_shift(g, _S16, out=t)
        t &= _LANE2
        h |= t
        np.left_shift(g, _S32, out=t)
        t &= _LANE3
        h |= t
    return h.view(np.uint16)


def _decode_block(words: np.ndarray, layout: Layout, k: int, out: np.ndarray) -> None:
    n, s = words.shape[0], layout.slots
    slots = list(layout.data_slots)
    all_slots = slots == list(range(s))
    raw = words.view(np.uint16)
    dest = out.view(np.float32).reshape(n, layout.n_rx, k, 2)
    if layout.is_complex and layout.scheme == "two_lane":
        raw = _two_lane_to_pairs(raw, layout.iq_order)  # now (n, slot, sample, IQ)
    elif layout.is_complex and layout.scheme == "iq_pairs" and layout.iq_order == "QI":
        pairs = np.ascontiguousarray(raw).view(np.uint32)
        raw = ((pairs >> np.uint32(16)) | (pairs << np.uint32(16))).view(np.uint16)
    if layout.offset_binary:
        raw = raw ^ np.uint16(0x8000)
    signed = raw.view(np.int16)
    if not layout.is_complex:
        if layout.scheme == "two_lane":
            src = signed.reshape(n, s, k)
        else:
            src = signed.reshape(n, k, s).transpose(0, 2, 1)
        np.copyto(dest[..., 0], src if all_slots else src[:, slots], casting="unsafe")
        dest[..., 1] = 0.0
    elif layout.scheme == "two_lane":
        src = signed.reshape(n, s, k, 2)
        np.copyto(dest, src if all_slots else src[:, slots], casting="unsafe")
    elif layout.scheme == "iq_pairs":
        cplx = signed.astype(np.float32).view(np.complex64).reshape(n, k, s)
        np.copyto(out, (cplx if all_slots else cplx[:, :, slots]).transpose(0, 2, 1))
    else:  # four_lane: per sample I of every slot, then Q of every slot
        f = signed.astype(np.float32).reshape(n, k, 2, s)
        i_part, q_part = (0, 1) if layout.iq_order == "IQ" else (1, 0)
        src_i, src_q = f[:, :, i_part], f[:, :, q_part]
        if not all_slots:
            src_i, src_q = src_i[:, :, slots], src_q[:, :, slots]
        np.copyto(dest[..., 0], src_i.transpose(0, 2, 1))
        np.copyto(dest[..., 1], src_q.transpose(0, 2, 1))


def decode_chirps(
    words: np.ndarray, layout: Layout, n_samples: int, out: np.ndarray | None = None, block_chirps: int = 256
) -> np.ndarray:
    """Decode ``(n_chirps, words_per_chirp)`` 16-bit words (int16 or uint16, any memory) into a
    ``(n_chirps, n_rx, n_samples)`` complex64 cube (I + jQ; imaginary part 0 for real data).

    Works through blocks of ``block_chirps`` chirps so the temporaries stay in cache."""
    n = words.shape[0]
    if out is None:
        out = np.empty((n, layout.n_rx, n_samples), np.complex64)
    if words.shape[1:] != (layout.words_per_chirp(n_samples),):
        raise ValueError(
            f"words have shape {words.shape}, the layout needs "
            f"(n_chirps, {layout.words_per_chirp(n_samples)})"
        )
    for a in range(0, n, block_chirps):
        b = min(n, a + block_chirps)
        _decode_block(words[a:b], layout, n_samples, out[a:b])
    return out


def encode_chirps(cube: np.ndarray, layout: Layout) -> np.ndarray:
    """Encode a ``(n_chirps, n_rx, n_samples)`` cube of integer-valued samples (complex, or
    real for ``complex_mode='real'``; each part in int16 range) into ``(n_chirps,
    words_per_chirp)`` int16 words; the inverse of :func:`decode_chirps`. Disabled slots are
    filled with ``layout.fill_word``."""
    cube = np.asarray(cube)
    if cube.ndim != 3 or cube.shape[1] != layout.n_rx:
        raise ValueError(f"cube must have shape (n_chirps, {layout.n_rx} rx, n_samples), got {cube.shape}")
    n, _, k = cube.shape
    layout.check(k)
    parts = [np.real(cube), np.imag(cube)] if layout.is_complex else [np.real(cube)]
    for p in parts:
        if np.any(p != np.round(p)) or np.any(p < -32768) or np.any(p > 32767):
            raise ValueError("cube samples must be integers in the int16 range")
    stacked = np.stack(parts, axis=-1).astype(np.int32)  # (n, rx, k, iq)
    if layout.offset_binary:
        stacked = stacked + 32768
    full = np.full((n, layout.slots, k, stacked.shape[-1]), layout.fill_word, np.int32)
    full[:, list(layout.data_slots)] = stacked
    words = np.empty((n, layout.words_per_chirp(k)), np.uint16)
    view = _word_view(words, layout, k)
    if layout.is_complex and layout.iq_order == "QI":
        view = view[..., ::-1]
    if layout.is_complex and layout.scheme == "two_lane":
        np.copyto(view, full.reshape(n, layout.slots, k // 2, 2, 2).astype(np.uint16, casting="unsafe"))
    else:
        np.copyto(view, full.astype(np.uint16, casting="unsafe"))
    return words.view(np.int16)
