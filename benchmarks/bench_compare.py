"""Wall time of ``radarlab compare`` on the bundled sessions, cold and warm (issue 18).

``python benchmarks/bench_compare.py [--sessions NAME ...]`` (run by ``benchmarks/run.py
--only compare``, three runs).

Every case is a fresh ``python -m radarlab.cli compare fixtures/NAME -o TMP`` process:

* **cold**: ``--no-cache`` with a fresh, empty ``--cache-dir`` (the twin, the curves, the
  mitigation evaluation and every figure computed), for every bundled session; the target
  ``<= 10`` s is on field-radar-a, the README's demo;
* **warm**: field-radar-a again on a cache that one earlier run of the same command filled
  (curves, mitigation evaluation and rendered figures read back);
* **baseline**, in the same run: ``python -c "import radarlab.cli"``, the interpreter's and the
  CLI's start-up, to scale the times by the machine's speed and load (the ratio row).

Wall times depend on the load of the shared machine (``run.py`` records the load average), so
the CPU time of the cold field-radar-a child (user + system, every thread) is reported beside
it. Rows in the format of :mod:`benchmarks._common`.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _common import Row, emit  # noqa: E402

DEMO = "field-radar-a"
TARGET_S = "<= 10"
SESSIONS = sorted(p.name for p in (ROOT / "fixtures").iterdir() if (p / "session.toml").is_file())


def _timed(args: list[str]) -> tuple[float, float]:
    """(wall s, CPU s of the child) of ``python ARGS`` run from the repository root."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise SystemExit(f"bench_compare: {' '.join(args)} failed (exit {proc.returncode}): {last}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _compare(name: str, out: Path, cache: Path, *, cold: bool) -> tuple[float, float]:
    args = ["-m", "radarlab.cli", "compare", str(ROOT / "fixtures" / name), "-o", str(out)]
    args += ["--cache-dir", str(cache)] + (["--no-cache"] if cold else [])
    return _timed(args)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", nargs="*", default=SESSIONS, help="bundled sessions to compare cold")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.sessions) - set(SESSIONS))
    if unknown:
        known = ", ".join(SESSIONS)
        raise SystemExit(f"bench_compare: no bundled session {', '.join(unknown)}; known: {known}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-compare-") as tmp:
        base_s, _ = _timed(["-c", "import radarlab.cli"])
        rows.append(Row('baseline: python -c "import radarlab.cli"', base_s, "s", None, "same run"))
        order = [DEMO, *[s for s in args.sessions if s != DEMO]] if DEMO in args.sessions else args.sessions
        for name in order:
            cache = Path(tmp) / f"cache-{name}"
            cache.mkdir()
            wall, cpu = _compare(name, Path(tmp) / f"cold-{name}", cache, cold=True)
            demo = name == DEMO
            note = "--no-cache, empty cache dir" + (" (the README demo)" if demo else "")
            rows.append(Row(f"cold compare {name}", wall, "s", TARGET_S if demo else None, note))
            if demo:
                rows.append(Row(f"cold compare {name}, CPU", cpu, "s", None, "user + system, all threads"))
                rows.append(Row(f"cold compare {name} / baseline", wall / base_s, "x", None, ""))
        if DEMO in args.sessions:
            cache = Path(tmp) / "cache-warm"
            cache.mkdir()
            _compare(DEMO, Path(tmp) / "fill", cache, cold=False)
            wall, _ = _compare(DEMO, Path(tmp) / "warm", cache, cold=False)
            rows.append(Row(f"warm compare {DEMO}", wall, "s", None, "cache filled by one earlier run"))
    emit(rows)


if __name__ == "__main__":
    main()
