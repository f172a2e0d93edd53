"""radarlab's data model: constructors and validators for the ADC dataset, the detection
dataset and the maps (``docs/design.md``, "Data model").

Every module speaks these schemas; the simulator produces exactly what ingest produces. SI
units everywhere; a unit-bearing name says its unit, and every data variable and coordinate
carries a ``units`` attribute ("1" for dimensionless, "dB" for decibels).

ADC dataset
    ``adc`` complex64 (frame, chirp, channel, sample); coords ``frame``, ``frame_time_s``
    (frame), ``chirp``, ``chirp_time_s`` (chirp), ``sample``, ``fast_time_s`` (sample),
    ``channel`` with ``tx`` and ``rx`` (channel), ``active_interferers`` (frame, int; -1 where
    unknown), optional ``valid`` (frame, chirp, bool). Attributes: the waveform (see
    :meth:`radarlab.waveform.Waveform.to_attrs`) plus ``radar``, ``source``, ``format``,
    ``source_files``, ``iq_order``.

Detection dataset
    dim ``detection``: ``detection_frame`` (the frame number each detection belongs to; the
    name ``frame`` is the frame dimension itself), ``time_s``, ``range_m``, ``azimuth_deg``,
    ``velocity_mps``, ``snr_db`` and optional ``elevation_deg``, ``noise_db``, ``rcs_dbsm``,
    ``x_m``, ``y_m``, ``z_m``, ``intensity``; dim ``frame``: ``frame_time_s``,
    ``active_interferers``, ``n_detections``.

Maps
    ``range_profile`` complex (frame, chirp, channel, range); ``range_doppler`` float32 dB
    (frame, doppler, range) after channel integration; coords ``range_m`` (range),
    ``velocity_mps`` (doppler), ``azimuth_deg`` (azimuth) where an angle FFT ran.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from radarlab.errors import SchemaError
from radarlab.waveform import WAVEFORM_KEYS, Waveform

__all__ = [
    "ADC_DIMS",
    "DETECTION_OPTIONAL",
    "DETECTION_REQUIRED",
    "UNKNOWN_INTERFERERS",
    "adc_dataset",
    "detection_dataset",
    "is_adc",
    "is_detections",
    "validate_adc",
    "validate_detections",
    "validate_maps",
    "waveform_of",
]

ADC_DIMS = ("frame", "chirp", "channel", "sample")
#: ``active_interferers`` value for frames whose activation state is not known.
UNKNOWN_INTERFERERS = -1
SOURCES = ("recording", "simulation")

#: Per-detection variables that every detection dataset has, with their units.
DETECTION_REQUIRED: dict[str, str] = {
    "detection_frame": "1",
    "time_s": "s",
    "range_m": "m",
    "azimuth_deg": "deg",
    "velocity_mps": "m/s",
    "snr_db": "dB",
}
#: Optional per-detection variables and their units.
DETECTION_OPTIONAL: dict[str, str] = {
    "elevation_deg": "deg",
    "noise_db": "dB",
    "rcs_dbsm": "dBsm",
    "x_m": "m",
    "y_m": "m",
    "z_m": "m",
    "intensity": "1",
    "power_db": "dB",
}

_ADC_REQUIRED_ATTRS = ("radar", "source", "format", "source_files", "iq_order", *WAVEFORM_KEYS)
_UNIT_SUFFIXES = ("_hz", "_s", "_m", "_deg", "_db", "_dbm", "_dbi", "_dbsm", "_mps", "_hz_per_s", "_v")


def _as_array(name: str, value: Any, length: int | None = None, dtype: Any = None) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != 1:
        raise SchemaError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise SchemaError(f"{name} has {arr.shape[0]} entries, expected {length}")
    return arr


def adc_dataset(
    adc: Any,
    waveform: Waveform,
    *,
    frame: Sequence[int] | None = None,
    frame_time_s: Sequence[float] | None = None,
    active_interferers: Sequence[int] | int | None = None,
    valid: Any = None,
    tx: Sequence[int] | None = None,
    rx: Sequence[int] | None = None,
    radar: str = "A",
    source: str = "recording",
    format: str = "unknown",
    source_files: Iterable[str] = (),
    iq_order: str = "IQ",
    attrs: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    """Build an ADC dataset from a (frame, chirp, channel, sample) complex cube.

    ``adc`` may be a numpy or dask array (it is not computed). ``frame_time_s`` defaults to
    ``frame / frame_rate_hz``; ``chirp_time_s`` is ``chirp * pri_s`` (``chirp * n_tx * pri_s``
    for a TDM-MIMO cube whose chirp axis holds ``n_loops`` loops and whose channels are the
    ``n_tx * n_rx`` virtual channels) and ``fast_time_s`` is
    ``adc_start_s + sample / sample_rate_hz``. ``tx``/``rx`` label each channel (default: TDM
    order, all RX of TX0, then TX1 ...). ``active_interferers`` defaults to -1 (unknown).
    """
    if getattr(adc, "ndim", None) != 4:
        raise SchemaError(f"adc must have 4 dims {ADC_DIMS}, got shape {getattr(adc, 'shape', None)}")
    n_frame, n_chirp, n_channel, n_sample = (int(s) for s in adc.shape)
    if np.dtype(adc.dtype) != np.complex64:
        adc = adc.astype(np.complex64)
    if n_sample != waveform.n_samples:
        raise SchemaError(f"adc has {n_sample} samples per chirp, the waveform says {waveform.n_samples}")
    if source not in SOURCES:
        raise SchemaError(f"source must be one of {SOURCES}, got {source!r}")
    # TDM-MIMO cubes hold one row per loop (all TX fired), with the TX folded into channels
    tdm = waveform.n_tx > 1 and n_chirp == waveform.n_loops and n_channel % waveform.n_tx == 0
    chirp_period_s = waveform.doppler_period_s if tdm else waveform.pri_s
    frame_arr = np.arange(n_frame) if frame is None else _as_array("frame", frame, n_frame, np.int64)
    if frame_time_s is None:
        t = frame_arr / waveform.frame_rate_hz
    else:
        t = _as_array("frame_time_s", frame_time_s, n_frame, np.float64)
    if active_interferers is None:
        act = np.full(n_frame, UNKNOWN_INTERFERERS, dtype=np.int32)
    elif np.ndim(active_interferers) == 0:
        act = np.full(n_frame, int(active_interferers), dtype=np.int32)  # type: ignore[arg-type]
    else:
        act = _as_array("active_interferers", active_interferers, n_frame, np.int32)
    if tx is None or rx is None:
        n_tx = waveform.n_tx if n_channel % waveform.n_tx == 0 else 1
        n_rx = n_channel // n_tx
        tx_arr = np.repeat(np.arange(n_tx), n_rx)
        rx_arr = np.tile(np.arange(n_rx), n_tx)
    else:
        tx_arr = _as_array("tx", tx, n_channel, np.int32)
        rx_arr = _as_array("rx", rx, n_channel, np.int32)
    coords: dict[str, Any] = {
        "frame": ("frame", frame_arr, {"units": "1", "long_name": "frame number"}),
        "frame_time_s": ("frame", t, {"units": "s", "long_name": "frame start time"}),
        "chirp": ("chirp", np.arange(n_chirp), {"units": "1"}),
        "chirp_time_s": (
            "chirp",
            np.arange(n_chirp) * chirp_period_s,
            {"units": "s", "long_name": "chirp (TDM loop) start within the frame"},
        ),
        "channel": ("channel", np.arange(n_channel), {"units": "1", "long_name": "virtual channel"}),
        "tx": ("channel", tx_arr.astype(np.int32), {"units": "1", "long_name": "transmitter"}),
        "rx": ("channel", rx_arr.astype(np.int32), {"units": "1", "long_name": "receiver"}),
        "sample": ("sample", np.arange(n_sample), {"units": "1"}),
        "fast_time_s": (
            "sample",
            waveform.adc_start_s + np.arange(n_sample) / waveform.sample_rate_hz,
            {"units": "s", "long_name": "time after ramp start"},
        ),
        "active_interferers": (
            "frame",
            act,
            {"units": "1", "long_name": "active interferers", "comment": "-1 where unknown"},
        ),
    }
    if valid is not None:
        if tuple(np.shape(valid)) != (n_frame, n_chirp):
            raise SchemaError(
                f"valid must have shape (frame, chirp) = {(n_frame, n_chirp)}, got {np.shape(valid)}"
            )
        coords["valid"] = (
            ("frame", "chirp"),
            np.asarray(valid, dtype=bool),
            {"units": "1", "long_name": "chirp holds received data"},
        )
    all_attrs: dict[str, Any] = {
        **waveform.to_attrs(),
        "radar": str(radar),
        "source": source,
        "format": str(format),
        "source_files": [str(s) for s in source_files] or [""],
        "iq_order": str(iq_order),
    }
    # the cube's own channel count wins over the waveform's (e.g. an RX mask dropped some)
    all_attrs["n_rx"] = int(len(np.unique(rx_arr)))
    if attrs:
        all_attrs.update(attrs)
    ds = xr.Dataset(
        {"adc": (ADC_DIMS, adc, {"units": "1", "long_name": "raw IF samples (I + jQ)"})},
        coords=coords,
        attrs=all_attrs,
    )
    validate_adc(ds)
    return ds


def waveform_of(ds: xr.Dataset) -> Waveform:
    """The waveform stated by a dataset's attributes."""
    try:
        return Waveform.from_attrs(ds.attrs)
    except ValueError as err:
        raise SchemaError(f"dataset attributes do not state a valid waveform: {err}") from None


def _require_coord(ds: xr.Dataset, name: str, dims: tuple[str, ...], kind: str | None = None) -> None:
    if name not in ds.variables:
        raise SchemaError(f"missing coordinate {name!r} (dims {dims})")
    var = ds[name]
    if tuple(var.dims) != dims:
        raise SchemaError(f"{name!r} has dims {tuple(var.dims)}, expected {dims}")
    if kind is not None and var.dtype.kind not in kind:
        raise SchemaError(f"{name!r} has dtype {var.dtype}, expected kind {kind!r}")
    if "units" not in var.attrs:
        raise SchemaError(f"{name!r} has no 'units' attribute")


def _check_unit_attrs(ds: xr.Dataset) -> None:
    for name, var in ds.variables.items():
        if "units" not in var.attrs:
            raise SchemaError(f"variable {name!r} has no 'units' attribute")


def validate_adc(ds: xr.Dataset) -> xr.Dataset:
    """Check an ADC dataset against the data model; raise :class:`SchemaError` naming the
    first thing that is wrong. Returns the dataset. Does not load data."""
    if not isinstance(ds, xr.Dataset):
        raise SchemaError(f"expected an xarray.Dataset, got {type(ds).__name__}")
    if "adc" not in ds.data_vars:
        raise SchemaError("missing data variable 'adc'")
    if tuple(ds["adc"].dims) != ADC_DIMS:
        raise SchemaError(f"'adc' has dims {tuple(ds['adc'].dims)}, expected {ADC_DIMS}")
    if ds["adc"].dtype != np.complex64:
        raise SchemaError(f"'adc' has dtype {ds['adc'].dtype}, expected complex64")
    _require_coord(ds, "frame", ("frame",), "iu")
    _require_coord(ds, "frame_time_s", ("frame",), "f")
    _require_coord(ds, "chirp", ("chirp",), "iu")
    _require_coord(ds, "chirp_time_s", ("chirp",), "f")
    _require_coord(ds, "sample", ("sample",), "iu")
    _require_coord(ds, "fast_time_s", ("sample",), "f")
    _require_coord(ds, "channel", ("channel",), "iu")
    _require_coord(ds, "tx", ("channel",), "iu")
    _require_coord(ds, "rx", ("channel",), "iu")
    _require_coord(ds, "active_interferers", ("frame",), "iu")
    if "valid" in ds.variables:
        _require_coord(ds, "valid", ("frame", "chirp"), "b")
    for key in _ADC_REQUIRED_ATTRS:
        if key not in ds.attrs:
            raise SchemaError(f"missing attribute {key!r}")
    if ds.attrs["source"] not in SOURCES:
        raise SchemaError(f"attribute 'source' must be one of {SOURCES}, got {ds.attrs['source']!r}")
    for key, value in ds.attrs.items():
        if (
            isinstance(value, float | np.floating)
            and not key.endswith(_UNIT_SUFFIXES)
            and key not in ("complex_if",)
            and not key.endswith(("_ratio", "_fraction", "_bits", "_count"))
        ):
            raise SchemaError(
                f"attribute {key!r} is a physical number without a unit suffix "
                f"(name it e.g. {key}_hz, {key}_s, {key}_db)"
            )
    waveform_of(ds)
    _check_unit_attrs(ds)
    return ds


def is_adc(ds: xr.Dataset) -> bool:
    """True if ``ds`` has an ``adc`` variable (an ADC dataset)."""
    return "adc" in ds.data_vars


def is_detections(ds: xr.Dataset) -> bool:
    """True if ``ds`` has a ``detection`` dimension (a detection dataset)."""
    return "detection" in ds.dims


def detection_dataset(
    detection_frame: Sequence[int],
    *,
    time_s: Sequence[float] | None = None,
    range_m: Sequence[float],
    azimuth_deg: Sequence[float],
    velocity_mps: Sequence[float],
    snr_db: Sequence[float],
    frame: Sequence[int] | None = None,
    frame_time_s: Sequence[float] | None = None,
    active_interferers: Sequence[int] | int | None = None,
    radar: str = "B",
    source: str = "recording",
    format: str = "unknown",
    source_files: Iterable[str] = (),
    attrs: Mapping[str, Any] | None = None,
    **optional: Sequence[float],
) -> xr.Dataset:
    """Build a detection dataset.

    ``frame`` lists every frame of the log (also those without detections; default: the
    sorted unique ``detection_frame`` values); ``frame_time_s`` gives their start times (default:
    the earliest detection time in each frame, NaN for empty frames); ``time_s`` per detection
    defaults to its frame's time. Optional per-detection columns (``elevation_deg``, ``x_m``,
    ...; see :data:`DETECTION_OPTIONAL`) are passed as keyword arguments.
    """
    det_frame = _as_array("detection_frame", detection_frame, None, np.int64)
    n = det_frame.shape[0]
    cols = {
        "range_m": _as_array("range_m", range_m, n, np.float64),
        "azimuth_deg": _as_array("azimuth_deg", azimuth_deg, n, np.float64),
        "velocity_mps": _as_array("velocity_mps", velocity_mps, n, np.float64),
        "snr_db": _as_array("snr_db", snr_db, n, np.float64),
    }
    for key, value in optional.items():
        if key not in DETECTION_OPTIONAL:
            raise SchemaError(
                f"unknown detection column {key!r}; known optional columns: {', '.join(DETECTION_OPTIONAL)}"
            )
        cols[key] = _as_array(key, value, n, np.float64)
    frames = np.unique(det_frame) if frame is None else _as_array("frame", frame, None, np.int64)
    if np.any(np.diff(frames) <= 0):
        raise SchemaError("frame numbers must be strictly increasing")
    if frames.shape[0] and int(frames[-1]) - int(frames[0]) + 1 == frames.shape[0]:
        # consecutive frame numbers (the usual log): a detection's position is its offset
        pos = det_frame - frames[0]
        if n:
            outside = (pos < 0) | (pos >= frames.shape[0])
            if outside.any():
                bad = det_frame[outside][0]
                raise SchemaError(f"detection_frame {bad} is not one of the dataset's frames")
    else:
        # one binary search gives both the membership test and each detection's frame position
        pos = np.searchsorted(frames, det_frame)
        if n:
            inside = pos < frames.shape[0]
            member = np.zeros(n, dtype=bool)
            member[inside] = frames[pos[inside]] == det_frame[inside]
            if not member.all():
                bad = det_frame[~member][0]
                raise SchemaError(f"detection_frame {bad} is not one of the dataset's frames")
    counts = np.bincount(pos, minlength=frames.shape[0]).astype(np.int32)
    if frame_time_s is None:
        if time_s is None:
            raise SchemaError("give time_s per detection or frame_time_s per frame")
        t_det = _as_array("time_s", time_s, n, np.float64)
        ft = np.full(frames.shape[0], np.inf)
        np.minimum.at(ft, pos, t_det)
        ft[np.isinf(ft)] = np.nan
    else:
        ft = _as_array("frame_time_s", frame_time_s, frames.shape[0], np.float64)
        t_det = ft[pos] if time_s is None else _as_array("time_s", time_s, n, np.float64)
    if active_interferers is None:
        act = np.full(frames.shape[0], UNKNOWN_INTERFERERS, dtype=np.int32)
    elif np.ndim(active_interferers) == 0:
        act = np.full(frames.shape[0], int(active_interferers), dtype=np.int32)  # type: ignore[arg-type]
    else:
        act = _as_array("active_interferers", active_interferers, frames.shape[0], np.int32)
    data_vars: dict[str, Any] = {
        "detection_frame": ("detection", det_frame, {"units": "1", "long_name": "frame of the detection"}),
        "time_s": ("detection", t_det, {"units": "s"}),
    }
    for key, arr in cols.items():
        unit = DETECTION_REQUIRED.get(key) or DETECTION_OPTIONAL[key]
        data_vars[key] = ("detection", arr, {"units": unit})
    data_vars["n_detections"] = ("frame", counts, {"units": "1"})
    coords = {
        "frame": ("frame", frames, {"units": "1", "long_name": "frame number"}),
        "frame_time_s": ("frame", ft, {"units": "s"}),
        "active_interferers": ("frame", act, {"units": "1", "comment": "-1 where unknown"}),
        "detection": ("detection", np.arange(n), {"units": "1"}),
    }
    all_attrs: dict[str, Any] = {
        "radar": str(radar),
        "source": source,
        "format": str(format),
        "source_files": [str(s) for s in source_files] or [""],
    }
    if attrs:
        all_attrs.update(attrs)
    ds = xr.Dataset(data_vars, coords=coords, attrs=all_attrs)
    validate_detections(ds)
    return ds


def validate_detections(ds: xr.Dataset) -> xr.Dataset:
    """Check a detection dataset against the data model; raise :class:`SchemaError` naming
    the first thing that is wrong. Returns the dataset."""
    if not isinstance(ds, xr.Dataset):
        raise SchemaError(f"expected an xarray.Dataset, got {type(ds).__name__}")
    if "detection" not in ds.dims and "detection_frame" not in ds.variables:
        raise SchemaError("missing dimension 'detection'")
    for key, unit in DETECTION_REQUIRED.items():
        if key not in ds.variables:
            raise SchemaError(f"missing detection variable {key!r}")
        if tuple(ds[key].dims) != ("detection",):
            raise SchemaError(f"{key!r} has dims {tuple(ds[key].dims)}, expected ('detection',)")
        if ds[key].attrs.get("units") != unit:
            raise SchemaError(f"{key!r} has units {ds[key].attrs.get('units')!r}, expected {unit!r}")
    for key, unit in DETECTION_OPTIONAL.items():
        if key in ds.variables and ds[key].attrs.get("units") != unit:
            raise SchemaError(f"{key!r} has units {ds[key].attrs.get('units')!r}, expected {unit!r}")
    _require_coord(ds, "frame", ("frame",), "iu")
    _require_coord(ds, "frame_time_s", ("frame",), "f")
    _require_coord(ds, "active_interferers", ("frame",), "iu")
    if "n_detections" not in ds.variables or tuple(ds["n_detections"].dims) != ("frame",):
        raise SchemaError("missing per-frame variable 'n_detections' (dims ('frame',))")
    for key in ("radar", "source", "format", "source_files"):
        if key not in ds.attrs:
            raise SchemaError(f"missing attribute {key!r}")
    if ds.attrs["source"] not in SOURCES:
        raise SchemaError(f"attribute 'source' must be one of {SOURCES}, got {ds.attrs['source']!r}")
    _check_unit_attrs(ds)
    return ds


_MAP_DIMS = {
    "range_profile": ("frame", "chirp", "channel", "range"),
    "range_doppler": ("frame", "doppler", "range"),
}
_MAP_COORDS = {"range": "range_m", "doppler": "velocity_mps", "azimuth": "azimuth_deg"}


def validate_maps(ds: xr.Dataset) -> xr.Dataset:
    """Check the maps in ``ds`` (any of ``range_profile``, ``range_doppler``): dims, the
    physical coordinate of each map dimension, units. Raises :class:`SchemaError`."""
    found = False
    for name, dims in _MAP_DIMS.items():
        if name not in ds.data_vars:
            continue
        found = True
        if tuple(ds[name].dims) != dims:
            raise SchemaError(f"{name!r} has dims {tuple(ds[name].dims)}, expected {dims}")
        if "units" not in ds[name].attrs:
            raise SchemaError(f"{name!r} has no 'units' attribute")
    if not found:
        raise SchemaError("no map found (expected 'range_profile' and/or 'range_doppler')")
    if "range_doppler" in ds.data_vars and ds["range_doppler"].attrs["units"] != "dB":
        raise SchemaError("'range_doppler' must be power in dB (units 'dB')")
    for dim, coord in _MAP_COORDS.items():
        if dim in ds.dims:
            _require_coord(ds, coord, (dim,), "f")
    return ds
