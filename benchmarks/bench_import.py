"""Start-up time of the command line (issues 17/18): the import of ``radarlab.cli`` and of each
command's module, ``radarlab --help``, ``radarlab info``, ``radarlab ingest``, ``radarlab
process`` and the import of the chain, each in a fresh interpreter.

Run on demand from the repository root::

    python benchmarks/bench_import.py [--runs N] [--baseline-tree DIR] [CASE ...]

Every case runs ``--runs`` times (default 3) in a fresh interpreter, round robin (one run of each
case per round, so load from other jobs hits all cases alike), after one untimed round that
warms the file cache; a case's time is the minimum of its runs (start-up noise only ever adds).
About 2 min by default on this machine. The baseline, measured in the same rounds, is
``python -c "import xarray"``: the library every data command needs, so a ratio says what a
command costs on top of (below 1: without) xarray. ``python -c pass``, the interpreter's own
start-up, is printed for scale. Rows (``BENCH-ROW``, see ``_common.py``): the baseline's and the
interpreter's times in s, and each case as a ratio against the baseline; there is no stated
target (issue 17 asks only for lazy imports), so all are reported only.

With ``--baseline-tree`` (a checkout or ``git archive`` export of another commit) every case
also runs with that tree on PYTHONPATH in the same rounds and the ratio of the minima
(this tree / that tree) is printed (no rows).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(tempfile.gettempdir()) / f"bench_import_{os.getpid()}.nc"

PASS = "python -c pass"
BASELINE = "import xarray"
COMMAND_MODULES = ("ingest", "process", "simulate", "compare", "highway", "view", "init", "live")

CASES: dict[str, list[str]] = {
    PASS: ["-c", "pass"],
    BASELINE: ["-c", "import xarray"],
    "import radarlab.cli": ["-c", "import radarlab.cli"],
    **{
        f"import radarlab.commands.{m}_cmd": ["-c", f"import radarlab.commands.{m}_cmd"]
        for m in COMMAND_MODULES
    },
    "radarlab --help": ["-m", "radarlab.cli", "--help"],
    "radarlab info fixtures/field-radar-a": ["-m", "radarlab.cli", "info", "fixtures/field-radar-a"],
    "radarlab ingest fixtures/field-radar-b": [
        "-m",
        "radarlab.cli",
        "ingest",
        "fixtures/field-radar-b",
        "-o",
        str(OUT),
    ],
    "radarlab process fixtures/field-radar-a --frames 0:8": [
        "-m",
        "radarlab.cli",
        "process",
        "fixtures/field-radar-a",
        "-o",
        str(OUT),
        "--frames",
        "0:8",
    ],
    "import radarlab.chain.pipeline": ["-c", "import radarlab.chain.pipeline"],
}


#: the cases the README's summary line shows (all are in RESULTS.md)
HEADLINES = ("import radarlab.cli", "radarlab --help", "radarlab process fixtures/field-radar-a --frames 0:8")


def _once(args: list[str], tree: Path) -> float:
    """Wall time of one fresh interpreter running ``args`` in ``tree``, s."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    OUT.unlink(missing_ok=True)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, check=False)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.decode(errors="replace").strip().splitlines() or ["(no message)"])[-1]
        raise SystemExit(f"bench_import: {tree}: {' '.join(args)} failed: {last}")
    return elapsed


def _stats(t: list[float]) -> str:
    return f"min {min(t):6.3f}  median {statistics.median(t):6.3f}  max {max(t):6.3f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", help="case names to run (default: all; the baseline always runs)")
    parser.add_argument("--runs", type=int, default=3, help="runs per case (the minimum is kept)")
    parser.add_argument("--baseline-tree", type=Path, default=None, help="another tree to compare with")
    args = parser.parse_args()
    unknown = [c for c in args.cases if c not in CASES]
    if unknown:
        raise SystemExit(f"bench_import: no case {unknown[0]!r}; known: {'; '.join(CASES)}")
    names = [n for n in CASES if not args.cases or n in args.cases or n in (PASS, BASELINE)]
    other_tree = args.baseline_tree.resolve() if args.baseline_tree else None
    this: dict[str, list[float]] = {n: [] for n in names}
    other: dict[str, list[float]] = {n: [] for n in names}
    try:
        for name in names:  # warm-up round: the first start-up reads the files from disk
            _once(CASES[name], ROOT)
        for _ in range(args.runs):
            for name in names:
                this[name].append(_once(CASES[name], ROOT))
                if other_tree is not None:
                    other[name].append(_once(CASES[name], other_tree))
    finally:
        OUT.unlink(missing_ok=True)
    base = min(this[BASELINE])
    rows = [
        Row(
            f"{BASELINE} (baseline)", base, "s", None, f"min of {args.runs} fresh interpreters", headline=True
        )
    ]
    for name in names:
        print(f"{name:55s} this     {_stats(this[name])}  (n={args.runs})")
        if other_tree is not None:
            ratio = min(this[name]) / min(other[name])
            print(f"{'':55s} other    {_stats(other[name])}  ratio of minima {ratio:.2f}")
        if name not in (PASS, BASELINE):
            headline = name in HEADLINES
            rows.append(
                Row(f"{name} / {BASELINE}", min(this[name]) / base, "x", None, "ratio of minima", headline)
            )
    rows.append(Row(PASS, min(this[PASS]), "s", None, "interpreter start-up, for scale"))
    emit(rows)


if __name__ == "__main__":
    main()
