"""Shared pieces of the sub-commands: JSON output, the progress helpers on stderr, the options
that open a recording (``--config``, ``--format``, ``--partial``: one definition for info,
ingest, process, view and init), the check of ``-o`` outputs and :func:`warn`, the one way a
command prints a warning (one line of at most :data:`radarlab.errors.MAX_ERROR_CHARS`)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from radarlab.commands.progress import progress
from radarlab.errors import MAX_ERROR_CHARS, InputError, one_line
from radarlab.io import json_default
from radarlab.jsonsafe import json_safe

__all__ = [
    "dask_client",
    "emit_json",
    "json_option",
    "opening_options",
    "output_path",
    "progress",
    "scheduler_option",
    "warn",
]

json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the headline numbers as one JSON object on stdout."
)


def scheduler_option(what: str) -> Callable[[Any], Any]:
    """The ``--scheduler ADDR`` option (one definition for process, compare and highway);
    ``what`` says what runs on the cluster's workers."""
    return click.option(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help=f"Address of an existing dask scheduler (tcp://host:port): {what}.",
    )


def dask_client(address: str) -> Any:
    """A dask.distributed client of the scheduler at ``address``; InputError naming it if none
    answers within 10 s."""
    from distributed import Client

    try:
        return Client(address, timeout=10)
    except (OSError, TimeoutError) as err:
        raise InputError(
            f"no dask scheduler answers at {address} ({err})",
            fix="start one (dask scheduler) or leave out --scheduler to run locally",
        ) from None


def emit_json(obj: Any) -> None:
    """Print ``obj`` as one line of JSON on stdout (:func:`radarlab.jsonsafe.json_safe`)."""
    click.echo(json.dumps(json_safe(obj), default=json_default))


def warn(message: str) -> None:
    """Print ``Warning: MESSAGE`` on stderr as one line of at most :data:`MAX_ERROR_CHARS`
    characters (line breaks folded, the end elided), so a warning that quotes a long input line
    or lists many items cannot flood the terminal; a message that starts with the file it is
    about keeps that name."""
    click.echo(one_line(f"Warning: {message}", MAX_ERROR_CHARS), err=True)


def _format_names() -> list[str]:
    from ingest.formats import FORMATS  # the registry only: no reader is imported

    return sorted(FORMATS)


def opening_options(fn: Any) -> Any:
    """The options of every command that opens a recording, passed to the command as
    ``config`` (Path or None), ``fmt`` (str or None) and ``partial`` (bool), and from there to
    :func:`ingest.open_recording` unchanged."""
    fn = click.option(
        "--partial",
        is_flag=True,
        help="Keep a trailing partial frame (whole chirps kept, the rest marked invalid).",
    )(fn)
    fn = click.option(
        "--format",
        "fmt",
        type=click.Choice(_format_names(), case_sensitive=False),
        default=None,
        help="Recording format (default: from the file name or the session).",
    )(fn)
    fn = click.option(
        "--config",
        "config",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        help="Waveform configuration: mmWave SDK .cfg, Studio .lua or .json, or a .toml of stated "
        "[waveform] parameters (docs/manifest.md).",
    )(fn)
    return fn


def output_path(ctx: click.Context | None, param: click.Parameter | None, value: Path | None) -> Path | None:
    """click callback of every ``-o`` / ``--rrd``: only the output's own folder may be missing.

    A file output may go into one new folder (``-o out/x.nc`` creates ``out``), a folder
    output (``compare -o``, ``init -o``) is created itself; a missing parent above that is
    refused in one line, never created (run as root, a typo once created ``/nonexistent/dir``)."""
    if value is None:
        return None
    target = Path(value).expanduser().absolute()
    is_dir = param is not None and isinstance(param.type, click.Path) and not param.type.file_okay
    own = target if is_dir else target.parent
    if not own.parent.is_dir():
        flag = "/".join(param.opts) if param is not None and param.opts else "-o"
        raise InputError(
            f"no such folder for {flag} {target.name}; radarlab creates only the output's own folder",
            path=own.parent,
            fix=f"create the folder first (mkdir -p), or choose another {flag}",
        )
    return Path(value)
