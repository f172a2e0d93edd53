"""The highway Monte Carlo on dask.distributed: tasks, seeds, a resumable on-disk cache, and
the PD dataset.

* One task = one batch of dwells of one drop for one (configuration, technique), at every
  penetration rate of the sweep: :func:`radarlab.sim.highway.dwell.simulate_dwells`. Its
  randomness comes from the root seed through :class:`numpy.random.SeedSequence` spawn keys
  built from the task key (and, for what all techniques share, from the scenario and drop),
  never from the worker or the order of execution: the same root seed gives the same PD on 1 or N workers.
* Cluster: a :class:`dask.distributed.LocalCluster` of ``workers`` single-threaded processes by
  default (``processes=False`` for an in-process one), or an existing cluster when
  ``scheduler`` gives its address. The local cluster and its dashboard listen on 127.0.0.1 only
  (a free port); its workers are stopped before the scheduler and log only critical errors,
  so a successful run prints no shutdown tracebacks.
* Cache: every finished task is written at once, atomically, as ``<cache>/<key>.json`` with the
  fingerprint of the settings and of the code; a run that is interrupted and started again with the same
  settings loads those files and submits only the missing tasks. Files with another
  fingerprint are ignored (and overwritten when that task is run again).
* Output: :func:`assemble_dataset` -- ``pd`` (config, technique, penetration), the mean over
  drops, with ``pd_se`` its drop-level standard error, ``pd_drop`` (..., drop), counts, the
  mean noise-floor rise, interferer paths per dwell, and per configuration and drop the
  vehicle and LOS counts and the target's RCS and clean margin. Drops are the independent
  unit (:mod:`radarlab.sim.highway.stats` aggregates over configurations per drop first).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.io import write_json
from radarlab.sim.highway.detection import clean_snr_db
from radarlab.sim.highway.dwell import simulate_dwells
from radarlab.sim.highway.mosarim import TECHNIQUES, check_technique
from radarlab.sim.highway.study import CONFIGS, TARGETS, DwellSize, StudySettings

__all__ = [
    "QUICK_DROPS",
    "SweepSpec",
    "TaskKey",
    "assemble_dataset",
    "cache_dir_for",
    "close_quietly",
    "expected_tasks",
    "full_spec",
    "quick_spec",
    "run_sweep",
    "start_local_cluster",
    "task_keys",
]

#: drops per density of ``--quick``: with 8 dwells per drop the drop-level standard error of a
#: density's PD (mean of its nine configurations) is 0.013-0.016 and that of the difference of
#: two densities 0.02-0.024, so a difference of 0.05 is about 2 standard errors (docs/highway.md)
QUICK_DROPS = 24


@dataclass(frozen=True)
class TaskKey:
    """(configuration index, technique, batch); a task runs every penetration of its spec."""

    config: int
    technique: str
    batch: int

    @property
    def name(self) -> str:
        """File-name-safe identifier."""
        return f"c{self.config:02d}_{self.technique}_b{self.batch:05d}"


@dataclass(frozen=True)
class SweepSpec:
    """What to run: configuration indices, techniques, penetration rates and the settings."""

    configs: tuple[int, ...] = tuple(range(len(CONFIGS)))
    techniques: tuple[str, ...] = TECHNIQUES
    penetrations: tuple[float, ...] = tuple(np.round(np.linspace(0.0, 1.0, 11), 6))
    settings: StudySettings = StudySettings()

    def __post_init__(self) -> None:
        for c in self.configs:
            if not 0 <= int(c) < len(CONFIGS):
                raise ValueError(f"configs: index {c} is outside 0..{len(CONFIGS) - 1}")
        for t in self.techniques:
            check_technique(t)
        for p in self.penetrations:
            if not 0.0 <= float(p) <= 1.0:
                raise ValueError(f"penetration {p} is outside [0, 1]")
        if (
            len(set(self.configs)) != len(self.configs)
            or len(set(self.techniques)) != len(self.techniques)
            or len(set(self.penetrations)) != len(self.penetrations)
        ):
            raise ValueError("configs, techniques and penetrations must not repeat")

    def fingerprint(self) -> str:
        """Hash of the settings and penetrations that decide a task's result (not of the
        configurations and techniques selected) and of radarlab's code, so a cache left by
        other code is never reused."""
        from radarlab.provenance import code_fingerprint

        settings = {
            **dataclasses.asdict(self.settings),
            "penetrations": [float(p) for p in self.penetrations],
            "code": code_fingerprint(),
        }
        text = json.dumps(settings, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def task_keys(spec: SweepSpec) -> list[TaskKey]:
    """Every task of ``spec``, drop by drop (tasks that share a drop are neighbours)."""
    return [
        TaskKey(int(c), t, b)
        for b in range(spec.settings.n_batches)
        for c in spec.configs
        for t in spec.techniques
    ]


def cache_dir_for(output: str | Path) -> Path:
    """The task cache beside an output file: ``OUT.nc`` -> ``OUT.cache/``."""
    out = Path(output)
    return out.with_name(out.name + ".cache") if out.suffix == "" else out.with_suffix(".cache")


def _run_task(key: TaskKey, settings: StudySettings, penetrations: tuple[float, ...]) -> list[dict[str, Any]]:
    """The task's records, one per penetration (per-dwell lists reduced to their sums)."""
    records = simulate_dwells(key.config, key.technique, penetrations, key.batch, settings)
    for record in records:
        rises = np.asarray(record.pop("rises"), dtype=float)
        record.pop("hits")
        record["rise_sum"] = float(rises.sum())
    return records


_TOPOLOGY_RADARS = {"front": 1, "partial": 3, "full": 7}
_SCENARIO_VEHICLES = {"low": 49, "medium": 143, "high": 334}


def _expected_cost(key: TaskKey) -> float:
    """A rough relative cost of a task (for ordering within a drop only): radars on the road."""
    cfg = CONFIGS[key.config]
    return 1.0 + _TOPOLOGY_RADARS[cfg.topology] * _SCENARIO_VEHICLES[cfg.scenario]


def _load_cached(
    cache: Path, keys: Iterable[TaskKey], fingerprint: str
) -> dict[TaskKey, list[dict[str, Any]]]:
    done: dict[TaskKey, list[dict[str, Any]]] = {}
    for key in keys:
        path = cache / f"{key.name}.json"
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if record.get("fingerprint") == fingerprint:
            done[key] = record["result"]
    return done


def run_sweep(
    spec: SweepSpec,
    cache: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    processes: bool = True,
    progress: Callable[[Iterable[Any], int, int], Iterable[Any]] | None = None,
    local_directory: str | Path | None = None,
) -> dict[TaskKey, list[dict[str, Any]]]:
    """Run every task of ``spec`` not already in ``cache`` on dask and return all results
    (per task one record per penetration of ``spec``).

    ``workers``: processes of the local cluster (default: the CPU count, at most 2 per core
    available); ``scheduler``: address of an existing cluster (then ``workers`` is ignored);
    ``progress(iterable, total, done_before)`` wraps the stream of finished tasks (e.g. a click
    progress bar). Each finished task is written to ``cache`` atomically before the next is
    awaited, so an interruption loses at most the tasks that were running.
    """
    from dask.distributed import Client, as_completed

    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    fingerprint = spec.fingerprint()
    keys = task_keys(spec)
    results = _load_cached(cache, keys, fingerprint)
    # drop by drop (a worker builds each drop once and keeps a few in its cache), longest tasks
    # of a drop first (fuller topology, denser traffic), so workers do not wait on one at the end
    todo = sorted((k for k in keys if k not in results), key=lambda k: (k.batch, -_expected_cost(k)))
    if not todo:
        return results
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = start_local_cluster(
            int(workers or os.cpu_count() or 1),
            processes=processes,
            local_directory=local_directory or cache / "dask",
        )
        client = Client(cluster)
    try:
        # the settings go with every task by value (a small dataclass): tasks without
        # dependencies are root tasks, which the scheduler queues and hands out as workers free up
        pens = tuple(float(p) for p in spec.penetrations)
        futures = {
            client.submit(
                _run_task, k, spec.settings, pens, key=f"highway-{fingerprint}-{k.name}", pure=False
            ): k
            for k in todo
        }
        stream: Iterable[Any] = as_completed(futures)
        if progress is not None:
            stream = progress(stream, len(keys), len(results))
        for fut in stream:
            key = futures[fut]
            result = fut.result()
            write_json(
                {"fingerprint": fingerprint, "key": dataclasses.asdict(key), "result": result},
                cache / f"{key.name}.json",
            )
            results[key] = result
    finally:
        close_quietly(client, cluster)
    return results


def start_local_cluster(
    workers: int, *, processes: bool = True, local_directory: str | Path | None = None
) -> Any:
    """A :class:`dask.distributed.LocalCluster` of ``workers`` single-threaded processes (or
    threads, ``processes=False``), listening on 127.0.0.1 only, set up as :func:`run_sweep`
    uses it; close it with :func:`close_quietly`."""
    import dask
    from dask.distributed import LocalCluster

    # Two dask defaults made a dwell ~2x slower in a worker than in-process: the nannies'
    # MALLOC_TRIM_THRESHOLD_ (it switches off glibc's dynamic mmap threshold, so every large
    # numpy temporary is mmap'd and unmapped again) and the workers' statistical profiler
    # (a stack sample every 10 ms). Start the workers without either.
    environ = {
        k: v
        for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
        if k != "MALLOC_TRIM_THRESHOLD_"
    }
    # workers log only what breaks a run: a worker whose heartbeat meets the scheduler
    # already closed at shutdown logs a traceback at ERROR level that says nothing
    environ["DASK_LOGGING__DISTRIBUTED"] = "critical"
    with dask.config.set(
        {"distributed.nanny.pre-spawn-environ": environ, "distributed.worker.profile.enabled": False}
    ):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=processes,
            # localhost only (an in-process cluster talks inproc:// and takes no host)
            **({"host": "127.0.0.1"} if processes else {}),
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
            local_directory=None if local_directory is None else str(local_directory),
        )


def close_quietly(client: Any, cluster: Any) -> None:
    """Close the client, then the local cluster, with the distributed loggers of this process
    raised to CRITICAL meanwhile: workers that lose the scheduler while it shuts down log
    heartbeat tracebacks that say nothing about the run."""
    names = ("distributed", "distributed.worker", "distributed.nanny", "distributed.core", "tornado")
    levels = {name: logging.getLogger(name).level for name in names}
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        if cluster is not None:
            # stop the workers before the scheduler, so no heartbeat meets a closed scheduler
            cluster.scale(0)
            deadline = time.monotonic() + 10.0
            while cluster.workers and time.monotonic() < deadline:
                time.sleep(0.05)
        client.close()
        if cluster is not None:
            cluster.close()
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


def assemble_dataset(spec: SweepSpec, results: dict[TaskKey, list[dict[str, Any]]]) -> xr.Dataset:
    """The PD dataset from task results (every task of ``spec`` must be present)."""
    s = spec.settings
    configs = list(spec.configs)
    techs = list(spec.techniques)
    pens = [float(p) for p in spec.penetrations]
    n_drops = s.drops
    shape = (len(configs), len(techs), len(pens), n_drops)
    n_dwells = np.zeros(shape, dtype=np.int64)
    n_det = np.zeros(shape, dtype=np.int64)
    rise = np.zeros(shape)
    paths = np.zeros(shape)
    per_drop = {
        name: np.zeros((len(configs), n_drops), dtype=dtype)
        for name, dtype in (
            ("los_count", np.int64),
            ("n_vehicles", np.int64),
            ("target_rcs_dbsm", float),
            ("target_margin_db", float),
        )
    }
    missing = [k.name for k in task_keys(spec) if k not in results]
    if missing:
        raise ValueError(f"{len(missing)} task(s) have no result, e.g. {missing[0]}")
    for key in task_keys(spec):
        records = results[key]
        if len(records) != len(pens):
            raise ValueError(f"task {key.name} has {len(records)} penetrations, the spec {len(pens)}")
        c, t = configs.index(key.config), techs.index(key.technique)
        for k, r in enumerate(records):
            idx = (c, t, k, int(r["drop"]))
            n_dwells[idx] += r["n_dwells"]
            n_det[idx] += r["n_detected"]
            rise[idx] += r["rise_sum"]
            paths[idx] += r["mean_interferers"] * r["n_dwells"]
            for name, values in per_drop.items():
                values[c, idx[3]] = r[name]
    with np.errstate(invalid="ignore", divide="ignore"):
        pd_drop = n_det / n_dwells
        pd = pd_drop.mean(-1)
        pd_se = pd_drop.std(-1, ddof=1) / np.sqrt(n_drops) if n_drops > 1 else np.full(pd.shape, np.nan)
        rise_db = 10 * np.log10(rise.sum(-1) / n_dwells.sum(-1))
        per_dwell = paths.sum(-1) / n_dwells.sum(-1)
    cfg = [CONFIGS[c] for c in configs]
    dims3 = ("config", "technique", "penetration")
    one = {"units": "1"}
    ds = xr.Dataset(
        {
            "pd": (
                dims3,
                pd,
                {
                    "units": "1",
                    "long_name": "probability of detection of the reference target, mean over drops",
                },
            ),
            "pd_se": (
                dims3,
                pd_se,
                {"units": "1", "long_name": "drop-level standard error of pd (NaN with one drop)"},
            ),
            "pd_drop": (dims3 + ("drop",), pd_drop, {"units": "1", "long_name": "PD per drop"}),
            "n_dwells": (dims3 + ("drop",), n_dwells, one),
            "n_detected": (dims3 + ("drop",), n_det, one),
            "noise_rise_db": (
                dims3,
                rise_db,
                {
                    "units": "dB",
                    "long_name": "mean range-Doppler noise-floor rise (power average over dwells)",
                },
            ),
            "interferer_paths": (
                dims3,
                per_dwell,
                {"units": "1", "long_name": "interferer paths reaching the host per dwell"},
            ),
            "los_count": (
                ("config", "drop"),
                per_drop["los_count"],
                {"units": "1", "long_name": "vehicles with LOS to the host"},
            ),
            "n_vehicles": (("config", "drop"), per_drop["n_vehicles"], one),
            "target_rcs_dbsm": (
                ("config", "drop"),
                per_drop["target_rcs_dbsm"],
                {"units": "dBsm", "long_name": "RCS of the reference target"},
            ),
            "target_margin_db": (
                ("config", "drop"),
                per_drop["target_margin_db"],
                {"units": "dB", "long_name": "clean SNR of the target over the CA-CFAR threshold"},
            ),
        },
        coords={
            "config": ("config", np.array(configs), one),
            "scenario": ("config", np.array([c.scenario for c in cfg]), one),
            "topology": ("config", np.array([c.topology for c in cfg]), one),
            "host_radar": ("config", np.array([c.host_radar for c in cfg]), one),
            "technique": ("technique", np.array(techs), one),
            "penetration": (
                "penetration",
                np.array(pens),
                {"units": "1", "long_name": "share of vehicles with radars"},
            ),
            "drop": ("drop", np.arange(n_drops), one),
        },
        attrs={
            "title": "highway study: PD of the host radar vs radar penetration",
            "root_seed": int(s.root_seed),
            "n_drops": int(n_drops),
            "settings": json.dumps(dataclasses.asdict(s), default=str),
            "fingerprint": spec.fingerprint(),
            "dwell_chirps": -1 if s.size.chirps is None else int(s.size.chirps),
            "targets": json.dumps(TARGETS),
            "clean_snr_db": json.dumps({h: round(clean_snr_db(h), 2) for h in TARGETS}),
            "n_tasks": len(results),
        },
    )
    return ds


def quick_spec(
    seed: int = 0,
    *,
    configs: Sequence[int] | None = None,
    techniques: Sequence[str] | None = None,
    penetrations: Sequence[float] | None = None,
    dwells: int | None = None,
    drops: int | None = None,
    **settings: Any,
) -> SweepSpec:
    """The ``--quick`` study: reduced dwells (32 chirps), :data:`QUICK_DROPS` drops x 8 dwells,
    penetration 0, 0.5, 1. Many short drops rather than few long ones: a drop's PD is set by
    the few radars that sit near the host and share its band for the whole 10 s, so the
    drop-to-drop spread dominates the binomial noise within a drop. ``settings``: further
    :class:`StudySettings` fields (e.g. ``target_margin_db``, ``plan``)."""
    study = StudySettings(
        root_seed=seed,
        dwells=dwells or 8,
        drops=drops or QUICK_DROPS,
        batch_dwells=dwells or 8,
        size=DwellSize(32),
        **settings,
    )
    return _spec(study, configs, techniques, penetrations, (0.0, 0.5, 1.0))


def full_spec(
    seed: int = 0,
    *,
    configs: Sequence[int] | None = None,
    techniques: Sequence[str] | None = None,
    penetrations: Sequence[float] | None = None,
    dwells: int | None = None,
    drops: int | None = None,
    **settings: Any,
) -> SweepSpec:
    """The full study: full-size dwells, ``drops`` drops per density (default one, as in the
    paper), every host frame of the 10-s scenario (``dwells`` to override), penetration 0,
    0.1, ..., 1, 50 dwells per task."""
    study = StudySettings(root_seed=seed, dwells=dwells, drops=drops or 1, batch_dwells=50, **settings)
    return _spec(study, configs, techniques, penetrations, tuple(np.round(np.linspace(0, 1, 11), 6)))


def _spec(
    study: StudySettings,
    configs: Sequence[int] | None,
    techniques: Sequence[str] | None,
    penetrations: Sequence[float] | None,
    default_penetrations: tuple[float, ...],
) -> SweepSpec:
    """A spec of ``study``: the selections given, else every configuration and technique."""
    return SweepSpec(
        tuple(configs) if configs is not None else tuple(range(len(CONFIGS))),
        tuple(techniques) if techniques is not None else TECHNIQUES,
        tuple(penetrations) if penetrations is not None else default_penetrations,
        study,
    )


def expected_tasks(spec: SweepSpec) -> int:
    """How many tasks ``spec`` runs."""
    return len(spec.configs) * len(spec.techniques) * spec.settings.n_batches
