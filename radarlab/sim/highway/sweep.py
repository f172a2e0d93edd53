"""The highway Monte Carlo on dask.distributed: tasks, seeds, a resumable on-disk cache, and
the PD dataset.

* One task = one batch of dwells of one (configuration, technique, penetration):
  :func:`radarlab.sim.highway.study.simulate_batch`. Its randomness comes from the root seed through
  :class:`numpy.random.SeedSequence` spawn keys built from the task key (and, for what all
  techniques share, from the scenario and replicate), never from the worker or the order of
  execution: the same root seed gives the same PD on 1 or N workers.
* Cluster: a :class:`dask.distributed.LocalCluster` of ``workers`` single-threaded processes by
  default (``processes=False`` for an in-process one), or an existing cluster when
  ``scheduler`` gives its address.
* Cache: every finished task is written at once, atomically, as ``<cache>/<key>.json`` with the
  fingerprint of the settings and of the code; a run that is interrupted and started again with the same
  settings loads those files and submits only the missing tasks. Files with another
  fingerprint are ignored (and overwritten when that task is run again).
* Output: :func:`assemble_dataset` -- ``pd`` (config, technique, penetration) plus
  ``pd_replicate`` (..., replicate), counts, the mean noise-floor rise, interferer paths per
  dwell, and per scenario replicate the vehicle and LOS counts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.io import write_json
from radarlab.sim.highway.mosarim import TECHNIQUES, check_technique
from radarlab.sim.highway.study import CONFIGS, TARGETS, StudySettings, clean_snr_db, simulate_batch

__all__ = ["SweepSpec", "TaskKey", "assemble_dataset", "cache_dir_for", "run_sweep", "task_keys"]


@dataclass(frozen=True)
class TaskKey:
    """(configuration index, technique, penetration, batch)."""

    config: int
    technique: str
    penetration: float
    batch: int

    @property
    def name(self) -> str:
        """File-name-safe identifier."""
        return f"c{self.config:02d}_{self.technique}_p{round(self.penetration * 1e6):07d}_b{self.batch:04d}"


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
        """Hash of the settings that decide a task's result (not of what is selected) and of
        radarlab's code, so a cache left by other code is never reused."""
        from radarlab.provenance import code_fingerprint

        settings = {**dataclasses.asdict(self.settings), "code": code_fingerprint()}
        text = json.dumps(settings, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def task_keys(spec: SweepSpec) -> list[TaskKey]:
    """Every task of ``spec``, grouped so tasks that share a drop are neighbours."""
    n_batches = spec.settings.n_batches
    return [
        TaskKey(int(c), t, float(p), b)
        for b in range(n_batches)
        for c in spec.configs
        for t in spec.techniques
        for p in spec.penetrations
    ]


def cache_dir_for(output: str | Path) -> Path:
    """The task cache beside an output file: ``OUT.nc`` -> ``OUT.cache/``."""
    out = Path(output)
    return out.with_name(out.name + ".cache") if out.suffix == "" else out.with_suffix(".cache")


def _run_task(key: TaskKey, settings: StudySettings) -> dict[str, Any]:
    result = simulate_batch(key.config, key.technique, key.penetration, key.batch, settings)
    rises = np.asarray(result.pop("rises"), dtype=float)
    result.pop("hits")
    result["rise_sum"] = float(rises.sum())
    return result


_TOPOLOGY_RADARS = {"front": 1, "partial": 3, "full": 7}
_SCENARIO_VEHICLES = {"low": 49, "medium": 143, "high": 334}


def _expected_cost(key: TaskKey) -> float:
    """A rough relative cost of a task (for ordering only): radars on the road."""
    cfg = CONFIGS[key.config]
    return 1.0 + key.penetration * _TOPOLOGY_RADARS[cfg.topology] * _SCENARIO_VEHICLES[cfg.scenario]


def _load_cached(cache: Path, keys: Iterable[TaskKey], fingerprint: str) -> dict[TaskKey, dict[str, Any]]:
    done: dict[TaskKey, dict[str, Any]] = {}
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
) -> dict[TaskKey, dict[str, Any]]:
    """Run every task of ``spec`` not already in ``cache`` on dask and return all results.

    ``workers``: processes of the local cluster (default: the CPU count, at most 2 per core
    available); ``scheduler``: address of an existing cluster (then ``workers`` is ignored);
    ``progress(iterable, total, done_before)`` wraps the stream of finished tasks (e.g. a click
    progress bar). Each finished task is written to ``cache`` atomically before the next is
    awaited, so an interruption loses at most the tasks that were running.
    """
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    fingerprint = spec.fingerprint()
    keys = task_keys(spec)
    results = _load_cached(cache, keys, fingerprint)
    # longest tasks first (more radars: higher penetration, fuller topology, denser traffic), so
    # the workers do not wait on one long task at the end
    todo = sorted((k for k in keys if k not in results), key=_expected_cost, reverse=True)
    if not todo:
        return results
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = int(workers or os.cpu_count() or 1)
        # Two dask defaults made a dwell ~2x slower in a worker than in-process: the nannies'
        # MALLOC_TRIM_THRESHOLD_ (it switches off glibc's dynamic mmap threshold, so every large
        # numpy temporary is mmap'd and unmapped again) and the workers' statistical profiler
        # (a stack sample every 10 ms). Start the workers without either.
        environ = {
            k: v
            for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
            if k != "MALLOC_TRIM_THRESHOLD_"
        }
        with dask.config.set(
            {"distributed.nanny.pre-spawn-environ": environ, "distributed.worker.profile.enabled": False}
        ):
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=":0",
                local_directory=str(local_directory or cache / "dask"),
            )
        client = Client(cluster)
    try:
        settings_future = client.scatter(spec.settings, broadcast=True)
        futures = {
            client.submit(_run_task, k, settings_future, key=f"highway-{fingerprint}-{k.name}", pure=False): k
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
        client.close()
        if cluster is not None:
            cluster.close()
    return results


def assemble_dataset(spec: SweepSpec, results: dict[TaskKey, dict[str, Any]]) -> xr.Dataset:
    """The PD dataset from task results (every task of ``spec`` must be present)."""
    s = spec.settings
    configs = list(spec.configs)
    techs = list(spec.techniques)
    pens = [float(p) for p in spec.penetrations]
    n_rep = s.replicates
    shape = (len(configs), len(techs), len(pens), n_rep)
    n_dwells = np.zeros(shape, dtype=np.int64)
    n_det = np.zeros(shape, dtype=np.int64)
    rise = np.zeros(shape)
    paths = np.zeros(shape)
    los = np.zeros((len(configs), n_rep), dtype=np.int64)
    n_veh = np.zeros((len(configs), n_rep), dtype=np.int64)
    missing = [k.name for k in task_keys(spec) if k not in results]
    if missing:
        raise ValueError(f"{len(missing)} task(s) have no result, e.g. {missing[0]}")
    for key in task_keys(spec):
        r = results[key]
        idx = (
            configs.index(key.config),
            techs.index(key.technique),
            pens.index(key.penetration),
            r["replicate"],
        )
        n_dwells[idx] += r["n_dwells"]
        n_det[idx] += r["n_detected"]
        rise[idx] += r["rise_sum"]
        paths[idx] += r["mean_interferers"] * r["n_dwells"]
        los[idx[0], idx[3]] = r["los_count"]
        n_veh[idx[0], idx[3]] = r["n_vehicles"]
    with np.errstate(invalid="ignore", divide="ignore"):
        pd_rep = n_det / n_dwells
        pd = n_det.sum(-1) / n_dwells.sum(-1)
        rise_db = 10 * np.log10(rise.sum(-1) / n_dwells.sum(-1))
        per_dwell = paths.sum(-1) / n_dwells.sum(-1)
    cfg = [CONFIGS[c] for c in configs]
    dims3 = ("config", "technique", "penetration")
    ds = xr.Dataset(
        {
            "pd": (
                dims3,
                pd,
                {"units": "1", "long_name": "probability of detection of the reference target"},
            ),
            "pd_replicate": (dims3 + ("replicate",), pd_rep, {"units": "1", "long_name": "PD per drop"}),
            "n_dwells": (dims3 + ("replicate",), n_dwells, {"units": "1"}),
            "n_detected": (dims3 + ("replicate",), n_det, {"units": "1"}),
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
                ("config", "replicate"),
                los,
                {"units": "1", "long_name": "vehicles with LOS to the host"},
            ),
            "n_vehicles": (("config", "replicate"), n_veh, {"units": "1"}),
        },
        coords={
            "config": ("config", np.array(configs), {"units": "1"}),
            "scenario": ("config", np.array([c.scenario for c in cfg]), {"units": "1"}),
            "topology": ("config", np.array([c.topology for c in cfg]), {"units": "1"}),
            "host_radar": ("config", np.array([c.host_radar for c in cfg]), {"units": "1"}),
            "technique": ("technique", np.array(techs), {"units": "1"}),
            "penetration": (
                "penetration",
                np.array(pens),
                {"units": "1", "long_name": "share of vehicles with radars"},
            ),
            "replicate": ("replicate", np.arange(n_rep), {"units": "1"}),
        },
        attrs={
            "title": "highway study: PD of the host radar vs radar penetration",
            "root_seed": int(s.root_seed),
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
) -> SweepSpec:
    """The ``--quick`` study: reduced dwells (32 chirps), 6 drops x 8 dwells, penetration 0, 0.5, 1.

    Six drops of eight dwells rather than three of sixteen (the same 48 dwells): vehicles of the
    host's carriageway keep their places for the whole 10 s and every radar keeps its carrier,
    so a drop's PD is set by the few radars that sit near the host and share its band
    (per-drop PD of one configuration spans 0.25-1.0) -- the drop-to-drop spread dominates the
    within-drop binomial noise, and more drops estimate the mean PD better at the same cost."""
    from radarlab.sim.highway.study import DwellSize

    settings = StudySettings(
        root_seed=seed, dwells=dwells or 8, replicates=6, batch_dwells=8, size=DwellSize(32)
    )
    return SweepSpec(
        tuple(configs) if configs is not None else tuple(range(len(CONFIGS))),
        tuple(techniques) if techniques is not None else TECHNIQUES,
        tuple(penetrations) if penetrations is not None else (0.0, 0.5, 1.0),
        settings,
    )


def full_spec(
    seed: int = 0,
    *,
    configs: Sequence[int] | None = None,
    techniques: Sequence[str] | None = None,
    penetrations: Sequence[float] | None = None,
    dwells: int | None = None,
) -> SweepSpec:
    """The full study: full-size dwells, one drop per scenario, every host frame of the 10-s
    scenario (``dwells`` to override), penetration 0, 0.1, ..., 1."""
    settings = StudySettings(root_seed=seed, dwells=dwells, replicates=1, batch_dwells=25)
    pens = tuple(penetrations) if penetrations is not None else tuple(np.round(np.linspace(0, 1, 11), 6))
    return SweepSpec(
        tuple(configs) if configs is not None else tuple(range(len(CONFIGS))),
        tuple(techniques) if techniques is not None else TECHNIQUES,
        pens,
        settings,
    )


def expected_tasks(spec: SweepSpec) -> int:
    """How many tasks ``spec`` runs."""
    return len(spec.configs) * len(spec.techniques) * len(spec.penetrations) * spec.settings.n_batches
