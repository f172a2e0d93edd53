"""Twin benchmark and recording-length study for the bundled sessions.

``python benchmarks/bench_sim_twin.py [time] [SESSION ...] [--factor F]`` (``time`` is the
default): the twin's curves (:func:`analyses.twin_curves.twin_curves`) of each session with
``F`` x the recording's frames per step, with common noise (the default) and with independent
noise per chunk, in the same run: seconds and their ratio. Rows (``BENCH-ROW``, see
``_common.py``), reported only (no issue states a target for the twin alone; ``compare``'s
cold time is bench_compare's): per session, independent / common noise time, and the twin's
time (common noise) over the measured curves' time of the same session (the chain over the
recording, timed in the same run).

``python benchmarks/bench_sim_twin.py spread SESSION --chunks 60 120 240``: for recordings of
each length (frames per step), the twin's ``noise_rise_recording_sd_db`` per step (how far one
recording of that length scatters around the expectation, over 8 hardware/timing draws) and
its Monte Carlo SE: how long a fixture's steps must be for a per-step error of ~0.7 dB.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SESSIONS = ["field-radar-a", "anechoic-radar-a", "anechoic-radar-b", "field-radar-b"]


def _setup(name: str, timed: list[float] | None = None):
    """The session, its analysis and chain configuration and the recording's frames per step;
    the measured curves' time (s) is appended to ``timed`` if given."""
    from analyses.comparison import _curves_of
    from analyses.curves import AnalysisConfig
    from ingest.manifest import load_session
    from ingest.recording import open_session
    from radarlab.sim.twin import twin_chain_config

    session = load_session(ROOT / "fixtures" / name if not Path(name).is_dir() else name)
    cfg = AnalysisConfig.from_mapping({k: v for k, v in dict(session.analysis).items() if k != "chain"})
    chain_cfg = twin_chain_config(session)
    t0 = time.perf_counter()
    measured, _ = _curves_of(open_session(session), session, cfg, chain_cfg, None)
    if timed is not None:
        timed.append(time.perf_counter() - t0)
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


def time_twins(names: list[str], factor: int) -> list[Row]:
    rows = []
    for name in names:
        measured_s: list[float] = []
        session, cfg, chain_cfg, rec = _setup(name, measured_s)
        out = {}
        for common in (False, True):
            t0 = time.perf_counter()
            _twin(session, cfg, chain_cfg, factor * rec, rec, common)
            out[common] = time.perf_counter() - t0
        print(
            f"{name}: {factor} x {rec} frames per step x {len(session.activation)} steps: independent noise "
            f"{out[False]:.1f} s, common noise {out[True]:.1f} s ({out[False] / out[True]:.1f}x); "
            f"measured curves {measured_s[0]:.1f} s"
        )
        detail = f"{factor} x {rec} frames per step"
        rows += [
            Row(f"{name}: twin, independent / common noise", out[False] / out[True], "x", None, detail),
            Row(
                f"{name}: twin (common noise) / measured curves",
                out[True] / measured_s[0],
                "x",
                None,
                detail,
                headline=True,
            ),
        ]
    return rows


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
    sub = parser.add_subparsers(dest="what")
    t = sub.add_parser("time")
    t.add_argument("names", nargs="*", default=SESSIONS)
    t.add_argument("--factor", type=int, default=1)
    s = sub.add_parser("spread")
    s.add_argument("name")
    s.add_argument("--chunks", type=int, nargs="+", default=[60, 120, 240])
    argv = sys.argv[1:]
    if not argv or argv[0] not in ("time", "spread", "-h", "--help"):
        argv = ["time", *argv]
    args = parser.parse_args(argv)
    if args.what == "time":
        emit(time_twins(args.names, args.factor))
    else:
        spread(args.name, args.chunks)


if __name__ == "__main__":
    main()
