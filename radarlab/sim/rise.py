"""Noise-floor rise of a simulated run, per activation step, against its same-seed twin with
every interferer off (``docs/physics.md``, "Noise floor").

Frames are simulated block by block and run through the processing chain
(:func:`radarlab.chain.pipeline.process`, detector off) so that the floor is the chain's one
definition (:func:`radarlab.chain.noise.noise_floor_db`): mean power of the channel-integrated
range-Doppler map away from the targets, zero Doppler and the band edges. Across the frames of
a step the floors are averaged in power (``rise_db``) and, for comparison, in dB
(``rise_db_mean_of_db``). The closed form of :func:`radarlab.sim.interference.expected_noise_rise_db`
is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from radarlab.datasets import adc_dataset
from radarlab.physics import power_mean_db
from radarlab.session import plan_steps
from radarlab.sim.host import Host
from radarlab.sim.ifsim import FrameStreams, Scene, compose_frame, frame_pair
from radarlab.sim.interference import (
    expected_inr,
    expected_noise_rise_db,
    frame_carriers_hz,
    interference_bursts,
    synthesize_interference,
)

__all__ = ["activation_steps", "noise_floors_db", "realisation_rises", "rise_by_step"]


def _floors(host: Any, blocks: list[np.ndarray], frames: list[int], config: Any) -> np.ndarray:
    from radarlab.chain.pipeline import process

    cube = np.stack(blocks)
    ds = adc_dataset(
        cube, host.waveform, frame=frames, source="simulation", format="simulation", radar=host.radar
    )
    return np.asarray(process(ds, config)["maps"]["noise_floor_db"].values, dtype=np.float64)


def noise_floors_db(
    host: Any,
    scene: Scene,
    *,
    n_frames: int,
    rng: np.random.Generator,
    config: Any = None,
    block_frames: int = 16,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame noise floor with the interferers as planned and with all of them off (same
    noise), dB of the input noise power per sample; and the active count: ``(floor, baseline,
    n_active)``, each ``(n_frames,)``."""
    from radarlab.chain.pipeline import ChainConfig

    cfg = config or ChainConfig(detector="none", exclude_range_m=tuple(t.range_m for t in scene.targets))
    streams = FrameStreams(rng)
    floor = np.empty(n_frames)
    base = np.empty(n_frames)
    active = np.zeros(n_frames, dtype=np.int32)
    starts: Iterable[int] = range(0, n_frames, block_frames)
    if progress is not None:
        starts = progress(starts)
    for b0 in starts:
        frames = list(range(b0, min(n_frames, b0 + block_frames)))
        on, off = [], []
        for f in frames:
            # one draw of targets + noise serves both runs: exactly the same-seed twin
            clean, with_itf, n_act = frame_pair(host, scene, f, streams)
            off.append(clean)
            on.append(with_itf)
            active[f] = n_act
        floor[frames] = _floors(host, on, frames, cfg)
        base[frames] = _floors(host, off, frames, cfg)
    return floor, base, active


def activation_steps(scene: Scene, n_frames: int) -> list[tuple[int, int, frozenset[int]]]:
    """``(first_frame, stop_frame, ids)`` of every activation step of ``scene`` inside
    ``n_frames`` frames (one step with every interferer when the scene has no plan)."""
    plan = scene.activation
    if plan is None:
        plan = ((0, frozenset(itf.id for itf in scene.interferers)),)
    return [(s.start, s.stop, s.ids) for s in plan_steps(plan, n_frames)]


def rise_by_step(
    host: Host,
    scene: Scene,
    floor_db: np.ndarray,
    baseline_db: np.ndarray,
    *,
    range_window: str | np.ndarray | None = "hann",
) -> list[dict[str, Any]]:
    """One record per activation step: frames, active ids and count, mean floor (power
    average), rise over the same-seed noise-only twin (power average and mean of dB), and the
    closed-form expected rise for the active interferers (weighted by ``range_window``, the
    chain's range window by default: bursts do not sit uniformly along the chirp)."""
    if isinstance(range_window, str):
        from radarlab.chain.windows import get_window

        range_window = get_window(range_window, host.waveform.n_samples)
    floor_db = np.asarray(floor_db, dtype=np.float64)
    baseline_db = np.asarray(baseline_db, dtype=np.float64)
    out = []
    by_id = {itf.id: itf for itf in scene.interferers}
    for start, stop, ids in activation_steps(scene, floor_db.shape[0]):
        sl = slice(start, stop)
        active = [by_id[i] for i in sorted(ids) if i in by_id]
        floor = float(power_mean_db(floor_db[sl]))
        base = float(power_mean_db(baseline_db[sl]))
        out.append(
            {
                "start_frame": int(start),
                "stop_frame": int(stop),
                "n_active": len(active),
                "active": sorted(int(i) for i in ids),
                "noise_floor_db": floor,
                "baseline_db": base,
                "rise_db": floor - base,
                "rise_db_mean_of_db": float(np.mean(floor_db[sl] - baseline_db[sl])),
                "closed_form_rise_db": (
                    expected_noise_rise_db(host, active, range_window=range_window) if active else 0.0
                ),
            }
        )
    return out


def _se(values: np.ndarray) -> float:
    """Standard error of the mean of independent values (NaN for fewer than two)."""
    return float(np.std(values, ddof=1) / np.sqrt(values.size)) if values.size > 1 else float("nan")


def _can_interfere(host: Host, interferers: Sequence[Any]) -> bool:
    """False when no interferer's sweep (or hopping band) can reach the host's IF band in any
    chirp: then no burst exists and the floor equals the interference-free one exactly."""
    return any(expected_inr(host, itf) > 0.0 for itf in interferers if itf.power_w > 0)


def realisation_rises(
    host: Host,
    scenes: Sequence[Scene],
    plan: Sequence[frozenset[int]],
    *,
    frames_per_step: int,
    seed: int | np.random.SeedSequence,
    config: Any = None,
    range_window: str | np.ndarray | None = "hann",
    block_frames: int = 8,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> dict[str, Any]:
    """The noise-floor rise of every activation step as an expectation over hardware.

    ``scenes`` are independent hardware realisations (:func:`radarlab.sim.scenes.draw_realisations`),
    ``plan`` the active ids of each step in order. Every realisation runs every step for
    ``frames_per_step`` frames. The thermal noise and targets of frame ``f`` of the schedule are
    the same in every realisation (from ``numpy.random.SeedSequence(seed)``'s first child), so
    each interference-free floor is computed once; each realisation's interference (hopping
    carriers) draws from its own child. Frames go through the chain in blocks and only their
    floors are kept; a frame without any burst, and a realisation whose interferers cannot reach
    the host's band, equal the interference-free floor exactly and are not processed.

    Per step: ``rise_db`` = mean over realisations of each realisation's rise (its frames'
    power-averaged floor, dB re the same frames without interference: what a recording of
    ``frames_per_step`` frames of that hardware shows), ``spread_db`` their standard
    deviation, ``se_db`` the Monte Carlo standard error of the mean (``spread_db / sqrt(R)``),
    ``closed_form_db`` the closed form (:func:`expected_noise_rise_db`, each realisation's own
    carriers, the limit of a long recording) averaged over the same realisations, and
    ``difference_se_db`` the standard error of the paired difference simulated - closed form.
    ``pooled_rise_db`` (``pooled_se_db``) is the power mean over every realisation's frames and
    ``pooled_closed_form_db`` its closed form, 10 log10 of the mean of (1 + INR) over the same
    realisations: free of the small-sample bias that a short realisation's dB value carries, it
    is the long-recording rise when the realisations share their carriers (a manifest that
    states them) and the expectation of the power over hardware otherwise.
    Returns ``{"steps": [...], "floor_db": (R, frames), "baseline_db": (frames,),
    "step_of_frame": (frames,)}`` (frames of the steps with something on only: a step with
    nothing on is not simulated, its rise is 0)."""
    from radarlab.chain.pipeline import ChainConfig

    if isinstance(range_window, str):
        from radarlab.chain.windows import get_window

        range_window = get_window(range_window, host.waveform.n_samples)
    targets = scenes[0].targets if scenes else ()
    cfg = config or ChainConfig(detector="none", exclude_range_m=tuple(t.range_m for t in targets))
    fps = int(frames_per_step)
    busy = [j for j, ids in enumerate(plan) if ids]  # a step with nothing on has a rise of exactly 0
    n = len(busy) * fps
    step_of = np.repeat(np.asarray(busy, dtype=np.int64), fps)
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    noise_seq, itf_seq = root.spawn(2)
    noise = FrameStreams(np.random.default_rng(noise_seq))
    itf_streams = [FrameStreams(np.random.default_rng(c)) for c in itf_seq.spawn(len(scenes))]
    w = host.waveform
    clean_cache: dict[int, np.ndarray] = {}

    def clean_frame(f: int) -> np.ndarray:
        if f not in clean_cache:
            clean_cache[f] = compose_frame(
                host, targets=targets, frame_start_s=host.frame_start_s(f), rng=noise.noise(f), digitise=False
            )
        return clean_cache[f]

    # the interference-free floor of every frame, once
    baseline = np.empty(n)
    for b0 in range(0, n, block_frames):
        frames = list(range(b0, min(n, b0 + block_frames)))
        blocks = [host.digitise(clean_frame(f)) for f in frames]
        baseline[frames] = _floors(host, blocks, frames, cfg) if frames else []
    floors = np.tile(baseline, (len(scenes), 1))
    closed = np.zeros((len(scenes), len(plan)))
    pending: list[tuple[int, int, np.ndarray]] = []

    def flush() -> None:
        if pending:
            vals = _floors(host, [c for _, _, c in pending], list(range(len(pending))), cfg)
            for (r, f, _), v in zip(pending, vals):
                floors[r, f] = v
            pending.clear()

    items: Iterable[Any] = list(enumerate(scenes))
    if progress is not None:
        items = progress(items)
    for r, scene in items:
        by_id = {itf.id: itf for itf in scene.interferers}
        for j, ids in enumerate(plan):
            active = [by_id[i] for i in sorted(ids) if i in by_id]
            closed[r, j] = expected_noise_rise_db(host, active, range_window=range_window) if active else 0.0
            if j not in busy or not _can_interfere(host, active):
                continue
            for f in range(busy.index(j) * fps, (busy.index(j) + 1) * fps):
                start = host.frame_start_s(f)
                carriers = frame_carriers_hz(active, itf_streams[r].interference(f))
                bursts = interference_bursts(host, active, frame_start_s=start, carriers_hz=carriers)
                if len(bursts) == 0:
                    continue
                cube = clean_frame(f).copy()
                synthesize_interference(
                    host, active, bursts=bursts, out=cube.reshape(w.n_chirps, w.n_rx, w.n_samples)
                )
                pending.append((r, f, host.digitise(cube)))
                if len(pending) >= block_frames:
                    flush()
    flush()
    steps = []
    for j, ids in enumerate(plan):
        if j in busy:
            sl = slice(busy.index(j) * fps, (busy.index(j) + 1) * fps)
            base = power_mean_db(baseline[sl])
            rise = np.array([power_mean_db(floors[r, sl]) - base for r in range(len(scenes))])
        else:
            rise = np.zeros(len(scenes))
        diff = rise - closed[:, j]
        # pooled: the power mean over every realisation and frame (delta-method SE over realisations)
        ratio = 10.0 ** (rise / 10.0)
        inr = 10.0 ** (closed[:, j] / 10.0)
        pooled_se = (
            10.0 / math.log(10.0) * float(np.std(ratio, ddof=1) / math.sqrt(ratio.size) / np.mean(ratio))
            if ratio.size > 1
            else float("nan")
        )
        steps.append(
            {
                "step": j,
                "n_active": len(ids),
                "active": sorted(int(i) for i in ids),
                "realisations": len(scenes),
                "frames_per_realisation": fps,
                "rise_db": float(np.mean(rise)),
                "spread_db": float(np.std(rise, ddof=1)) if rise.size > 1 else float("nan"),
                "se_db": _se(rise),
                "closed_form_db": float(np.mean(closed[:, j])),
                "closed_form_spread_db": float(np.std(closed[:, j], ddof=1))
                if rise.size > 1
                else float("nan"),
                "difference_db": float(np.mean(diff)),
                "difference_se_db": _se(diff),
                "pooled_rise_db": float(10.0 * np.log10(np.mean(ratio))),
                "pooled_se_db": pooled_se,
                "pooled_closed_form_db": float(10.0 * np.log10(np.mean(inr))),
                "rise_by_realisation_db": rise.tolist(),
            }
        )
    return {"steps": steps, "floor_db": floors, "baseline_db": baseline, "step_of_frame": step_of}
