"""Progress of long commands, on stderr (stdout stays clean for ``--json``), one implementation
for every command: a bar on a terminal, a line every :data:`LOG_INTERVAL_S` seconds (and at the
end) where stderr is a log file or a pipe, so a non-TTY run is never silent for minutes."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import click

__all__ = ["Bar", "dask_progress", "progress", "stages"]

T = TypeVar("T")
#: Seconds between two progress lines when stderr is not a terminal.
LOG_INTERVAL_S = 10.0


class Bar:
    """A progress bar of ``length`` units labelled ``label`` (``quiet``: draws nothing)."""

    def __init__(self, length: int, label: str, *, quiet: bool = False, done: int = 0):
        self.length, self.label, self.quiet = max(int(length), 0), label, quiet
        self.pos = int(done)
        self._tty = sys.stderr.isatty()
        self._bar: Any = None
        self._last = time.monotonic()
        self._t0 = self._last

    def __enter__(self) -> Bar:
        if not self.quiet and not self._tty:
            self._line(None)
        if not self.quiet and self._tty:
            self._bar = click.progressbar(
                length=max(self.length, 1),
                label=self.label,
                file=sys.stderr,
                show_pos=True,
                item_show_func=lambda s: s or "",
            )
            self._bar.__enter__()
            if self.pos:
                self._bar.update(self.pos)
        return self

    def update(self, n: int = 1, item: str | None = None) -> None:
        """Advance by ``n`` units; ``item`` names what is being worked on."""
        self.pos += n
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(n, item) if item is not None else self._bar.update(n)
            return
        now = time.monotonic()
        if now - self._last >= LOG_INTERVAL_S:
            self._last = now
            self._line(item)

    def _line(self, item: str | None) -> None:
        pct = f" ({100.0 * self.pos / self.length:.0f} %)" if self.length else ""
        tail = f", {item}" if item else ""
        click.echo(
            f"{self.label}: {self.pos}/{self.length}{pct} after {time.monotonic() - self._t0:.1f} s{tail}",
            err=True,
        )

    def __exit__(self, *exc: Any) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.__exit__(*exc)
        elif exc[0] is None:
            self._line(None)


def progress(
    items: Iterable[T], label: str, *, length: int | None = None, quiet: bool = False
) -> Iterator[T]:
    """Iterate ``items`` under a :class:`Bar` (``length`` defaults to ``len(items)``)."""
    if length is None:
        length = len(items) if hasattr(items, "__len__") else 0  # type: ignore[arg-type]
    with Bar(length, label, quiet=quiet) as bar:
        for item in items:
            yield item
            bar.update(1)


class stages:
    """A bar over the named stages of a job: ``step(label)`` as each stage starts."""

    def __init__(self, labels: list[str], label: str, *, quiet: bool = False):
        self._bar = Bar(len(labels), label, quiet=quiet)
        self._started = 0

    def __enter__(self) -> stages:
        self._bar.__enter__()
        return self

    def step(self, label: str) -> None:
        self._bar.update(1 if self._started else 0, label)
        self._started += 1

    def __exit__(self, *exc: Any) -> None:
        self._bar.update(max(0, self._bar.length - self._bar.pos))
        self._bar.__exit__(*exc)


@contextmanager
def dask_progress(label: str, *, quiet: bool = False, key_prefix: str | None = None) -> Iterator[None]:
    """A :class:`Bar` advanced by every finished task of the dask (local scheduler) computations
    inside the block (only tasks whose key starts with ``key_prefix`` where given)."""
    from dask.callbacks import Callback

    holder: dict[str, Bar] = {}

    class _CB(Callback):
        def _start_state(self, dsk: Any, state: Any) -> None:
            if "bar" not in holder:
                total = len(state["ready"]) + len(state["waiting"]) + len(state.get("running", ()))
                if key_prefix is not None:
                    total = sum(1 for k in dsk if str(k).startswith(key_prefix))
                holder["bar"] = Bar(total, label, quiet=quiet).__enter__()

        def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
            if "bar" in holder and (key_prefix is None or str(key).startswith(key_prefix)):
                holder["bar"].update(1)

    with _CB():
        try:
            yield
        finally:
            if "bar" in holder:
                holder["bar"].__exit__(None, None, None)
