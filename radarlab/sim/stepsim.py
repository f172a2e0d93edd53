"""One hardware realisation through every activation step at once, with common random numbers.

:func:`simulate_steps` gives, for the interferer sets ``A_0, A_1, ...`` of a plan, the frames
``simulate_adc(host, scene with A_s on, n_frames=n, rng=g)`` would give for every step ``s``
when each step is handed a generator ``g`` in the same state: the same targets, the same
thermal noise frame by frame (common random numbers) and the same interferer timing. Frames are
computed once per distinct content: with fixed carriers, frame ``f`` of step ``s`` depends only
on which interferers of ``A_s`` have an in-band burst in frame ``f`` (``H_s,f``; an interferer
with no burst adds nothing, :func:`radarlab.sim.interference.interference_bursts`), so steps
with the same ``H_s,f`` share one frame. Where an interferer hops (its carrier is redrawn per
frame from a stream whose draws depend on which interferers are on) every step gets its own.

Returned as :class:`StepFrames`: ``cube[index[s, f]]`` is frame ``f`` of step ``s``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radarlab.sim.host import Host
from radarlab.sim.ifsim import FrameStreams, Scene, _finish, thermal_noise
from radarlab.sim.interference import Bursts, frame_carriers_hz, interference_bursts, synthesize_interference
from radarlab.sim.targets import TargetEchoes

__all__ = ["StepFrames", "simulate_steps"]


@dataclass(frozen=True)
class StepFrames:
    """Distinct frames ``cube`` (U, chirp, channel, sample) complex64 in the dataset layout,
    ``index`` (S, n_frames): the row of ``cube`` that is frame ``f`` of step ``s``, and
    ``n_active`` (S,): interferers on in each step."""

    cube: np.ndarray
    index: np.ndarray
    n_active: np.ndarray


def _subset(bursts: Bursts, positions: np.ndarray, n_all: int) -> Bursts:
    """The rows of ``bursts`` (indexed on the full interferer list) of the interferers at
    ``positions``, re-indexed on the list of those interferers (order kept)."""
    keep = np.isin(bursts.interferer, positions)
    remap = np.full(n_all, -1, dtype=np.int64)
    remap[positions] = np.arange(positions.size)
    return Bursts(
        remap[bursts.interferer[keep]],
        bursts.chirp[keep],
        bursts.first[keep],
        bursts.stop[keep],
        bursts.f_m_hz[keep],
        bursts.alpha_m[keep],
        bursts.tau_s[keep],
        bursts.carrier_hz[keep],
        bursts.alpha_i[keep],
    )


def simulate_steps(
    host: Host,
    scene: Scene,
    active_sets: Sequence[frozenset[int]],
    *,
    n_frames: int,
    rng: np.random.Generator,
    noise: bool = True,
) -> StepFrames:
    """Frames ``0 .. n_frames - 1`` of ``scene`` under every interferer set of ``active_sets``
    (see the module docstring); ``rng`` is consumed as :func:`radarlab.sim.ifsim.simulate_adc`
    consumes it."""
    n = int(n_frames)
    if n < 1:
        raise ValueError(f"n_frames must be a positive integer, got {n_frames!r}")
    sets = [frozenset(int(i) for i in ids) for ids in active_sets]
    if not sets:
        raise ValueError("simulate_steps needs at least one interferer set")
    all_itf = list(scene.interferers)
    ids = [itf.id for itf in all_itf]
    unknown = sorted(set().union(*sets) - set(ids))
    if unknown:
        raise ValueError(f"interferer set names unknown interferer(s) {unknown}")
    hopping = any(itf.carrier_policy == "hopping" for itf in all_itf if any(itf.id in s for s in sets))
    positions = [np.array([p for p, i in enumerate(ids) if i in s], dtype=np.int64) for s in sets]
    streams = FrameStreams(rng)
    echoes = TargetEchoes(host, scene.targets, dtype=np.complex64)
    frames: list[np.ndarray] = []
    index = np.empty((len(sets), n), dtype=np.int64)
    for f in range(n):
        start = host.frame_start_s(f)
        union = None
        hit: frozenset[int] = frozenset()
        if not hopping and any(p.size for p in positions):
            union = interference_bursts(host, all_itf, frame_start_s=start)
            hit = frozenset(int(ids[j]) for j in np.unique(union.interferer))
        made: dict[object, int] = {}
        noise_f = thermal_noise(host, streams.noise(f)) if noise else None  # dataset layout
        for s, (ids_s, pos) in enumerate(zip(sets, positions, strict=True)):
            key: object = s if hopping else (ids_s & hit)
            if key in made:
                index[s, f] = made[key]
                continue
            signal = echoes(start)
            active = [all_itf[p] for p in pos]
            if active and (hopping or key):
                if hopping:
                    carriers = frame_carriers_hz(active, streams.interference(f))
                    synthesize_interference(
                        host, active, frame_start_s=start, carriers_hz=carriers, out=signal
                    )
                else:
                    assert union is not None
                    sub = _subset(union, pos, len(all_itf))
                    synthesize_interference(host, active, frame_start_s=start, bursts=sub, out=signal)
            cube = _finish(host, host.to_dataset_layout(signal), None, False)
            if noise_f is not None:
                cube += noise_f
            if host.adc_full_scale is not None:
                cube = host.digitise(cube)
            made[key] = len(frames)
            index[s, f] = len(frames)
            frames.append(cube)
    cube = np.stack(frames)
    return StepFrames(cube, index, np.array([len(s) for s in sets], dtype=np.int64))
