"""``radarlab info PATH`` and ``radarlab ingest PATH -o OUT.nc``: what a recording holds, and
any raw file or session converted to radarlab's netCDF.

Both open the recording through :func:`ingest.open_recording` (lazily: ``info`` on a 20 GB
capture reads only headers and index), accept ``--config`` (waveform configuration),
``--format``, ``--partial`` (keep a trailing partial frame, its missing chirps marked invalid)
and ``--json`` (one JSON object on stdout). ``ingest`` writes frame block after frame block
(progress bar on stderr) to a temporary file renamed onto ``OUT.nc`` only when complete.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import click
import numpy as np
import xarray as xr

from radarlab.commands.common import emit_json, json_option, opening_options, output_path, warn
from radarlab.commands.progress import dask_progress
from radarlab.summary import activation_table, describe

__all__ = ["info", "ingest"]

_BLOCK_BYTES = 64 << 20  # complex64 bytes per frame block written at once


def _open(path: Path, config: Path | None, fmt: str | None, partial: bool) -> tuple[xr.Dataset, list[str]]:
    from ingest import open_recording

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = open_recording(path, format=fmt, config=config, partial=partial)
    notes = [str(w.message) for w in caught]
    for note in notes:
        warn(note)
    return ds, notes


def _print_text(d: dict[str, Any]) -> None:
    click.echo(f"{d['path']}")
    click.echo(f"  format      {d['format']} ({d.get('kind', '')}, {d['source']}, radar {d['radar']})")
    click.echo(f"  files       {', '.join(Path(f).name for f in d['source_files'] if f)}")
    if d.get("kind") == "adc":
        click.echo(f"  waveform    {d['waveform']['summary']}")
        if d.get("layout_scheme"):
            click.echo(
                f"  layout      {d['layout_scheme']}, {d.get('complex_mode')}, {d.get('iq_order')}, "
                f"RX {d.get('rx_mask')}" + (", packet headers" if d.get("packet_headers") else "")
            )
        adc_dims = ("frame", "chirp", "channel", "sample")
        dims = " x ".join(f"{n} {k}" for k, n in d["dims"].items() if k in adc_dims)
        click.echo(f"  shape       {dims}  (TX {sorted(set(d['virtual_channels']['tx']))})")
        click.echo(
            f"  duration    {d['duration_s']:.3f} s ({d['frames']} frames from frame "
            f"{d.get('first_frame', 0)})"
        )
        pk = d.get("packets")
        if pk:
            click.echo(
                f"  packets     {pk['packets']} received, {pk['lost_packets']} lost "
                f"({pk['lost_bytes']} bytes zero-filled), {pk['out_of_order_packets']} out of order"
            )
        click.echo(f"  valid       {d['invalid_chirps']} invalid chirps in {d['incomplete_frames']} frames")
    elif d.get("kind") == "detections":
        rate = d.get("frame_rate_hz")
        click.echo(
            f"  frames      {d['frames']} over {d['duration_s']:.3f} s"
            + (f" ({rate:.2f} Hz)" if rate else "")
        )
        per = d.get("detections_per_frame")
        click.echo(
            f"  detections  {d['detections']}"
            + (f" (median {per['median']:g} per frame, max {per['max']})" if per else "")
        )
        click.echo(f"  fields      {', '.join(d['fields'])}")
    else:
        click.echo(f"  variables   {', '.join(d.get('variables', []))}")
    if d.get("outside_paths"):
        click.echo(f"  outside     {', '.join(d['outside_paths'])} (allow_outside_paths = true)")
    if "active_interferers" in d:
        click.echo(
            "  active      "
            + ", ".join(
                f"{'unknown' if k == '-1' else k + ' on'}: {n} frames"
                for k, n in d["active_interferers"].items()
            )
        )
    if d.get("activation") is not None:
        steps = d["activation"]

        def when(s: dict[str, Any]) -> str:
            return f"frame {s['start_frame']}" if s["start_frame"] is not None else f"{s['start_time_s']} s"

        if not steps:
            click.echo("  activation  no plan")
        for i, s in enumerate(steps):
            ids = _id_ranges(s["active"])
            on = f"{len(s['active'])} on [{ids}]" if s["active"] else "none on"
            click.echo(f"  {'activation' if i == 0 else '':10}  from {when(s)}: {on}")


def _id_ranges(ids: list[int]) -> str:
    """Interferer ids as compact runs: [1, 2, 3, 7] -> '1-3, 7'."""
    runs: list[tuple[int, int]] = []
    for v in sorted(ids):
        if runs and runs[-1][1] == v - 1:
            runs[-1] = (runs[-1][0], v)
        else:
            runs.append((v, v))
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs)


@click.command("info")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@opening_options
@json_option
def info(path: Path, config: Path | None, fmt: str | None, partial: bool, as_json: bool) -> None:
    """Format, waveform, shape, duration, lost packets and activation plan of PATH (a raw file,
    a detection log, a radarlab file, or a session folder / session.toml)."""
    from ingest.manifest import is_session, load_session, outside_paths

    ds, notes = _open(path, config, fmt, partial)
    d = describe(ds, path)
    session = load_session(path) if is_session(path) else None
    d["activation"] = activation_table(session) if session is not None else None
    d["outside_paths"] = [str(f) for f in outside_paths(session)] if session is not None else []
    d["warnings"] = notes
    if as_json:
        emit_json(d)
    else:
        _print_text(d)


@click.command("ingest")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    help="The netCDF file to write (written to a temporary name, then renamed).",
)
@opening_options
@click.option("--compress", is_flag=True, help="gzip-compress the data variables.")
@json_option
def ingest(
    path: Path,
    output: Path,
    config: Path | None,
    fmt: str | None,
    partial: bool,
    compress: bool,
    as_json: bool,
) -> None:
    """Convert PATH (any raw file, log or session) to radarlab's netCDF OUT.nc."""
    from radarlab.io import no_distributed_probe, write_netcdf

    ds, notes = _open(path, config, fmt, partial)
    n_blocks = 1
    if "adc" in ds.data_vars and ds.sizes.get("frame", 0):
        per_frame = int(np.prod(ds["adc"].shape[1:])) * 8
        block = max(1, _BLOCK_BYTES // max(per_frame, 1))
        n_blocks = -(-ds.sizes["frame"] // block)
        ds = ds.chunk({"frame": block, "chirp": -1, "channel": -1, "sample": -1})
    from radarlab.io import check_output

    inputs = [path, path / "session.toml" if path.is_dir() else None, config, ds.attrs.get("config_file")]
    check_output(output, protected=[*inputs, *np.atleast_1d(ds.attrs.get("source_files", []))])
    with no_distributed_probe():  # a local write: no need to import dask.distributed (~1 s)
        with dask_progress(f"ingest {path.name} ({n_blocks} frame blocks)", quiet=n_blocks < 2):
            write_netcdf(ds, output, compress=compress)
        d = describe(ds, path)
    summary = {
        "output": str(output),
        "bytes": output.stat().st_size,
        "format": d["format"],
        "kind": d.get("kind"),
        "dims": d["dims"],
        "frames": d["frames"],
        "lost_packets": d.get("lost_packets", 0),
        "invalid_chirps": d.get("invalid_chirps", 0),
        "frame_blocks": n_blocks,
        "warnings": notes,
    }
    if as_json:
        emit_json(summary)
    else:
        click.echo(
            f"wrote {output} ({summary['bytes']} bytes): {d['format']} {d.get('kind')}, "
            + ", ".join(f"{n} {k}" for k, n in d["dims"].items())
        )
