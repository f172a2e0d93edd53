"""``radarlab process PATH -o OUT.nc``: the processing chain on a recording or session.

Writes one netCDF-4 file (atomically, streamed block by block so memory does not grow with the
capture) with groups ``/maps`` (range-Doppler maps, noise floor per frame, reference-target SNR
for a session's ``[[targets]]``) and ``/detections`` (the detection dataset); read it back with
:func:`radarlab.chain.result.open_processed`. ``--scheduler ADDR`` runs the frame blocks on an
existing dask.distributed cluster. ``--json`` prints the noise floor per activation step
(frames with the same number of active interferers in a row), power-averaged, with its rise
over the first interferer-free step, and ``invalid_chirps`` / ``partial_frames`` /
``withheld_frames``: frames with lost chirps (the recording's ``valid`` mask) are processed with
those chirps zeroed and the Doppler gain corrected, and frames with fewer than half their chirps
valid emit no detections (one ``Warning:`` line on stderr says so).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import xarray as xr

from radarlab.commands.common import (
    dask_client,
    emit_json,
    json_option,
    opening_options,
    output_path,
    progress,
    scheduler_option,
    warn,
)
from radarlab.errors import InputError

__all__ = ["process"]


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


def _open(path: Path, fmt: str | None, config_path: Path | None, partial: bool = False) -> xr.Dataset:
    """The recording at ``path`` through :func:`ingest.open_recording` (module-level so that a
    cluster's workers can open it again: the ``--scheduler`` opener)."""
    from ingest.recording import open_recording

    return open_recording(path, format=fmt, config=config_path, partial=partial)


@click.command("process")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "out_path",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    required=True,
    help="Output netCDF file (written atomically).",
)
@opening_options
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
    help="Frames per processing block (default: ~64 MiB of cube).",
)
@click.option(
    "--range-profile",
    "keep_range_profile",
    is_flag=True,
    help="Also write the complex range profile (frame, chirp, channel, range) to /maps: as large "
    "as the ADC cube (complex64), so off by default.",
)
@scheduler_option("process the frame blocks on its workers")
@json_option
def process(
    path: Path,
    out_path: Path,
    config: Path | None,
    fmt: str | None,
    partial: bool,
    detector: str,
    pfa: float,
    fixed_level_db: float | None,
    fixed_margin_db: float,
    noise_method: str,
    mitigate: str | None,
    frames_text: str | None,
    block_frames: int | None,
    keep_range_profile: bool,
    scheduler: str | None,
    as_json: bool,
) -> None:
    """Run the processing chain on PATH (a recording or a session) and write maps, noise floor
    per frame, reference-target SNR and detections to OUT.nc (groups /maps and /detections)."""
    import functools

    from analyses.steps import step_summary
    from ingest.manifest import is_session, load_session
    from radarlab.chain.pipeline import ChainConfig, process_to_netcdf
    from radarlab.datasets import is_adc
    from radarlab.io import check_output, input_paths

    ds = _open(path, fmt, config, partial)
    check_output(
        out_path,
        protected=[*input_paths(path), config, *np.atleast_1d(ds.attrs.get("source_files", []))],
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
        client = dask_client(scheduler) if scheduler else None
        try:
            result = process_to_netcdf(
                ds,
                out_path,
                cfg,
                frames=positions,
                target_ranges_m=targets,
                keep_range_profile=keep_range_profile,
                progress=lambda items, n: progress(items, "process: frame blocks", length=n),
                client=client,
                opener=functools.partial(_open, path, fmt, config, partial),
            )
        finally:
            if client is not None:
                client.close()
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(str(err), path=path) from None
    n_frames = result["maps"].sizes["frame"]
    n_det = result["detections"].sizes["detection"]
    click.echo(f"process: {n_frames} frames, {n_det} detections -> {out_path}", err=True)
    withheld = int(result.attrs.get("withheld_frames", 0))
    invalid = int(result.attrs.get("invalid_chirps", 0))
    partial_frames = int(result.attrs.get("partial_frames", 0))
    fraction = float(result.attrs.get("min_valid_chirp_fraction", cfg.min_valid_chirp_fraction))
    warnings = []
    if withheld:
        warnings.append(
            f"detections withheld in {withheld} of {n_frames} frames: fewer than {fraction:.0%} of their "
            f"chirps valid ({invalid} invalid chirps in {partial_frames} frames; lost packets)"
        )
    elif invalid:
        warnings.append(
            f"{invalid} invalid chirps in {partial_frames} frames: zeroed, their power corrected for the "
            "lost Doppler gain"
        )
    for text in warnings:
        warn(text)
    if as_json:
        emit_json(
            {
                "output": str(out_path),
                "n_frames": int(n_frames),
                "n_detections": int(n_det),
                "detector": detector,
                "pfa": pfa,
                "noise_method": noise_method,
                "mitigation": mitigate,
                "invalid_chirps": invalid,
                "partial_frames": partial_frames,
                "withheld_frames": withheld,
                "min_valid_chirp_fraction": fraction,
                "withheld_reason": result.attrs.get("withheld_reason") if withheld else None,
                "warnings": warnings,
                "steps": step_summary(
                    result["maps"].to_dataset(), result["detections"]["n_detections"].values
                ),
            }
        )
