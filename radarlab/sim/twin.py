"""The simulated twin of a session: the same waveform, receiver, targets, interferers and
activation plan, drawn from its own seed, long enough to estimate each step's expectation.

* Seed: :data:`DEFAULT_TWIN_SEED` unless the caller gives one; a ``[simulation] seed`` in the
  manifest is never used (it may be the one the recording was made with, and replaying it would
  make measurement and twin agree by construction).
* Length: ``frames_per_step`` frames in every activation step
  (:func:`default_twin_frames_per_step`), split into hardware realisations of the recording's
  step length: realisation ``r`` is one scene (drawn waveforms and carriers where the manifest
  does not state them, frame phases, clock drifts) used in every step, and its chunk of a step
  is a pseudo-recording of that step. Every draw comes from ``numpy.random.SeedSequence(seed)``:
  its first child spawns the realisations' scenes
  (:func:`radarlab.sim.scenes.draw_realisations`), its second the frames of every (step,
  realisation) chunk.
* Detector of a detection-level radar: the session's ``[analysis.chain]``, else
  :data:`DETECTION_RADARS` by radar letter.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import xarray as xr

from radarlab.errors import InputError
from radarlab.session import Session
from radarlab.sim.ifsim import Scene, simulate_adc, simulate_detections
from radarlab.sim.scenes import (
    build_scene,
    draw_realisations,
    frames_per_step_of,
    host_of,
    realisations_of,
    scene_activation,
    simulation_frames,
    with_activation,
)

__all__ = [
    "DEFAULT_TWIN_SEED",
    "DETECTION_RADARS",
    "TWIN_BATCH_BYTES",
    "TWIN_CHUNK_FRAMES",
    "TwinChunk",
    "TwinRealisation",
    "batch_safe",
    "default_twin_frames_per_step",
    "expected_rise_db",
    "is_detection_radar",
    "simulate_twin",
    "twin_batches",
    "twin_chain_config",
    "twin_chunks",
    "twin_detection_rates",
    "twin_realisations",
    "twin_seed",
    "twin_session",
]

#: The twin's default seed (``radarlab compare --seed``). A fixed constant, independent of any
#: seed the recording was made with: the twin knows the set-up, not the interferers' draws.
DEFAULT_TWIN_SEED = 20261214
#: Default twin length: ``TWIN_FACTOR`` times the recording's frames per step, at least
#: ``TWIN_MIN_FACTOR`` times, and otherwise capped at ``TWIN_MAX_FRAMES`` frames in all.
TWIN_FACTOR = 32
TWIN_MIN_FACTOR = 8
TWIN_MAX_FRAMES = 3000
#: Frames the twin simulates at a time (bounded memory however long the twin is).
TWIN_CHUNK_FRAMES = 200
#: radar letter -> detector of its detection-level twin (Radar B: CA-CFAR, Radar C: fixed threshold)
DETECTION_RADARS = {"B": "ca_cfar", "C": "fixed"}


def twin_seed(seed: int | None) -> int:
    """The twin's seed: ``seed`` if given, else :data:`DEFAULT_TWIN_SEED`."""
    return DEFAULT_TWIN_SEED if seed is None else int(seed)


def is_detection_radar(session: Session) -> bool:
    """True for a radar that reports only detections (its twin runs a detector)."""
    return session.radar.upper() in DETECTION_RADARS


def twin_chain_config(session: Session, mitigate: str | None = None) -> Any:
    """The chain settings of the session and its twin: ``[analysis.chain]``, with the detector
    of :data:`DETECTION_RADARS` for a detection-level radar whose table does not name one, and
    ``mitigate`` (a signal-level mitigation) where given."""
    from radarlab.chain.pipeline import ChainConfig

    table = session.analysis.get("chain") if session.analysis else None
    chain = dict(table) if isinstance(table, dict) else {}
    if is_detection_radar(session):
        chain.setdefault("detector", DETECTION_RADARS[session.radar.upper()])
    if mitigate:
        chain["mitigation"] = mitigate
    return ChainConfig.from_mapping(chain)


def default_twin_frames_per_step(recording_frames_per_step: int, n_steps: int) -> int:
    """Frames per activation step of the twin when not given: ``TWIN_FACTOR`` x the recording's
    (largest) step, but no more than ``TWIN_MAX_FRAMES`` in all unless that would give fewer than
    ``TWIN_MIN_FACTOR`` x; always a whole multiple of the recording's step, so that the twin
    splits into recording-length pseudo-recordings."""
    per = max(1, int(recording_frames_per_step))
    cap = TWIN_MAX_FRAMES // max(1, int(n_steps))
    factor = max(TWIN_MIN_FACTOR, min(TWIN_FACTOR, cap // per))
    return int(factor * per)


def twin_session(
    session: Session,
    frames_per_step: int | None = None,
    *,
    n_frames: int | None = None,
    recording_frames: int | None = None,
) -> Session:
    """The session as its twin simulates it. With ``frames_per_step`` every activation step of
    the plan, in order, gets that many frames; else ``n_frames`` frames (default
    :func:`radarlab.sim.scenes.simulation_frames` with the recording's ``recording_frames``)
    with the plan as recorded. The result's ``[simulation] n_frames`` is set."""
    from radarlab.sim.scenes import with_frames

    if frames_per_step is None:
        return with_frames(session, n_frames or simulation_frames(session, recording_frames))
    n = int(frames_per_step)
    if n < 1:
        raise InputError(f"twin frames per step must be >= 1, got {frames_per_step!r}")
    plan = scene_activation(session)
    if not plan:
        return with_frames(session, n)
    return with_frames(
        with_activation(session, tuple((j * n, ids) for j, (_, ids) in enumerate(plan))), n * len(plan)
    )


def simulate_twin(
    session: Session,
    *,
    seed: int | Sequence[int],
    detections: bool = False,
    noise: bool = True,
    n_frames: int | None = None,
    frames_per_step: int | None = None,
    recording_frames: int | None = None,
    chain_config: Any = None,
) -> xr.Dataset:
    """The twin as one run (:func:`twin_session`), the scene and every frame drawn from
    ``numpy.random.default_rng(seed)``. ``detections`` runs it through the chain's detector
    (``chain_config``, default :func:`twin_chain_config`) and returns a detection dataset, as a
    detection-level radar logs it; ``noise=False`` leaves the thermal noise out."""
    twin = twin_session(session, frames_per_step, n_frames=n_frames, recording_frames=recording_frames)
    n = simulation_frames(twin)
    rng = np.random.default_rng(seed)
    scene = build_scene(twin, rng)
    host = host_of(twin)
    if detections:
        cfg = chain_config if chain_config is not None else twin_chain_config(session)
        return simulate_detections(host, scene, n_frames=n, rng=rng, config=cfg)
    return simulate_adc(host, scene, n_frames=n, rng=rng, noise=noise)


@dataclass(frozen=True)
class TwinChunk:
    """One pseudo-recording of the twin: activation step ``step`` (position in the plan) with
    ``ids`` on, hardware realisation ``realisation``, ``n_frames`` frames at twin frame
    positions ``first_frame`` on, its scene (that realisation's, with ``ids`` on) and the
    generator its frames are drawn from."""

    index: int
    step: int
    ids: frozenset[int]
    first_frame: int
    n_frames: int
    scene: Scene
    rng: np.random.Generator
    realisation: int = 0


def _seed_sequences(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """(hardware, frames) children of the twin's root ``SeedSequence(seed)``."""
    hardware, frames = np.random.SeedSequence(int(seed)).spawn(2)
    return hardware, frames


def twin_chunks(
    session: Session, *, seed: int, frames_per_step: int, chunk_frames: int | None = None
) -> Iterator[TwinChunk]:
    """The twin's chunks in order: every activation step as ``frames_per_step`` frames, split
    into chunks of ``chunk_frames`` (at most :data:`TWIN_CHUNK_FRAMES`), chunk ``r`` of every
    step being hardware realisation ``r`` (one scene for all steps); seeds as in the module
    docstring."""
    twin = twin_session(session, frames_per_step)
    plan = scene_activation(twin) or ((0, frozenset(p.id for p in twin.interferers)),)
    n = int(frames_per_step)
    size = max(1, min(TWIN_CHUNK_FRAMES, int(chunk_frames or TWIN_CHUNK_FRAMES), n))
    starts = list(range(0, n, size))
    hardware_seq, frames_seq = _seed_sequences(seed)
    hardware = draw_realisations(twin, hardware_seq, len(starts))
    frame_seqs = frames_seq.spawn(len(plan) * len(starts))
    offset = 0
    k = 0
    for j, (_, ids) in enumerate(plan):
        for r, c0 in enumerate(starts):
            m = min(size, n - c0)
            rng = np.random.default_rng(frame_seqs[j * len(starts) + r])
            scene = replace(hardware[r], activation=((0, frozenset(ids)),))
            yield TwinChunk(k, j, frozenset(ids), offset, m, scene, rng, realisation=r)
            offset += m
            k += 1


@dataclass(frozen=True)
class TwinRealisation:
    """Hardware realisation ``realisation`` of the twin through every activation step with
    common random numbers (:func:`radarlab.sim.stepsim.simulate_steps`): its scene (every
    interferer; the steps say which are on), ``n_frames`` frames per step drawn from ``rng``,
    and per step ``(chunk index, step, ids, first twin frame)`` of the chunk it stands for."""

    realisation: int
    scene: Scene
    n_frames: int
    rng: np.random.Generator
    steps: tuple[tuple[int, int, frozenset[int], int], ...]


def twin_realisations(
    session: Session, *, seed: int, frames_per_step: int, chunk_frames: int | None = None
) -> list[TwinRealisation]:
    """The twin of :func:`twin_chunks` grouped by hardware realisation, with common random
    numbers: the chunks of realisation ``r`` in every step share their frames' generator, the
    one :func:`twin_chunks` gives step 0's chunk ``r`` (so every step sees the same thermal
    noise, frame by frame, and step 0 is unchanged). Same chunk indices, sizes and twin frame
    positions as :func:`twin_chunks`."""
    chunks = list(twin_chunks(session, seed=seed, frames_per_step=frames_per_step, chunk_frames=chunk_frames))
    n_real = 1 + max(ch.realisation for ch in chunks)
    _, frames_seq = _seed_sequences(seed)
    seqs = frames_seq.spawn(n_real)
    out = []
    for r in range(n_real):
        mine = [ch for ch in chunks if ch.realisation == r]
        scene = replace(mine[0].scene, activation=None)
        steps = tuple((ch.index, ch.step, ch.ids, ch.first_frame) for ch in mine)
        out.append(TwinRealisation(r, scene, mine[0].n_frames, np.random.default_rng(seqs[r]), steps))
    return out


#: ADC cube bytes the twin simulates and runs through the chain per call (:func:`twin_batches`).
TWIN_BATCH_BYTES = 96 * 2**20


def batch_safe(chain_config: Any) -> bool:
    """True when the chain gives every frame the same result however frames are grouped into
    calls: not for a ``fixed`` detector whose level is calibrated on the first block of a call."""
    return not (
        getattr(chain_config, "detector", None) == "fixed"
        and getattr(chain_config, "fixed_level_db", None) is None
    )


def twin_batches(
    chunks: Iterable[TwinChunk], host: Any, chain_config: Any = None, *, batch_bytes: int | None = None
) -> Iterator[list[TwinChunk]]:
    """Consecutive chunks grouped into batches of at most ``batch_bytes`` (default
    :data:`TWIN_BATCH_BYTES`) of complex64 ADC cube (at least one chunk each), to be simulated
    and processed in one call; one chunk per batch where :func:`batch_safe` says grouping would
    change the chain's results."""
    w = host.waveform
    frame_bytes = 8 * w.n_chirps * w.n_rx * w.n_samples
    limit = int(batch_bytes or TWIN_BATCH_BYTES)
    grouped = chain_config is None or batch_safe(chain_config)
    batch: list[TwinChunk] = []
    size = 0
    for ch in chunks:
        nbytes = ch.n_frames * frame_bytes
        if batch and (not grouped or size + nbytes > limit):
            yield batch
            batch, size = [], 0
        batch.append(ch)
        size += nbytes
    if batch:
        yield batch


def expected_rise_db(
    session: Session, counts: Sequence[int], *, seed: int, realisations: int | None = None
) -> list[float]:
    """Closed-form expected noise-floor rise (dB re the interference-free floor) of a session's
    twin with the interferers of the activation step that has ``n`` on, for each ``n`` in
    ``counts`` (NaN where no step has that many): the mean over the twin's first
    ``realisations`` hardware realisations (default ``[simulation] realisations``) of each
    realisation's closed form (:func:`radarlab.sim.interference.expected_noise_rise_db`, the
    expectation over interferer timing that a long recording of that hardware averages to)."""
    from radarlab.sim.interference import expected_noise_rise_db

    n_real = int(realisations or realisations_of(session))
    hardware = draw_realisations(session, _seed_sequences(seed)[0], n_real)
    host = host_of(session)
    sets: dict[int, frozenset[int]] = {}
    for step in session.activation:
        sets.setdefault(len(step.active), frozenset(step.active))
    out = []
    for n in counts:
        ids = sets.get(int(n))
        if ids is None:
            out.append(float("nan"))
            continue
        values = [
            expected_noise_rise_db(host, [itf for itf in scene.interferers if itf.id in ids])
            for scene in hardware
        ]
        out.append(float(np.mean(values)))
    return out


def twin_detection_rates(
    session: Session,
    *,
    seed: int,
    realisations: int | None = None,
    frames_per_step: int | None = None,
    counts: Sequence[int] | None = None,
    gate_m: float | None = None,
    chain_config: Any = None,
    progress: Any = None,
) -> dict[str, Any]:
    """Per activation step and reference target, the fraction of the twin's frames in which
    the chain's detector reports a detection within ``gate_m`` of the target's range (default
    two range cells), over ``realisations`` hardware realisations x ``frames_per_step`` frames
    (defaults: ``[simulation]``), streamed realisation by realisation: only the counts are kept.

    ``counts`` restricts the steps to those with that many interferers on. Returns
    ``{"n_active": (S,), "targets": names, "range_m": (T,), "rate": (S, T), "se": (S, T),
    "rate_by_realisation": (R, S, T)}``; ``se`` is the standard error of the rate from the
    spread over realisations."""
    from radarlab.sim.ifsim import simulate_detections

    host = host_of(session)
    n_real = int(realisations or realisations_of(session))
    fps = int(frames_per_step or frames_per_step_of(session))
    plan = [
        ids for _, ids in (scene_activation(session) or ((0, frozenset(p.id for p in session.interferers)),))
    ]
    if counts is not None:
        wanted = {int(c) for c in counts}
        plan = [ids for ids in plan if len(ids) in wanted]
    cfg = chain_config if chain_config is not None else twin_chain_config(session)
    gate = float(gate_m if gate_m is not None else 2.0 * host.waveform.range_resolution_m)
    ranges = np.array([t.range_m for t in session.targets], dtype=float)
    hardware_seq, frames_seq = _seed_sequences(seed)
    hardware = draw_realisations(session, hardware_seq, n_real)
    frame_seqs = frames_seq.spawn(n_real * len(plan))
    hits = np.zeros((n_real, len(plan), ranges.size))
    items: Any = list(enumerate(hardware))
    if progress is not None:
        items = progress(items)
    for r, scene in items:
        for j, ids in enumerate(plan):
            run = replace(scene, activation=((0, frozenset(ids)),))
            rng = np.random.default_rng(frame_seqs[r * len(plan) + j])
            det = simulate_detections(host, run, n_frames=fps, rng=rng, config=cfg)
            frame_of = np.asarray(det["detection_frame"].values)
            rng_m = np.asarray(det["range_m"].values)
            for f in range(fps):
                seen = rng_m[frame_of == det["frame"].values[f]]
                hits[r, j] += (np.abs(seen[None, :] - ranges[:, None]) <= gate).any(axis=1)
    per = hits / fps
    rate = per.mean(axis=0)
    se = per.std(axis=0, ddof=1) / np.sqrt(n_real) if n_real > 1 else np.full_like(rate, np.nan)
    return {
        "n_active": np.array([len(ids) for ids in plan]),
        "targets": [t.name for t in session.targets],
        "range_m": ranges,
        "rate": rate,
        "se": se,
        "rate_by_realisation": per,
    }
