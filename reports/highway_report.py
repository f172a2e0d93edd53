"""Regenerate ``reports/highway.md`` and its figures: the quick study over many drops with
drop-level standard errors, the share of drops that show each of the paper's orderings, the
LOS counts over drops, PD against the target's clean margin, and the two predefined-frequency
band plans.

Run: ``python reports/highway_report.py [--drops N] [--workers 2] [--cache DIR]`` (28 min on
the shared 2-core machine at load 8-15; finished tasks are kept in ``--cache`` so a rerun
resumes). ``--full NC --wall-s S`` instead writes ``reports/highway_full.md`` from the full
study's dataset (``radarlab highway -o reports/highway_full.nc``, which took S seconds).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import xarray as xr

from radarlab.io import write_netcdf
from radarlab.sim.highway.mosarim import MitigationPlan
from radarlab.sim.highway.stats import Estimate, drop_contrast, drop_mean, drop_values, paper_orderings
from radarlab.sim.highway.sweep import QUICK_DROPS, SweepSpec, assemble_dataset, quick_spec, run_sweep
from radarlab.viz.highway_figure import margin_figure, save_figure, save_highway_figure, save_summary_figure

HERE = Path(__file__).resolve().parent
#: the paper's LOS counts of its single drop per density (Fig. "scenarios with LOS")
PAPER_LOS = {"low": 31, "medium": 33, "high": 23}
MARGINS_DB = (0.0, 3.0, 6.0, 9.0, 12.0, 15.0)
SCENARIOS = ("low", "medium", "high")


def _run(spec: SweepSpec, cache: Path, workers: int) -> xr.Dataset:
    return assemble_dataset(spec, run_sweep(spec, cache, workers=workers, local_directory=cache / "dask"))


def _fmt(e: Estimate, pct: bool = False) -> str:
    k = 100.0 if pct else 1.0
    return f"{k * e.mean:.3f} ± {k * e.se:.3f}" if not pct else f"{k * e.mean:.1f} ± {k * e.se:.1f} %"


def los_table(ds: xr.Dataset) -> list[str]:
    lines = [
        "| density | paper (one drop) | mean ± SE | SD | min | median | max | drops within ±3 of the paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in SCENARIOS:
        first = int(np.flatnonzero(ds["scenario"].values == s)[0])
        v = ds["los_count"].values[first].astype(float)
        near = float(np.mean(np.abs(v - PAPER_LOS[s]) <= 3))
        lines.append(
            f"| {s} | {PAPER_LOS[s]} | {v.mean():.1f} ± {v.std(ddof=1) / np.sqrt(v.size):.1f} | "
            f"{v.std(ddof=1):.1f} | {v.min():.0f} | {np.median(v):.0f} | {v.max():.0f} | {100 * near:.0f} % |"
        )
    return lines


def band_figure(ds_mount: xr.Dataset, ds_dir: xr.Dataset):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    colours = {"SBZA": "tab:blue", "SRR": "tab:orange", "LRR": "tab:green"}
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharey=True)
    pens = ds_mount["penetration"].values
    for ax, s in zip(axes, SCENARIOS):
        for host, c in colours.items():
            for ds, tech, ls, label in (
                (ds_mount, "none", ":", "none"),
                (ds_mount, "predefined_frequency", "-", "by mount (paper)"),
                (ds_dir, "predefined_frequency", "--", "by direction + class"),
            ):
                est = [drop_mean(ds, tech, float(p), scenario=s, host_radar=host) for p in pens]
                y = np.array([100 * e.mean for e in est])
                e = np.array([196 * e.se for e in est])
                ax.errorbar(100 * pens, y, yerr=e, color=c, ls=ls, capsize=2, label=f"{host}, {label}")
        ax.set_title(f"{s} density: predefined frequency, two band plans", fontsize=8)
        ax.set_xlabel("penetration rate (%)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("PD (%), mean over topologies")
    axes[-1].legend(fontsize=5, ncol=1)
    fig.tight_layout()
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--drops", type=int, default=QUICK_DROPS)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/radarlab-highway-report"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--full", type=Path, default=None, help="write highway_full.md from this dataset")
    parser.add_argument("--wall-s", type=float, default=float("nan"), help="the full run's wall time, s")
    args = parser.parse_args()
    if args.full is not None:
        full_report(args.full, args.wall_s)
        return
    cache = args.cache
    t0 = time.perf_counter()

    quick = quick_spec(args.seed, drops=args.drops)
    ds = _run(quick, cache / "quick", args.workers)
    t_quick = time.perf_counter() - t0
    ds.attrs["command"] = f"python reports/highway_report.py --drops {args.drops}"
    write_netcdf(ds, HERE / "highway_quick.nc")
    save_highway_figure(ds, HERE / "highway_quick.png")
    save_summary_figure(ds, HERE / "highway_quick_summary.png")

    direction = quick_spec(
        args.seed,
        drops=args.drops,
        techniques=("predefined_frequency",),
        plan=MitigationPlan(frequency_plan="direction"),
    )
    ds_dir = _run(direction, cache / "direction", args.workers)
    save_figure(band_figure(ds, ds_dir), HERE / "highway_bands.png")

    margin_rows: list[dict[str, object]] = []
    for m in MARGINS_DB:
        spec = quick_spec(
            args.seed, drops=args.drops, techniques=("none",), penetrations=(1.0,), target_margin_db=m
        )
        dm = _run(spec, cache / f"margin{m:g}", args.workers)
        for s in SCENARIOS:
            e = drop_mean(dm, "none", 1.0, scenario=s)
            margin_rows.append(dict(margin_db=m, scenario=s, mean=e.mean, se=e.se, n_drops=e.n_drops))
    save_figure(margin_figure(margin_rows), HERE / "highway_margin.png")
    wall = time.perf_counter() - t0

    # ---- the report
    n = args.drops
    margins = {
        h: ds["target_margin_db"].values[ds["host_radar"].values == h].ravel() for h in ("LRR", "SRR", "SBZA")
    }
    L: list[str] = [
        "# Highway study: PD over drops, the paper's orderings, target margin, band plans",
        "",
        f"Regenerate: `python reports/highway_report.py --drops {n}` (this run: {wall / 60:.1f} min on "
        f"{args.workers} workers, the quick study itself {t_quick:.0f} s; root seed {args.seed}). "
        "The model and every calibrated parameter: [`docs/highway.md`](../docs/highway.md).",
        "",
        f"Quick study: reduced dwells (32 chirps), {n} drops per density x 8 dwells, 27 configurations, "
        "5 techniques, penetration 0 / 0.5 / 1. Every value is a mean over drops ± its drop-level "
        "standard error (the nine configurations of a density share their drops, so configurations "
        "are averaged within each drop first; `radarlab.sim.highway.stats`).",
        "",
        "## Reference target as built: its clean margin over the CA-CFAR threshold",
        "",
        "| host | margin mean over drops (dB) | SD over drops (dB) | range |",
        "|---|---|---|---|",
    ]
    for h, v in margins.items():
        L.append(f"| {h} | {v.mean():.1f} | {v.std(ddof=1):.1f} | {v.min():.1f} .. {v.max():.1f} |")
    L += [
        "",
        "## PD without mitigation at full penetration, by density",
        "",
        "| density | PD ± SE | per-drop PD: 10 % / median / 90 % | drops with PD < 0.5 |",
        "|---|---|---|---|",
    ]
    for s in SCENARIOS:
        e = drop_mean(ds, "none", 1.0, scenario=s)
        v = drop_values(ds, "none", 1.0, scenario=s)
        q = np.quantile(v, [0.1, 0.5, 0.9])
        L.append(f"| {s} | {_fmt(e)} | {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f} | {np.mean(v < 0.5):.0%} |")
    L += ["", "Differences (per-drop-index contrast, drop-level SE):", ""]
    for a, b in (("medium", "high"), ("low", "medium"), ("low", "high")):
        e = drop_contrast(ds, {"scenario": a}, {"scenario": b}, "none", 1.0)
        z = e.mean / e.se if e.se > 0 else float("nan")
        L.append(f"* {a} - {b}: {_fmt(e)} ({z:+.1f} SE)")
    for p in (0.5,):
        e = drop_mean(ds, "none", p, scenario="low")
        L.append(f"* low density at {100 * p:.0f} % penetration: {_fmt(e)}")
    L += [
        "",
        "## By topology, host type and technique (full penetration)",
        "",
        "| group | PD ± SE |",
        "|---|---|",
    ]
    for coord in ("topology", "host_radar"):
        for v in dict.fromkeys(ds[coord].values.tolist()):
            L.append(f"| none, {coord} {v} | {_fmt(drop_mean(ds, 'none', 1.0, **{coord: v}))} |")
    for t in ds["technique"].values:
        L.append(f"| {t}, all configurations | {_fmt(drop_mean(ds, str(t), 1.0))} |")
    L += [
        "",
        "## How often a single drop shows each of the paper's orderings",
        "",
        "The paper simulates one drop per density. The share of drops (drop index d of every density "
        "together) in which its statement holds, ± binomial SE over the drops:",
        "",
        "| statement (no mitigation unless named, full penetration) | share of drops |",
        "|---|---|",
    ]
    for name, e in paper_orderings(ds).items():
        L.append(f"| {name} | {100 * e.mean:.0f} ± {100 * e.se:.0f} % |")
    L += [
        "",
        "## LOS counts over drops beside the paper's single drop",
        "",
        *los_table(ds),
        "",
        "## PD against the target's clean margin (no mitigation, full penetration)",
        "",
        "`--target-margin-db M` sets the target's RCS per drop and host so that its clean SNR is M dB "
        "above the interior CA-CFAR threshold for every host type. ![margin](highway_margin.png)",
        "",
        "| margin (dB) | " + " | ".join(SCENARIOS) + " |",
        "|---|---|---|---|",
    ]
    for m in MARGINS_DB:
        cells = [
            next(
                f"{r['mean']:.3f} ± {r['se']:.3f}"
                for r in margin_rows
                if r["margin_db"] == m and r["scenario"] == s
            )
            for s in SCENARIOS
        ]
        L.append(f"| {m:g} | " + " | ".join(cells) + " |")
    L += [
        "",
        "## Predefined frequency: two band plans",
        "",
        '`mount` (the paper\'s wording, "distinct frequency bands based on radar placement"): 7 bands of '
        "571 MHz, one per mounting position; every front LRR of both carriageways shares one band, so "
        "oncoming LRRs, which face each other, always overlap the LRR host's band. `direction`: the "
        "four position-class bands once per direction of travel (8 bands of 500 MHz). "
        "![bands](highway_bands.png)",
        "",
        "| host, density | none | by mount | by direction + class |",
        "|---|---|---|---|",
    ]
    for h in ("LRR", "SRR", "SBZA"):
        for s in SCENARIOS:
            row = [
                _fmt(drop_mean(ds, "none", 1.0, scenario=s, host_radar=h)),
                _fmt(drop_mean(ds, "predefined_frequency", 1.0, scenario=s, host_radar=h)),
                _fmt(drop_mean(ds_dir, "predefined_frequency", 1.0, scenario=s, host_radar=h)),
            ]
            L.append(f"| {h}, {s} | " + " | ".join(row) + " |")
    L += ["", "At penetration 0 (the bandwidth cost alone):", ""]
    for h in ("LRR", "SRR", "SBZA"):
        a = drop_mean(ds, "predefined_frequency", 0.0, host_radar=h)
        b = drop_mean(ds_dir, "predefined_frequency", 0.0, host_radar=h)
        c = drop_mean(ds, "none", 0.0, host_radar=h)
        L.append(f"* {h}: none {_fmt(c)}, by mount {_fmt(a)}, by direction + class {_fmt(b)}")
    L += [
        "",
        "Figures: [PD vs penetration with 95 % intervals](highway_quick.png), "
        "[summary](highway_quick_summary.png); data: `highway_quick.nc` (`pd`, `pd_se`, `pd_drop`).",
        "",
        f"Settings: `{json_settings(quick)}`",
        "",
    ]
    (HERE / "highway.md").write_text("\n".join(L))
    print(f"wrote {HERE / 'highway.md'} in {wall / 60:.1f} min")


def full_report(path: Path, wall_s: float) -> None:
    """``highway_full.md``: the full study's PD (mean over configurations) by technique and
    penetration, by density / topology / host without mitigation, and its LOS counts."""
    with xr.open_dataset(path) as opened:
        ds = opened.load()
    pens = [float(p) for p in ds["penetration"].values]
    n = int(ds.sizes["drop"])
    head = "| group | " + " | ".join(f"{100 * p:.0f} %" for p in pens) + " |"
    rule = "|---" * (len(pens) + 1) + "|"
    L = [
        "# Highway study: the full run",
        "",
        f"`{ds.attrs.get('command', 'radarlab highway')} -o reports/highway_full.nc` (root seed "
        f"{ds.attrs['root_seed']}): {ds.attrs['n_tasks']} tasks, "
        f"{int(ds['n_dwells'].sum()) // len(pens):,} full-size host frames, each at {len(pens)} "
        f"rates, **{wall_s / 60:.1f} min** wall time on 2 local workers of the shared 2-core "
        f"machine. {n} drop(s) per density with every host frame of the 10-s scenario, as in the "
        "paper; with one drop the PDs carry no drop-level error, and their density differences "
        "are single-drop outcomes (how often each ordering appears over drops: "
        "[`highway.md`](highway.md)).",
        "",
        "![PD vs penetration](highway_full.png) ![summary](highway_full_summary.png)",
        "",
        "## PD averaged over the 27 configurations",
        "",
        head.replace("group", "technique"),
        rule,
    ]
    for t in ds["technique"].values:
        L.append(f"| {t} | " + " | ".join(f"{drop_mean(ds, str(t), p).mean:.2f}" for p in pens) + " |")
    L += ["", "## PD without mitigation by density, topology and host type", "", head, rule]
    for coord in ("scenario", "topology", "host_radar"):
        for v in dict.fromkeys(ds[coord].values.tolist()):
            cells = " | ".join(f"{drop_mean(ds, 'none', p, **{coord: v}).mean:.2f}" for p in pens)
            L.append(f"| {coord} {v} | {cells} |")
    L += ["", "## LOS counts of the drop", "", *los_table(ds), ""]
    (HERE / "highway_full.md").write_text("\n".join(L))
    print(f"wrote {HERE / 'highway_full.md'}")


def json_settings(spec: SweepSpec) -> str:
    import json

    return json.dumps(dataclasses.asdict(spec.settings), default=str)


if __name__ == "__main__":
    main()
