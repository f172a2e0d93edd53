"""The simulated twin's per-step curves: the twin of :mod:`radarlab.sim.twin` (by default
every hardware realisation through all its steps with common noise, distinct frames only,
:func:`radarlab.sim.stepsim.simulate_steps`) through the chain in large batches (ADC sessions)
or the chain's detector and the target association (detection-level sessions), only the
per-frame results kept, then the same curves as the recording's with errors from the spread of
the chunk means."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import xarray as xr

from analyses.association import frame_association
from analyses.curves import AnalysisConfig, adc_curves, detection_curves
from radarlab.session import Session

__all__ = ["twin_curves"]

_Z95 = 1.959963984540054


def twin_chunks_of(session: Session, seed: int, frames_per_step: int, chunk_frames: int | None) -> Any:
    from radarlab.sim.twin import twin_chunks

    return twin_chunks(session, seed=seed, frames_per_step=frames_per_step, chunk_frames=chunk_frames)


def _chunk_parts(
    session: Session,
    host: Any,
    seed: int,
    frames_per_step: int,
    chunk_frames: int | None,
    chain_cfg: Any,
    run: Callable[[xr.Dataset], Any],
    batch_bytes: int | None,
) -> tuple[list[Any], list[np.ndarray]]:
    """Every chunk with its own noise, consecutive chunks batched."""
    from radarlab.sim.ifsim import simulate_adc_runs
    from radarlab.sim.twin import twin_batches

    per: list[Any] = []
    chunk_of: list[np.ndarray] = []
    chunks = twin_chunks_of(session, seed, frames_per_step, chunk_frames)
    for batch in twin_batches(chunks, host, chain_cfg, batch_bytes=batch_bytes):
        chunk_of.extend(np.full(ch.n_frames, ch.index) for ch in batch)
        runs = [(ch.scene, ch.n_frames, ch.rng) for ch in batch]
        per.append(run(simulate_adc_runs(host, runs, first_frame=batch[0].first_frame)))
    return per, chunk_of


def _shared_noise_parts(
    session: Session,
    host: Any,
    seed: int,
    frames_per_step: int,
    chunk_frames: int | None,
    run: Callable[[xr.Dataset], Any],
    batch_bytes: int | None,
) -> tuple[list[Any], list[np.ndarray]]:
    """Every realisation through all steps with common noise; distinct frames only are run
    through the chain (in batches), then every twin frame is picked from them in twin order."""
    from radarlab.sim.ifsim import simulated_adc_dataset
    from radarlab.sim.stepsim import simulate_steps
    from radarlab.sim.twin import TWIN_BATCH_BYTES, twin_realisations

    w = host.waveform
    limit = int(batch_bytes or TWIN_BATCH_BYTES)
    frame_bytes = 8 * w.n_chirps * w.n_rx * w.n_samples
    parts: list[Any] = []
    pending: list[np.ndarray] = []
    pending_active: list[np.ndarray] = []
    n_done = 0
    n_pending = 0
    # per chunk: (chunk index, first twin frame, unique-frame ids, active count)
    picks: list[tuple[int, int, np.ndarray, int]] = []

    def flush() -> None:
        nonlocal pending, pending_active, n_done, n_pending
        if not pending:
            return
        cube = np.concatenate(pending)
        frame_time = np.zeros(cube.shape[0])
        adc = simulated_adc_dataset(
            host,
            _named_scene(session),
            cube,
            frame_time_s=frame_time,
            active_interferers=np.concatenate(pending_active),
            frame=np.arange(n_done, n_done + cube.shape[0]),
        )
        parts.append(run(adc))
        n_done += cube.shape[0]
        pending, pending_active, n_pending = [], [], 0

    for real in twin_realisations(
        session, seed=seed, frames_per_step=frames_per_step, chunk_frames=chunk_frames
    ):
        sets = [ids for _, _, ids, _ in real.steps]
        out = simulate_steps(host, real.scene, sets, n_frames=real.n_frames, rng=real.rng)
        if n_pending and (n_pending + out.cube.shape[0]) * frame_bytes > limit:
            flush()
        base = n_done + n_pending
        pending.append(out.cube)
        # the active count a distinct frame is labelled with is irrelevant: it is relabelled below
        pending_active.append(np.zeros(out.cube.shape[0], dtype=np.int32))
        n_pending += out.cube.shape[0]
        for s, (index, _, ids, first) in enumerate(real.steps):
            picks.append((index, first, base + out.index[s], len(ids)))
    flush()
    picks.sort(key=lambda p: p[1])
    order = np.concatenate([p[2] for p in picks])
    frames = np.concatenate([np.arange(p[1], p[1] + p[2].size) for p in picks])
    active = np.concatenate([np.full(p[2].size, p[3], dtype=np.int32) for p in picks])
    chunk_of = [np.full(p[2].size, p[0]) for p in picks]

    def pick(x: Any) -> Any:
        x = x.isel(frame=order).assign_coords(frame=frames)
        if "active_interferers" in x.coords:
            x = x.assign_coords(active_interferers=("frame", active))
        return x

    if parts and isinstance(parts[0], xr.Dataset) and "range_doppler" in parts[0]:
        # the maps stay distinct (the detectors run on each distinct frame once, see
        # analyses.curves.adc_curves); only the per-frame results are laid out in twin order
        distinct = _concat_frames(parts)
        full = pick(distinct.drop_vars("range_doppler"))
        return [DistinctMaps(full, distinct["range_doppler"], order)], chunk_of
    if parts and isinstance(parts[0], list):
        cols = []
        for c in range(len(parts[0])):
            col = [p[c] for p in parts]
            if all(x is None for x in col):
                cols.append(None)
                continue
            col = [
                x if x is not None else xr.full_like(p[2], np.nan, dtype=float) for x, p in zip(col, parts)
            ]
            cols.append(pick(_concat_frames(col)))
        return [tuple(cols)], chunk_of
    return [pick(_concat_frames(parts))], chunk_of


@dataclass(frozen=True)
class DistinctMaps:
    """The chain's per-frame results of every twin frame (``per_frame``: ``noise_floor_db``,
    ``reference_snr_db``, in twin order) with the range-Doppler maps of the distinct frames only
    (``maps``, dB): frame ``i`` of ``per_frame`` has the map ``maps[index[i]]``."""

    per_frame: xr.Dataset
    maps: xr.DataArray
    index: np.ndarray


def _named_scene(session: Session) -> Any:
    from radarlab.sim.ifsim import Scene

    return Scene(name=session.name)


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
    batch_bytes: int | None = None,
    common_noise: bool = True,
) -> tuple[xr.Dataset, list[str]]:
    """The twin's curves and warnings (see :mod:`radarlab.sim.twin` for how it is drawn).

    Errors: frames of one chunk share a timing draw, so the twin's standard errors
    (``noise_rise_se_db``, ``snr_loss_se_db``; intervals = value +- 1.96 SE) come from the spread
    of the chunk means (:func:`analyses.uncertainty.chunk_errors`), and ``*_recording_sd_db``
    says how far one recording of the chunk's length scatters around the expectation.

    ``common_noise`` (the default): every step of a hardware realisation sees the same thermal
    noise frame by frame (:func:`radarlab.sim.twin.twin_realisations`), and a frame whose
    content repeats that of another step (no new interferer in band) is simulated and run
    through the chain once (:func:`radarlab.sim.stepsim.simulate_steps`). Each step's frames
    have the same distribution as with independent noise; the errors (step and reference
    taken as independent) are then conservative. ``common_noise=False`` (and a ``fixed``
    detector calibrated per call, :func:`radarlab.sim.twin.batch_safe`): every chunk its own
    noise (:func:`radarlab.sim.twin.twin_chunks`).

    Frames are simulated and run through the chain in batches of up to ``batch_bytes`` of ADC
    cube per call (:data:`radarlab.sim.twin.TWIN_BATCH_BYTES`); every frame is the one it
    would be alone, so the curves do not depend on the batching."""
    from radarlab.chain.pipeline import process
    from radarlab.sim.scenes import host_of

    host = host_of(session)
    ranges = [t.range_m for t in session.targets] or None

    # an ADC twin keeps only the maps, floors and SNRs, which do not depend on the chain's
    # detector: skip its detections (the curves run their own detectors on the maps)
    maps_cfg = chain_cfg if detections else replace(chain_cfg, detector="none")

    def run(adc: xr.Dataset) -> Any:
        if detections:
            det = process(adc, chain_cfg)["detections"].to_dataset()
            return list(frame_association(det, session.targets, range_tol_m=cfg.gate_m))
        proc = process(adc, maps_cfg, target_ranges_m=ranges)["maps"].to_dataset()
        keep = [v for v in ("noise_floor_db", "reference_snr_db", "range_doppler") if v in proc]
        return proc[keep].load()

    from radarlab.sim.twin import batch_safe

    if common_noise and batch_safe(chain_cfg):
        per, chunk_of = _shared_noise_parts(
            session, host, seed, frames_per_step, chunk_frames, run, batch_bytes
        )
    else:
        per, chunk_of = _chunk_parts(
            session, host, seed, frames_per_step, chunk_frames, chain_cfg, run, batch_bytes
        )
    chunk = np.concatenate(chunk_of)
    if detections:
        from analyses.snr import target_snr_from_log

        cols = list(zip(*per))
        joined = [None if col[0] is None else _concat_frames(list(col)) for col in cols]
        curves, warns = detection_curves(joined[0], joined[1], joined[2], session, cfg, noise_db=joined[3])
        floor, snr = joined[3], target_snr_from_log(joined[0], joined[1])
    elif len(per) == 1 and isinstance(per[0], DistinctMaps):
        proc = per[0].per_frame
        curves, warns = adc_curves(proc, session, cfg, maps=per[0].maps, map_index=per[0].index)
    else:
        proc = _concat_frames(per)
        curves, warns = adc_curves(proc, session, cfg)
    if not detections:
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
