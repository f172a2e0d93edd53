"""Ingest of 1-million-detection logs against reading the same file with its library alone.

CSV: ``ingest.csvlog.open_csv`` vs ``pandas.read_csv`` of the same file (default C engine, and
the pyarrow engine for both). MDF4: ``ingest.mdf4.open_mdf4`` vs ``asammdf.MDF(path).select``
of the same signals, for the array layout (64-slot array signals + count) and the slot layout
(``range_0 ... range_63`` ...); and, because ``select`` alone gives (frame, slot) arrays rather
than detections, also against ``select`` plus the few numpy lines that flatten the used slots
into a detection list. The target is a ratio of at most 1.5 (ingest / library alone). The
machine is shared: the two sides of each ratio alternate so that load hits both alike.

Rows (``BENCH-ROW``, see ``_common.py``): the worst CPU-time ratio over the six comparisons,
target ``<= 1.5`` (the check); each comparison's CPU-time and wall-time ratios, reported only.

Run: ``python benchmarks/bench_ingest_detections.py [--n 1000000] [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402

N_SLOTS = 64
QUANTITIES = {"range": "m", "azimuth": "deg", "velocity": "m/s", "snr": "dB"}
MDF_COLUMNS = {"range_m": "range", "azimuth_deg": "azimuth", "velocity_mps": "velocity", "snr_db": "snr"}


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def compare(base: Callable[[], object], ours: Callable[[], object], repeat: int) -> tuple[float, ...]:
    """Fastest wall and CPU time of ``repeat`` runs of each: (base wall, ours wall, base CPU,
    ours CPU), s. The two alternate so that a load change on the (shared) machine hits both
    alike; CPU time is the steadier measure there. One untimed warm-up run each first."""
    base()
    ours()
    runs_base, runs_ours = [], []
    for _ in range(repeat):
        runs_base.append(_timed(base))
        runs_ours.append(_timed(ours))
    return (
        min(r[0] for r in runs_base),
        min(r[0] for r in runs_ours),
        min(r[1] for r in runs_base),
        min(r[1] for r in runs_ours),
    )


def write_csv(path: Path, n: int, rng: np.random.Generator) -> None:
    frame = np.sort(rng.integers(0, n // 50, n))
    df = pd.DataFrame(
        {
            "frame": frame,
            "t": frame * 0.05,
            "range": rng.uniform(0.5, 200, n),
            "az": rng.uniform(-1, 1, n),
            "vel": rng.uniform(-100, 100, n),
            "snr": rng.uniform(1, 1e4, n),
        }
    )
    df.to_csv(path, index=False, float_format="%.6f")


def write_mdf(path: Path, n: int, rng: np.random.Generator, layout: str) -> None:
    from asammdf import MDF, Signal

    n_frames = n // (N_SLOTS // 2)
    count = rng.integers(0, N_SLOTS + 1, n_frames).astype(np.uint8)
    t = np.arange(n_frames) * 0.05
    sigs = []
    for name, unit in QUANTITIES.items():
        values = rng.uniform(0.5, 100.0, (n_frames, N_SLOTS))
        if layout == "array":
            samples = np.zeros(n_frames, dtype=[(name, "<f8", (N_SLOTS,))])
            samples[name] = values
            sigs.append(Signal(samples, t, name=name, unit=unit))
        else:
            sigs += [Signal(values[:, k], t, name=f"{name}_{k}", unit=unit) for k in range(N_SLOTS)]
    sigs.append(Signal(count, t, name="n_detections"))
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    mdf.save(path, overwrite=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="detections per log")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    from asammdf import MDF

    from ingest.csvlog import open_csv
    from ingest.mdf4 import open_mdf4

    rng = np.random.default_rng(1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "dets.csv"
        write_csv(csv, args.n, rng)
        opts = {
            "columns": {
                "range_m": "range",
                "azimuth_deg": "az",
                "velocity_mps": "vel",
                "snr_db": "snr",
                "time_s": "t",
            },
            "frame_column": "frame",
            "units": {"azimuth_deg": "rad", "velocity_mps": "km/h", "snr_db": "linear"},
        }
        n_det = open_csv([csv], options=opts).sizes["detection"]
        for engine in ("c", "pyarrow"):
            times = compare(
                lambda engine=engine: pd.read_csv(csv, engine=engine),
                lambda engine=engine: open_csv([csv], options={**opts, "engine": engine}),
                args.repeat,
            )
            rows.append(
                (
                    f"CSV ({engine} engine)",
                    f"{n_det} detections, {csv.stat().st_size / 1e6:.0f} MB",
                    "pandas.read_csv",
                    *times,
                )
            )
        for layout in ("array", "slots"):
            path = Path(tmp) / f"dets_{layout}.mf4"
            write_mdf(path, args.n, rng, layout)
            with MDF(path) as m:
                names = [n for n in m.channels_db if n != "time" and "[" not in n]

            def plain(path=path, names=names) -> object:
                with MDF(path) as m:
                    return m.select(names)

            def plain_list(path=path, names=names, layout=layout) -> object:
                """asammdf, then the least numpy that turns its frames into a detection list."""
                with MDF(path) as m:
                    sigs = {s.name: s for s in m.select(names)}
                count = sigs.pop("n_detections").samples.astype(np.int64)
                if layout == "array":
                    mats = {k: s.samples[k] for k, s in sigs.items()}
                else:
                    mats = {
                        q: np.column_stack([sigs[f"{q}_{k}"].samples for k in range(N_SLOTS)])
                        for q in QUANTITIES
                    }
                valid = np.arange(N_SLOTS)[None, :] < count[:, None]
                return {k: v[valid] for k, v in mats.items()}, np.repeat(np.arange(count.shape[0]), count)

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                n_det = open_mdf4([path], options={"columns": MDF_COLUMNS}).sizes["detection"]
            times = compare(
                plain, lambda path=path: open_mdf4([path], options={"columns": MDF_COLUMNS}), args.repeat
            )
            rows.append(
                (
                    f"MDF4 {layout} layout",
                    f"{len(names)} signals, {n_det} detections",
                    "asammdf select",
                    *times,
                )
            )
            times = compare(
                plain_list, lambda path=path: open_mdf4([path], options={"columns": MDF_COLUMNS}), args.repeat
            )
            rows.append(
                (
                    f"MDF4 {layout} layout, as a detection list",
                    f"{n_det} detections",
                    "select+flatten",
                    *times,
                )
            )
    print(f"{'log':52s} {'baseline':>15s} {'wall s':>13s} {'ratio':>6s} {'CPU s':>13s} {'ratio':>6s}")
    worst, worst_of = 0.0, ""
    out: list[Row] = []
    for what, detail, baseline, base_w, ours_w, base_c, ours_c in rows:
        if ours_c / base_c > worst:
            worst, worst_of = ours_c / base_c, what
        print(
            f"{what + ', ' + detail:52s} {baseline:>15s} {base_w:6.3f} {ours_w:6.3f} {ours_w / base_w:6.2f} "
            f"{base_c:6.3f} {ours_c:6.3f} {ours_c / base_c:6.2f}"
        )
        out += [
            Row(f"{what}: CPU time / {baseline}", ours_c / base_c, "x", None, detail),
            Row(f"{what}: wall time / {baseline}", ours_w / base_w, "x", None, "best of the repeats"),
        ]
    print(
        f"worst CPU-time ratio {worst:.2f} ({worst_of}; target <= 1.5): "
        f"{'OK' if worst <= 1.5 else 'TOO SLOW'}"
    )
    emit(
        [
            Row(
                "worst CPU-time ratio, ingest / library alone",
                worst,
                "x",
                "<= 1.5",
                f"max over the {len(rows)} comparisons below",
            ),
            *out,
        ]
    )


if __name__ == "__main__":
    main()
