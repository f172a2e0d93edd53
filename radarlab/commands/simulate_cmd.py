"""``radarlab simulate LAYOUT_OR_SESSION -o OUT.nc``: the simulated twin of a session or a
preset layout (``anechoic``, ``field-a``, ``field-b``) written as an ADC dataset (or, for the
detection-level radars B and C, as a detection dataset through the chain's detector)."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import click
import numpy as np

from radarlab.commands.common import emit_json, json_option, output_path, progress
from radarlab.commands.progress import dask_progress

#: above this many bytes of ADC samples the run is simulated lazily, frame by frame, while writing
LAZY_BYTES = 512 * 2**20


@click.command("simulate")
@click.argument("layout_or_session")
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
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
    from ingest.manifest import open_experiment
    from ingest.recording import recording_frames
    from radarlab.io import check_output, input_paths, write_netcdf
    from radarlab.sim import scenes
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.rise import noise_floors_db, rise_by_step
    from radarlab.sim.twin import is_detection_radar, twin_chain_config

    check_output(output, protected=input_paths(layout_or_session))
    session = open_experiment(layout_or_session)
    n_frames = frames or scenes.simulation_frames(session, recording_frames(session))
    session = scenes.with_frames(session, n_frames)
    if carriers is not None:
        session = dataclasses.replace(
            session, simulation={**dict(session.simulation), "carrier_policy": carriers}
        )
    if chirps is not None:
        n_tx = session.waveform.n_tx if session.waveform is not None else 1
        if chirps % n_tx:
            raise click.BadParameter(f"must be a multiple of n_tx ({n_tx})", param_hint="--chirps")
        session = scenes.with_chirps(session, chirps)
    scene_rng, run_rng = np.random.default_rng(seed).spawn(2)
    scene = scenes.build_scene(session, scene_rng)
    host = scenes.host_of(session)
    run_state = run_rng.bit_generator.state
    w = host.waveform
    lazy = n_frames * w.n_chirps * w.n_rx * w.n_samples * 8 > LAZY_BYTES
    ds = simulate_adc(
        host,
        scene,
        n_frames=n_frames,
        rng=run_rng,
        progress=lambda it: progress(it, "simulating frames", length=n_frames),
        attrs={"seed": int(seed)},
        lazy=lazy,
    )
    kind = output_kind
    if kind == "auto":
        kind = "detections" if is_detection_radar(session) else "adc"
    bar = (
        dask_progress("simulating frames", key_prefix="simulate-frame-") if lazy else contextlib.nullcontext()
    )
    with bar:
        if kind == "detections":
            out_ds = simulate_detections(
                host, scene, n_frames=n_frames, rng=run_rng, adc=ds, config=twin_chain_config(session)
            )
            out_ds.attrs["seed"] = int(seed)
        else:
            out_ds = ds
        path = write_netcdf(out_ds, output)
    if not as_json:
        click.echo(f"wrote {path} ({kind}, {n_frames} frames, layout {session.name})", err=True)
        return
    run_rng.bit_generator.state = run_state  # the same per-frame streams as the run written
    floor, base, _ = noise_floors_db(
        host, scene, n_frames=n_frames, rng=run_rng, progress=lambda it: progress(it, "noise floors")
    )
    steps = rise_by_step(host, scene, floor, base)
    emit_json(
        {
            "output": str(path),
            "layout": session.name,
            "kind": kind,
            "seed": int(seed),
            "n_frames": n_frames,
            "n_chirps": host.waveform.n_chirps,
            "n_interferers": len(scene.interferers),
            "noise_power_dbm": float(10 * np.log10(host.noise_power_w / 1e-3)),
            "noise_floor_average": "power",
            "steps": steps,
        }
    )
