"""Benchmark of the rerun view on a Radar A recording (simulated anechoic chamber, 512 chirps x
472 samples x 4 RX per frame): what logging costs on top of the processing chain.

Reports, measured in the same run: after a warm-up, ``--repeat`` rounds of one call of each
(round robin, :func:`_common.round_robin`, so that load from other jobs on the shared machine
hits the baseline and the view alike); the ratios are of the medians:

* ``chain``: :func:`radarlab.chain.pipeline.process` over every frame, block by block (the
  series and detections need at least this);
* ``view``: :func:`radarlab.viz.rerun.write_rrd` with maps for every frame (``max_frames`` =
  number of frames), i.e. chain + one channel's range FFT + the three maps placed in
  physical coordinates (colour-index images) + the range–Doppler tensor + the range
  profiles + the series (with the step-averaged floor) + the pinned frames + the .rrd;
* ``view_decimated``: the same with maps for a quarter of the frames.

Prints the ratios view / chain and view_decimated / chain, the same ratio of process CPU time
(all threads: scipy.fft's workers and rerun's encoder included; less sensitive than wall time
to how much of the machine other jobs leave, since the chain's FFTs use both cores and the
logging one), the .rrd size per mapped frame and the peak resident memory. Target: view / chain
<= 2.

Run: ``python benchmarks/bench_viz.py [--frames N] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit, round_robin  # noqa: E402

from radarlab.chain.pipeline import ChainConfig, process  # noqa: E402
from radarlab.sim.ifsim import simulate_adc  # noqa: E402
from radarlab.sim.presets import preset_session  # noqa: E402
from radarlab.sim.scenes import build_scene, host_of, with_frames  # noqa: E402
from radarlab.viz.rerun import ViewOptions, write_rrd  # noqa: E402


def _cpu_timed(func: Callable[[], object], record: list[float]) -> Callable[[], object]:
    """``func`` appending the process CPU seconds of each call to ``record``."""

    def run() -> object:
        t0 = time.process_time()
        try:
            return func()
        finally:
            record.append(time.process_time() - t0)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    layout = with_frames(preset_session("anechoic"), args.frames)
    rng = np.random.default_rng(0)
    ds = simulate_adc(host_of(layout), build_scene(layout, rng), n_frames=args.frames, rng=rng)
    print(f"data: {dict(ds.sizes)}, {ds['adc'].nbytes / 2**20:.0f} MiB")
    targets = [t.range_m for t in layout.targets]
    block = ChainConfig(block_frames=4)
    quarter = max(1, args.frames // 4)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.rrd"
        out_dec = Path(tmp) / "bench_dec.rrd"
        cpu: dict[str, list[float]] = {"chain": [], "view": []}
        times = round_robin(
            {
                "chain": _cpu_timed(lambda: process(ds, block, target_ranges_m=targets), cpu["chain"]),
                "view": _cpu_timed(
                    lambda: write_rrd(ds, out, session=layout, options=ViewOptions(max_frames=args.frames)),
                    cpu["view"],
                ),
                "view_decimated": lambda: write_rrd(
                    ds, out_dec, session=layout, options=ViewOptions(max_frames=quarter)
                ),
            },
            args.repeat,
        )
        # round_robin's warm-up call is the first of each record
        cpu_chain, cpu_view = (statistics.median(cpu[k][1:]) for k in ("chain", "view"))
        size_all = out.stat().st_size
    t_chain, t_view, t_dec = (times[k][1] for k in ("chain", "view", "view_decimated"))
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"chain           {t_chain:7.2f} s  ({args.frames / t_chain:5.1f} frames/s)")
    print(f"view            {t_view:7.2f} s  ratio view / chain = {t_view / t_chain:.2f}  (target <= 2)")
    print(f"view_decimated  {t_dec:7.2f} s  ratio = {t_dec / t_chain:.2f}  (maps for {quarter} frames)")
    print(f"process CPU     chain {cpu_chain:.2f} s, view {cpu_view:.2f} s: ratio {cpu_view / cpu_chain:.2f}")
    print(
        f".rrd size: {size_all / 2**20:.1f} MiB for {args.frames} mapped frames "
        f"({size_all / args.frames / 2**20:.2f} MiB per frame)"
    )
    print(f"peak resident memory: {peak_mib:.0f} MiB (cube itself {ds['adc'].nbytes / 2**20:.0f} MiB)")
    emit(
        [
            Row("view / chain", t_view / t_chain, "x", "<= 2", f"maps on all {args.frames} frames"),
            Row("view_decimated / chain", t_dec / t_chain, "x", None, f"maps on {quarter} frames"),
            Row(
                "view / chain, process CPU",
                cpu_view / cpu_chain,
                "x",
                None,
                "CPU seconds of all threads, medians of the rounds",
            ),
            Row(".rrd size per mapped frame", size_all / args.frames / 2**20, "MiB", None),
            Row("peak resident memory", peak_mib, "MiB", None, f"cube {ds['adc'].nbytes / 2**20:.0f} MiB"),
        ]
    )


if __name__ == "__main__":
    main()
