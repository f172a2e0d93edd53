"""``radarlab view PATH``: signal maps, detections and series in the rerun viewer.

``--rrd OUT.rrd`` writes the recording with no viewer; ``--serve`` serves the web viewer on
127.0.0.1 only and blocks until Ctrl-C; without either, the native viewer is spawned when a
display exists, otherwise the command says so and writes ``<name>.rrd`` in the current folder
(never inside the source recording's folder).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import click

from radarlab.commands.common import emit_json, json_option, opening_options, output_path, progress
from radarlab.errors import InputError

__all__ = ["parse_frames", "view"]


def parse_frames(text: str | None) -> tuple[int | None, int | None]:
    """``"A:B"`` -> (A, B) frame numbers, ``A <= frame < B``; either side may be empty; a
    single number ``"A"`` means just that frame."""
    if text is None or text.strip() in ("", ":"):
        return None, None
    try:
        if ":" not in text:
            a = int(text)
            return a, a + 1
        left, right = text.split(":", 1)
        a = int(left) if left.strip() else None
        b = int(right) if right.strip() else None
    except ValueError:
        raise InputError(
            f"--frames {text!r} is not A:B with integer frame numbers",
            fix="e.g. --frames 10:50, --frames :20 or --frames 7",
        ) from None
    if a is not None and b is not None and b <= a:
        raise InputError(f"--frames {text!r} selects nothing (B must be greater than A)")
    return a, b


def _default_rrd_name(path: Path, session: object | None) -> Path:
    stem = getattr(session, "name", None) or (path.name if path.is_dir() else path.stem)
    if stem == "session":
        stem = path.resolve().parent.name
    return Path.cwd() / f"{stem}.rrd"


@click.command("view")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--rrd",
    "rrd_path",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    default=None,
    help="Write the recording to this .rrd file (no viewer is started unless --serve).",
)
@click.option("--serve", is_flag=True, help="Serve the web viewer on 127.0.0.1 and wait for Ctrl-C.")
@click.option(
    "--frames",
    "frames_text",
    default=None,
    metavar="A:B",
    help="Frame numbers A <= frame < B (either side may be empty).",
)
@click.option(
    "--max-frames",
    type=click.IntRange(min=1),
    default=32,
    show_default=True,
    help="At most this many frames get signal maps (decimated evenly); series cover all.",
)
@click.option(
    "--mitigate",
    default=None,
    metavar="NAME",
    help="Interference mitigation before the range FFT (zero, taper, ar).",
)
@opening_options
@click.option(
    "--channel",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Channel (position) shown in the single-channel maps.",
)
@click.option(
    "--web-port",
    type=click.IntRange(min=0, max=65535),
    default=0,
    help="Web viewer port for --serve (0: a free one).",
)
@json_option
def view(
    path: Path,
    rrd_path: Path | None,
    serve: bool,
    frames_text: str | None,
    max_frames: int,
    mitigate: str | None,
    config: Path | None,
    fmt: str | None,
    partial: bool,
    channel: int,
    web_port: int,
    as_json: bool,
) -> None:
    """Signal maps (time–chirp, range–chirp, range–Doppler), CFAR detections, a top view and
    the per-frame noise floor and reference SNR of PATH in the rerun viewer."""
    from ingest.manifest import experiment_of_attrs, is_session, load_session
    from ingest.recording import open_recording
    from radarlab.chain.pipeline import ChainConfig
    from radarlab.viz import viewer
    from radarlab.viz.rerun import ViewOptions, write_rrd

    frames = parse_frames(frames_text)
    if mitigate is not None:
        from radarlab.chain.mitigation import MITIGATIONS

        if mitigate not in MITIGATIONS:
            raise InputError(
                f"--mitigate {mitigate!r} is not a known mitigation",
                fix=f"use one of {', '.join(MITIGATIONS)}",
            )
    ds = open_recording(path, format=fmt, config=config, partial=partial)
    # the set-up for the top view: the session, or the layout a simulated file was made from
    session = load_session(path) if is_session(path) else experiment_of_attrs(ds.attrs)
    config = ChainConfig(mitigation=mitigate) if mitigate else None
    if "channel" in ds.dims and channel >= ds.sizes["channel"]:
        raise InputError(
            f"--channel {channel} is out of range: the recording has {ds.sizes['channel']} channels",
            path=path,
        )
    options = ViewOptions(frames=frames, max_frames=max_frames, channel=channel, config=config)

    spawn = not rrd_path and not serve
    no_display_note = None
    if spawn and not viewer.has_display():
        no_display_note = "no display ($DISPLAY / $WAYLAND_DISPLAY unset): not starting the viewer"
        spawn = False
        rrd_path = _default_rrd_name(path, session)
    tmpdir = None
    if rrd_path is None:
        if spawn:
            rrd_path = _default_rrd_name(path, session)
        else:
            tmpdir = tempfile.TemporaryDirectory(prefix="radarlab-view-")
            rrd_path = Path(tmpdir.name) / "view.rrd"
    try:
        bar = None if as_json else (lambda it, label, n: progress(it, label, length=n))
        summary = write_rrd(ds, rrd_path, session=session, options=options, progress=bar)
        out = {"rrd": None if tmpdir else str(rrd_path), **summary.to_dict()}
        click.echo(f"view: {summary.describe()}", err=True)
        if no_display_note:
            click.echo(
                f"view: {no_display_note}; wrote {rrd_path} (open it with `rerun {rrd_path}` or use --serve)",
                err=True,
            )
        elif not tmpdir:
            click.echo(f"view: wrote {rrd_path}", err=True)
        if spawn:
            viewer.spawn_viewer(rrd_path)
            click.echo("view: native viewer started", err=True)
        if serve:
            try:
                served = viewer.serve_rrd(rrd_path, web_port=web_port or None)
            except RuntimeError as err:
                raise click.ClickException(f"could not serve the web viewer: {err}") from None
            out["url"] = served.url
            if as_json:
                emit_json(out)
            click.echo(f"view: web viewer on {served.url} (127.0.0.1 only); Ctrl-C to stop", err=True)
            viewer.wait_until_interrupted(served)
            return
        if as_json:
            emit_json(out)
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()
