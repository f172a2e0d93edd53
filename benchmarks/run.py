"""Run the benchmarks, check their targets, regenerate ``benchmarks/RESULTS.md``.

``python benchmarks/run.py [--check] [--only NAME ...] [--skip NAME ...] [--runs 3]``
``python benchmarks/run.py --render``

Every ``benchmarks/bench_*.py`` is found by its name and run ``--runs`` times (default three) as
its own process; each run prints its results as ``BENCH-ROW`` lines (the format is defined in
``benchmarks/_common.py``), every speed a ratio against a baseline measured in the same run.
For each metric the table gives min / median / max over the runs and whether the median meets
the stated target. A benchmark that prints no row (not yet on the shared format) or fails is
listed as such, with its exit code.

The raw rows are kept in ``benchmarks/results.json`` (one entry per benchmark, with the date,
the machine and its load) and ``RESULTS.md`` is generated from it, so ``--only`` re-runs a few
benchmarks and keeps the others' last results. With ``--check`` the exit code is 1 when a
target is missed or a benchmark failed in this run.

The README's "Benchmarks" section holds a generated block between the lines
``<!-- benchmarks:begin -->`` and ``<!-- benchmarks:end -->``: one line per benchmark with its
headline metrics (those with a target or marked ``headline``, else its first three): median,
min-max, target and whether it is met (or by how much it is missed), and a link to
``RESULTS.md``. ``run.py`` rewrites that block together with
``RESULTS.md``; ``--render`` rewrites both from ``results.json`` without running anything
(e.g. after merging ``results.json`` entries from several branches). Never edit either by
hand. ``--skip`` of a benchmark that is not in this tree is ignored with a note, so one
command line serves trees that lack some of them. Every file is written atomically.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import meets, parse_rows  # noqa: E402

RESULTS_JSON = HERE / "results.json"
RESULTS_MD = HERE / "RESULTS.md"
README = HERE.parent / "README.md"
BEGIN = "<!-- benchmarks:begin -->"
END = "<!-- benchmarks:end -->"
#: rows shown in the README for a benchmark none of whose metrics has a target
UNTARGETED_HEADLINES = 3


def discover(only: list[str], skip: list[str]) -> list[Path]:
    """The ``bench_*.py`` files beside this script, filtered by name (with or without the
    ``bench_`` prefix and ``.py``)."""

    def name(p: Path) -> str:
        return p.stem.removeprefix("bench_")

    found = sorted(HERE.glob("bench_*.py"))
    known = {name(p) for p in found}
    for n in only:
        key = n.removeprefix("bench_").removesuffix(".py")
        if key not in known:
            raise SystemExit(f"benchmarks/run.py: no benchmark {n!r}; known: {', '.join(sorted(known))}")
    for n in skip:
        if n.removeprefix("bench_").removesuffix(".py") not in known:
            print(f"run.py: --skip {n}: no such benchmark in this tree (ignored)", file=sys.stderr)
    keys_only = {n.removeprefix("bench_").removesuffix(".py") for n in only}
    keys_skip = {n.removeprefix("bench_").removesuffix(".py") for n in skip}
    return [p for p in found if (not keys_only or name(p) in keys_only) and name(p) not in keys_skip]


def _load() -> float | None:
    try:
        return os.getloadavg()[0]
    except OSError:
        return None


def _run_once(cmd: list[str], env: dict, timeout_s: float) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of one benchmark process. It runs in its own process group,
    which is killed whole (its dask workers and sender processes too) on a timeout or when
    run.py itself is interrupted; a timeout gives exit code -9 and says so on stderr."""
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=HERE.parent,
        start_new_session=True,
    )  # fmt: skip
    try:
        out, err = proc.communicate(timeout=timeout_s)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return -9, out, err + f"\ntimed out after {timeout_s:.0f} s (run.py --timeout)"
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise


def run_bench(path: Path, runs: int, extra: list[str], timeout_s: float = 900.0) -> dict:
    """Run one benchmark ``runs`` times; its rows per run, exit codes, loads before each run
    and wall times (s)."""
    env = dict(os.environ)
    root = str(HERE.parent)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    entry: dict = {"runs": [], "returncodes": [], "load_before": [], "run_s": []}
    for i in range(runs):
        entry["load_before"].append(_load())
        print(f"run.py: {path.name} run {i + 1}/{runs} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        code, out, err = _run_once([sys.executable, str(path), *extra], env, timeout_s)
        entry["run_s"].append(round(time.perf_counter() - t0, 1))
        entry["returncodes"].append(code)
        entry["runs"].append([r.__dict__ for r in parse_rows(out)])
        if code != 0:
            entry["error"] = (err.strip().splitlines() or ["(no message)"])[-1][:300]
    entry["date_utc"] = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M")
    entry["machine"] = f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    return entry


def summarize(entry: dict) -> list[dict]:
    """Per metric: min / median / max over the runs, unit, target, met (on the median)."""
    by_metric: dict[str, dict] = {}
    for rows in entry["runs"]:
        for r in rows:
            m = by_metric.setdefault(
                r["metric"], {"values": [], **{k: r.get(k) for k in ("unit", "target", "note", "headline")}}
            )
            m["values"].append(float(r["value"]))
    out = []
    for metric, m in by_metric.items():
        v = m["values"]
        med = statistics.median(v)
        out.append(
            {
                "metric": metric,
                "n": len(v),
                "min": min(v),
                "median": med,
                "max": max(v),
                "unit": m["unit"] or "",
                "target": m["target"],
                "met": meets(med, m["target"]),
                "note": m["note"] or "",
                "headline": bool(m["headline"]),
            }
        )
    return out


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}"


def render(results: dict) -> str:
    """RESULTS.md from the stored results."""
    lines = [
        "# Benchmark results",
        "",
        "Generated by `python benchmarks/run.py` from `benchmarks/results.json`; do not edit by hand.",
        "Each metric: min / median / max over the runs of one invocation; speeds are ratios against",
        "a baseline measured in the same run. Targets are checked on the median.",
        "The machine is shared (other jobs run beside the benchmarks): the load average before each",
        "run is given, and absolute times under load are slower than on an idle machine.",
        "",
    ]
    for name in sorted(results):
        entry = results[name]
        loads = [f"{x:.1f}" for x in entry.get("load_before", []) if x is not None]
        lines += [
            f"## {name}",
            "",
            f"{entry.get('date_utc', '?')} UTC, {entry.get('machine', '?')}, "
            f"{len(entry.get('runs', []))} runs, load average before each: {', '.join(loads) or 'n/a'}"
            + (
                f"; each run took {', '.join(f'{t:.0f}' for t in entry['run_s'])} s"
                if entry.get("run_s")
                else ""
            ),
            "",
        ]
        rows = summarize(entry)
        bad = [c for c in entry.get("returncodes", []) if c != 0]
        if bad:
            lines += [f"**failed** in {len(bad)} run(s): {entry.get('error', '')}", ""]
        if not rows:
            lines += ["No `BENCH-ROW` output: this benchmark is not on the shared format yet.", ""]
            continue
        lines += [
            "| metric | min | median | max | unit | target | met | note |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            met = "" if r["met"] is None else ("yes" if r["met"] else f"**no** (by {_miss(r)})")
            lines.append(
                f"| {r['metric']} | {_fmt(r['min'])} | {_fmt(r['median'])} | {_fmt(r['max'])} | {r['unit']} "
                f"| {r['target'] or ''} | {met} | {r['note']} |"
            )
        lines.append("")
    return "\n".join(lines)


def _miss(r: dict) -> str:
    """How far the median is from the target, in the metric's unit."""
    return _fmt(abs(r["median"] - float(r["target"].split()[1])))


def _headlines(rows: list[dict]) -> list[dict]:
    """The metrics the README shows: those with a target or marked as headline, else the first
    few."""
    shown = [r for r in rows if r["target"] is not None or r["headline"]]
    return shown or rows[:UNTARGETED_HEADLINES]


def _metric_text(r: dict) -> str:
    unit = "x" if r["unit"] == "x" else f" {r['unit']}"
    text = f"{r['metric']} {_fmt(r['median'])}{unit} ({_fmt(r['min'])}-{_fmt(r['max'])}"
    if r["target"] is not None:
        text += f"; target {r['target']}: "
        if r["met"]:
            text += "met"
        else:
            text += f"**missed** by {_miss(r)}"
    return text + ")"


def render_readme_block(results: dict) -> str:
    """The README's generated block, markers included: one line per benchmark (its headline
    metrics as median (min-max; target: met)), then the link to ``RESULTS.md``."""
    lines = [
        BEGIN,
        "<!-- generated by `python benchmarks/run.py` from benchmarks/results.json; do not edit -->",
        "",
        "Median (min-max) over the runs of one invocation; speeds are ratios (x) against a baseline",
        "measured in the same run. Every metric, its note and the machine's load are in",
        "[`benchmarks/RESULTS.md`](benchmarks/RESULTS.md).",
        "",
    ]
    for name in sorted(results):
        entry = results[name]
        runs = entry.get("runs", [])
        loads = [x for x in entry.get("load_before", []) if x is not None]
        load = ""
        if loads:
            low, high = f"{min(loads):.1f}", f"{max(loads):.1f}"
            load = f", load {low}" + (f"-{high}" if high != low else "")
        date = entry.get("date_utc", "?")[:10]
        n_runs = f"{len(runs)} run" + ("" if len(runs) == 1 else "s")
        head = f"- **{name.removeprefix('bench_')}** ({date}, {n_runs}{load}): "
        bad = [c for c in entry.get("returncodes", []) if c != 0]
        parts = []
        if bad:
            parts.append(f"**failed** in {len(bad)} of {len(entry.get('returncodes', []))} runs")
        rows = summarize(entry)
        if rows:
            parts += [_metric_text(r) for r in _headlines(rows)]
        else:
            parts.append("no `BENCH-ROW` output")
        lines.append(head + "; ".join(parts) + ".")
    lines.append(END)
    return "\n".join(lines)


def replace_block(text: str, block: str, where: Path) -> str:
    """``text`` with the lines from ``BEGIN`` to ``END`` replaced by ``block``. Raises
    SystemExit with one line naming ``where`` when the markers are missing or out of order."""
    lines = text.split("\n")
    starts = [i for i, line in enumerate(lines) if line.strip() == BEGIN]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise SystemExit(
            f"benchmarks/run.py: {where} needs exactly one line {BEGIN} followed by one line {END} "
            "(in its Benchmarks section) for the generated results; add them"
        )
    return "\n".join([*lines[: starts[0]], block, *lines[ends[0] + 1 :]])


def readme_block(text: str) -> str:
    """The block between (and including) the markers in ``text`` ("" if there is none)."""
    lines = text.split("\n")
    try:
        i = next(k for k, line in enumerate(lines) if line.strip() == BEGIN)
        j = next(k for k, line in enumerate(lines) if line.strip() == END and k > i)
    except StopIteration:
        return ""
    return "\n".join(lines[i : j + 1])


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename, so a
    reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_outputs(results: dict, *, with_json: bool = True) -> None:
    """``results.json`` (unless ``with_json`` is false), ``RESULTS.md`` and the README block from
    ``results`` (at the module's ``RESULTS_JSON``, ``RESULTS_MD`` and ``README``). The README is
    checked for its markers before anything is written."""
    new_readme = replace_block(README.read_text(), render_readme_block(results), README)
    if with_json:
        write_atomic(RESULTS_JSON, json.dumps(results, indent=1) + "\n")
    write_atomic(RESULTS_MD, render(results))
    write_atomic(README, new_readme)


def build_parser() -> argparse.ArgumentParser:
    """run.py's command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if a target is missed or a benchmark fails"
    )
    # "extend": `--skip a --skip b` skips both (the default "store" would keep only the last)
    parser.add_argument(
        "--only", nargs="*", action="extend", default=[], help="run only these benchmarks (e.g. chain viz)"
    )
    parser.add_argument(
        "--skip", nargs="*", action="extend", default=[], help="do not run these (repeatable)"
    )
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds before one run is killed")
    parser.add_argument(
        "--render",
        action="store_true",
        help="only regenerate RESULTS.md and the README block from results.json (run nothing)",
    )
    parser.add_argument(
        "--bench-args", default="", help="extra arguments for every benchmark (e.g. '--repeat 5')"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        results = json.loads(RESULTS_JSON.read_text()) if RESULTS_JSON.is_file() else {}
    except json.JSONDecodeError as err:
        raise SystemExit(
            f"benchmarks/run.py: {RESULTS_JSON} is not valid JSON ({err}); fix or delete it"
        ) from None
    if args.render:
        write_outputs(results, with_json=False)
        print(f"run.py: rendered {RESULTS_MD} and the block in {README} from {RESULTS_JSON}", file=sys.stderr)
        return 0
    failed = []
    for path in discover(args.only, args.skip):
        entry = run_bench(path, args.runs, args.bench_args.split(), args.timeout)
        results[path.stem] = entry
        rows = summarize(entry)
        missed = [r["metric"] for r in rows if r["met"] is False]
        if missed or any(c != 0 for c in entry["returncodes"]):
            failed.append(f"{path.stem}: " + ("; ".join(missed) or entry.get("error", "failed")))
        for r in rows:
            mark = {True: "ok", False: "MISSED", None: ""}[r["met"]]
            print(
                f"{path.stem:24s} {r['metric']:45s} {_fmt(r['median']):>8s} {r['unit']:3s} "
                f"{r['target'] or '':8s} {mark}"
            )
        write_outputs(results)
    if failed:
        print("run.py: targets missed or failures:\n  " + "\n  ".join(failed), file=sys.stderr)
    return 1 if (args.check and failed) else 0


if __name__ == "__main__":
    sys.exit(main())
