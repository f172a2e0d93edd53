"""``radarlab highway``: the highway PD study (PD vs penetration for every mitigation) on dask."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import click
import numpy as np

from radarlab.commands.common import emit_json, json_option, output_path, scheduler_option
from radarlab.commands.progress import Bar
from radarlab.errors import InputError
from radarlab.sim.highway.mosarim import FREQUENCY_PLANS, TECHNIQUES
from radarlab.sim.highway.study import CONFIGS

#: configurations of the paper's table (indices 0 .. N_CONFIGS - 1)
N_CONFIGS = len(CONFIGS)

__all__ = ["highway", "highway_misses", "parse_configs", "parse_penetrations", "parse_techniques"]


def parse_configs(text: str | None) -> tuple[int, ...] | None:
    """ "0,3,9-11" -> (0, 3, 9, 10, 11); None or "all" -> None (every configuration)."""
    if text is None or text.strip().lower() == "all":
        return None
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                out.extend(range(a, b + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise InputError(
            f"--configs {text!r} is not a list of indices", fix="write e.g. --configs 0,3,9-11"
        ) from None
    bad = [c for c in out if not 0 <= c < len(CONFIGS)]
    if bad or not out:
        raise InputError(
            f"--configs {text!r}: indices must lie in 0..{len(CONFIGS) - 1} (the paper's table)",
            fix="write e.g. --configs 0-8 for the low-density scenario",
        )
    return tuple(dict.fromkeys(out))


def parse_techniques(text: str | None) -> tuple[str, ...] | None:
    """Comma-separated technique names; None or "all" -> None (all five)."""
    from radarlab.sim.highway.mosarim import TECHNIQUES

    if text is None or text.strip().lower() == "all":
        return None
    names = tuple(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    bad = [t for t in names if t not in TECHNIQUES]
    if bad or not names:
        raise InputError(
            f"--techniques: unknown {', '.join(bad) or text!r}", fix=f"choose from {', '.join(TECHNIQUES)}"
        )
    return names


def parse_penetrations(text: str | None) -> tuple[float, ...] | None:
    """Comma-separated fractions in [0, 1] (a value > 1 is read as percent)."""
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(
            f"--penetration {text!r} is not a list of numbers", fix="write e.g. --penetration 0,0.5,1"
        ) from None
    vals = [v / 100.0 if v > 1.0 else v for v in vals]
    if not vals or any(not 0.0 <= v <= 1.0 for v in vals):
        raise InputError(
            f"--penetration {text!r}: rates must be fractions in [0, 1] (or percent up to 100)",
            fix="write e.g. --penetration 0,0.25,0.5,1",
        )
    return tuple(dict.fromkeys(round(v, 6) for v in vals))


def _bar(stream: Iterable[Any], total: int, done: int) -> Iterator[Any]:
    """The highway tasks under the commands' one progress bar, starting at ``done`` (resumed)."""
    with Bar(total, "highway tasks", done=done) as bar:
        for item in stream:
            yield item
            bar.update(1)


@click.command("highway")
@click.option(
    "--quick",
    is_flag=True,
    help="Reduced dwells (32 chirps), 24 drops x 8 dwells, penetration 0/0.5/1.",
)
@click.option(
    "--configs", default=None, help="Configuration indices of the paper's table, e.g. 0-8,17 (default all)."
)
@click.option("--techniques", default=None, help="Comma-separated techniques (default all five).")
@click.option(
    "--penetration", "penetration", default=None, help="Comma-separated penetration rates in [0, 1]."
)
@click.option(
    "--dwells",
    type=click.IntRange(min=1),
    default=None,
    help="Dwells per drop (default: quick 8, full every frame of the 10-s scenario).",
)
@click.option(
    "--drops",
    type=click.IntRange(min=1),
    default=None,
    help="Independent 3GPP drops per density (default: quick 24, full 1 as in the paper).",
)
@click.option(
    "--target-margin-db",
    type=float,
    default=None,
    help="Clean SNR margin of the reference target over the CFAR threshold, dB, every host type "
    "(default: the targets as built, about 6-8 dB; see docs/highway.md).",
)
@click.option(
    "--frequency-plan",
    type=click.Choice(FREQUENCY_PLANS),
    default="mount",
    show_default=True,
    help="Band plan of predefined frequency: by mounting position (the paper), position class, "
    "or direction of travel and class.",
)
@click.option(
    "--workers", type=click.IntRange(min=1), default=None, help="Local worker processes (default: CPUs)."
)
@scheduler_option("run the study's tasks on its workers instead of a local cluster")
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Root seed of every random draw."
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    required=True,
    help="OUT.nc",
)
@json_option
def highway(
    quick: bool,
    configs: str | None,
    techniques: str | None,
    penetration: str | None,
    dwells: int | None,
    drops: int | None,
    target_margin_db: float | None,
    frequency_plan: str,
    workers: int | None,
    scheduler: str | None,
    seed: int,
    output: Path,
    as_json: bool,
) -> None:
    """Highway study: PD of the host radar vs radar penetration for every mitigation technique.

    Runs on dask.distributed (a local cluster of processes, or --scheduler ADDR), keeps every
    finished task in OUT.cache/ so an interrupted run resumes, writes OUT.nc (pd with dims
    config, technique, penetration, with pd_se over drops and pd_drop per drop), the five-panel
    figure OUT.png and the summary figure OUT_summary.png.
    """
    from radarlab.io import write_json, write_netcdf
    from radarlab.sim.highway.mosarim import MitigationPlan
    from radarlab.sim.highway.sweep import (
        assemble_dataset,
        cache_dir_for,
        expected_tasks,
        full_spec,
        quick_spec,
        run_sweep,
    )
    from radarlab.viz.highway_figure import pd_summary, save_highway_figure, save_summary_figure

    if output.suffix.lower() != ".nc":
        raise InputError(f"output {output} must end in .nc", path=output, fix="write e.g. -o highway.nc")
    make = quick_spec if quick else full_spec
    spec = make(
        seed,
        configs=parse_configs(configs),
        techniques=parse_techniques(techniques),
        penetrations=parse_penetrations(penetration),
        dwells=dwells,
        drops=drops,
        target_margin_db=target_margin_db,
        plan=MitigationPlan(frequency_plan=frequency_plan),
    )
    cache = cache_dir_for(output)
    started = time.perf_counter()
    results = run_sweep(spec, cache, workers=workers, scheduler=scheduler, progress=None if as_json else _bar)
    ds = assemble_dataset(spec, results)
    ds.attrs["command"] = "radarlab highway" + (" --quick" if quick else "")
    write_netcdf(ds, output)
    figure = save_highway_figure(ds, output.with_suffix(".png"))
    compact = save_summary_figure(ds, output.with_name(output.stem + "_summary.png"))
    summary = {
        "output": str(output),
        "figure": str(figure),
        "summary_figure": str(compact),
        "tasks": expected_tasks(spec),
        "wall_time_s": round(time.perf_counter() - started, 2),
        "seed": seed,
        "quick": quick,
        "drops": spec.settings.drops,
        "los_count": {
            str(s): [int(v) for v in ds["los_count"].values[list(ds["scenario"].values).index(s)]]
            for s in dict.fromkeys(ds["scenario"].values.tolist())
        },
        **pd_summary(ds),
    }
    write_json({**summary, "settings": dataclasses.asdict(spec.settings)}, output.with_suffix(".json"))
    if as_json:
        emit_json(summary)
    else:
        click.echo(
            f"wrote {output}, {figure} and {compact} ({summary['tasks']} tasks, {summary['wall_time_s']} s)",
            err=True,
        )
        top = 100 * summary["penetration"]
        n = spec.settings.drops
        click.echo(f"PD at {top:.0f} % penetration, mean over configurations ± drop-level SE ({n} drops):")
        for tech, est in summary["pd_by_technique"].items():
            click.echo(f"  {tech:24s} {_pct(est)}")
        for key, label in (("pd_none_by_scenario", "density"), ("pd_none_by_topology", "topology")):
            for name, est in summary.get(key, {}).items():
                click.echo(f"  no mitigation, {label} {name:8s} {_pct(est)}")


def _pct(est: dict[str, float]) -> str:
    se = est["se"]
    return f"{100 * est['mean']:5.1f} %" + ("" if se != se else f" ± {100 * se:.1f}")


@click.command("highway-misses")
@click.argument("config", type=click.IntRange(0, N_CONFIGS - 1))
@click.option(
    "--technique",
    type=click.Choice(TECHNIQUES),
    default="none",
    show_default=True,
    help="Mitigation technique.",
)
@click.option(
    "--penetration", type=click.FloatRange(0.0, 1.0), default=1.0, show_default=True, help="Penetration rate."
)
@click.option("--quick", is_flag=True, help="The --quick study's dwells (reduced, 24 drops x 8 dwells).")
@click.option("--drops", type=click.IntRange(min=1), default=None, help="Drops per density.")
@click.option("--dwells", type=click.IntRange(min=1), default=None, help="Dwells per drop.")
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Root seed of every random draw."
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    default=None,
    help="OUT.nc",
)
@json_option
def highway_misses(
    config: int,
    technique: str,
    penetration: float,
    quick: bool,
    drops: int | None,
    dwells: int | None,
    seed: int,
    output: Path | None,
    as_json: bool,
) -> None:
    """Which interferer masked the target: every missed dwell of one highway configuration
    (index into the paper's table) with the interferer path that put the most power into the
    host's frame -- its mount, radar type, path (direct or wall), length and INR."""
    from radarlab.io import write_netcdf
    from radarlab.sim.highway.attribution import explain_misses
    from radarlab.sim.highway.sweep import full_spec, quick_spec

    spec = (quick_spec if quick else full_spec)(seed, dwells=dwells, drops=drops)
    ds = explain_misses(config, technique, penetration, spec.settings)
    if output is not None:
        if output.suffix.lower() != ".nc":
            raise InputError(f"output {output} must end in .nc", path=output, fix="write e.g. -o misses.nc")
        write_netcdf(ds, output)
    strong = ds["mount"].values != ""
    lengths = ds["length_m"].values[strong]

    def counts(var: str) -> dict[str, int]:
        names, n = np.unique(ds[var].values[strong], return_counts=True)
        return {str(k): int(v) for k, v in zip(names, n)}

    keys = ("config", "scenario", "topology", "host_radar", "technique", "penetration")
    summary = {
        **{k: ds.attrs[k] for k in keys},
        "n_dwells": int(ds.attrs["n_dwells"]),
        "n_missed": int(ds.sizes["miss"]),
        "pd": float(ds.attrs["pd"]),
        "noise_misses": int((~strong).sum()),
        "median_length_m": float(np.median(lengths)) if lengths.size else None,
        "by_mount": counts("mount"),
        "by_path": counts("path"),
    }
    if as_json:
        emit_json({**summary, "misses": ds.to_dataframe().reset_index().to_dict(orient="records")})
        return
    click.echo(
        f"config {config} ({summary['scenario']} / {summary['topology']} / {summary['host_radar']} host), "
        f"{technique}, penetration {penetration:g}: {summary['n_missed']} of {summary['n_dwells']} "
        f"dwells missed (PD {100 * summary['pd']:.1f} %)"
    )
    for row in ds.to_dataframe().itertuples():
        if not row.mount:
            click.echo(f"  drop {row.drop} frame {row.frame:4d}: no interferer (a noise miss)")
            continue
        side = "same direction" if row.same_direction else "oncoming"
        click.echo(
            f"  drop {row.drop} frame {row.frame:4d}: {row.mount} ({row.radar_type}, {side}) "
            f"{row.path} path {row.length_m:6.1f} m, INR {row.inr_db:5.1f} dB of {row.total_inr_db:5.1f} dB "
            f"from {row.n_paths} paths"
        )
