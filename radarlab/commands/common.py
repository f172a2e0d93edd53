"""Shared pieces of the sub-commands: JSON output, progress bars on stderr, errors."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

import click
import numpy as np

from radarlab.io import json_default

T = TypeVar("T")

json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the headline numbers as one JSON object on stdout."
)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as one line of JSON on stdout (NaN written as null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float | np.floating) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        return v

    click.echo(json.dumps(clean(obj), default=json_default))


def progress(
    items: Iterable[T],
    label: str,
    *,
    length: int | None = None,
    quiet: bool = False,
    every_s: float = 10.0,
) -> Iterator[T]:
    """Progress over ``items`` on stderr (stdout stays clean for --json): a click bar on a
    terminal; on anything else (a log, CI) a line ``label: i/n (pct) after t s`` at the start,
    at most every ``every_s`` seconds, and at the end, so a long run is never silent."""
    if quiet:
        yield from items
        return
    if sys.stderr.isatty():
        with click.progressbar(items, label=label, length=length, file=sys.stderr, show_pos=True) as bar:
            yield from bar
        return
    import time

    t0 = last = time.monotonic()
    total = f"/{length}" if length else ""

    def line(i: int) -> None:
        pct = f" ({100.0 * i / length:.0f} %)" if length else ""
        click.echo(f"{label}: {i}{total}{pct} after {time.monotonic() - t0:.1f} s", err=True)

    line(0)
    i = 0
    for i, item in enumerate(items, start=1):
        yield item
        now = time.monotonic()
        if now - last >= every_s:
            line(i)
            last = now
    line(i)
