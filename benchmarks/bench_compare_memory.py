"""Peak memory of a cold ``radarlab compare``, stage by stage, on each bundled session.

``python benchmarks/bench_compare_memory.py [SESSION ...] [--twin-frames-per-step N] [--warm]``

Each session runs in its own child process with a fresh (empty) cache folder, so every run is
cold; with ``--warm`` it runs a second time on the same cache and reports that too. A thread in
the child samples ``/proc/self/status`` every 20 ms: ``VmRSS`` (resident memory, with the pages
of the memory-mapped recording) and ``RssAnon`` (private memory: what a chain that keeps every
frame, or a twin that holds its cube, makes grow). The stage labels are the ones of
:data:`analyses.comparison.STAGES` (the ``step`` callback of :func:`run_comparison`), and for each
stage the peak over its duration is printed, with the import of the comparison modules as a
stage of its own. Rows (``BENCH-ROW``, :mod:`benchmarks._common`): the peak private and resident
memory of the whole run per session (MiB), reported only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _common import Row, emit  # noqa: E402

_CHILD = r"""
import json, resource, sys, threading, time
state = {"stage": "imports", "peaks": {}, "order": []}
def read():
    out = {}
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(("VmRSS:", "RssAnon:")):
                k, v = line.split()[:2]
                out[k[:-1]] = int(v) * 1024
    return out
def note(stage):
    sample()
    state["stage"] = stage
    if stage not in state["order"]:
        state["order"].append(stage)
def sample():
    r = read()
    p = state["peaks"].setdefault(state["stage"], {"VmRSS": 0, "RssAnon": 0})
    for k in p:
        p[k] = max(p[k], r.get(k, 0))
def watch():
    while True:
        sample()
        time.sleep(0.02)
state["order"].append("imports")
threading.Thread(target=watch, daemon=True).start()
t0 = time.perf_counter()
from analyses.cache import Cache
from analyses.comparison import run_comparison
t_import = time.perf_counter() - t0
args = json.loads(sys.argv[1])
t1 = time.perf_counter()
run_comparison(args["session"], out_dir=args["out"], cache=Cache(args["cache"]),
               twin_frames_per_step=args["tfps"], step=note)
t_run = time.perf_counter() - t1
sample()
print("RESULT " + json.dumps({"peaks": state["peaks"], "order": state["order"], "import_s": t_import,
      "run_s": t_run, "maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def run_once(session: Path, cache: Path, out: Path, tfps: int | None) -> dict:
    """One ``run_comparison`` of ``session`` in a child process; its stage peaks and times."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    arg = json.dumps({"session": str(session), "out": str(out), "cache": str(cache), "tfps": tfps})
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, arg], capture_output=True, text=True, env=env, check=False
    )
    if res.returncode != 0:
        raise SystemExit(f"{session.name}: compare failed\n{res.stderr[-3000:]}")
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def _table(name: str, label: str, r: dict) -> list[str]:
    mib = 2**20
    lines = [
        f"{name} ({label}): run {r['run_s']:.1f} s, imports {r['import_s']:.1f} s, "
        f"ru_maxrss {r['maxrss'] / mib:.0f} MiB",
        f"  {'stage':<18} {'peak RssAnon MiB':>16} {'peak VmRSS MiB':>15}",
    ]
    for stage in r["order"]:
        p = r["peaks"].get(stage)
        if p:
            lines.append(f"  {stage:<18} {p['RssAnon'] / mib:>16.0f} {p['VmRSS'] / mib:>15.0f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sessions", nargs="*", type=Path)
    ap.add_argument("--twin-frames-per-step", type=int, default=None)
    ap.add_argument("--warm", action="store_true", help="also run a second time on the same cache")
    args = ap.parse_args(argv)
    sessions = args.sessions or sorted(
        p for p in (ROOT / "fixtures").iterdir() if (p / "session.toml").is_file()
    )
    rows = []
    for session in sessions:
        with tempfile.TemporaryDirectory() as tmp:
            cache, out = Path(tmp) / "cache", Path(tmp) / "out"
            runs = [("cold", run_once(session, cache, out, args.twin_frames_per_step))]
            if args.warm:
                runs.append(("warm", run_once(session, cache, out, args.twin_frames_per_step)))
        for label, r in runs:
            print("\n".join(_table(session.name, label, r)), flush=True)
            peak_anon = max(p["RssAnon"] for p in r["peaks"].values()) / 2**20
            peak_rss = max(p["VmRSS"] for p in r["peaks"].values()) / 2**20
            rows += [
                Row(f"compare {label} peak private memory, {session.name}", peak_anon, "MiB"),
                Row(f"compare {label} peak RSS, {session.name}", peak_rss, "MiB"),
                Row(f"compare {label} run time, {session.name}", r["run_s"], "s"),
            ]
    emit(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
