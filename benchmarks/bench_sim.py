"""Simulator benchmark: one Radar A frame (512 chirps x 472 samples x 4 RX) with 30 interferers,
sparse synthesis against the dense reference in the same run (target: >= 10x); a whole
anechoic frame (targets + noise + 30 interferers, dataset layout) against the frame period
(real time, 66.7 ms; target >= 3x) and against a baseline in the same run (the earlier
complex128 echoes and two-pass noise) and the bare noise draw, min / median / max of the
repeats; the noise draw (Box-Muller in polar form) against numpy's ziggurat normals for I and
Q; and simulated frames per second for each preset.

Run: ``python benchmarks/bench_sim.py [--repeats N]``. Timings are the best of N (the machine
is shared); the ratios measured in one run are the headline.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from radarlab.sim.dense import synthesize_interference_dense
from radarlab.sim.host import Host
from radarlab.sim.ifsim import FrameStreams, iter_frames
from radarlab.sim.interference import (
    ReceivedInterferer,
    draw_timing,
    frame_carriers_hz,
    interference_bursts,
    synthesize_interference,
)
from radarlab.sim.presets import PRESETS, preset_session
from radarlab.sim.scenes import build_scene, host_of
from radarlab.waveform import RADAR_A, draw_waveform

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def radar_a_frame(repeats: int) -> None:
    rng = np.random.default_rng(1)
    host = Host(RADAR_A)
    itfs = []
    for i in range(30):
        wf = draw_waveform(("LRR", "SRR", "SBZA")[i % 3], rng)
        start, drift = draw_timing(wf, rng)
        # carriers redrawn near the host's sweep so that every interferer hits this frame
        itfs.append(
            ReceivedInterferer(
                wf,
                1e-9,
                start - 0.5 * wf.frame_period_s * rng.random(),
                drift,
                "hopping",
                (76.8e9, 77.3e9),
                azimuth_deg=float(rng.uniform(-30, 30)),
                id=i,
            )
        )
    carriers = frame_carriers_hz(itfs, rng)
    bursts = interference_bursts(host, itfs, carriers_hz=carriers)
    sparse = synthesize_interference(host, itfs, carriers_hz=carriers)
    dense = synthesize_interference_dense(host, itfs, carriers_hz=carriers)
    err = np.linalg.norm(sparse - dense) / np.linalg.norm(dense)
    t_sparse = best_of(lambda: synthesize_interference(host, itfs, carriers_hz=carriers), repeats)
    t_dense = best_of(
        lambda: synthesize_interference_dense(host, itfs, carriers_hz=carriers), max(1, repeats // 2)
    )
    total = RADAR_A.n_chirps * RADAR_A.n_samples
    hit = len({(int(i), int(k)) for i, k in zip(bursts.interferer, bursts.chirp)})
    print("Radar A frame, 512 chirps x 472 samples x 4 RX, 30 interferers")
    print(
        f"  bursts {len(bursts)}, in-band samples {bursts.total_samples} "
        f"({bursts.total_samples / (30 * total):.1%} of interferers x samples), "
        f"{hit} interferer-chirp pairs hit"
    )
    print(
        f"  sparse {t_sparse * 1e3:8.1f} ms   dense {t_dense * 1e3:8.1f} ms   "
        f"speed-up {t_dense / t_sparse:5.1f}x   relative difference {err:.1e}"
    )
    emit(
        [
            Row(
                "sparse synthesis: dense / sparse, Radar A frame",
                t_dense / t_sparse,
                "x",
                ">= 10",
                "30 interferers",
            )
        ]
    )


def radar_a_frame_all_hit(repeats: int) -> None:
    """Worst case: every interferer ramps through the whole host frame and crosses the band in
    every chirp (carriers at the host's, slopes 5-40 % off the host's)."""
    rng = np.random.default_rng(2)
    host = Host(RADAR_A)
    itfs = []
    for i in range(30):
        slope = RADAR_A.slope_hz_per_s * (1 + rng.choice([-1, 1]) * rng.uniform(0.05, 0.4))
        pri = RADAR_A.pri_s * rng.uniform(0.9, 1.1)
        wf = RADAR_A.replace(
            slope_hz_per_s=slope,
            pri_s=pri,
            chirp_duration_s=min(18e-6, pri),
            n_samples=400,
            n_chirps=600,
            frame_rate_hz=1.0 / (600 * pri * 1.01),
            carrier_hz=RADAR_A.carrier_hz + rng.uniform(-20e6, 20e6),
        )
        itfs.append(
            ReceivedInterferer(wf, 1e-9, -rng.uniform(0, 1e-3), rng.normal(0, 20), azimuth_deg=float(i), id=i)
        )
    bursts = interference_bursts(host, itfs)
    t_sparse = best_of(lambda: synthesize_interference(host, itfs), repeats)
    t_dense = best_of(lambda: synthesize_interference_dense(host, itfs), max(1, repeats // 2))
    total = RADAR_A.n_chirps * RADAR_A.n_samples
    emit(
        [Row("sparse synthesis: dense / sparse, worst case", t_dense / t_sparse, "x", ">= 10", "all in band")]
    )
    print("Same frame, worst case (all 30 interferers in band in every chirp)")
    print(
        f"  bursts {len(bursts)}, in-band samples {bursts.total_samples} "
        f"({bursts.total_samples / (30 * total):.1%} of interferers x samples)"
    )
    print(
        f"  sparse {t_sparse * 1e3:8.1f} ms   dense {t_dense * 1e3:8.1f} ms   "
        f"speed-up {t_dense / t_sparse:5.1f}x"
    )


def _baseline_frame(host: Host, scene, frame: int, streams: FrameStreams) -> np.ndarray:
    """The earlier frame path: complex128 echoes, noise drawn as two separate I and Q passes."""
    from radarlab.sim.targets import synthesize_targets

    start = host.frame_start_s(frame)
    active = scene.active_interferers(frame)
    signal = synthesize_targets(host, scene.targets, frame_start_s=start)
    synthesize_interference(host, active, frame_start_s=start, out=signal)
    out = host.to_dataset_layout(signal).astype(np.complex64)
    rng = streams.noise(frame)
    sigma = np.float32(np.sqrt(host.noise_power_w / 2.0))
    noise = np.empty(out.shape, dtype=np.complex64)
    noise.real = rng.standard_normal(out.shape, dtype=np.float32) * sigma
    noise.imag = rng.standard_normal(out.shape, dtype=np.float32) * sigma
    return out + noise


def _stats(times: list[float]) -> tuple[float, float, float]:
    t = sorted(times)
    return t[0], t[len(t) // 2], t[-1]


def anechoic_frame(repeats: int, n_frames: int = 8) -> None:
    """A whole anechoic frame with all 30 interferers on, as a run makes it (a run of
    ``n_frames`` frames through :func:`iter_frames`: the static echoes are computed once per
    run), against real time, the earlier single-frame path and the bare noise draw of one frame
    (complex64 normals: the floor of any simulator that draws the thermal noise per sample).
    Each of ``repeats`` runs gives one per-frame time; min / median / max are printed."""
    from radarlab.sim.ifsim import _frame, thermal_noise

    lay = preset_session("anechoic")
    host = host_of(lay)
    scene = build_scene(lay, np.random.default_rng(0))
    scene = type(scene)(targets=scene.targets, interferers=scene.interferers, activation=None)
    period = host.waveform.frame_period_s
    run, single, old, noise, zig = [], [], [], [], []
    buf = np.empty(host.waveform.n_chirps * host.waveform.n_rx * host.waveform.n_samples * 2, np.float32)
    for r in range(repeats):
        streams = FrameStreams(np.random.default_rng(2 + r))
        t0 = time.perf_counter()
        for _ in iter_frames(host, scene, n_frames=n_frames, streams=streams):
            pass
        run.append((time.perf_counter() - t0) / n_frames)
        single.append(best_of(lambda s=streams: _frame(host, scene, 1, s, noise=True, interference=True), 1))
        old.append(best_of(lambda s=streams: _baseline_frame(host, scene, 1, s), 1))
        noise.append(best_of(lambda s=streams: thermal_noise(host, s.noise(1)), 1))
        zig.append(best_of(lambda s=streams: s.noise(1).standard_normal(dtype=np.float32, out=buf), 1))
    print(
        f"Anechoic frame, 512 chirps x 4 RX x 472 samples, 30 interferers on; {repeats} runs min/median/max"
    )
    for label, t in (
        (f"in a run of {n_frames}", run),
        ("single frame", single),
        ("earlier path", old),
        ("noise draw alone", noise),
    ):
        lo, med, hi = _stats(t)
        print(
            f"  {label:<18} {lo * 1e3:7.1f} / {med * 1e3:7.1f} / {hi * 1e3:7.1f} ms   "
            f"real time x {period / hi:4.1f} / {period / med:4.1f} / {period / lo:4.1f}"
        )
    ratio = [a / b for a, b in zip(run, noise, strict=True)]
    speed = [b / a for a, b in zip(run, old, strict=True)]
    print(
        "  frame in a run / noise draw (same repeat): {:.2f} / {:.2f} / {:.2f};  "
        "earlier path / frame in a run: {:.2f} / {:.2f} / {:.2f}".format(*_stats(ratio), *_stats(speed))
    )
    emit(
        [
            Row(
                "anechoic frame: frame period / simulation time",
                period / statistics.median(run),
                "x",
                ">= 3",
                "512 x 4 x 472, 30 interferers, median of the repeats; > 1 is faster than real time",
            ),
            Row("anechoic frame / its noise draw", statistics.median(ratio), "x", None, "same repeat"),
            Row("earlier path / anechoic frame", statistics.median(speed), "x", None, "same repeat"),
            Row(
                "numpy ziggurat I and Q / thermal_noise",
                statistics.median([z / n for z, n in zip(zig, noise, strict=True)]),
                "x",
                None,
                "one frame's noise, same repeat (Box-Muller in polar form)",
            ),
        ]
    )


def presets(repeats: int, n_frames: int) -> None:
    print(f"Simulated frames per second (full waveforms, {n_frames} frames with all interferers on)")
    for name in PRESETS:
        lay = preset_session(name)
        scene = build_scene(lay, np.random.default_rng(0))
        host = host_of(lay)
        scene = type(scene)(targets=scene.targets, interferers=scene.interferers, activation=None, name=name)

        def run(host=host, scene=scene):
            for _ in iter_frames(
                host, scene, n_frames=n_frames, streams=FrameStreams(np.random.default_rng(2))
            ):
                pass

        t = best_of(run, repeats)
        w = host.waveform
        print(
            f"  {name:<9} {w.n_chirps} chirps x {w.n_rx} RX x {w.n_samples} samples, "
            f"{len(scene.interferers)} interferers: {n_frames / t:6.2f} frames/s "
            f"({t / n_frames * 1e3:.0f} ms/frame)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=4)
    args = parser.parse_args()
    radar_a_frame(args.repeats)
    radar_a_frame_all_hit(args.repeats)
    anechoic_frame(args.repeats)
    presets(args.repeats, args.frames)


if __name__ == "__main__":
    main()
