"""``radarlab simulate LAYOUT_OR_SESSION -o OUT.nc``: the simulated twin of a session or a
preset layout (``anechoic``, ``field-a``, ``field-b``) written as an ADC dataset (or, for the
detection-level radars B and C, as a detection dataset through the chain's detector)."""

from __future__ import annotations

import contextlib
import dataclasses
import sys
from pathlib import Path

import click
import numpy as np

from radarlab.commands.common import emit_json, json_option, progress

#: radar -> detector of its detection-level twin (Radar B: CA-CFAR, Radar C: fixed threshold)
DETECTION_RADARS = {"B": "ca_cfar", "C": "fixed"}
#: above this many bytes of ADC samples the run is simulated lazily, frame by frame, while writing
LAZY_BYTES = 512 * 2**20


@contextlib.contextmanager
def _frame_progress(n_frames: int, label: str):
    """A click bar on stderr advanced by every simulated frame of a lazy (dask) run."""
    from dask.callbacks import Callback

    with click.progressbar(length=n_frames, label=label, file=sys.stderr, show_pos=True) as bar:

        class _Frames(Callback):
            def _posttask(self, key, result, dsk, state, worker_id):  # noqa: ANN001 - dask's hook
                if str(key).startswith("simulate-frame-"):
                    bar.update(1)

        with _Frames():
            yield


@click.command("simulate")
@click.argument("layout_or_session")
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="netCDF file to write.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random draw.")
@click.option(
    "--frames", type=click.IntRange(min=1), default=None, help="Frames to simulate (default: the layout's)."
)
@click.option(
    "--chirps", type=click.IntRange(min=1), default=None, help="Chirps per frame (default: the waveform's)."
)
@click.option(
    "--output-kind",
    type=click.Choice(["auto", "adc", "detections"]),
    default="auto",
    show_default=True,
    help="auto: detections for radars B and C, ADC samples otherwise.",
)
@click.option(
    "--carriers",
    type=click.Choice(["fixed", "per_frame"]),
    default=None,
    help="Interferer carriers fixed per radar or redrawn every frame (default: the layout's).",
)
@json_option
def simulate(
    layout_or_session: str,
    output: Path,
    seed: int,
    frames: int | None,
    chirps: int | None,
    output_kind: str,
    carriers: str | None,
    as_json: bool,
) -> None:
    """Simulate LAYOUT_OR_SESSION (a preset name or a session folder / session.toml)."""
    from radarlab.io import write_netcdf
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.layouts import build_scene, load_layout
    from radarlab.sim.rise import noise_floors_db, rise_by_step

    layout = load_layout(layout_or_session)
    from radarlab.io import check_output, input_paths

    check_output(output, protected=input_paths(layout_or_session))
    if frames is not None:
        layout = layout.with_frames(frames)
    if carriers is not None:
        layout = dataclasses.replace(layout, carrier_policy=carriers)
    if chirps is not None:
        if chirps % layout.host.waveform.n_tx:
            raise click.BadParameter(
                f"must be a multiple of n_tx ({layout.host.waveform.n_tx})", param_hint="--chirps"
            )
        layout = layout.with_chirps(chirps)
    scene_rng, run_rng = np.random.default_rng(seed).spawn(2)
    scene = build_scene(layout, scene_rng)
    host = layout.host
    run_state = run_rng.bit_generator.state
    w = host.waveform
    lazy = layout.n_frames * w.n_chirps * w.n_rx * w.n_samples * 8 > LAZY_BYTES
    ds = simulate_adc(
        host,
        scene,
        n_frames=layout.n_frames,
        rng=run_rng,
        progress=lambda it: progress(it, "simulating frames", length=layout.n_frames),
        attrs={"seed": int(seed)},
        lazy=lazy,
    )
    kind = output_kind
    if kind == "auto":
        kind = "detections" if host.radar.upper() in DETECTION_RADARS else "adc"
    bar = _frame_progress(layout.n_frames, "simulating frames") if lazy else contextlib.nullcontext()
    with bar:
        if kind == "detections":
            out_ds = simulate_detections(
                host,
                scene,
                n_frames=layout.n_frames,
                rng=run_rng,
                adc=ds,
                detector=DETECTION_RADARS.get(host.radar.upper(), "ca_cfar"),
            )
            out_ds.attrs["seed"] = int(seed)
        else:
            out_ds = ds
        path = write_netcdf(out_ds, output)
    if not as_json:
        click.echo(f"wrote {path} ({kind}, {layout.n_frames} frames, layout {layout.name})", err=True)
        return
    run_rng.bit_generator.state = run_state  # the same per-frame streams as the run written
    floor, base, _ = noise_floors_db(
        host, scene, n_frames=layout.n_frames, rng=run_rng, progress=lambda it: progress(it, "noise floors")
    )
    steps = rise_by_step(host, scene, floor, base)
    emit_json(
        {
            "output": str(path),
            "layout": layout.name,
            "kind": kind,
            "seed": int(seed),
            "n_frames": layout.n_frames,
            "n_chirps": host.waveform.n_chirps,
            "n_interferers": len(scene.interferers),
            "noise_power_dbm": float(10 * np.log10(host.noise_power_w / 1e-3)),
            "noise_floor_average": "power",
            "steps": steps,
        }
    )
