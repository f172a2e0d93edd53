"""What every ``benchmarks/bench_*.py`` shares: the row format that ``benchmarks/run.py`` reads,
and a round-robin timer.

The row format (documented here once)
-------------------------------------
A benchmark prints, besides anything human-readable, one line per result::

    BENCH-ROW {"metric": "...", "value": 1.23, "unit": "x", "target": "<= 1.5", "note": "..."}

i.e. the prefix ``BENCH-ROW`` and one JSON object with

* ``metric`` (str): what was measured, e.g. ``"process() / floor, 1 frame"``; the same name in
  every run, so that ``run.py`` can put three runs side by side;
* ``value`` (float): the number, a ratio against a baseline measured *in the same run*
  wherever the result is a speed (machines differ; ratios travel);
* ``unit`` (str): ``"x"`` for ratios, else the unit (``"ms"``, ``"MiB"``, ``"M samples/s"``);
* ``target`` (str or null): the stated target as ``"<= 1.5"``, ``">= 5"``, ``"< 2"`` or
  ``"> 1"``, checked by ``run.py --check`` on the median of the runs; null: reported only;
* ``note`` (str, optional): one short line (what the baseline is, the data size);
* ``headline`` (bool, optional, default false): show this row in the README's one-line summary
  of the benchmark even without a target (rows with a target are always shown; a benchmark
  with neither shows its first three rows).

Use :func:`emit` to print rows; :func:`parse_rows` reads them back; :func:`meets` checks one.
"""

from __future__ import annotations

import json
import operator
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

__all__ = ["PREFIX", "Row", "emit", "meets", "parse_rows", "round_robin"]

PREFIX = "BENCH-ROW "
_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}


@dataclass(frozen=True)
class Row:
    """One result of a benchmark run (fields as in the module docstring)."""

    metric: str
    value: float
    unit: str = "x"
    target: str | None = None
    note: str = ""
    headline: bool = False


def emit(rows: Iterable[Row]) -> None:
    """Print each row as a ``BENCH-ROW`` line on stdout."""
    for row in rows:
        print(PREFIX + json.dumps(asdict(row)), flush=True)


def parse_rows(text: str) -> list[Row]:
    """The rows printed in ``text`` (other lines ignored)."""
    out = []
    for line in text.splitlines():
        if line.startswith(PREFIX):
            d = json.loads(line[len(PREFIX) :])
            out.append(
                Row(**{k: d[k] for k in ("metric", "value", "unit", "target", "note", "headline") if k in d})
            )
    return out


def meets(value: float, target: str | None) -> bool | None:
    """Whether ``value`` meets ``target`` (``"<= 1.5"`` etc.); None without a target.
    Raises ValueError naming a target it cannot read."""
    if target is None:
        return None
    parts = target.split()
    if len(parts) != 2 or parts[0] not in _OPS:
        raise ValueError(f"target {target!r} is not '<op> number' with op one of {', '.join(_OPS)}")
    return bool(_OPS[parts[0]](value, float(parts[1])))


def round_robin(funcs: dict[str, Callable[[], object]], repeat: int) -> dict[str, tuple[float, float]]:
    """(best, median) seconds of each function over ``repeat`` rounds, one call of each per
    round after a warm-up, so that load from other processes on a shared machine hits all of
    them alike."""
    for func in funcs.values():
        func()
    times: dict[str, list[float]] = {k: [] for k in funcs}
    for _ in range(repeat):
        for key, func in funcs.items():
            t0 = time.perf_counter()
            func()
            times[key].append(time.perf_counter() - t0)
    return {k: (min(v), statistics.median(v)) for k, v in times.items()}
