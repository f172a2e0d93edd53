"""Host IF synthesis: targets + thermal noise + interference -> an ADC dataset exactly like the
ones ingest produces (``source = "simulation"``), and its detection-level twin for radars that
only report detections.

* Thermal noise: circular complex Gaussian with power ``k T0 F f_s * receive_gain`` per sample
  (:attr:`radarlab.sim.host.Host.noise_power_w`).
* Everything random comes from the one ``numpy.random.Generator`` passed in: it seeds a
  :class:`numpy.random.SeedSequence` whose children give every frame its own noise stream and
  its own interference stream (carrier redraws). A run with the interferers switched off
  therefore sees the same noise, frame by frame: the noise-floor rise is measured against that.
* ``active_interferers`` per frame comes from the scene's activation plan.
* The ADC (clipping at full scale, quantisation) acts on the sum.

Entry points: :func:`simulate_adc` (a whole run, in memory), :func:`iter_frames` (one frame at
a time, bounded memory), :func:`compose_frame` (targets + noise + caller-made interference for
one frame; the highway study uses it), :func:`simulate_detections` (the ADC run through the
processing chain's CA-CFAR or fixed-threshold detector).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from radarlab.datasets import adc_dataset
from radarlab.physics import w_to_dbm
from radarlab.sim.host import Host
from radarlab.sim.interference import ReceivedInterferer, frame_carriers_hz, synthesize_interference
from radarlab.sim.targets import PointTarget, TargetEchoes, synthesize_targets

__all__ = [
    "FrameStreams",
    "Scene",
    "compose_frame",
    "frame_pair",
    "iter_frames",
    "simulate_adc",
    "simulate_adc_runs",
    "simulated_adc_dataset",
    "simulate_detections",
    "standard_complex_normal",
    "thermal_noise",
]


@dataclass(frozen=True)
class Scene:
    """What the host sees: targets, interferers (with received powers already computed, see
    :mod:`radarlab.sim.scenes`) and the activation plan ``((start_frame, active ids), ...)``
    (sorted by start frame; before the first step nothing is on). ``activation=None`` means
    every interferer is on in every frame."""

    targets: tuple[PointTarget, ...] = ()
    interferers: tuple[ReceivedInterferer, ...] = ()
    activation: tuple[tuple[int, frozenset[int]], ...] | None = None
    name: str = "scene"
    attrs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        ids = [itf.id for itf in self.interferers]
        if len(set(ids)) != len(ids):
            raise ValueError("scene interferer ids must be unique")
        if self.activation is not None:
            starts = [s for s, _ in self.activation]
            if starts != sorted(starts):
                raise ValueError("scene activation steps must be sorted by start frame")
            known = set(ids)
            for start, active in self.activation:
                unknown = sorted(set(active) - known)
                if unknown:
                    raise ValueError(
                        f"activation step at frame {start} names unknown interferer(s) {unknown}"
                    )

    def active_ids(self, frame: int) -> frozenset[int]:
        """Ids of the interferers that are on in ``frame``."""
        if self.activation is None:
            return frozenset(itf.id for itf in self.interferers)
        current: frozenset[int] = frozenset()
        for start, active in self.activation:
            if frame >= start:
                current = frozenset(active)
            else:
                break
        return current

    def active_interferers(self, frame: int) -> list[ReceivedInterferer]:
        ids = self.active_ids(frame)
        return [itf for itf in self.interferers if itf.id in ids]


class FrameStreams:
    """Per-frame random streams derived from one Generator: ``noise(f)`` and ``interference(f)``
    are independent Generators, the same for a given seed whatever else is switched on."""

    def __init__(self, rng: np.random.Generator):
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator (seed it for reproducible runs)")
        self.entropy = int(rng.integers(0, 2**63 - 1))

    def _child(self, kind: int, frame: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.entropy, kind, int(frame)]))

    def noise(self, frame: int) -> np.random.Generator:
        return self._child(0, frame)

    def interference(self, frame: int) -> np.random.Generator:
        return self._child(1, frame)


def standard_complex_normal(rng: np.random.Generator, out: np.ndarray) -> np.ndarray:
    """Fill the complex64 array ``out`` with circular complex Gaussian values whose real and
    imaginary parts are independent standard normals (E|z|^2 = 2), and return it.

    Box-Muller in polar form: magnitude sqrt(-2 ln(1 - u)) from a float64 uniform u (so the
    magnitude is not cut short before 8.5), phase 2 pi v from a float32 uniform v; u is drawn
    for all values first, then v. Exact for exact uniforms, and about 2.4x faster than numpy's
    ziggurat ``standard_normal`` for the I and Q parts, which dominated a simulated frame."""
    flat = out.reshape(-1)
    n = flat.size
    mag = np.empty(n, dtype=np.float32)
    u = rng.random(n)
    np.subtract(1.0, u, out=u)  # (0, 1]: the log is finite
    mag[:] = u
    del u
    np.log(mag, out=mag)
    mag *= np.float32(-2.0)
    np.sqrt(mag, out=mag)
    phase = rng.random(n, dtype=np.float32)
    phase *= np.float32(2.0 * np.pi)
    parts = flat.view(np.float32)
    re, im = parts[0::2], parts[1::2]
    np.cos(phase, out=re)
    np.sin(phase, out=im)
    re *= mag
    im *= mag
    return out


def thermal_noise(host: Host, rng: np.random.Generator, shape: Sequence[int] | None = None) -> np.ndarray:
    """Complex Gaussian noise of power ``host.noise_power_w`` per sample, complex64, in the
    dataset layout (chirp, channel, sample) unless ``shape`` says otherwise
    (:func:`standard_complex_normal` scaled by sqrt(power / 2))."""
    w = host.waveform
    if shape is None:
        shape = (w.n_loops, w.n_virtual, w.n_samples) if w.n_tx > 1 else (w.n_chirps, w.n_rx, w.n_samples)
    out = standard_complex_normal(rng, np.empty(tuple(shape), dtype=np.complex64))
    out *= np.float32(np.sqrt(host.noise_power_w / 2.0))
    return out


def compose_frame(
    host: Host,
    *,
    targets: Sequence[PointTarget] = (),
    interference: np.ndarray | None = None,
    frame_start_s: float = 0.0,
    rng: np.random.Generator | None = None,
    digitise: bool = True,
) -> np.ndarray:
    """One frame in the dataset layout (chirp, channel, sample), complex64: echoes of
    ``targets`` + ``interference`` (time-order ``(n_chirps, n_rx, n_samples)`` as returned by
    :func:`radarlab.sim.interference.synthesize_interference`, or already in dataset layout) +
    thermal noise drawn from ``rng`` (None: no noise), then the ADC."""
    signal = synthesize_targets(host, targets, frame_start_s=frame_start_s)
    if interference is not None:
        itf = np.asarray(interference)
        if itf.shape == signal.shape:
            signal += itf
        else:
            cube = host.to_dataset_layout(signal)
            if itf.shape != cube.shape:
                raise ValueError(
                    f"interference has shape {itf.shape}; expected {signal.shape} (time order) "
                    f"or {cube.shape} (dataset layout)"
                )
            signal = cube + itf
            return _finish(host, signal, rng, digitise)
    return _finish(host, host.to_dataset_layout(signal), rng, digitise)


def _finish(host: Host, cube: np.ndarray, rng: np.random.Generator | None, digitise: bool) -> np.ndarray:
    out = cube.astype(np.complex64, copy=cube.dtype != np.complex64)
    if rng is not None:
        out += thermal_noise(host, rng, out.shape)
    if digitise and host.adc_full_scale is not None:
        out = host.digitise(out)
    return out


def _frame(
    host: Host,
    scene: Scene,
    frame: int,
    streams: FrameStreams,
    *,
    noise: bool,
    interference: bool,
    echoes: TargetEchoes | None = None,
) -> tuple[np.ndarray, int]:
    start = host.frame_start_s(frame)
    active = scene.active_interferers(frame)
    if echoes is None:
        echoes = TargetEchoes(host, scene.targets, dtype=np.complex64, cache=False)
    signal = echoes(start)
    if interference and active:
        carriers = frame_carriers_hz(active, streams.interference(frame))
        synthesize_interference(host, active, frame_start_s=start, carriers_hz=carriers, out=signal)
    cube = _finish(host, host.to_dataset_layout(signal), streams.noise(frame) if noise else None, True)
    return cube, len(active)


def frame_pair(
    host: Host, scene: Scene, frame: int, streams: FrameStreams
) -> tuple[np.ndarray, np.ndarray, int]:
    """Frame ``frame`` without and with its active interferers (same targets and noise), both in
    the dataset layout after the ADC, and the active count: what :func:`iter_frames` yields with
    ``interference=False`` and ``True``, computed once."""
    start = host.frame_start_s(frame)
    active = scene.active_interferers(frame)
    clean = compose_frame(
        host, targets=scene.targets, frame_start_s=start, rng=streams.noise(frame), digitise=False
    )
    with_itf = clean
    if active:
        carriers = frame_carriers_hz(active, streams.interference(frame))
        with_itf = clean.copy()
        w = host.waveform
        synthesize_interference(
            host,
            active,
            frame_start_s=start,
            carriers_hz=carriers,
            out=with_itf.reshape(w.n_chirps, w.n_rx, w.n_samples),
        )
    if host.adc_full_scale is not None:
        clean, with_itf = host.digitise(clean), host.digitise(with_itf)
    return clean, with_itf, len(active)


def iter_frames(
    host: Host,
    scene: Scene,
    *,
    n_frames: int,
    rng: np.random.Generator | None = None,
    noise: bool = True,
    interference: bool = True,
    frames: Iterable[int] | None = None,
    streams: FrameStreams | None = None,
) -> Iterator[tuple[int, np.ndarray, int]]:
    """Yield ``(frame, cube, n_active)`` for every frame; ``cube`` is (chirp, channel, sample)
    complex64. ``interference=False`` gives the same run with every interferer off (pass the
    same ``streams``, or an rng in the same state, to get the same noise)."""
    if streams is None:
        if rng is None:
            raise ValueError("give rng (a seeded numpy.random.Generator) or streams")
        streams = FrameStreams(rng)
    echoes = TargetEchoes(host, scene.targets, dtype=np.complex64)
    for f in range(int(n_frames)) if frames is None else frames:
        cube, n_active = _frame(
            host, scene, int(f), streams, noise=noise, interference=interference, echoes=echoes
        )
        yield int(f), cube, n_active


def simulate_adc(
    host: Host,
    scene: Scene,
    *,
    n_frames: int,
    rng: np.random.Generator,
    noise: bool = True,
    interference: bool = True,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    attrs: dict[str, Any] | None = None,
    lazy: bool = False,
) -> xr.Dataset:
    """Simulate ``n_frames`` frames and return an ADC dataset (:func:`radarlab.datasets.adc_dataset`,
    ``source="simulation"``, ``format="simulation"``) with ``active_interferers`` per frame.

    ``progress`` wraps the frame iterator (e.g. :func:`radarlab.commands.common.progress`).
    ``lazy=True`` returns a dask-backed ``adc`` with one chunk per frame, each frame simulated
    when computed (e.g. while :func:`radarlab.io.write_netcdf` writes it), so a long twin never
    sits in memory whole; the samples are the same as the eager run's (per-frame streams)."""
    if isinstance(n_frames, bool) or int(n_frames) < 1:
        raise ValueError(f"n_frames must be a positive integer, got {n_frames!r}")
    w = host.waveform
    n_frames = int(n_frames)
    first = (w.n_loops, w.n_virtual, w.n_samples) if w.n_tx > 1 else (w.n_chirps, w.n_rx, w.n_samples)
    active = np.array([len(scene.active_ids(f)) for f in range(n_frames)], dtype=np.int32)
    if lazy:
        import dask
        import dask.array as da

        streams = FrameStreams(rng)
        echoes = TargetEchoes(host, scene.targets, dtype=np.complex64)

        def one(f: int) -> np.ndarray:
            return _frame(host, scene, f, streams, noise=noise, interference=interference, echoes=echoes)[0][
                None
            ]

        cube = da.concatenate(
            [
                da.from_delayed(
                    dask.delayed(one, name=f"simulate-frame-{streams.entropy}-{f}")(f),
                    shape=(1, *first),
                    dtype=np.complex64,
                )
                for f in range(n_frames)
            ],
            axis=0,
        )
    else:
        cube = np.empty((n_frames, *first), dtype=np.complex64)
        _fill(cube, host, scene, rng, noise=noise, interference=interference, progress=progress)
    frame_time = np.array([host.frame_start_s(f) for f in range(n_frames)])
    return _adc_of(host, scene, cube, frame_time, active, noise, interference, attrs)


def _fill(
    cube: np.ndarray,
    host: Host,
    scene: Scene,
    rng: np.random.Generator,
    *,
    noise: bool,
    interference: bool,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> None:
    """Simulate ``len(cube)`` frames of ``scene`` (frames 0, 1, ...) into ``cube``."""
    it: Iterable[tuple[int, np.ndarray, int]] = iter_frames(
        host, scene, n_frames=len(cube), rng=rng, noise=noise, interference=interference
    )
    if progress is not None:
        it = progress(it)
    for f, frame_cube, _ in it:
        cube[f] = frame_cube


def _adc_of(
    host: Host,
    scene: Scene,
    cube: np.ndarray,
    frame_time: np.ndarray,
    active: np.ndarray,
    noise: bool,
    interference: bool,
    attrs: dict[str, Any] | None,
    frame: np.ndarray | None = None,
) -> xr.Dataset:
    w = host.waveform
    all_attrs = {
        "simulation_scene": scene.name,
        "noise_figure_db": host.noise_figure_db,
        "tx_power_dbm": host.tx_power_dbm,
        "tx_gain_dbi": host.tx_gain_dbi,
        "rx_gain_dbi": host.rx_gain_dbi,
        "receive_gain_db": host.receive_gain_db,
        "noise_power_dbm": float(w_to_dbm(host.noise_power_w)),
        "if_band_low_hz": host.if_filter.band_low_hz,
        "if_band_high_hz": host.if_filter.band_high_hz,
        "lpf_shape": host.if_filter.shape,
        "lpf_order": host.if_filter.order,
        "n_interferers": len(scene.interferers),
        "simulation_noise": int(noise),
        "simulation_interference": int(interference),
    }
    if host.adc_bits is not None:
        all_attrs["adc_bits"] = int(host.adc_bits)
    all_attrs.update(scene.attrs)
    if attrs:
        all_attrs.update(attrs)
    return adc_dataset(
        cube,
        w,
        frame=frame,
        valid=np.ones(cube.shape[:2], dtype=bool),
        frame_time_s=frame_time,
        active_interferers=active,
        radar=host.radar,
        source="simulation",
        format="simulation",
        source_files=(),
        attrs=all_attrs,
    )


def simulated_adc_dataset(
    host: Host,
    scene: Scene,
    cube: np.ndarray,
    *,
    frame_time_s: np.ndarray,
    active_interferers: np.ndarray,
    frame: np.ndarray | None = None,
    noise: bool = True,
    interference: bool = True,
) -> xr.Dataset:
    """The ADC dataset :func:`simulate_adc` returns, around frames the caller simulated
    (``cube`` (frame, chirp, channel, sample) complex64 in the dataset layout)."""
    return _adc_of(
        host, scene, cube, frame_time_s, active_interferers, noise, interference, None, frame=frame
    )


def simulate_adc_runs(
    host: Host,
    runs: Sequence[tuple[Scene, int, np.random.Generator]],
    *,
    first_frame: int = 0,
    noise: bool = True,
    interference: bool = True,
) -> xr.Dataset:
    """Several independent runs ``(scene, n_frames, rng)`` in one ADC dataset, one after the
    other along ``frame`` (numbered from ``first_frame``): run ``i``'s frames are exactly those
    of ``simulate_adc(host, scene_i, n_frames=n_i, rng=rng_i)`` (each run starts at its own
    time 0), so one chain call can process them all. Attributes are those of the first run."""
    if not runs:
        raise ValueError("simulate_adc_runs needs at least one run")
    w = host.waveform
    first = (w.n_loops, w.n_virtual, w.n_samples) if w.n_tx > 1 else (w.n_chirps, w.n_rx, w.n_samples)
    sizes = [int(n) for _, n, _ in runs]
    if any(n < 1 for n in sizes):
        raise ValueError(f"every run needs n_frames >= 1, got {sizes}")
    cube = np.empty((sum(sizes), *first), dtype=np.complex64)
    times, active = [], []
    a = 0
    for (scene, _, rng), n in zip(runs, sizes, strict=True):
        _fill(cube[a : a + n], host, scene, rng, noise=noise, interference=interference)
        times.append([host.frame_start_s(f) for f in range(n)])
        active.append([len(scene.active_ids(f)) for f in range(n)])
        a += n
    return _adc_of(
        host,
        runs[0][0],
        cube,
        np.concatenate(times),
        np.concatenate(active).astype(np.int32),
        noise,
        interference,
        None,
        frame=np.arange(first_frame, first_frame + cube.shape[0]),
    )


def simulate_detections(
    host: Host,
    scene: Scene,
    *,
    n_frames: int,
    rng: np.random.Generator,
    detector: str = "ca_cfar",
    config: Any = None,
    adc: xr.Dataset | None = None,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> xr.Dataset:
    """The detection-level twin for radars that report only detections (B: CA-CFAR, C: fixed
    threshold): simulate the ADC run (or take ``adc``), run it through
    :func:`radarlab.chain.pipeline.process` with ``detector`` (or a full ``config``) and return
    the detection dataset, like an ingested B/C log (``source="simulation"``)."""
    from radarlab.chain.pipeline import ChainConfig, process

    if adc is None:
        adc = simulate_adc(host, scene, n_frames=n_frames, rng=rng, progress=progress)
    cfg = config if config is not None else ChainConfig(detector=detector)
    det = process(adc, cfg)["detections"].to_dataset()
    det.attrs.update({"simulation_scene": scene.name, "detector": cfg.detector, "source": "simulation"})
    return det
