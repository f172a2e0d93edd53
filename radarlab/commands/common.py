"""Shared pieces of the sub-commands: JSON output and the progress helpers on stderr."""

from __future__ import annotations

import json
from typing import Any

import click

from radarlab.commands.progress import progress
from radarlab.io import json_default
from radarlab.jsonsafe import json_safe

__all__ = ["emit_json", "json_option", "progress"]

json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the headline numbers as one JSON object on stdout."
)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as one line of JSON on stdout (:func:`radarlab.jsonsafe.json_safe`)."""
    click.echo(json.dumps(json_safe(obj), default=json_default))
