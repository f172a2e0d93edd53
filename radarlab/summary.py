"""A dataset's headline facts (``radarlab info``, ``radarlab ingest --json``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.datasets import is_adc, waveform_of
from radarlab.jsonsafe import json_safe
from radarlab.session import Session

__all__ = ["activation_table", "describe"]


def describe(ds: xr.Dataset, path: Path) -> dict[str, Any]:
    """The headline facts of an opened dataset (recording, simulation or chain output) as a
    JSON-ready dict: format, dims, frames and duration (s), waveform, packet losses and invalid
    chirps, detections per frame, frames per active-interferer count."""
    out: dict[str, Any] = {
        "path": str(path),
        "format": ds.attrs.get("format", "unknown"),
        "source": ds.attrs.get("source", ""),
        "radar": ds.attrs.get("radar", ""),
        "source_files": list(np.atleast_1d(ds.attrs.get("source_files", []))),
    }
    out["dims"] = {str(k): int(v) for k, v in ds.sizes.items()}
    if "frame_time_s" in ds.coords and ds.sizes.get("frame", 0):
        t = np.asarray(ds["frame_time_s"].values, float)
        finite = t[np.isfinite(t)]
        out["frames"] = int(ds.sizes["frame"])
        out["first_frame"] = int(ds["frame"].values[0])
    else:
        finite = np.zeros(0)
        out["frames"] = int(ds.sizes.get("frame", 0))
    if is_adc(ds):
        wf = waveform_of(ds)
        out["kind"] = "adc"
        out["shape"] = [int(s) for s in ds["adc"].shape]
        out["waveform"] = {**{k: json_safe(v) for k, v in wf.to_attrs().items()}, "summary": wf.summary()}
        period = 1.0 / wf.frame_rate_hz
        out["duration_s"] = float(finite[-1] - finite[0] + period) if len(finite) else 0.0
        out["virtual_channels"] = {"tx": ds["tx"].values.tolist(), "rx": ds["rx"].values.tolist()}
        for key in ("layout_scheme", "complex_mode", "iq_order", "rx_mask", "packet_headers", "config_file"):
            if key in ds.attrs:
                out[key] = json_safe(ds.attrs[key])
        keys = ("packets", "lost_packets", "lost_bytes", "out_of_order_packets", "duplicate_packets")
        packets = {k: int(ds.attrs[k]) for k in keys if k in ds.attrs}
        if packets:
            out["packets"] = packets
        out["lost_packets"] = int(ds.attrs.get("lost_packets", 0))
        if "valid" in ds.coords:
            valid = np.asarray(ds["valid"].values, bool)
            out["invalid_chirps"] = int(valid.size - valid.sum())
            out["incomplete_frames"] = int(np.count_nonzero(~valid.all(axis=1)))
        else:
            out["invalid_chirps"] = 0
            out["incomplete_frames"] = 0
    elif "detection" in ds.dims:
        out["kind"] = "detections"
        out["detections"] = int(ds.sizes["detection"])
        out["fields"] = sorted(str(k) for k, v in ds.data_vars.items() if v.dims == ("detection",))
        out["duration_s"] = float(finite[-1] - finite[0]) if len(finite) > 1 else 0.0
        out["frame_rate_hz"] = float(1.0 / np.median(np.diff(finite))) if len(finite) > 2 else None
        if "n_detections" in ds:
            n = np.asarray(ds["n_detections"].values)
            out["detections_per_frame"] = {
                "median": float(np.median(n)) if n.size else 0.0,
                "max": int(n.max()) if n.size else 0,
            }
    else:
        out["kind"] = "maps" if any(v in ds for v in ("range_profile", "range_doppler")) else "dataset"
        out["variables"] = sorted(str(k) for k in ds.data_vars)
    if "active_interferers" in ds.coords:
        act = np.asarray(ds["active_interferers"].values)
        values, counts = np.unique(act, return_counts=True)
        out["active_interferers"] = {str(int(v)): int(c) for v, c in zip(values, counts)}
    return out


def activation_table(session: Session) -> list[dict[str, Any]]:
    """The session's activation plan as JSON-ready rows (start frame or time, active ids)."""
    return [
        {
            "start_frame": s.start_frame,
            "start_time_s": s.start_time_s,
            "active": list(s.active),
            "source": s.source,
        }
        for s in session.activation
    ]
