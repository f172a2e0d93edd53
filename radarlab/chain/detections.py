"""Detection lists: detected cells of a range-Doppler map as a detection dataset
(:func:`radarlab.datasets.detection_dataset`)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import xarray as xr

from radarlab.chain.angle import angle_fft, azimuth_axis_deg, virtual_order
from radarlab.datasets import detection_dataset

__all__ = ["detection_columns", "detection_list", "detections_from_columns"]


def detection_columns(
    rd_power: np.ndarray,
    mask: np.ndarray,
    *,
    range_m: np.ndarray,
    velocity_mps: np.ndarray,
    noise_power: np.ndarray,
    cube: np.ndarray | None = None,
    doppler_index: np.ndarray | None = None,
    channel_order: np.ndarray | None = None,
    angle_n_fft: int = 64,
    spacing_wavelengths: float = 0.5,
) -> dict[str, np.ndarray]:
    """Per-detection columns from plain arrays: ``rd_power`` and ``mask`` (frame, doppler,
    range), ``noise_power`` per frame (linear), optional complex ``cube`` (frame, doppler',
    channel, range) whose Doppler row ``doppler_index[d]`` belongs to map row ``d`` for the
    azimuth, its channels in virtual-array order or put in it by ``channel_order`` (only the
    detected cells' snapshots are reordered, not the cube). Returns the frame *position*, range_m,
    velocity_mps, azimuth_deg, snr_db, power_db and noise_db of every detected cell."""
    f, d, r = np.nonzero(mask)
    power = rd_power[f, d, r].astype(np.float64)
    noise = np.asarray(noise_power, dtype=np.float64)[f]
    with np.errstate(divide="ignore"):
        power_db = 10.0 * np.log10(power)
        noise_db = 10.0 * np.log10(noise)
    if cube is not None and cube.shape[2] > 1 and f.size:
        rows = d if doppler_index is None else doppler_index[d]
        snapshots = cube[f, rows, :, r]  # (n_det, channel)
        if channel_order is not None:
            snapshots = snapshots[:, channel_order]
        spec = np.abs(
            angle_fft(snapshots, n_fft=angle_n_fft, spacing_wavelengths=spacing_wavelengths, axis=-1)
        )
        az_axis = azimuth_axis_deg(angle_n_fft, spacing_wavelengths)
        spec[:, ~np.isfinite(az_axis)] = -1.0
        azimuth = az_axis[np.argmax(spec, axis=-1)]
    else:
        azimuth = np.zeros(f.size)
    return {
        "frame_pos": f,
        "range_m": np.asarray(range_m, dtype=np.float64)[r],
        "velocity_mps": np.asarray(velocity_mps, dtype=np.float64)[d],
        "azimuth_deg": azimuth,
        "snr_db": power_db - noise_db,
        "power_db": power_db,
        "noise_db": noise_db,
    }


def detection_list(
    rd_power: xr.DataArray,
    mask: Any,
    *,
    noise_power: Any = None,
    cube: xr.DataArray | None = None,
    angle_n_fft: int = 64,
    spacing_wavelengths: float = 0.5,
    radar: str | None = None,
    source: str | None = None,
    format: str | None = None,
    source_files: Iterable[str] | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    """The detected cells of ``rd_power`` (linear, (frame, doppler, range) with coords
    ``range_m`` and ``velocity_mps``) as a detection dataset.

    ``snr_db`` is the cell power over ``noise_power`` (linear per frame, or a per-frame dB
    ``noise_floor_db`` DataArray; default: the frame's mean noise floor); ``azimuth_deg`` is
    the peak of an angle FFT over the channels of ``cube`` (the complex (frame, doppler,
    channel, range) spectrum) where it has more than one channel, else 0. ``frame_time_s`` and
    ``active_interferers`` come from the map's coords; radar/source/format/source_files default
    to the map's attributes.
    """
    from radarlab.chain.noise import noise_floor_db

    if not isinstance(rd_power, xr.DataArray):
        raise ValueError(
            f"rd_power must be an xarray.DataArray (frame, doppler, range), got {type(rd_power).__name__}"
        )
    rd = rd_power if "frame" in rd_power.dims else rd_power.expand_dims("frame")
    rd = rd.transpose("frame", "doppler", "range")
    m = np.asarray(mask.values if isinstance(mask, xr.DataArray) else mask, dtype=bool)
    if m.ndim == 2:
        m = m[None]
    if m.shape != rd.shape:
        raise ValueError(f"mask shape {m.shape} does not match rd_power shape {rd.shape}")
    if noise_power is None:
        noise = 10.0 ** (noise_floor_db(rd).values / 10.0)
    elif isinstance(noise_power, xr.DataArray) and noise_power.attrs.get("units") == "dB":
        noise = 10.0 ** (np.atleast_1d(noise_power.values) / 10.0)
    else:
        noise = np.broadcast_to(np.asarray(noise_power, dtype=np.float64), (rd.sizes["frame"],))
    cube_arr = None
    if cube is not None:
        c = cube if "frame" in cube.dims else cube.expand_dims("frame")
        c = c.isel(channel=virtual_order(c)).transpose("frame", "doppler", "channel", "range")
        cube_arr = np.asarray(c.values)
    cols = detection_columns(
        np.asarray(rd.values),
        m,
        range_m=rd.coords["range_m"].values,
        velocity_mps=rd.coords["velocity_mps"].values,
        noise_power=noise,
        cube=cube_arr,
        angle_n_fft=angle_n_fft,
        spacing_wavelengths=spacing_wavelengths,
    )
    frames = rd.coords["frame"].values if "frame" in rd.coords else np.arange(rd.sizes["frame"])
    n_frame = frames.size
    ft = rd.coords["frame_time_s"].values if "frame_time_s" in rd.coords else np.full(n_frame, np.nan)
    act = rd.coords["active_interferers"].values if "active_interferers" in rd.coords else None
    a = rd_power.attrs
    return detections_from_columns(
        cols,
        frame=frames,
        frame_time_s=ft,
        active_interferers=act,
        radar=radar if radar is not None else str(a.get("radar", "A")),
        source=source if source is not None else str(a.get("source", "recording")),
        format=format if format is not None else str(a.get("format", "chain")),
        source_files=source_files if source_files is not None else a.get("source_files", ()),
        attrs=attrs,
    )


def detections_from_columns(
    cols: dict[str, np.ndarray],
    *,
    frame: np.ndarray,
    frame_time_s: np.ndarray,
    active_interferers: np.ndarray | None,
    radar: str,
    source: str,
    format: str,
    source_files: Any,
    attrs: dict[str, Any] | None = None,
) -> xr.Dataset:
    """A detection dataset from :func:`detection_columns` output (``frame_pos`` indexes
    ``frame``); ranges in m, velocities in m/s, SNR / power / noise in dB."""
    frame = np.asarray(frame)
    return detection_dataset(
        frame[cols["frame_pos"]],
        range_m=cols["range_m"],
        azimuth_deg=cols["azimuth_deg"],
        velocity_mps=cols["velocity_mps"],
        snr_db=cols["snr_db"],
        power_db=cols["power_db"],
        noise_db=cols["noise_db"],
        frame=frame,
        frame_time_s=frame_time_s,
        active_interferers=active_interferers,
        radar=radar,
        source=source,
        format=format,
        source_files=source_files,
        attrs=attrs,
    )
