"""``radarlab compare SESSION`` (measured against simulated, with a report) and
``radarlab reproduce`` (the paper's experimental claims from the bundled sessions).

``compare`` runs :func:`analyses.comparison.run_comparison` under one progress bar (stderr)
and prints the agreement table at the end (or, with ``--json``, the headline numbers as one
JSON object on stdout). ``--check`` exits with status 1 when the primary curve's verdict is
``fail`` (beyond the tolerance plus two combined standard errors); ``inconclusive`` (this
recording cannot tell; the report says whether its own error or the twin's scatter of one
recording of its length makes it so) does not fail the check. Several sessions are a campaign
(:func:`analyses.comparison.compare_campaign`): each into ``-o``/<session name>, in turn or, with
``--scheduler ADDR``, one task per session on a dask cluster. ``reproduce`` runs the comparison of
every bundled session and
writes the table of the paper's claims (:mod:`analyses.reproduction`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from radarlab.commands.common import dask_client, emit_json, json_option, output_path, scheduler_option
from radarlab.commands.progress import Bar, stages
from radarlab.errors import InputError

__all__ = ["compare", "reproduce"]


def _summary_lines(metrics: dict[str, Any], out_dir: Path | None) -> list[str]:
    from analyses.agreement import inconclusive_reason

    s = metrics["session"]
    lines = [
        f"{s['name']}: {s['environment']} session, radar {s['radar']}, {s['kind']} data, "
        f"{s['n_frames']} frames"
    ]
    if metrics["agreement"]:
        prim = metrics["agreement"][0]
        lines.append(
            f"{prim['name']} per step (measured ± SE vs twin ± MC SE, {metrics['twin_frames_per_step']} "
            "twin frames per step):"
        )
        lines.append(
            f"{'active':>6} {'measured dB':>16} {'twin dB':>14} {'closed form':>11} {'diff':>6}  verdict"
        )
        for st in prim["steps"]:
            closed = st.get("expected_db")
            lines.append(
                f"{st['n_active']:>6} {st['measured_db']:>9.2f} ± {st['measured_se_db']:<4.2f} "
                f"{st['simulated_db']:>7.2f} ± {st['simulated_se_db']:<4.2f} "
                f"{'' if closed is None else f'{closed:.2f}':>11} "
                f"{st['difference_db']:>6.2f}  {st['verdict']}"
            )
        lines.append(f"{'curve':<28} {'steps':>5} {'max|diff| dB':>12} {'mean diff dB':>12}  verdict")
        for a in metrics["agreement"]:
            lines.append(
                f"{a['name']:<28} {len(a['steps']):>5} {a['max_abs_difference_db']:>12.2f} "
                f"{a['mean_difference_db']:>12.2f}  {a['verdict']}"
            )
        lines.append(
            f"agreement on {metrics['primary_curve']}: {metrics['verdict']} (tolerance "
            f"{metrics['tolerance_db']:g} dB; fail = beyond tolerance + 2 combined SE, inconclusive = "
            "this recording cannot tell)"
        )
        for a in metrics["agreement"]:
            reason = inconclusive_reason(a)
            if reason:
                lines.append(f"  {a['name']}: {reason}")
    else:
        lines.append("no simulated curve to compare with")
    rows = metrics.get("findings") or []
    if rows:
        lines.append("headline (recording | twin; ± SE, units: frames, the twin's chunks):")
        for f in rows:
            if f["kind"] == "range_check":  # the radar equation against the detections: one sentence
                lines.append(f"  {f['sentence']}")
            elif f["kind"] != "degradation":
                lines.append(f"  {f['quantity']} [{f['unit']}]: {f['measured_text']} | {f['simulated_text']}")
        steps = [f for f in rows if f["kind"] == "degradation"]
        if steps:
            lines.append(
                "reference targets, first step degraded / lost (active interferers; recording | twin):"
            )
        for deg, lost in zip(steps[::2], steps[1::2]):
            name = deg["quantity"].split(":", 1)[0].replace(" degraded", "")
            lines.append(
                f"  {name}: degraded {deg['measured_text']} | {deg['simulated_text']}; "
                f"lost {lost['measured_text']} | {lost['simulated_text']}"
            )
    for w in metrics["warnings"]:
        lines.append(f"warning: {w}")
    if out_dir is not None:
        lines.append(f"report: {out_dir / 'report.html'}")
    return lines


def cache_options(fn: Any) -> Any:
    """The --cache-dir and --no-cache options shared by compare and reproduce."""
    fn = click.option("--no-cache", is_flag=True, help="Recompute everything; store nothing.")(fn)
    return click.option(
        "--cache-dir",
        type=click.Path(file_okay=False, path_type=Path),
        default=None,
        help="Cache folder (default $RADARLAB_CACHE_DIR or ~/.cache/radarlab).",
    )(fn)


@click.command("compare")
@click.argument("sessions", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    callback=output_path,
    default=None,
    help="Report folder (default: reports/<session name>). With several SESSIONs (a campaign), the "
    "folder that holds one report folder per session, OUTPUT/<session name> (default: reports).",
)
@click.option("--no-sim", is_flag=True, help="Analyse the measurement only; no simulated twin.")
@click.option("--rerun", "with_rerun", is_flag=True, help="Also write an .rrd for the rerun viewer.")
@click.option(
    "--check",
    is_flag=True,
    help="Exit with status 1 when the verdict on the primary curve is 'fail': some step differs from the "
    "twin by more than the tolerance plus two combined standard errors (measurement bootstrap and twin "
    "Monte Carlo, or the twin's scatter of one recording this long). 'inconclusive' (beyond the "
    "tolerance but within the errors: this recording cannot tell) does not fail the check. In a "
    "campaign: when any session fails.",
)
@click.option(
    "--tolerance",
    "tolerance_db",
    type=click.FloatRange(min=0.0),
    default=1.5,
    show_default=True,
    help="Agreement tolerance, dB.",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=None,
    help="Seed of the simulated twin's interference timing, carriers and noise (default 20261214, a "
    "fixed constant; a [simulation] seed in the manifest is not used, so the twin never replays the "
    "recording's draws).",
)
@click.option(
    "--twin-frames-per-step",
    type=click.IntRange(min=1),
    default=None,
    help="Frames the twin simulates in every activation step (default: 32x the recording's, capped at "
    "3000 frames in all but never below 8x). More frames, smaller Monte Carlo error.",
)
@click.option(
    "--mitigate",
    type=str,
    default=None,
    help="Interference mitigation applied before the range FFT: zero, taper or ar.",
)
@scheduler_option(
    "compare the sessions on its workers, one task per session, no more in flight than there are "
    "workers (the cache folder must be reachable from the workers)"
)
@cache_options
@json_option
def compare(
    sessions: tuple[Path, ...],
    out_dir: Path | None,
    no_sim: bool,
    with_rerun: bool,
    check: bool,
    tolerance_db: float,
    seed: int | None,
    twin_frames_per_step: int | None,
    mitigate: str | None,
    scheduler: str | None,
    cache_dir: Path | None,
    no_cache: bool,
    as_json: bool,
) -> None:
    """Measurement vs simulation of SESSION: curves with their errors, the agreement verdict
    (pass / inconclusive / fail), the mitigation evaluation, report.html + metrics.json.

    Several SESSIONs (e.g. DIR/*/) are a campaign: each is compared in turn, or with
    --scheduler on a dask cluster, into OUTPUT/<session name>/, then one line per session."""
    from ingest.manifest import load_session, require_session
    from radarlab.io import check_output, input_paths

    for path in sessions:
        require_session(path)
    if mitigate is not None:
        from radarlab.chain.mitigation import check_method

        check_method(mitigate)
    names = [load_session(path).name for path in sessions]
    campaign = len(sessions) > 1
    if campaign:
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise InputError(
                f"two sessions of the campaign are both named {twice[0]!r}: their reports would overwrite "
                "each other",
                fix="give each session its own name (name = ... in its session.toml)",
            )
        root = out_dir if out_dir is not None else Path("reports")
        root.mkdir(exist_ok=True)  # the output's own folder (its parent was checked)
        targets = [root / n for n in names]
    else:
        targets = [out_dir if out_dir is not None else Path("reports") / names[0]]
    protected = [p for path in sessions for p in input_paths(path)]
    for target in targets:
        check_output(target, protected=protected, folder=True)
    options = {
        "simulate": not no_sim,
        "seed": seed,
        "tolerance_db": tolerance_db,
        "mitigate": mitigate,
        "twin_frames_per_step": twin_frames_per_step,
        "rerun": with_rerun,
    }
    if not campaign and scheduler is None:
        results = [_compare_here(sessions[0], targets[0], options, cache_dir, no_cache, as_json)]
    else:
        results = _campaign(sessions, targets, options, cache_dir, no_cache, scheduler, as_json)
    failed = [m for m in results if m["verdict"] == "fail"]
    if check and failed:
        worst = max(failed, key=lambda m: m["max_abs_difference_db"])
        which = f"{', '.join(m['session']['name'] for m in failed)}: " if campaign else ""
        click.echo(
            f"Error: {which}the recording disagrees with its twin beyond {tolerance_db:g} dB plus two "
            f"combined standard errors (largest difference {worst['max_abs_difference_db']:.2f} dB)",
            err=True,
        )
        sys.exit(1)


def _compare_here(
    session: Path,
    out_dir: Path,
    options: dict[str, Any],
    cache_dir: Path | None,
    no_cache: bool,
    as_json: bool,
) -> Any:
    """One session, here, under a bar over its stages; prints its table or its JSON; returns
    its metrics."""
    from analyses.cache import Cache
    from analyses.comparison import STAGES, run_comparison
    from analyses.metrics import compare_json

    cache = Cache(cache_dir, enabled=not no_cache)
    with stages(list(STAGES), "compare") as bar:
        result = run_comparison(session, out_dir=out_dir, cache=cache, step=bar.step, **options)
    metrics = result.metrics
    if as_json:
        emit_json(compare_json(metrics, result.files, cache))
    else:
        for line in _summary_lines(metrics, out_dir):
            click.echo(line)
    return metrics


def _campaign(
    sessions: tuple[Path, ...],
    targets: list[Path],
    options: dict[str, Any],
    cache_dir: Path | None,
    no_cache: bool,
    scheduler: str | None,
    as_json: bool,
) -> list[Any]:
    """Several sessions (:func:`analyses.comparison.compare_campaign`), here in turn or on the
    cluster at ``scheduler``, under a bar over the sessions; prints each session's table and one
    line per session (or, with ``as_json``, ``{"sessions": [...]}``); returns their metrics."""
    from analyses.cache import default_cache_dir
    from analyses.comparison import compare_campaign
    from analyses.metrics import compare_json

    cache_root = cache_dir if cache_dir is not None else default_cache_dir()
    client = None
    if scheduler is not None:
        client = dask_client(scheduler)
    try:
        with Bar(len(sessions), "compare: sessions") as bar:
            entries = compare_campaign(
                list(zip(sessions, targets)),
                cache_root=cache_root,
                cache_enabled=not no_cache,
                client=client,
                done=lambda e: bar.update(1, e.session),
                **options,
            )
    finally:
        if client is not None:
            client.close()
    if as_json:
        emit_json(
            {
                "sessions": [
                    compare_json(e.metrics, {k: Path(v) for k, v in e.files.items()}, e) for e in entries
                ]
            }
        )
        return [e.metrics for e in entries]
    for e, target in zip(entries, targets):
        for line in _summary_lines(e.metrics, target):
            click.echo(line)
        click.echo("")
    click.echo(f"campaign: {len(entries)} sessions")
    for e, target in zip(entries, targets):
        m = e.metrics
        diff = m.get("max_abs_difference_db")
        click.echo(
            f"  {e.session:<28} {m['verdict'] or 'no twin':<13} "
            f"{'' if diff is None else f'max|diff| {diff:.2f} dB':<20} {target / 'report.html'}"
        )
    return [e.metrics for e in entries]


@click.command("reproduce")
@click.option(
    "-o",
    "--output",
    "out_file",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    default=None,
    help="Write the table as Markdown to this file (e.g. reports/reproduction.md).",
)
@click.option(
    "--fixtures",
    "fixtures_dir",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    default=None,
    help="Folder of the bundled sessions (default: the repository's fixtures/).",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=None,
    help="Seed of the simulated twins (default 20261214, as for compare).",
)
@click.option(
    "--mc-frames",
    type=click.IntRange(min=10),
    default=800,
    show_default=True,
    help="Frames per step of the simulator presets' Monte Carlo "
    "(MC error ~0.6 dB at 800; 2400 for ~0.35 dB).",
)
@cache_options
@json_option
def reproduce(
    out_file: Path | None,
    fixtures_dir: Path | None,
    seed: int | None,
    mc_frames: int,
    cache_dir: Path | None,
    no_cache: bool,
    as_json: bool,
) -> None:
    """The paper's experimental claims: paper value, radarlab value with its standard error,
    difference (simulator presets, bundled sessions measured, their twins)."""
    from analyses.cache import Cache
    from analyses.reproduction import CLAIMS_SESSIONS
    from analyses.reproduction import reproduce as reproduce_claims

    cache = Cache(cache_dir, enabled=not no_cache)
    labels = [*CLAIMS_SESSIONS, "simulator presets"]
    with stages(labels, "reproduce") as bar:
        rows, table = reproduce_claims(
            fixtures_dir, seed=seed, cache=cache, mc_frames=mc_frames, each=bar.step
        )
    if out_file is not None:
        from radarlab.io import atomic_path

        with atomic_path(out_file, suffix=".md.part") as tmp:
            tmp.write_text(table, encoding="utf-8")
    if as_json:
        emit_json({"claims": rows, "output": str(out_file) if out_file else None})
    else:
        click.echo(table)
