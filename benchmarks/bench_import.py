"""Start-up time of the command line (issues 17/18): ``radarlab --help``, ``radarlab info``,
``radarlab ingest`` and the import of the chain, each in a fresh interpreter.

Run on demand from the repository root::

    python benchmarks/bench_import.py [N] [BASELINE_TREE|-] [CASE ...]

N runs per case (default 5); min / median / max wall time in seconds. With BASELINE_TREE (a
checkout or ``git archive`` export of another commit) every case also runs with that tree on
PYTHONPATH, alternating run by run so both see the same machine load, and the ratio of the
minima is printed. ``python -c pass`` is the interpreter's own start-up, for scale."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(tempfile.gettempdir()) / f"bench_import_{os.getpid()}.nc"

CASES: dict[str, list[str]] = {
    "python -c pass": ["-c", "pass"],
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
    "radarlab process fixtures/field-radar-a": [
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
    "import radarlab.commands.process_cmd": ["-c", "import radarlab.commands.process_cmd"],
}


def _once(args: list[str], tree: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, check=False)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {' '.join(args)} failed: {proc.stderr.decode()[-500:]}")
    return elapsed


def _stats(t: list[float]) -> str:
    return f"min {min(t):6.3f}  median {statistics.median(t):6.3f}  max {max(t):6.3f} s"


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    base = Path(sys.argv[2]).resolve() if len(sys.argv) > 2 and sys.argv[2] != "-" else None
    only = sys.argv[3:]  # case names to run (default: all)
    for name, args in CASES.items():
        if only and name not in only:
            continue
        this, other = [], []
        for _ in range(n):
            this.append(_once(args, ROOT))
            if base is not None:
                other.append(_once(args, base))
        print(f"{name:40s} this     {_stats(this)}  (n={n})")
        if base is not None:
            print(f"{'':40s} baseline {_stats(other)}  ratio of minima {min(this) / min(other):.2f}")
    OUT.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
