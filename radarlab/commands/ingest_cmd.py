"""``radarlab info PATH`` and ``radarlab ingest PATH -o OUT.nc``: what a recording holds, and
any raw file or session converted to radarlab's netCDF.

Both open the recording through :func:`ingest.open_recording` (lazily: ``info`` on a 20 GB
capture reads only headers and index), accept ``--config`` (waveform configuration),
``--format``, ``--partial`` (keep a trailing partial frame, its missing chirps marked invalid)
and ``--json`` (one JSON object on stdout). ``ingest`` writes frame block after frame block
(progress bar on stderr) to a temporary file renamed onto ``OUT.nc`` only when complete.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Any

import click
import numpy as np
import xarray as xr

from radarlab.commands.common import emit_json, json_option

__all__ = ["describe", "info", "ingest"]

_BLOCK_BYTES = 64 << 20  # complex64 bytes per frame block written at once


def _format_choice() -> click.Choice:
    from ingest.formats import FORMATS

    return click.Choice(sorted(FORMATS), case_sensitive=False)


def _common(fn: Any) -> Any:
    fn = click.option(
        "--partial",
        is_flag=True,
        help="Keep a trailing partial frame (whole chirps kept, the rest marked invalid).",
    )(fn)
    fn = click.option(
        "--format",
        "fmt",
        type=_format_choice(),
        default=None,
        help="Recording format (default: from the file name or the session).",
    )(fn)
    fn = click.option(
        "--config",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        help="Waveform configuration: mmWave SDK .cfg, Studio .lua or .json.",
    )(fn)
    return fn


def _open(path: Path, config: Path | None, fmt: str | None, partial: bool) -> tuple[xr.Dataset, list[str]]:
    from ingest import open_recording

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = open_recording(path, format=fmt, config=config, partial=partial)
    notes = [str(w.message) for w in caught]
    for note in notes:
        click.echo(f"Warning: {note}", err=True)
    return ds, notes


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _activation(path: Path) -> list[dict[str, Any]] | None:
    from ingest.session import is_session, load_session

    if not is_session(path):
        return None
    session = load_session(path)
    return [
        {"start_frame": s.start_frame, "start_time_s": s.start_time_s, "active": list(s.active)}
        for s in session.activation
    ]


def describe(ds: xr.Dataset, path: Path) -> dict[str, Any]:
    """The headline facts of an opened recording as a JSON-ready dict."""
    from radarlab.datasets import is_adc, waveform_of

    out: dict[str, Any] = {
        "path": str(path),
        "format": ds.attrs.get("format", "unknown"),
        "source": ds.attrs.get("source", ""),
        "radar": ds.attrs.get("radar", ""),
        "source_files": list(np.atleast_1d(ds.attrs.get("source_files", []))),
    }
    out["dims"] = {str(k): int(v) for k, v in ds.sizes.items()}
    if "frame_time_s" in ds.coords and ds.sizes.get("frame", 0):
        t = np.asarray(ds["frame_time_s"].values, float)
        finite = t[np.isfinite(t)]
        out["frames"] = int(ds.sizes["frame"])
        out["first_frame"] = int(ds["frame"].values[0])
    else:
        finite = np.zeros(0)
        out["frames"] = int(ds.sizes.get("frame", 0))
    if is_adc(ds):
        wf = waveform_of(ds)
        out["kind"] = "adc"
        out["shape"] = [int(s) for s in ds["adc"].shape]
        out["waveform"] = {**{k: _plain(v) for k, v in wf.to_attrs().items()}, "summary": wf.summary()}
        period = 1.0 / wf.frame_rate_hz
        out["duration_s"] = float(finite[-1] - finite[0] + period) if len(finite) else 0.0
        out["virtual_channels"] = {"tx": ds["tx"].values.tolist(), "rx": ds["rx"].values.tolist()}
        for key in ("layout_scheme", "complex_mode", "iq_order", "rx_mask", "packet_headers", "config_file"):
            if key in ds.attrs:
                out[key] = _plain(ds.attrs[key])
        keys = ("packets", "lost_packets", "lost_bytes", "out_of_order_packets", "duplicate_packets")
        packets = {k: int(ds.attrs[k]) for k in keys if k in ds.attrs}
        if packets:
            out["packets"] = packets
        out["lost_packets"] = int(ds.attrs.get("lost_packets", 0))
        if "valid" in ds.coords:
            valid = np.asarray(ds["valid"].values, bool)
            out["invalid_chirps"] = int(valid.size - valid.sum())
            out["incomplete_frames"] = int(np.count_nonzero(~valid.all(axis=1)))
        else:
            out["invalid_chirps"] = 0
            out["incomplete_frames"] = 0
    elif "detection" in ds.dims:
        out["kind"] = "detections"
        out["detections"] = int(ds.sizes["detection"])
        out["fields"] = sorted(str(k) for k, v in ds.data_vars.items() if v.dims == ("detection",))
        out["duration_s"] = float(finite[-1] - finite[0]) if len(finite) > 1 else 0.0
        out["frame_rate_hz"] = float(1.0 / np.median(np.diff(finite))) if len(finite) > 2 else None
        if "n_detections" in ds:
            n = np.asarray(ds["n_detections"].values)
            out["detections_per_frame"] = {
                "median": float(np.median(n)) if n.size else 0.0,
                "max": int(n.max()) if n.size else 0,
            }
    else:
        out["kind"] = "maps" if any(v in ds for v in ("range_profile", "range_doppler")) else "dataset"
        out["variables"] = sorted(str(k) for k in ds.data_vars)
    if "active_interferers" in ds.coords:
        act = np.asarray(ds["active_interferers"].values)
        values, counts = np.unique(act, return_counts=True)
        out["active_interferers"] = {str(int(v)): int(c) for v, c in zip(values, counts)}
    return out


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
@_common
@json_option
def info(path: Path, config: Path | None, fmt: str | None, partial: bool, as_json: bool) -> None:
    """Format, waveform, shape, duration, lost packets and activation plan of PATH (a raw file,
    a detection log, a radarlab file, or a session folder / session.toml)."""
    ds, notes = _open(path, config, fmt, partial)
    d = describe(ds, path)
    d["activation"] = _activation(path)
    d["warnings"] = notes
    if as_json:
        emit_json(d)
    else:
        _print_text(d)


class _DaskProgress:
    """A dask callback that advances a click progress bar (stderr) as frame blocks finish."""

    def __init__(self, label: str, quiet: bool):
        self.label, self.quiet = label, quiet
        self.bar: Any = None

    def __enter__(self) -> _DaskProgress:
        from dask.callbacks import Callback

        outer = self

        class _CB(Callback):
            def _start_state(self, dsk: Any, state: Any) -> None:
                total = len(state["ready"]) + len(state["waiting"]) + len(state.get("running", ()))
                if not outer.quiet and outer.bar is None:
                    outer.bar = click.progressbar(
                        length=max(total, 1), label=outer.label, file=sys.stderr, show_pos=True
                    )
                    outer.bar.__enter__()

            def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
                if outer.bar is not None:
                    outer.bar.update(1)

        self.cb = _CB()
        self.cb.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.cb.__exit__(*exc)
        if self.bar is not None:
            self.bar.__exit__(*exc)


@click.command("ingest")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="The netCDF file to write (written to a temporary name, then renamed).",
)
@_common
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
    from radarlab.io import write_netcdf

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
    with _DaskProgress(f"ingest {path.name} ({n_blocks} frame blocks)", quiet=n_blocks < 2):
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
