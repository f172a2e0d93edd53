"""Snapshot of radarlab's published numbers, to show a refactoring changed none of them.

``python benchmarks/same_numbers.py snapshot OUT.json`` runs ``radarlab reproduce --json`` and
``radarlab compare SESSION --json`` on every bundled session (fixed seeds, an empty cache) and
stores every number they print and every number of each written ``metrics.json`` (the paths of
the temporary output folder written as ``<out>``, of the repository as ``<repo>``);
``python benchmarks/same_numbers.py check OUT.json`` runs them again and lists every number
that moved (exit 1), relative tolerance 1e-9. Run it before a refactoring (in a checkout of the
old commit, with ``PYTHONPATH`` pointing there) and after.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SESSIONS = sorted(p.name for p in (ROOT / "fixtures").iterdir() if (p / "session.toml").is_file())


def _run(args: list[str], cache: str, out: str) -> dict:
    cmd = [sys.executable, "-m", "radarlab.cli", *args, "--json", "--cache-dir", cache]
    proc = subprocess.run(cmd, cwd=out, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed: {proc.stderr.strip()[-400:]}")
    return json.loads(proc.stdout)


def snapshot() -> dict:
    """Every number of reproduce and of compare on each bundled session, keyed by its path."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        result = {"reproduce": _run(["reproduce", "--fixtures", str(ROOT / "fixtures")], cache, out)}
        for name in SESSIONS:
            args = ["compare", str(ROOT / "fixtures" / name), "-o", str(Path(out) / name)]
            result[f"compare/{name}"] = _run(args, cache, out)
            metrics = json.loads((Path(out) / name / "metrics.json").read_text())
            metrics.pop("radarlab_version", None)
            result[f"metrics/{name}"] = metrics
        text = json.dumps(result).replace(out, "<out>").replace(str(ROOT), "<repo>")
    return json.loads(text)


def _flatten(obj, prefix: str = "") -> dict[str, object]:
    if isinstance(obj, dict):
        out: dict[str, object] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}/{k}"))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(_flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: obj}


def differences(before: dict, after: dict) -> list[str]:
    """Lines naming every leaf that differs (numbers beyond a relative 1e-9)."""
    a, b = _flatten(before), _flatten(after)
    lines = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key, "<missing>"), b.get(key, "<missing>")
        if isinstance(x, int | float) and isinstance(y, int | float) and not isinstance(x, bool):
            if math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) or (math.isnan(x) and math.isnan(y)):
                continue
        elif x == y:
            continue
        lines.append(f"{key}: {x!r} -> {y!r}")
    return lines


def main() -> None:
    if len(sys.argv) != 3 or sys.argv[1] not in ("snapshot", "check"):
        raise SystemExit(__doc__)
    path = Path(sys.argv[2])
    if sys.argv[1] == "snapshot":
        path.write_text(json.dumps(snapshot(), indent=1, sort_keys=True))
        print(f"wrote {path}")
        return
    diff = differences(json.loads(path.read_text()), snapshot())
    print("\n".join(diff) if diff else "same numbers")
    raise SystemExit(1 if diff else 0)


if __name__ == "__main__":
    main()
