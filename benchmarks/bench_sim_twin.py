"""Twin benchmark and recording-length study for the bundled sessions.

``python benchmarks/bench_sim_twin.py time [SESSION ...] [--factor F]``: the twin's curves
(:func:`analyses.twin_curves.twin_curves`) of each session with ``F`` x the recording's frames
per step, with common noise (the default) and with independent noise per chunk, in the same
run: seconds and their ratio.

``python benchmarks/bench_sim_twin.py spread SESSION --chunks 60 120 240``: for recordings of
each length (frames per step), the twin's ``noise_rise_recording_sd_db`` per step (how far one
recording of that length scatters around the expectation, over 8 hardware/timing draws) and
its Monte Carlo SE: how long a fixture's steps must be for a per-step error of ~0.7 dB.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _setup(name: str):
    from analyses.comparison import _curves_of
    from analyses.curves import AnalysisConfig
    from ingest.manifest import load_session
    from ingest.recording import open_session
    from radarlab.sim.twin import twin_chain_config

    session = load_session(ROOT / "fixtures" / name if not Path(name).is_dir() else name)
    cfg = AnalysisConfig.from_mapping({k: v for k, v in dict(session.analysis).items() if k != "chain"})
    chain_cfg = twin_chain_config(session)
    measured, _ = _curves_of(open_session(session), session, cfg, chain_cfg, None)
    return session, cfg, chain_cfg, int(measured["n_frames"].max())


def _twin(session, cfg, chain_cfg, fps: int, chunk: int, common_noise: bool = True):
    from analyses.twin_curves import twin_curves
    from radarlab.sim.twin import DEFAULT_TWIN_SEED

    return twin_curves(
        session,
        seed=DEFAULT_TWIN_SEED,
        frames_per_step=fps,
        detections=session.radar.upper() == "B",
        cfg=cfg,
        chain_cfg=chain_cfg,
        chunk_frames=chunk,
        common_noise=common_noise,
    )[0]


def time_twins(names: list[str], factor: int) -> None:
    for name in names:
        session, cfg, chain_cfg, rec = _setup(name)
        out = {}
        for common in (False, True):
            t0 = time.perf_counter()
            _twin(session, cfg, chain_cfg, factor * rec, rec, common)
            out[common] = time.perf_counter() - t0
        print(
            f"{name}: {factor} x {rec} frames per step x {len(session.activation)} steps: independent noise "
            f"{out[False]:.1f} s, common noise {out[True]:.1f} s ({out[False] / out[True]:.1f}x)"
        )


def spread(name: str, chunks: list[int]) -> None:
    session, cfg, chain_cfg, rec = _setup(name)
    print(f"{name}: recording {rec} frames per step")
    for chunk in chunks:
        cur = _twin(session, cfg, chain_cfg, 8 * chunk, chunk)
        sd = cur["noise_rise_recording_sd_db"].values
        se = cur["noise_rise_se_db"].values
        print(
            f"  {chunk:5d} frames per step: recording SD max {np.nanmax(sd):.2f} dB "
            f"(per step {np.round(sd, 2).tolist()}), twin SE max {np.nanmax(se):.2f} dB"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    t = sub.add_parser("time")
    t.add_argument(
        "names", nargs="*", default=["field-radar-a", "anechoic-radar-a", "anechoic-radar-b", "field-radar-b"]
    )
    t.add_argument("--factor", type=int, default=1)
    s = sub.add_parser("spread")
    s.add_argument("name")
    s.add_argument("--chunks", type=int, nargs="+", default=[60, 120, 240])
    args = parser.parse_args()
    if args.what == "time":
        time_twins(args.names, args.factor)
    else:
        spread(args.name, args.chunks)


if __name__ == "__main__":
    main()
