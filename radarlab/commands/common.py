"""Shared pieces of the sub-commands: JSON output, the progress helpers on stderr, the options
that open a recording (``--config``, ``--format``, ``--partial``: one definition for info,
ingest, process, view and init) and the check of ``-o`` outputs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from radarlab.commands.progress import progress
from radarlab.errors import InputError
from radarlab.io import json_default
from radarlab.jsonsafe import json_safe

__all__ = ["emit_json", "json_option", "opening_options", "output_path", "progress"]

json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the headline numbers as one JSON object on stdout."
)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as one line of JSON on stdout (:func:`radarlab.jsonsafe.json_safe`)."""
    click.echo(json.dumps(json_safe(obj), default=json_default))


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
    """click callback of every ``-o`` (file or folder): the output's parent folder must exist.

    Only the output itself (a file, or a report / session folder) is ever created, never
    missing parents (run as root, a typo would otherwise create ``/nonexistent/dir``)."""
    if value is None:
        return None
    parent = Path(value).expanduser().absolute().parent
    if not parent.is_dir():
        flag = "/".join(param.opts) if param is not None and param.opts else "-o"
        raise InputError(
            f"no such folder for {flag} {Path(value).name}; radarlab creates only the output itself",
            path=parent,
            fix=f"create the folder first (mkdir -p), or choose another {flag}",
        )
    return Path(value)
