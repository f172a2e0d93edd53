"""Mitigation throughput against the processing chain alone, measured in the same run.

One Radar A frame (512 chirps x 4 RX x 472 samples) of the anechoic layout with all 30 USRR
interferers on, simulated with the project simulator (the most interfered of a few frames),
goes through :func:`radarlab.chain.pipeline.process` (CA-CFAR) without mitigation and with each
of :data:`radarlab.chain.mitigation.MITIGATIONS`; the burst detector and each repair alone are
timed on the same frame. Prints the median of ``--repeats`` warm runs and the ratio to the
chain alone.

    python benchmarks/bench_mitigation.py [--repeats 7] [--frames 6]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402

from radarlab.chain.bursts import detect_bursts_block  # noqa: E402
from radarlab.chain.mitigation import MITIGATIONS, mitigate_block  # noqa: E402
from radarlab.chain.pipeline import ChainConfig, process  # noqa: E402
from radarlab.sim.ifsim import simulate_adc  # noqa: E402
from radarlab.sim.presets import preset_session  # noqa: E402
from radarlab.sim.scenes import build_scene, host_of, with_activation  # noqa: E402


def median_s(func: Callable[[], object], repeats: int) -> float:
    func()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--frames", type=int, default=6, help="frames simulated to pick the most interfered one")
    args = ap.parse_args()

    layout = preset_session("anechoic")
    ids = frozenset(p.id for p in layout.interferers)
    layout = with_activation(layout, ((0, ids),))
    scene = build_scene(layout, np.random.default_rng(4))
    ds = simulate_adc(host_of(layout), scene, n_frames=args.frames, rng=np.random.default_rng(9))
    hits = [float(detect_bursts_block(ds["adc"].values[f : f + 1]).mean()) for f in range(args.frames)]
    best = int(np.argmax(hits))
    frame = ds.isel(frame=[best]).load()
    x = frame["adc"].values
    mask = detect_bursts_block(x)
    n_samples = x.size
    print(
        f"frame {tuple(x.shape)} (frame, chirp, channel, sample), {hits[best] * 100:.2f} % of samples hit, "
        f"{len(np.unique(np.nonzero(mask[0, :, 0, :])[0]))} of {x.shape[1]} chirps hit"
    )

    rows: list[tuple[str, float]] = []
    base = median_s(lambda: process(frame, ChainConfig()), args.repeats)
    rows.append(("chain (process, CA-CFAR)", base))
    for m in MITIGATIONS:
        rows.append(
            (f"chain + {m}", median_s(lambda m=m: process(frame, ChainConfig(mitigation=m)), args.repeats))
        )
    rows.append(("detect bursts alone", median_s(lambda: detect_bursts_block(x), args.repeats)))
    for m in MITIGATIONS:
        rows.append(
            (f"{m} repair alone (mask given)", median_s(lambda m=m: mitigate_block(x, m, mask), args.repeats))
        )

    print(f"{'variant':34s} {'ms/frame':>10s} {'M samples/s':>12s} {'x chain':>8s}")
    for name, t in rows:
        print(f"{name:34s} {t * 1e3:10.1f} {n_samples / t / 1e6:12.1f} {t / base:8.2f}")
    emit(
        [Row("chain (process, CA-CFAR)", base * 1e3, "ms", None, "one frame")]
        + [Row(f"{name} / chain", t / base, "x", None) for name, t in rows[1:]]
    )


if __name__ == "__main__":
    main()
