"""The simulated twin's per-step curves: each chunk of :func:`radarlab.sim.twin.twin_chunks`
through the chain (ADC sessions) or the chain's detector and the target association
(detection-level sessions), only the per-frame results kept, then the same curves as the
recording's with errors from the spread of the chunk means."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import xarray as xr

from analyses.association import frame_association
from analyses.curves import AnalysisConfig, adc_curves, detection_curves
from radarlab.session import Session

__all__ = ["twin_curves"]

_Z95 = 1.959963984540054


def _concat_frames(parts: list[Any]) -> Any:
    return xr.concat(parts, dim="frame", coords="minimal", compat="override", combine_attrs="override")


def twin_curves(
    session: Session,
    *,
    seed: int,
    frames_per_step: int,
    detections: bool,
    cfg: AnalysisConfig,
    chain_cfg: Any,
    chunk_frames: int | None = None,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
) -> tuple[xr.Dataset, list[str]]:
    """The twin's curves and warnings (see :mod:`radarlab.sim.twin` for how it is drawn).

    Errors: frames of one chunk share a timing draw, so the twin's standard errors
    (``noise_rise_se_db``, ``snr_loss_se_db``; intervals = value +- 1.96 SE) come from the spread
    of the chunk means (:func:`analyses.uncertainty.chunk_errors`), and ``*_recording_sd_db``
    says how far one recording of the chunk's length scatters around the expectation."""
    from radarlab.chain.pipeline import process
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.scenes import host_of
    from radarlab.sim.twin import twin_chunks

    host = host_of(session)
    ranges = [t.range_m for t in session.targets] or None
    per: list[Any] = []
    chunk_of: list[np.ndarray] = []
    for ch in twin_chunks(session, seed=seed, frames_per_step=frames_per_step, chunk_frames=chunk_frames):
        chunk_of.append(np.full(ch.n_frames, ch.index))
        frames = np.arange(ch.first_frame, ch.first_frame + ch.n_frames)
        if detections:
            det = simulate_detections(host, ch.scene, n_frames=ch.n_frames, rng=ch.rng, config=chain_cfg)
            part = [
                x.assign_coords(frame=frames) if x is not None else None
                for x in frame_association(det, session.targets, range_tol_m=cfg.gate_m)
            ]
        else:
            adc = simulate_adc(host, ch.scene, n_frames=ch.n_frames, rng=ch.rng)
            proc = process(adc, chain_cfg, target_ranges_m=ranges)["maps"].to_dataset()
            keep = [v for v in ("noise_floor_db", "reference_snr_db", "range_doppler") if v in proc]
            part = proc[keep].assign_coords(frame=frames).load()
        per.append(part)
    chunk = np.concatenate(chunk_of)
    if detections:
        from analyses.snr import target_snr_from_log

        cols = list(zip(*per))
        joined = [None if col[0] is None else _concat_frames(list(col)) for col in cols]
        curves, warns = detection_curves(joined[0], joined[1], joined[2], session, cfg, noise_db=joined[3])
        floor, snr = joined[3], target_snr_from_log(joined[0], joined[1])
    else:
        proc = _concat_frames(per)
        curves, warns = adc_curves(proc, session, cfg)
        floor = proc["noise_floor_db"]
        snr = proc["reference_snr_db"] if "reference_snr_db" in proc else None
        if snr is not None:
            snr = snr.assign_coords(target=curves["target"].values)
    return _chunk_errors(curves, chunk, floor, snr, cfg), warns


def _chunk_errors(
    curves: xr.Dataset, chunk: np.ndarray, floor: xr.DataArray | None, snr: xr.DataArray | None, cfg: Any
) -> xr.Dataset:
    """Replace the twin's frame-bootstrap errors by the chunk-based ones (see :func:`twin_curves`)."""
    from analyses.uncertainty import chunk_errors

    ref = int(curves.attrs["baseline_n_active"])
    for name, values, how in (
        ("noise_rise", floor, cfg.noise_averaging),
        ("snr_loss", snr, cfg.snr_averaging),
    ):
        if values is None or f"{name}_db" not in curves:
            continue
        err = chunk_errors(values.transpose("frame", ...), chunk, how=how, baseline_n_active=ref, name=name)
        for var in (f"{name}_se_db", f"{name}_recording_sd_db"):
            curves[var] = err[var].assign_coords(step=curves["step"]).drop_vars(["n_active", "n_frames"])
        value, se = curves[f"{name}_db"], curves[f"{name}_se_db"]
        curves[f"{name}_lo_db"] = (value - _Z95 * se).assign_attrs(units="dB", long_name="value - 1.96 SE")
        curves[f"{name}_hi_db"] = (value + _Z95 * se).assign_attrs(units="dB", long_name="value + 1.96 SE")
    curves.attrs["twin_chunk_frames"] = int(np.bincount(chunk).max())
    return curves
