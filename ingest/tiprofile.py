"""Waveform configurations of TI mmWave devices: the mmWave SDK CLI profile (``.cfg``), an
mmWave Studio Lua script (``.lua``) and an mmWave Studio JSON setup (``.mmwave.json`` /
``.setup.json``).

:func:`read_waveform_config` returns the :class:`~radarlab.waveform.Waveform` the file states
and the sample-layout options it implies (keys of ``[recording.layout]``: ``scheme`` from the
device or LVDS lanes, ``iq_order`` from the sample swap, ``complex_mode`` from the ADC output
format, ``rx_mask`` from the enabled receivers, ``tx_order`` from the chirps' TX enables,
``adc_bits``).

Argument orders (TI mmWave SDK user guide, mmWave Studio Lua API):

* ``profileCfg id startFreq_GHz idle_us adcStart_us rampEnd_us txOutPower txPhaseShifter
  slope_MHz_per_us txStart_us numAdcSamples sampleRate_ksps hpf1 hpf2 rxGain``
* ``chirpCfg start end profile startFreqVar slopeVar idleVar adcStartVar txMask``
* ``frameCfg chirpStart chirpEnd numLoops numFrames periodicity_ms trigger delay``
* ``channelCfg rxMask txMask cascading``; ``adcCfg bits(0=12,1=14,2=16) fmt(0 real, 1 complex
  1x, 2 complex 2x)``; ``adcbufCfg subFrame fmt(0 complex, 1 real) sampleSwap(1 = Q first)
  chanInterleave chirpThreshold``; ``lvdsStreamCfg subFrame enableHeader dataFmt enableSW``
* ``ar1.ProfileConfig(id, startFreq, idle, adcStart, rampEnd, txPower0..2, txPhase0..2, slope,
  txStart, numAdcSamples, sampleRate, hpf1, hpf2, rxGain)`` (18 arguments)
* ``ar1.ChirpConfig(start, end, profile, startFreqVar, slopeVar, idleVar, adcStartVar, tx0, tx1, tx2)``
* ``ar1.FrameConfig(chirpStart, chirpEnd, numFrames, numLoops, periodicity_ms, delay, ..., trigger)``
* ``ar1.ChanNAdcConfig(tx0, tx1, tx2, rx0, rx1, rx2, rx3, bits, fmt, iqSwap)``
* ``ar1.LVDSLaneConfig(laneFmtMap, lane1, lane2, lane3, lane4, msbFirst, packetEndPulse, crc)``

The PRI is idle + ramp end time; the chirp duration the ramp end time; ``n_tx`` the number of
chirps in a loop (TDM-MIMO), ``n_chirps`` that times the loop count.

Over 500 lines because three configuration formats (.cfg, .lua, .json) are read into one
waveform with one set of TI limits.
"""

from __future__ import annotations

import ast
import json
import operator
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["read_waveform_config", "waveform_from_params"]

_FOUR_LANE_DEVICES = ("12", "14")  # xWR12xx / xWR14xx stream on four LVDS lanes

#: TI's limits (mmWave SDK / mmwavelink): chirp configuration indices 0..511, 1..255 loops per
#: frame, at most 4096 ADC samples per chirp (the largest of any xWR device), frame periods up
#: to 1342.18 ms (a 40-bit count of 5 ns ticks); a configuration beyond them is corrupted.
MAX_CHIRP_INDEX = 511
MAX_LOOPS = 255
MAX_ADC_SAMPLES = 4096
MAX_PERIODICITY_MS = 1342.18
#: the longest Lua right-hand side evaluated (characters); longer ones are left unread
_MAX_LUA_EXPR = 400


def _int_field(value: Any, name: str, path: Path, lo: int, hi: int) -> int:
    """``value`` as an integer in ``[lo, hi]``, or an :class:`InputError` naming ``name``."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {str(value)[:40]!r} is not a number", path=path) from None
    if not (lo <= f <= hi) or f != int(f):
        raise InputError(
            f"{name} = {str(value)[:40]} is not an integer in {lo}..{hi} (TI's limit)", path=path
        )
    return int(f)


def _real_field(value: Any, name: str, path: Path, lo: float, hi: float, *, low_open: bool = False) -> float:
    """``value`` as a finite float in ``[lo, hi]`` (``(lo, hi]`` with ``low_open``)."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {str(value)[:40]!r} is not a number", path=path) from None
    if not (lo < f <= hi if low_open else lo <= f <= hi):
        bracket = "(" if low_open else "["
        raise InputError(f"{name} = {str(value)[:40]} is outside {bracket}{lo:g}, {hi:g}]", path=path)
    return f


def _chirp_range(start: Any, end: Any, name: str, path: Path) -> range:
    """Chirp indices ``start..end`` of a chirpCfg / frameCfg, within TI's 0..511."""
    a = _int_field(start, f"{name} start chirp", path, 0, MAX_CHIRP_INDEX)
    b = _int_field(end, f"{name} end chirp", path, 0, MAX_CHIRP_INDEX)
    if b < a:
        raise InputError(f"{name} ends at chirp {b} before it starts ({a})", path=path)
    return range(a, b + 1)


def _scheme_for_device(name: str) -> str | None:
    m = re.search(r"(?:[xai]wr|ar)\s*(\d{2})(?:\d{2}|xx)", name, re.IGNORECASE)
    if not m:
        return None
    return "four_lane" if m.group(1) in _FOUR_LANE_DEVICES else "two_lane"


def waveform_from_params(
    *,
    start_ghz: float,
    idle_us: float,
    adc_start_us: float,
    ramp_end_us: float,
    slope_mhz_per_us: float,
    n_samples: int,
    sample_rate_ksps: float,
    chirps_per_loop: int,
    n_loops: int,
    periodicity_ms: float,
    n_rx: int,
    complex_if: bool,
    path: str | Path,
    name: str = "",
) -> Waveform:
    """A waveform from TI's units (GHz, us, MHz/us, ksps, ms), every field checked against
    TI's limits first (non-finite, zero or out-of-range values name the field)."""
    p = Path(path)
    start_ghz = _real_field(start_ghz, "start frequency (GHz)", p, 1.0, 300.0)
    idle_us = _real_field(idle_us, "idle time (us)", p, 0.0, 1e5)
    adc_start_us = _real_field(adc_start_us, "ADC start time (us)", p, -1e3, 1e5)
    ramp_end_us = _real_field(ramp_end_us, "ramp end time (us)", p, 0.0, 1e5, low_open=True)
    slope_mhz_per_us = _real_field(slope_mhz_per_us, "slope (MHz/us)", p, -1e4, 1e4)
    n_samples = _int_field(n_samples, "ADC samples per chirp", p, 1, MAX_ADC_SAMPLES)
    sample_rate_ksps = _real_field(sample_rate_ksps, "sample rate (ksps)", p, 0.0, 1e5, low_open=True)
    chirps_per_loop = _int_field(chirps_per_loop, "chirps per loop", p, 1, MAX_CHIRP_INDEX + 1)
    n_loops = _int_field(n_loops, "loops per frame", p, 1, MAX_LOOPS)
    periodicity_ms = _real_field(
        periodicity_ms, "frame periodicity (ms)", p, 0.0, MAX_PERIODICITY_MS, low_open=True
    )
    n_rx = _int_field(n_rx, "RX count", p, 0, 32)
    try:
        return Waveform(
            carrier_hz=start_ghz * 1e9,
            slope_hz_per_s=slope_mhz_per_us * 1e12,
            sample_rate_hz=sample_rate_ksps * 1e3,
            n_samples=int(n_samples),
            chirp_duration_s=ramp_end_us * 1e-6,
            pri_s=(idle_us + ramp_end_us) * 1e-6,
            n_chirps=int(chirps_per_loop * n_loops),
            frame_rate_hz=1e3 / periodicity_ms,
            n_rx=max(1, int(n_rx)),
            n_tx=int(chirps_per_loop),
            adc_start_s=adc_start_us * 1e-6,
            complex_if=complex_if,
            name=name,
        )
    except (ValueError, ArithmeticError) as err:
        raise InputError(f"the configuration does not state a valid waveform: {err}", path=path) from None


def _bits(mask: int) -> list[int]:
    return [i for i in range(32) if mask >> i & 1]


def _tx_of(mask: int, slot: int) -> int:
    bits = _bits(mask)
    return bits[0] if len(bits) == 1 else slot


# --- mmWave SDK CLI profile ------------------------------------------------------------------
def _read_sdk_cfg(path: Path) -> tuple[Waveform, dict[str, Any]]:
    cmds: dict[str, list[list[str]]] = {}
    platform = ""
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip()
        if line.startswith("%"):
            m = re.match(r"%\s*Platform\s*:\s*(\S+)", line)
            if m:
                platform = m.group(1)
            continue
        if not line:
            continue
        parts = line.split()
        cmds.setdefault(parts[0], []).append(parts[1:])

    def one(name: str) -> list[str]:
        if name not in cmds:
            raise InputError(
                f"the SDK profile has no {name} command",
                path=path,
                fix=f"add the {name} line the device was configured with",
            )
        return cmds[name][-1]

    def nums(args: list[str], n: int, name: str) -> list[float]:
        if len(args) < n:
            raise InputError(f"{name} has {len(args)} arguments, expected {n}", path=path)
        try:
            values = [float(a) for a in args]
        except ValueError:
            raise InputError(f"{name} has a non-numeric argument: {' '.join(args)}", path=path) from None
        import math

        bad = [a for a, v in zip(args, values) if not math.isfinite(v)]
        if bad:
            raise InputError(f"{name} has a non-finite argument {bad[0]}: {' '.join(args)}", path=path)
        return values

    if "advFrameCfg" in cmds or "subFrameCfg" in cmds:
        raise InputError(
            "advanced frame configurations (advFrameCfg/subFrameCfg) are not supported",
            path=path,
            fix="use a profile with frameCfg",
        )
    prof = nums(one("profileCfg"), 14, "profileCfg")
    frame = nums(one("frameCfg"), 5, "frameCfg")
    chan = nums(one("channelCfg"), 2, "channelCfg")
    adc = nums(one("adcCfg"), 2, "adcCfg")
    slots = list(_chirp_range(frame[0], frame[1], "frameCfg", path))
    chirp_start, chirp_end, n_loops, periodicity = slots[0], slots[-1], frame[2], frame[4]
    chirps = {}
    for args in cmds.get("chirpCfg", []):
        c = nums(args, 8, "chirpCfg")
        tx_mask = _int_field(c[7], "chirpCfg TX mask", path, 0, 0xFFFF)
        for idx in _chirp_range(c[0], c[1], "chirpCfg", path):
            chirps[idx] = tx_mask
    missing = [i for i in slots if i not in chirps]
    if missing:
        raise InputError(
            f"frameCfg uses chirps {chirp_start}..{chirp_end} but chirpCfg defines none for {missing}",
            path=path,
        )
    rx_mask = _bits(_int_field(chan[0], "channelCfg RX mask", path, 1, 0xFF))
    fmt = _int_field(adc[1], "adcCfg output format", path, 0, 2)
    mode = {0: "real", 1: "complex1x", 2: "complex2x"}.get(fmt)
    if mode is None:
        raise InputError(
            f"adcCfg output format {fmt} is unknown (0 real, 1 complex 1x, 2 complex 2x)", path=path
        )
    options: dict[str, Any] = {
        "complex_mode": mode,
        "rx_mask": rx_mask,
        "tx_order": [_tx_of(chirps[i], k) for k, i in enumerate(slots)],
        "adc_bits": {0: 12, 1: 14, 2: 16}.get(int(adc[0]), 16),
    }
    if "adcbufCfg" in cmds:
        buf = nums(one("adcbufCfg"), 4, "adcbufCfg")
        if len(buf) == 4:  # SDK 1.x: no sub-frame index
            buf = [-1.0, *buf]
        if mode != "real":
            options["iq_order"] = "QI" if int(buf[2]) == 1 else "IQ"
        if (int(buf[1]) == 1) != (mode == "real"):
            raise InputError(
                f"contradictory profile: adcCfg says {mode} but adcbufCfg says "
                f"{'real' if int(buf[1]) == 1 else 'complex'}",
                path=path,
            )
    if "lvdsStreamCfg" in cmds:
        lvds = nums(one("lvdsStreamCfg"), 4, "lvdsStreamCfg")
        if int(lvds[1]) == 1:
            raise InputError(
                "lvdsStreamCfg enables the HSI header in the LVDS stream; radarlab reads "
                "header-less ADC streams only",
                path=path,
                fix="record with lvdsStreamCfg -1 0 1 0",
            )
        if int(lvds[2]) != 1:
            raise InputError(f"lvdsStreamCfg data format {int(lvds[2])} is not raw ADC data (1)", path=path)
    scheme = _scheme_for_device(platform) if platform else None
    if scheme:
        options["scheme"] = scheme
    wf = waveform_from_params(
        start_ghz=prof[1],
        idle_us=prof[2],
        adc_start_us=prof[3],
        ramp_end_us=prof[4],
        slope_mhz_per_us=prof[7],
        n_samples=prof[9],
        sample_rate_ksps=prof[10],
        chirps_per_loop=len(slots),
        n_loops=n_loops,
        periodicity_ms=periodicity,
        n_rx=len(rx_mask),
        complex_if=mode != "real",
        path=path,
        name=path.stem,
    )
    return wf, options


# --- mmWave Studio Lua -----------------------------------------------------------------------
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


class _Unreadable(Exception):
    """A Lua expression radarlab does not evaluate (kept as its text)."""


def _lua_value(expr: str, env: Mapping[str, Any]) -> Any:
    """The value of a Lua right-hand side: a number, a string literal, or arithmetic
    (``+ - * /``, unary minus) on numbers and named numbers. Anything else -- string
    arithmetic, division by zero, a non-finite or huge result, a long or deeply nested
    expression -- is returned as its text, which the callers report as unreadable."""
    import math

    expr = expr.strip()
    if not expr:
        return None
    if len(expr) > _MAX_LUA_EXPR:
        return expr[:_MAX_LUA_EXPR] + "..."
    try:
        node = ast.parse(expr, mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return expr

    def number(v: Any) -> float | int:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise _Unreadable
        if not math.isfinite(v) or abs(v) > 1e300:
            raise _Unreadable
        return float(v) if isinstance(v, int) and abs(v) > 2**53 else v  # numpy takes no huge ints

    def ev(n: ast.AST, depth: int = 0) -> Any:
        if depth > 50:
            raise _Unreadable
        if isinstance(n, ast.Constant):
            return n.value if isinstance(n.value, str) else number(n.value)
        if isinstance(n, ast.Name):
            if n.id not in env:
                raise _Unreadable
            return env[n.id]
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            return number(-number(ev(n.operand, depth + 1)))
        if isinstance(n, ast.BinOp) and type(n.op) in _OPS:
            left, right = number(ev(n.left, depth + 1)), number(ev(n.right, depth + 1))
            if isinstance(n.op, ast.Div) and right == 0:
                raise _Unreadable
            return number(_OPS[type(n.op)](left, right))
        raise _Unreadable

    try:
        return ev(node)
    except (_Unreadable, ArithmeticError, RecursionError):
        return expr


def _short(args: list[Any], limit: int = 120) -> str:
    """The arguments of a call as text cut to ``limit`` characters (for error lines)."""
    text = ", ".join(str(a) for a in args)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _split_args(text: str) -> list[str]:
    out, depth, cur, quote = [], 0, [], ""
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    if "".join(cur).strip():
        out.append("".join(cur))
    return out


def _read_lua(path: Path) -> tuple[Waveform, dict[str, Any]]:
    env: dict[str, Any] = {}
    calls: dict[str, list[list[Any]]] = {}
    for raw in path.read_text(errors="replace").splitlines():
        line = raw.split("--", 1)[0].strip()
        if not line:
            continue
        m = re.match(r"^(?:local\s+)?([A-Za-z_]\w*)\s*=\s*(.+)$", line)
        if m and not line.startswith("ar1."):
            env[m.group(1)] = _lua_value(m.group(2), env)
            continue
        m = re.match(r"^ar1\.(\w+)\s*\((.*)\)\s*;?$", line)
        if m:
            calls.setdefault(m.group(1), []).append([_lua_value(a, env) for a in _split_args(m.group(2))])

    def last(name: str, n: int) -> list[Any]:
        if name not in calls:
            raise InputError(f"the Lua script never calls ar1.{name}", path=path)
        args = calls[name][-1]
        if len(args) < n or not all(isinstance(a, int | float) for a in args[:n]):
            raise InputError(f"ar1.{name} has unreadable arguments ({_short(args)})", path=path)
        return args

    prof = last("ProfileConfig", 18)
    frame = last("FrameConfig", 5)
    chan = last("ChanNAdcConfig", 10)
    chirps: dict[int, int] = {}
    for args in calls.get("ChirpConfig", []):
        if len(args) < 10 or not all(isinstance(a, int | float) for a in args[:10]):
            raise InputError(f"ar1.ChirpConfig has unreadable arguments ({_short(args)})", path=path)
        mask = sum(int(bool(args[7 + t])) << t for t in range(3))
        for idx in _chirp_range(args[0], args[1], "ar1.ChirpConfig", path):
            chirps[idx] = mask
    slots = list(_chirp_range(frame[0], frame[1], "ar1.FrameConfig", path))
    missing = [i for i in slots if i not in chirps]
    if missing:
        raise InputError(
            f"ar1.FrameConfig uses chirps {slots[0]}..{slots[-1]} but ar1.ChirpConfig defines "
            f"none for {missing}",
            path=path,
        )
    if not all(isinstance(a, int | float) and a == a for a in chan[:10]):
        raise InputError(f"ar1.ChanNAdcConfig has unreadable arguments ({_short(chan)})", path=path)
    rx_mask = [r for r in range(4) if chan[3 + r]]
    fmt = _int_field(chan[8], "ar1.ChanNAdcConfig ADC format", path, 0, 2)
    mode = {0: "real", 1: "complex1x", 2: "complex2x"}.get(fmt)
    if mode is None:
        raise InputError(
            f"ar1.ChanNAdcConfig ADC format {fmt} is unknown (0 real, 1 complex 1x, 2 complex 2x)", path=path
        )
    options: dict[str, Any] = {
        "complex_mode": mode,
        "rx_mask": rx_mask,
        "tx_order": [_tx_of(chirps[i], k) for k, i in enumerate(slots)],
        "adc_bits": {0: 12, 1: 14, 2: 16}.get(chan[7], 16),
    }
    if mode != "real":
        options["iq_order"] = "QI" if chan[9] else "IQ"
    if "LVDSLaneConfig" in calls:
        lanes = calls["LVDSLaneConfig"][-1]
        n_lanes = sum(int(bool(x)) for x in lanes[1:5] if isinstance(x, int | float))
        options["scheme"] = "four_lane" if n_lanes == 4 else "two_lane"
    elif "SelectChipVersion" in calls:
        scheme = _scheme_for_device(str(calls["SelectChipVersion"][-1][0]))
        if scheme:
            options["scheme"] = scheme
    wf = waveform_from_params(
        start_ghz=prof[1],
        idle_us=prof[2],
        adc_start_us=prof[3],
        ramp_end_us=prof[4],
        slope_mhz_per_us=prof[11],
        n_samples=prof[13],
        sample_rate_ksps=prof[14],
        chirps_per_loop=len(slots),
        n_loops=frame[3],
        periodicity_ms=frame[4],
        n_rx=len(rx_mask),
        complex_if=mode != "real",
        path=path,
        name=path.stem,
    )
    return wf, options


# --- mmWave Studio JSON ----------------------------------------------------------------------
def _find(obj: Any, key: str) -> Any:
    """First value stored under ``key`` (case-insensitive) anywhere in a JSON tree."""
    stack = [obj]
    key = key.lower()
    while stack:
        cur = stack.pop(0)
        if isinstance(cur, dict):
            for k, v in cur.items():
                if k.lower() == key:
                    return v
            stack.extend(cur.values())
        elif isinstance(cur, list):
            stack.extend(cur)
    return None


def _find_all(obj: Any, key: str) -> list[Any]:
    out, stack, key = [], [obj], key.lower()
    while stack:
        cur = stack.pop(0)
        if isinstance(cur, dict):
            for k, v in cur.items():
                if k.lower() == key:
                    out.append(v)
                else:
                    stack.append(v)
        elif isinstance(cur, list):
            stack.extend(cur)
    return out


def _num(v: Any, name: str, path: Path) -> float:
    if isinstance(v, str):
        try:
            return float(int(v, 0)) if v.strip().lower().startswith("0x") else float(v)
        except ValueError:
            pass
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    raise InputError(f"the JSON setup has no readable {name} (got {v!r})", path=path)


def _read_json(path: Path, _seen: tuple[Path, ...] = ()) -> tuple[Waveform, dict[str, Any]]:
    if path.resolve() in _seen:
        chain = " -> ".join(p.name for p in (*_seen, path.resolve()))
        raise InputError(
            f"the setup files point at each other ({chain})",
            path=path,
            fix="point configUsed at the .mmwave.json",
        )
    try:
        data = json.loads(path.read_text(errors="replace"))
    except json.JSONDecodeError as err:
        raise InputError(f"not valid JSON: {err}", path=path) from None
    except RecursionError:
        raise InputError("not readable JSON: nested too deeply", path=path) from None
    if _find(data, "rlProfileCfg_t") is None:
        used = _find(data, "configUsed")
        if isinstance(used, str) and used:
            candidate = path.parent / Path(used.replace("\\", "/")).name
            if candidate.exists() and candidate != path:
                return _read_json(candidate, (*_seen, path.resolve()))
            raise InputError(
                f"the setup file points at {used!r}, which is not beside it",
                path=path,
                fix=f"copy {Path(used.replace(chr(92), '/')).name} next to {path.name}",
            )
        raise InputError("no rlProfileCfg_t in the JSON: not an mmWave Studio configuration", path=path)
    prof = _find(data, "rlProfileCfg_t")
    frame = _find(data, "rlFrameCfg_t")
    chan = _find(data, "rlChanCfg_t") or {}
    adc = _find(data, "rlAdcOutCfg_t") or {}
    if not isinstance(prof, dict) or not isinstance(frame, dict):
        raise InputError("the JSON lacks rlProfileCfg_t or rlFrameCfg_t tables", path=path)

    def p(key: str) -> float:
        return _num(_find(prof, key), key, path)

    fmt_table = _find(adc, "fmt") or adc
    fmt = int(
        _num(
            _find(fmt_table, "b2AdcOutFmt") if _find(fmt_table, "b2AdcOutFmt") is not None else 1,
            "b2AdcOutFmt",
            path,
        )
    )
    mode = {0: "real", 1: "complex1x", 2: "complex2x"}.get(fmt, "complex1x")
    bits = int(
        _num(
            _find(fmt_table, "b2AdcBits") if _find(fmt_table, "b2AdcBits") is not None else 2,
            "b2AdcBits",
            path,
        )
    )
    rx_en = _int_field(
        _num(_find(chan, "rxChannelEn") or 15, "rxChannelEn", path), "rxChannelEn", path, 1, 0xFF
    )
    chirps: dict[int, int] = {}
    for c in _find_all(data, "rlChirpCfg_t"):
        if isinstance(c, dict):
            mask = _int_field(_num(_find(c, "txEnable"), "txEnable", path), "txEnable", path, 0, 0xFFFF)
            for idx in _chirp_range(
                _num(_find(c, "chirpStartIdx"), "chirpStartIdx", path),
                _num(_find(c, "chirpEndIdx"), "chirpEndIdx", path),
                "rlChirpCfg_t",
                path,
            ):
                chirps[idx] = mask
    slots = list(
        _chirp_range(
            _num(_find(frame, "chirpStartIdx"), "chirpStartIdx", path),
            _num(_find(frame, "chirpEndIdx"), "chirpEndIdx", path),
            "rlFrameCfg_t",
            path,
        )
    )
    options: dict[str, Any] = {
        "complex_mode": mode,
        "rx_mask": _bits(rx_en),
        "adc_bits": {0: 12, 1: 14, 2: 16}.get(bits, 16),
    }
    if all(i in chirps for i in slots):
        options["tx_order"] = [_tx_of(chirps[i], k) for k, i in enumerate(slots)]
    swap = _find(data, "iqSwapSel")
    if swap is not None and mode != "real":
        options["iq_order"] = "QI" if int(_num(swap, "iqSwapSel", path)) else "IQ"
    lanes = _find(data, "laneEn")
    if lanes is not None:
        options["scheme"] = "four_lane" if len(_bits(int(_num(lanes, "laneEn", path)))) == 4 else "two_lane"
    wf = waveform_from_params(
        start_ghz=p("startFreqConst_GHz"),
        idle_us=p("idleTimeConst_usec"),
        adc_start_us=p("adcStartTimeConst_usec"),
        ramp_end_us=p("rampEndTime_usec"),
        slope_mhz_per_us=p("freqSlopeConst_MHz_usec"),
        n_samples=p("numAdcSamples"),
        sample_rate_ksps=p("digOutSampleRate"),
        chirps_per_loop=len(slots),
        n_loops=_num(_find(frame, "numLoops"), "numLoops", path),
        periodicity_ms=_num(_find(frame, "framePeriodicity_msec"), "framePeriodicity_msec", path),
        n_rx=len(options["rx_mask"]),
        complex_if=mode != "real",
        path=path,
        name=path.stem,
    )
    return wf, options


def read_waveform_config(path: str | Path) -> tuple[Waveform, dict[str, Any]]:
    """Read a TI waveform configuration (SDK ``.cfg``, Studio ``.lua`` or ``.json``).

    Returns the waveform and the ``[recording.layout]`` options it implies. Raises
    :class:`InputError` naming the file and the command that is missing or unreadable.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("no such waveform configuration file", path=p)
    try:
        return _read_config(p)
    except (ArithmeticError, ValueError, TypeError, RecursionError, MemoryError, UnicodeError) as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"unreadable waveform configuration: {type(err).__name__}: {err}", path=p) from None


def _read_config(p: Path) -> tuple[Waveform, dict[str, Any]]:
    suffix = p.suffix.lower()
    if suffix == ".lua":
        return _read_lua(p)
    if suffix == ".json":
        return _read_json(p)
    if suffix in (".cfg", ".txt"):
        return _read_sdk_cfg(p)
    text = p.read_text(errors="replace")
    if "ar1." in text:
        return _read_lua(p)
    if "profileCfg" in text:
        return _read_sdk_cfg(p)
    raise InputError("not a waveform configuration (expected an SDK .cfg, a Studio .lua or .json)", path=p)
