"""Reference-target association: which detections of each frame are the session's reference
targets, and how many are something else.

Each target (anything with ``name``, ``range_m`` and ``azimuth_deg`` attributes or keys, e.g.
:class:`radarlab.session.Target`) has a gate: ``|range - range_m| <= range_tol_m`` and
``|azimuth - azimuth_deg| <= azimuth_tol_deg`` (azimuth difference wrapped to ±180°; with
``velocity_tol_mps`` also ``|velocity - velocity_mps| <= velocity_tol_mps`` for targets that
state a velocity). A detection inside several gates belongs to the one whose centre is nearest
in gate units (``(dr / range_tol)^2 + (daz / azimuth_tol)^2``). Per frame and target the
detection with the highest SNR among those belonging to it is *the* target detection; the
others in its gate (sidelobes, multipath of the reflector) are counted in ``n_gated`` but are
not false alarms. Every detection in no gate is an "other detection": for a radar that
detects with a fixed threshold, a false alarm.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import xarray as xr

from ingest.columns import UNKNOWN_FRAME
from radarlab.datasets import validate_detections
from radarlab.errors import InputError

__all__ = ["associate_targets", "frame_association"]


def _field(target: Any, key: str, default: Any = None) -> Any:
    if isinstance(target, Mapping):
        return target.get(key, default)
    return getattr(target, key, default)


def associate_targets(
    detections: xr.Dataset,
    targets: Iterable[Any],
    *,
    range_tol_m: float = 1.0,
    azimuth_tol_deg: float = 5.0,
    velocity_tol_mps: float | None = None,
) -> xr.Dataset:
    """Associate a detection dataset with reference targets.

    Returns a Dataset with dims (``frame``, ``target``): ``detected`` (bool), ``snr_db``,
    ``range_m``, ``azimuth_deg``, ``velocity_mps`` of the target detection (NaN where not
    detected), ``n_gated`` (detections belonging to the target); and per ``frame``:
    ``other_detections`` (detections in no gate: the false alarms of a fixed-threshold radar)
    and ``n_detections``. Coordinates: ``frame``, ``frame_time_s``, ``active_interferers`` from
    the detections; ``target`` (names), ``target_range_m``, ``target_azimuth_deg``. Tolerances
    are in m, deg and m/s.
    """
    validate_detections(detections)
    targets = list(targets)
    for key, tol in (
        ("range_tol_m", range_tol_m),
        ("azimuth_tol_deg", azimuth_tol_deg),
        ("velocity_tol_mps", velocity_tol_mps),
    ):
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"{key} must be a positive number, got {tol!r}")
    if not targets:
        raise InputError("no reference targets to associate", fix="add [[targets]] to the session manifest")
    names = [str(_field(t, "name", f"target{i}")) for i, t in enumerate(targets)]
    if len(set(names)) != len(names):
        raise InputError(f"reference target names are not unique: {names}")
    try:
        t_range = np.array([float(_field(t, "range_m")) for t in targets])
        t_az = np.array([float(_field(t, "azimuth_deg", 0.0) or 0.0) for t in targets])
    except (TypeError, ValueError):
        raise InputError("every reference target needs a numeric range_m (and azimuth_deg)") from None
    t_vel = np.array(
        [np.nan if _field(t, "velocity_mps") is None else float(_field(t, "velocity_mps")) for t in targets]
    )
    frames = detections["frame"].values
    if frames.shape[0] and np.all(frames == UNKNOWN_FRAME):
        raise InputError(
            "the detection log's frames are unknown (frame -1), so there is nothing to associate per frame",
            fix="recover frames with frame_column, frame_gap_s or frames = 'timestamp' when ingesting",
        )
    r = detections["range_m"].values
    az = detections["azimuth_deg"].values
    vel = detections["velocity_mps"].values
    snr = detections["snr_db"].values
    dr = (r[:, None] - t_range[None, :]) / range_tol_m
    daz = ((az[:, None] - t_az[None, :] + 180.0) % 360.0 - 180.0) / azimuth_tol_deg
    gate = (np.abs(dr) <= 1.0) & (np.abs(daz) <= 1.0)
    if velocity_tol_mps is not None:
        dv = np.abs(vel[:, None] - t_vel[None, :]) / velocity_tol_mps
        gate &= np.isnan(t_vel)[None, :] | (dv <= 1.0)
    dist = np.where(gate, dr * dr + daz * daz, np.inf)
    owner = np.where(gate.any(axis=1), np.argmin(dist, axis=1), -1)
    n_frames, n_targets = frames.shape[0], len(targets)
    fpos = np.searchsorted(frames, detections["detection_frame"].values)
    # the highest-SNR detection of each (frame, target): sort by cell, then SNR, take the last
    mine = np.flatnonzero(owner >= 0)
    cell = fpos[mine] * n_targets + owner[mine]
    snr_key = np.where(np.isnan(snr[mine]), -np.inf, snr[mine])
    order = np.lexsort((snr_key, cell))
    cell_sorted = cell[order]
    last = np.flatnonzero(np.r_[cell_sorted[1:] != cell_sorted[:-1], True]) if cell.size else np.zeros(0, int)
    best = mine[order[last]]
    best_cell = cell_sorted[last]
    shape = (n_frames, n_targets)

    def pick(values: np.ndarray) -> np.ndarray:
        out = np.full(n_frames * n_targets, np.nan)
        out[best_cell] = values[best]
        return out.reshape(shape)

    detected = np.zeros(n_frames * n_targets, bool)
    detected[best_cell] = True
    n_gated = np.bincount(cell, minlength=n_frames * n_targets).reshape(shape).astype(np.int32)
    other = np.bincount(fpos[owner < 0], minlength=n_frames).astype(np.int32)
    ft = ("frame", "target")
    out = xr.Dataset(
        {
            "detected": (ft, detected.reshape(shape), {"units": "1", "long_name": "target detected"}),
            "snr_db": (ft, pick(snr), {"units": "dB", "long_name": "SNR of the target detection"}),
            "range_m": (ft, pick(r), {"units": "m", "long_name": "range of the target detection"}),
            "azimuth_deg": (ft, pick(az), {"units": "deg", "long_name": "azimuth of the target detection"}),
            "velocity_mps": (
                ft,
                pick(vel),
                {"units": "m/s", "long_name": "velocity of the target detection"},
            ),
            "n_gated": (ft, n_gated, {"units": "1", "long_name": "detections belonging to the target"}),
            "other_detections": (
                "frame",
                other,
                {
                    "units": "1",
                    "long_name": "detections in no target gate (false alarms at a fixed threshold)",
                },
            ),
            "n_detections": ("frame", detections["n_detections"].values.astype(np.int32), {"units": "1"}),
        },
        coords={
            "frame": detections["frame"],
            "frame_time_s": detections["frame_time_s"],
            "active_interferers": detections["active_interferers"],
            "target": ("target", names, {"units": "1"}),
            "target_range_m": ("target", t_range, {"units": "m"}),
            "target_azimuth_deg": ("target", t_az, {"units": "deg"}),
        },
        attrs={
            "range_tol_m": float(range_tol_m),
            "azimuth_tol_deg": float(azimuth_tol_deg),
            **({"velocity_tol_mps": float(velocity_tol_mps)} if velocity_tol_mps is not None else {}),
            "radar": detections.attrs.get("radar", ""),
            "source": detections.attrs.get("source", ""),
        },
    )
    return out


def frame_association(
    det: xr.Dataset, targets: Iterable[Any], *, range_tol_m: float
) -> tuple[xr.DataArray, xr.DataArray, xr.DataArray, xr.DataArray | None]:
    """Per frame of a detection log: ``(detected, snr_db, other_detections, noise_db)``, the
    first three from :func:`associate_targets`, ``noise_db`` the log's mean reported noise level
    per frame (dB as logged; None where the log has none)."""
    assoc = associate_targets(det, targets, range_tol_m=range_tol_m)
    noise = None
    if "noise_db" in det and det["noise_db"].dims == ("detection",) and det.sizes["detection"]:
        frame_idx = xr.DataArray(det["detection_frame"].values, dims="detection")
        per_frame = det["noise_db"].groupby(frame_idx.rename("frame")).mean()
        noise = per_frame.reindex(frame=det["frame"].values).assign_coords(
            active_interferers=("frame", det["active_interferers"].values)
        )
    return assoc["detected"], assoc["snr_db"], assoc["other_detections"], noise
