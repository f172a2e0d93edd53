"""Highway study benchmark: dwells per second per worker (reduced and full-size dwells), the
speed-up from 1 to 2 dask workers on the same tasks, and the wall time of the full study
(estimated from a measured sample when running it would take more than ~10 minutes).

Run: ``python benchmarks/bench_highway.py [--full-sample N] [--tasks N] [--run-full DIR]``.
Ratios are against baselines measured in the same run (1 worker; the reduced dwell).
``--run-full DIR`` runs the whole full study on 2 local workers (resumable: tasks finished in
``DIR`` are kept) and reports its wall time and the PD it gives.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from radarlab.sim.highway.mosarim import TECHNIQUES
from radarlab.sim.highway.study import CONFIGS, simulate_batch
from radarlab.sim.highway.sweep import SweepSpec, expected_tasks, full_spec, quick_spec, run_sweep, task_keys


def serial_rate(spec: SweepSpec, n_tasks: int, seed: int = 1) -> tuple[float, int, float]:
    """Dwells per second of one process on a spread sample of ``spec``'s tasks (after a warm-up
    task per scenario so drops are cached, as they are on a worker)."""
    keys = task_keys(spec)
    rng = np.random.default_rng(seed)
    sample = [keys[i] for i in rng.choice(len(keys), size=min(n_tasks, len(keys)), replace=False)]
    for key in sample[:3]:
        simulate_batch(key.config, key.technique, key.penetration, key.batch, spec.settings)
    dwells = 0
    start = time.perf_counter()
    for key in sample:
        dwells += simulate_batch(key.config, key.technique, key.penetration, key.batch, spec.settings)[
            "n_dwells"
        ]
    elapsed = time.perf_counter() - start
    return dwells / elapsed, dwells, elapsed


def _run_keys(keys: list, settings) -> int:
    return sum(
        simulate_batch(k.config, k.technique, k.penetration, k.batch, settings)["n_dwells"] for k in keys
    )


def two_process_time(spec: SweepSpec) -> float:
    """Wall time of the sweep's tasks split in two halves run at once by two plain processes
    (no dask): what two cores of this machine give at best, s."""
    from concurrent.futures import ProcessPoolExecutor

    keys = task_keys(spec)
    halves = [keys[0::2], keys[1::2]]
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_run_keys, [[] for _ in halves], [spec.settings] * 2))  # start both processes
        t0 = time.perf_counter()
        list(pool.map(_run_keys, halves, [spec.settings] * 2))
        return time.perf_counter() - t0


def cluster_time(spec: SweepSpec, workers: int) -> float:
    """Wall time of the whole sweep on a fresh local cluster, cluster start included, s."""
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        run_sweep(spec, Path(tmp) / "cache", workers=workers, local_directory=tmp)
        return time.perf_counter() - t1


def startup_time(workers: int) -> float:
    """Start and stop of an idle local cluster of ``workers`` processes, s."""
    from dask.distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with LocalCluster(
            n_workers=workers, threads_per_worker=1, dashboard_address=":0", local_directory=tmp
        ):
            return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--tasks", type=int, default=144, help="about this many tasks in the 1-vs-2-worker comparison"
    )
    parser.add_argument(
        "--full-dwells",
        action="store_true",
        help="compare 1 and 2 workers on full-size dwells (the full study's tasks) instead of reduced ones",
    )
    parser.add_argument("--full-sample", type=int, default=12, help="full-size tasks timed for the estimate")
    parser.add_argument(
        "--measure-config",
        type=int,
        default=None,
        metavar="INDEX",
        help="also run one configuration's full study (full-size and reduced dwells, every "
        "frame of the 10 s, 5 techniques x 11 rates) on 2 workers: its wall time, and the "
        "PD difference reduced - full on the same drop and frames",
    )
    parser.add_argument(
        "--run-full",
        type=Path,
        default=None,
        metavar="DIR",
        help="run and time the whole full study on 2 workers, cache in DIR (about 50 min on 2 cores)",
    )
    args = parser.parse_args()
    if args.run_full is not None:
        run_full(args.run_full)
        return

    quick = quick_spec(5)
    full = full_spec(5)
    print(f"quick study: {expected_tasks(quick)} tasks; full study: {expected_tasks(full)} tasks")

    rate_q, dw_q, t_q = serial_rate(quick, 40)
    print(f"reduced dwell (32 chirps): {rate_q:8.1f} dwells/s per worker ({dw_q} dwells in {t_q:.1f} s)")
    small_full = dataclasses.replace(
        full, settings=dataclasses.replace(full.settings, dwells=25, batch_dwells=25)
    )
    rate_f, dw_f, t_f = serial_rate(small_full, args.full_sample)
    print(
        f"full-size dwell:           {rate_f:8.1f} dwells/s per worker ({dw_f} dwells in {t_f:.1f} s)"
        f"  -> {rate_q / rate_f:.1f}x the reduced dwell's cost"
    )

    # 1 vs 2 workers on the same tasks (reduced dwells, or the full study's full-size ones);
    # the machine's load says how many cores were really free
    base = small_full.settings if args.full_dwells else quick.settings
    configs, techniques, pens = (6, 15, 24, 8, 17, 26), TECHNIQUES[:2], (0.5, 1.0)
    per_replicate = len(configs) * len(techniques) * len(pens) * base.batches_per_replicate
    sub = SweepSpec(
        configs=configs,
        techniques=techniques,
        penetrations=pens,
        settings=dataclasses.replace(base, root_seed=9, replicates=max(1, round(args.tasks / per_replicate))),
    )
    n = expected_tasks(sub)
    start = time.perf_counter()
    for key in task_keys(sub):
        simulate_batch(key.config, key.technique, key.penetration, key.batch, sub.settings)
    t0 = time.perf_counter() - start
    load = os.getloadavg()[0]
    t_two = two_process_time(sub)
    t1 = cluster_time(sub, 1)
    t2 = cluster_time(sub, 2)
    s1, s2 = startup_time(1), startup_time(2)
    print(
        f"{n} tasks ({'full-size' if args.full_dwells else 'reduced'} dwells): in-process {t0:.1f} s, "
        f"1 worker {t1:.1f} s, 2 workers {t2:.1f} s (start included) "
        f"-> speed-up {t1 / t2:.2f}x, {(t1 - s1) / (t2 - s2):.2f}x without the start ({s1:.1f}/{s2:.1f} s); "
        f"target >= 1.7x; two plain processes (no dask) on the same tasks: {t0 / t_two:.2f}x the "
        f"in-process time, the machine's own ceiling; load average {load:.1f} / "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs before / after"
    )

    # full study estimate: every host frame of 10 s (25-30 FPS) x 27 configs x 5 techniques x 11 rates
    frames = 275.0  # mean over host frame rates of 25-30 FPS (time-frequency coding: 25 FPS)
    n_dwells = len(full.configs) * len(full.techniques) * len(full.penetrations) * frames
    serial = n_dwells / rate_f
    print(
        f"full study: about {n_dwells:,.0f} full-size dwells -> {serial / 3600:.1f} h of in-process compute; "
        f"scaled by the measured cluster/in-process times: {serial * t1 / t0 / 3600:.1f} h on 1 worker, "
        f"{serial * t2 / t0 / 3600:.1f} h on 2 workers (estimated from the measured rates, not run)"
    )
    qs = quick.settings
    print(
        f"quick study estimate: {expected_tasks(quick) * qs.dwells / rate_q * t2 / t0:.0f} s on 2 workers "
        f"(+ cluster start), {len(CONFIGS)} configs x {len(quick.techniques)} techniques x "
        f"{len(quick.penetrations)} rates x {qs.replicates} drops x {qs.dwells} dwells"
    )

    if args.measure_config is not None:
        measure_config(args.measure_config)


def measure_config(index: int) -> None:
    """One configuration's full study with full-size and with reduced dwells on 2 workers."""
    from radarlab.sim.highway.study import DwellSize
    from radarlab.sim.highway.sweep import assemble_dataset

    spec = full_spec(0, configs=(index,))
    reduced = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, size=DwellSize(32)))
    out = {}
    for name, sp in (("full-size", spec), ("reduced", reduced)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            ds = assemble_dataset(sp, run_sweep(sp, Path(tmp) / "cache", workers=2, local_directory=tmp))
            out[name] = (time.perf_counter() - t0, ds)
    (t_full, full_ds), (t_red, red_ds) = out["full-size"], out["reduced"]
    n = int(full_ds["n_dwells"].sum())
    diff = (red_ds["pd"] - full_ds["pd"]).values
    print(
        f"config {index} full study: {n} dwells; full-size {t_full:.0f} s, reduced {t_red:.0f} s (2 workers) "
        f"-> 27 configurations of this cost: {27 * t_full / 3600:.1f} h (full-size)"
    )
    print(
        f"PD reduced - full-size over {diff.size} cells (same drop and frames): mean {diff.mean():+.4f}, "
        f"mean |.| {np.abs(diff).mean():.4f}, max |.| {np.abs(diff).max():.3f}"
    )


def run_full(directory: Path) -> None:
    """The whole full study on 2 local workers: wall time (a resumed run counts only what it ran)
    and PD without mitigation by scenario and topology at penetration 0, 0.5 and 1."""
    from radarlab.sim.highway.sweep import assemble_dataset

    spec = full_spec(0)
    directory.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ds = assemble_dataset(spec, run_sweep(spec, directory / "cache", workers=2, local_directory=directory))
    wall = time.perf_counter() - t0
    n = int(ds["n_dwells"].sum())
    print(f"full study: {expected_tasks(spec)} tasks, {n:,} dwells in {wall / 3600:.2f} h on 2 workers")
    pd = ds["pd"].sel(technique="none")
    for coord in ("scenario", "topology"):
        for value in np.unique(ds[coord].values):
            sel = pd.isel(config=np.flatnonzero(ds[coord].values == value))
            row = ", ".join(f"{p:.1f}: {float(sel.sel(penetration=p).mean()):.3f}" for p in (0.0, 0.5, 1.0))
            print(f"  PD without mitigation, {coord} {value:8s} at penetration {row}")


if __name__ == "__main__":
    main()
