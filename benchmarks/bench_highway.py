"""Highway study benchmark: the cost of the full study's tasks, the speed-up from 1 to 2 dask
workers on the same tasks (against the same tasks run in one process), the full study's
wall time (estimated from a measured sample; ``--run-full`` runs it), and the wall time of
``radarlab highway --quick`` against the in-process cost of its tasks.

Run: ``python benchmarks/bench_highway.py [--sample N] [--tasks N] [--repeat K] [--quick-drops N]
[--quick-inproc-drops N] [--no-quick] [--run-full DIR]``. Ratios are against baselines measured
in the same run. A full-study task is one batch of 50 full-size dwells of one drop for one
(configuration, technique) at all 11 penetrations; a ``--quick`` task is one drop's 8 reduced
dwells at 3 penetrations.

Smaller default: the whole ``--quick`` study (24 drops, 3240 tasks) takes 100 s on an idle
machine and 6 min at load 10, which would make one run of this benchmark 8 min; by default it
runs ``radarlab highway --quick --drops 4`` (the first 4 drops, 540 tasks: the same tasks, each
built and run as in the whole study), so a run takes about 2-3 min. ``--quick-drops 24`` times
the whole ``--quick`` study; ``--no-quick`` skips it.

Rows (``BENCH-ROW``, see ``_common.py``), targets from issue 15: the full study's wall time on 2
workers (estimated from the sample at the 2-worker efficiency measured, not run) ``<= 30`` min;
the 1 -> 2 worker speed-up ``>= 1.7``; reported only: a full-size task's in-process time, the
2-worker and the two-plain-process speed-ups over in-process (the latter the machine's ceiling
at the time), the ``--quick --drops N`` wall time, a ``--quick`` task's in-process time (all
tasks of its first ``--quick-inproc-drops`` drops) and the wall time over the in-process cost
of all its tasks (0.5 would be perfect on 2 cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402

from radarlab.sim.highway.dwell import simulate_dwells  # noqa: E402
from radarlab.sim.highway.sweep import (  # noqa: E402
    SweepSpec,
    expected_tasks,
    full_spec,
    quick_spec,
    run_sweep,
    task_keys,
)

ROOT = Path(__file__).resolve().parents[1]


def _run_keys(keys: list, spec: SweepSpec) -> int:
    """Run the tasks in this process; the dwells they simulated (each at every rate)."""
    pens = tuple(spec.penetrations)
    return sum(
        simulate_dwells(k.config, k.technique, pens, k.batch, spec.settings)[0]["n_dwells"] for k in keys
    )


def sample_keys(spec: SweepSpec, n: int, seed: int = 1) -> list:
    """A spread random sample of ``spec``'s tasks that hold dwells (the batches past the host's
    frame count are empty)."""
    keys = [k for k in task_keys(spec) if k.batch % spec.settings.batches_per_drop < 5]
    rng = np.random.default_rng(seed)
    return [keys[i] for i in sorted(rng.choice(len(keys), size=min(n, len(keys)), replace=False))]


def serial_time(spec: SweepSpec, keys: list) -> tuple[float, int]:
    """In-process wall time of ``keys`` (after one warm-up task per scenario, as on a worker
    that has built its drops), s, and the dwells they ran (per penetration)."""
    for scen_first in {k.config // 9: k for k in keys}.values():
        _run_keys([scen_first], spec)
    t0 = time.perf_counter()
    dwells = _run_keys(keys, spec)
    return time.perf_counter() - t0, dwells


def two_process_time(spec: SweepSpec) -> float:
    """Wall time of the spec's tasks split in two halves run at once by two plain processes
    (no dask, drops built first): what two cores of this machine give at best right now, s."""
    from concurrent.futures import ProcessPoolExecutor

    keys = task_keys(spec)
    halves = [keys[0::2], keys[1::2]]
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_build_drops, [spec, spec]))
        t0 = time.perf_counter()
        list(pool.map(_run_keys, halves, [spec, spec]))
        return time.perf_counter() - t0


def _build_drops(spec: SweepSpec) -> int:
    """Build (and cache in this process) every drop and host the spec's tasks use."""
    from radarlab.sim.highway.detection import target_rcs_dbsm
    from radarlab.sim.highway.study import CONFIGS, scene_draw

    s = spec.settings
    for c in spec.configs:
        cfg = CONFIGS[c]
        for d in range(s.drops):
            scene_draw(s.root_seed, cfg.scenario, d, s.scenario(cfg.scenario))
            target_rcs_dbsm(s, cfg.scenario, cfg.host_radar, d)
    return 0


def cluster_time(spec: SweepSpec, workers: int) -> tuple[float, float]:
    """Wall time of the sweep on a local cluster of ``workers``: (from cluster start, s; on the
    started cluster whose workers have built the drops, s)."""
    from dask.distributed import Client

    from radarlab.sim.highway.sweep import close_quietly, start_local_cluster

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        cluster = start_local_cluster(workers, local_directory=tmp)
        client = Client(cluster)
        try:
            client.run(_build_drops, spec)
            t1 = time.perf_counter()
            run_sweep(spec, Path(tmp) / "cache", scheduler=cluster.scheduler_address)
            t2 = time.perf_counter()
        finally:
            close_quietly(client, cluster)
        return t2 - t0, t2 - t1


def quick_task_time(spec: SweepSpec, n_drops: int) -> tuple[float, int]:
    """In-process time of every task of the first ``n_drops`` drops of a ``--quick`` spec (each
    drop built once, inside the time, as a worker builds it), s, and the tasks run."""
    per_drop = spec.settings.batches_per_drop
    keys = [k for k in task_keys(spec) if k.batch // per_drop < n_drops]
    _run_keys(keys[-1:], spec)  # warm-up (imports, caches that do not depend on the drop)
    t0 = time.perf_counter()
    _run_keys(keys, spec)
    return time.perf_counter() - t0, len(keys)


def quick_wall_time(drops: int) -> float:
    """Wall time of ``radarlab highway --quick --drops N --json`` in a fresh interpreter
    (start-up, local cluster, tasks, dataset, figures), s."""
    with tempfile.TemporaryDirectory(prefix="bench-highway-") as tmp:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        cmd = [sys.executable, "-m", "radarlab.cli", "highway", "--quick", "--drops", str(drops), "--json"]
        t0 = time.perf_counter()
        proc = subprocess.run(
            [*cmd, "-o", f"{tmp}/quick.nc"], cwd=ROOT, env=env, capture_output=True, text=True, check=False
        )
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise SystemExit(f"bench_highway: {' '.join(cmd[2:])} failed: {last}")
    tasks = json.loads(proc.stdout)["tasks"]
    print(f"radarlab highway --quick --drops {drops}: {wall:.1f} s wall for {tasks} tasks")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sample", type=int, default=16, help="full-study tasks timed in-process")
    parser.add_argument("--tasks", type=int, default=24, help="full-study tasks in the 1-vs-2-worker run")
    parser.add_argument("--repeat", type=int, default=1, help="repeat the 1-vs-2-worker comparison")
    parser.add_argument(
        "--run-full", type=Path, default=None, metavar="DIR", help="run and time the whole full study"
    )
    parser.add_argument("--measure-config", type=int, default=None, metavar="INDEX")
    parser.add_argument(
        "--quick-drops", type=int, default=4, help="drops of the --quick run (24: the whole --quick study)"
    )
    parser.add_argument("--quick-inproc-drops", type=int, default=2, help="of these, drops timed in-process")
    parser.add_argument("--no-quick", action="store_true", help="skip the radarlab highway --quick run")
    args = parser.parse_args()
    if args.run_full is not None:
        run_full(args.run_full)
        return
    full = full_spec(5)
    quick = quick_spec(0)  # the seed of `radarlab highway --quick`
    n_full = expected_tasks(full)
    print(f"full study: {n_full} tasks; quick study: {expected_tasks(quick)} tasks")

    keys = sample_keys(full, args.sample)
    t_serial, dwells = serial_time(full, keys)
    per_task = t_serial / len(keys)
    n_pen = len(full.penetrations)
    print(
        f"full-size tasks in-process: {per_task:.2f} s per task ({dwells} dwells x {n_pen} rates "
        f"in {t_serial:.1f} s: {dwells * n_pen / t_serial:.0f} dwell-rates/s)"
    )
    # the full study: its tasks that hold dwells (host frame rates 25-30 FPS: 250-300 of the
    # 300 dwell slots; the sixth batch of a 25-FPS host is empty)
    busy = sum(1 for k in task_keys(full) if k.batch % full.settings.batches_per_drop < 5) + 0.5 * (
        n_full // full.settings.batches_per_drop
    )
    serial_full = busy * per_task
    print(f"full study estimate: {serial_full / 60:.1f} min of in-process compute")

    rows = [
        Row(
            "full-size task in-process",
            per_task,
            "s",
            None,
            f"mean of {len(keys)} sampled tasks",
            headline=True,
        )
    ]
    speedups: dict[str, list[float]] = {"1->2": [], "2/in": [], "two/in": [], "est": []}
    sub_keys = sample_keys(full, args.tasks, seed=9)
    configs = tuple(sorted({k.config for k in sub_keys}))[:4]
    for r in range(args.repeat):
        # the same tasks on 1 and on 2 workers, and in one process
        sub = dataclasses.replace(full, configs=configs, techniques=("none", "predefined_polarization"))
        sub = dataclasses.replace(sub, settings=dataclasses.replace(sub.settings, dwells=150))
        load0 = os.getloadavg()[0]
        _build_drops(sub)
        t0 = time.perf_counter()
        _run_keys(task_keys(sub), sub)
        t_in = time.perf_counter() - t0
        (s1, t1), (s2, t2) = cluster_time(sub, 1), cluster_time(sub, 2)
        t_two = two_process_time(sub)
        print(
            f"run {r + 1}: {expected_tasks(sub)} tasks (drops built): in-process {t_in:.1f} s, "
            f"1 worker {t1:.1f} s ({t_in / t1:.2f}x in-process), 2 workers {t2:.1f} s "
            f"({t_in / t2:.2f}x in-process) -> 1->2 speed-up {t1 / t2:.2f}x (target >= 1.7x); with "
            f"cluster start and drop building {s1:.1f} / {s2:.1f} s ({s1 / s2:.2f}x); two plain "
            f"processes (no dask) {t_in / t_two:.2f}x in-process (the machine's ceiling now); load average "
            f"{load0:.1f} / {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs before / after"
        )
        print(
            f"  full study on 2 workers at this efficiency: {serial_full * t2 / t_in / 60:.1f} min "
            "(estimated from the measured sample, not run)"
        )
        for key, value in (("1->2", t1 / t2), ("2/in", t_in / t2), ("two/in", t_in / t_two)):
            speedups[key].append(value)
        speedups["est"].append(serial_full * t2 / t_in / 60)
    med = {k: statistics.median(v) for k, v in speedups.items()}
    n_sub = f"{expected_tasks(sub)} tasks, drops built, median of {args.repeat}"
    rows += [
        Row("full study on 2 workers (estimate)", med["est"], "min", "<= 30", "from the sample, not run"),
        Row("1 -> 2 workers speed-up", med["1->2"], "x", ">= 1.7", n_sub),
        Row("2 workers / in-process speed-up", med["2/in"], "x", None, "same tasks"),
        Row("two plain processes / in-process", med["two/in"], "x", None, "the machine's ceiling now"),
    ]
    if not args.no_quick:
        qspec = quick_spec(0, drops=args.quick_drops)  # seed 0: that of `radarlab highway --quick`
        n_q = expected_tasks(qspec)
        inproc_drops = min(args.quick_inproc_drops, args.quick_drops)
        t_drops, n_tasks = quick_task_time(qspec, inproc_drops)
        per_quick = t_drops / n_tasks
        compute = per_quick * n_q
        print(
            f"--quick tasks in-process: {per_quick * 1e3:.1f} ms per task ({n_tasks} tasks in "
            f"{t_drops:.1f} s) "
            f"-> {compute:.0f} s for the {n_q} tasks of {args.quick_drops} drops"
        )
        wall = quick_wall_time(args.quick_drops)
        run_name = f"highway --quick --drops {args.quick_drops}"
        rows += [
            Row(
                f"{run_name} wall time",
                wall,
                "s",
                None,
                f"{n_q} of {expected_tasks(quick)} tasks, 2 workers",
                headline=True,
            ),
            Row(
                "--quick task in-process",
                per_quick * 1e3,
                "ms",
                None,
                f"all tasks of {inproc_drops} drops",
                headline=True,
            ),
            Row(f"{run_name} wall / in-process cost", wall / compute, "x", None, "0.5: perfect on 2 cores"),
        ]
    emit(rows)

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
