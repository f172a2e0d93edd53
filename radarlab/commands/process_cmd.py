"""``radarlab process PATH -o OUT.nc``: the processing chain on a recording or session.

Writes one netCDF (atomically) with the range-Doppler maps, the noise floor per frame, the
reference-target SNR (for a session's ``[[targets]]``) and the detection list; ``--json``
prints the noise floor per activation step (frames with the same number of active
interferers in a row), power-averaged, with its rise over the first interferer-free step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np
import xarray as xr

from radarlab.commands.common import emit_json, json_option, progress
from radarlab.errors import InputError

__all__ = ["activation_step_summary", "process"]


def _parse_frames(text: str | None, frame_numbers: np.ndarray) -> np.ndarray | None:
    """``A:B`` frame numbers (``A <= frame < B``; either side may be empty; ``A`` alone is one
    frame) -> positions along the frame dim."""
    if text is None or text.strip() in ("", ":"):
        return None
    try:
        if ":" in text:
            left, right = text.split(":", 1)
            a = int(left) if left.strip() else None
            b = int(right) if right.strip() else None
        else:
            a = int(text)
            b = a + 1
    except ValueError:
        raise InputError(
            f"--frames {text!r} is not A:B with integer frame numbers",
            fix="e.g. --frames 10:50, --frames :20 or --frames 7",
        ) from None
    keep = np.ones(frame_numbers.size, dtype=bool)
    if a is not None:
        keep &= frame_numbers >= a
    if b is not None:
        keep &= frame_numbers < b
    if not keep.any():
        raise InputError(
            f"--frames {text!r} selects no frame (the recording has frames "
            f"{int(frame_numbers.min())}..{int(frame_numbers.max())})"
        )
    return np.nonzero(keep)[0]


def activation_step_summary(result: xr.Dataset) -> list[dict[str, Any]]:
    """Noise floor per activation step of a chain result: runs of consecutive frames with the
    same ``active_interferers``. Each step: first/last frame, frame count, active interferers,
    noise floor (power-averaged and dB-averaged, dB), its rise over the first step with no
    interferer active (else over the first step), detections per frame."""
    act = np.asarray(result["active_interferers"].values)
    floor = np.asarray(result["noise_floor_db"].values, dtype=np.float64)
    frames = np.asarray(result["frame"].values)
    ndet = np.asarray(result["n_detections"].values)
    if act.size == 0:
        return []
    starts = np.concatenate([[0], np.nonzero(np.diff(act) != 0)[0] + 1])
    stops = np.concatenate([starts[1:], [act.size]])
    steps = []
    for s, e in zip(starts, stops):
        f = floor[s:e]
        steps.append(
            {
                "first_frame": int(frames[s]),
                "last_frame": int(frames[e - 1]),
                "n_frames": int(e - s),
                "active_interferers": int(act[s]),
                "noise_floor_db": float(10.0 * np.log10(np.mean(10.0 ** (f / 10.0)))),
                "noise_floor_db_avg_of_db": float(np.mean(f)),
                "detections_per_frame": float(np.mean(ndet[s:e])),
            }
        )
    ref = next((st for st in steps if st["active_interferers"] == 0), steps[0])
    for st in steps:
        st["rise_db"] = st["noise_floor_db"] - ref["noise_floor_db"]
    return steps


def _open(path: Path, fmt: str | None, config_path: Path | None) -> xr.Dataset:
    """Open through :func:`ingest.open_recording`; a radarlab netCDF opens directly with
    :func:`radarlab.io.read_netcdf` (lazily) when its ingest opener is not installed."""
    from ingest.recording import open_recording

    try:
        return open_recording(path, format=fmt, config=config_path)
    except ModuleNotFoundError as err:
        if fmt is None and path.suffix.lower() == ".nc" and (err.name or "").startswith("ingest"):
            from radarlab.io import read_netcdf

            return read_netcdf(path)
        raise


@click.command("process")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "out_path",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Output netCDF file (written atomically).",
)
@click.option(
    "--config",
    "config_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Waveform configuration file (SDK .cfg, Studio .lua or .json).",
)
@click.option("--format", "fmt", default=None, help="Recording format (default: from the name / manifest).")
@click.option(
    "--detector",
    type=click.Choice(["ca_cfar", "os_cfar", "fixed", "none"]),
    default="ca_cfar",
    show_default=True,
    help="Detector on the range-Doppler map.",
)
@click.option(
    "--pfa",
    type=click.FloatRange(min=0.0, max=1.0, min_open=True, max_open=True),
    default=1e-4,
    show_default=True,
    help="Design false-alarm probability of the CFAR detectors.",
)
@click.option(
    "--fixed-level-db",
    type=float,
    default=None,
    help="Fixed detector level, dB (default: --fixed-margin-db over the first frame's floor).",
)
@click.option(
    "--fixed-margin-db",
    type=float,
    default=15.0,
    show_default=True,
    help="Fixed detector: margin over the reference noise floor, dB.",
)
@click.option(
    "--noise-method",
    type=click.Choice(["mean", "median", "trimmed"]),
    default="mean",
    show_default=True,
    help="Noise-floor estimator.",
)
@click.option("--mitigate", default=None, metavar="NAME", help="Mitigation before the range FFT.")
@click.option(
    "--frames",
    "frames_text",
    default=None,
    metavar="A:B",
    help="Frame numbers A <= frame < B (either side may be empty).",
)
@click.option(
    "--block-frames",
    type=click.IntRange(min=1),
    default=None,
    help="Frames per processing block (default: ~256 MiB of cube).",
)
@json_option
def process(
    path: Path,
    out_path: Path,
    config_path: Path | None,
    fmt: str | None,
    detector: str,
    pfa: float,
    fixed_level_db: float | None,
    fixed_margin_db: float,
    noise_method: str,
    mitigate: str | None,
    frames_text: str | None,
    block_frames: int | None,
    as_json: bool,
) -> None:
    """Run the processing chain on PATH (a recording or a session) and write maps, noise floor
    per frame, reference-target SNR and detections to OUT.nc."""
    from ingest.session import is_session, load_session
    from radarlab.chain.pipeline import ChainConfig
    from radarlab.chain.pipeline import process as run_chain
    from radarlab.datasets import is_adc
    from radarlab.io import write_netcdf

    ds = _open(path, fmt, config_path)
    from radarlab.io import check_output, input_paths

    check_output(
        out_path,
        protected=[*input_paths(path), config_path, *np.atleast_1d(ds.attrs.get("source_files", []))],
    )
    if not is_adc(ds):
        raise InputError(
            "holds detections, not ADC samples: the chain needs IF samples",
            path=path,
            fix="use 'radarlab info' or 'radarlab compare' for detection logs",
        )
    targets = None
    if is_session(path):
        session = load_session(path)
        targets = [t.range_m for t in session.targets] or None
    positions = _parse_frames(frames_text, np.asarray(ds["frame"].values))
    try:
        cfg = ChainConfig(
            detector=detector,
            pfa=pfa,
            fixed_level_db=fixed_level_db,
            fixed_margin_db=fixed_margin_db,
            noise_method=noise_method,
            mitigation=mitigate,
            block_frames=block_frames,
        )
        result = run_chain(
            ds,
            cfg,
            frames=positions,
            target_ranges_m=targets,
            progress=lambda items, n: progress(items, "process: frame blocks", length=n),
        )
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(str(err), path=path) from None
    write_netcdf(result, out_path)
    n_frames = result.sizes["frame"]
    click.echo(f"process: {n_frames} frames, {result.sizes['detection']} detections -> {out_path}", err=True)
    if as_json:
        emit_json(
            {
                "output": str(out_path),
                "n_frames": int(n_frames),
                "n_detections": int(result.sizes["detection"]),
                "detector": detector,
                "pfa": pfa,
                "noise_method": noise_method,
                "mitigation": mitigate,
                "steps": activation_step_summary(result),
            }
        )
