"""``radarlab init CAPTURE [--config CFG] -o SESSION_DIR`` (a commented ``session.toml``
skeleton from a capture and its configuration) and ``radarlab validate SESSION`` (every
problem of a session at once, one line each).

``init`` creates only SESSION_DIR itself (its parent must exist), never overwrites an
existing ``session.toml`` and never copies or modifies the capture: files outside SESSION_DIR
are referenced by absolute path with ``allow_outside_paths = true``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import click

from radarlab.commands.common import emit_json, json_option, opening_options, output_path, warn
from radarlab.errors import InputError

__all__ = ["init", "validate"]


@click.command("init")
@click.argument("capture", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    "session_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    callback=output_path,
    help="The session folder to write session.toml into (created if missing; its parent must exist).",
)
@opening_options
@json_option
def init(
    capture: Path, session_dir: Path, config: Path | None, fmt: str | None, partial: bool, as_json: bool
) -> None:
    """Inspect CAPTURE (and its waveform configuration) and write a commented session.toml
    skeleton into SESSION_DIR: the waveform as read, the device the configuration names, the
    receiver, targets and interferers marked TODO, a stub activation plan and, for ADC data,
    the steps the noise floor proposes (radarlab steps)."""
    from ingest.authoring import session_skeleton
    from ingest.manifest import MANIFEST_NAME
    from radarlab.io import atomic_path

    manifest = session_dir / MANIFEST_NAME
    if manifest.exists():
        raise InputError(
            "already exists", path=manifest, fix="edit it, or choose another -o for a new session"
        )
    text, ds = session_skeleton(
        capture, session_dir, config=config, format=fmt, partial=partial, propose_steps=_proposed_steps
    )
    session_dir.mkdir(exist_ok=True)
    with atomic_path(manifest, suffix=".toml.part") as tmp:
        tmp.write_text(text, encoding="utf-8")
    todo = sum("TODO" in line for line in text.splitlines())
    if as_json:
        emit_json({"manifest": str(manifest), "todo": todo, "dims": dict(ds.sizes)})
    else:
        click.echo(
            f"wrote {manifest} ({todo} TODO lines); fill them in, then: radarlab validate {session_dir}"
        )


def _proposed_steps(ds: Any) -> list[dict[str, Any]]:
    """The activation steps ``radarlab steps`` proposes on the recording: the change points of
    its noise floor and of the burst detector's per-frame counts (the same evidence, so the
    same steps; no reference targets are known before the session is written)."""
    from analyses.changepoints import recording_evidence, steps_of_recording

    floor, bursts = recording_evidence(ds)
    return steps_of_recording(floor, bursts)


def _analysis_keys(session: Path) -> set[str] | None:
    """The known ``[analysis]`` keys (the fields of :class:`analyses.curves.AnalysisConfig`),
    imported only where the manifest has ``[analysis]`` keys to check (the analyses pull in
    scipy.signal: about 2 s)."""
    import tomllib

    from ingest.manifest import find_manifest

    try:
        data = tomllib.loads(find_manifest(session).read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, InputError):
        return None  # validate_session reports it
    table = data.get("analysis")
    if not isinstance(table, dict) or not set(table) - {"chain"}:
        return None
    from analyses.curves import AnalysisConfig

    return {f.name for f in dataclasses.fields(AnalysisConfig)}


@click.command("validate")
@click.argument("session", type=click.Path(exists=True, path_type=Path))
@json_option
def validate(session: Path, as_json: bool) -> None:
    """Check SESSION (a folder or its session.toml): every manifest problem at once, then that
    the recording opens and agrees with the manifest. Exits 1 when there is a problem."""
    from ingest.authoring import validate_session

    result = validate_session(session, analysis_keys=_analysis_keys(session))
    if as_json:
        emit_json(
            {
                "manifest": str(result.manifest),
                "ok": result.ok,
                "problems": result.problems,
                "warnings": result.warnings,
                **dict(result.summary),
            }
        )
    else:
        for note in result.warnings:
            warn(f"{result.manifest}: {note}")
        if result.ok:
            dims = ", ".join(f"{n} {k}" for k, n in dict(result.summary.get("dims", {})).items())
            click.echo(f"{result.manifest}: valid ({result.summary.get('kind')}: {dims})")
        else:
            for problem in result.problems:
                click.echo(f"  {problem}", err=True)
    if not result.ok:
        raise InputError(
            f"{len(result.problems)} problem(s)" + ("" if as_json else ", listed above"),
            path=result.manifest,
            fix="correct them, then run radarlab validate again",
        )
