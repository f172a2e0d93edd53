"""``radarlab simulate LAYOUT_OR_SESSION [-o OUT.nc]``: the simulated twin of a session or a
preset layout (``anechoic``, ``field-a``, ``field-b``).

It always estimates every activation step's noise-floor rise as an expectation over hardware:
``--realisations`` independent hardware draws (waveforms drawn from their types, carriers,
frame phases, clock drifts), each running every step for ``--frames-per-step`` frames, streamed
(only per-frame noise floors are kept), and prints per step the mean rise, its spread over the
draws, its Monte Carlo standard error and the closed form over the same draws. With ``-o`` it
also writes one realisation (the first) as a run of ``--frames`` frames with the plan as
stated: an ADC dataset, or for the detection-level radars B and C a detection dataset through
the chain's detector, simulated frame by frame while writing when it is large."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Any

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
    default=None,
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    help="netCDF file to write one realisation to (default: write nothing, print the rises).",
)
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Root seed of every random draw."
)
@click.option(
    "--frames",
    type=click.IntRange(min=1),
    default=None,
    help="Frames of the run written with -o (default: the layout's).",
)
@click.option(
    "--chirps", type=click.IntRange(min=1), default=None, help="Chirps per frame (default: the waveform's)."
)
@click.option(
    "--realisations",
    type=click.IntRange(min=2),
    default=None,
    help="Hardware realisations of the rise estimate (default: the layout's [simulation] realisations).",
)
@click.option(
    "--frames-per-step",
    type=click.IntRange(min=1),
    default=None,
    help="Frames of every step per realisation (default: the layout's [simulation] frames_per_step).",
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
    type=click.Choice(["fixed", "hopping"]),
    default=None,
    help="fixed: every radar keeps its carrier; hopping: frequency hopping, redrawn every frame "
    "(default: the layout's, else fixed).",
)
@click.option("--compress", is_flag=True, help="gzip-compress the data variables of the file written.")
@json_option
def simulate(
    layout_or_session: str,
    output: Path | None,
    seed: int,
    frames: int | None,
    chirps: int | None,
    realisations: int | None,
    frames_per_step: int | None,
    output_kind: str,
    carriers: str | None,
    compress: bool,
    as_json: bool,
) -> None:
    """Simulate LAYOUT_OR_SESSION (a preset name or a session folder / session.toml)."""
    from ingest.manifest import open_experiment
    from ingest.recording import recording_frames
    from radarlab.io import check_output, input_paths
    from radarlab.sim import scenes
    from radarlab.sim.rise import realisation_rises

    if output is not None:
        check_output(output, protected=input_paths(layout_or_session))
    session = open_experiment(layout_or_session)
    if carriers is not None:
        session = dataclasses.replace(
            session, simulation={**dict(session.simulation), "carrier_policy": carriers}
        )
    if chirps is not None:
        n_tx = session.waveform.n_tx if session.waveform is not None else 1
        if chirps % n_tx:
            raise click.BadParameter(f"must be a multiple of n_tx ({n_tx})", param_hint="--chirps")
        session = scenes.with_chirps(session, chirps)
    scenes.validate_for_simulation(session)
    n_real = realisations or scenes.realisations_of(session)
    fps = frames_per_step or scenes.frames_per_step_of(session)
    host = scenes.host_of(session)
    root = np.random.SeedSequence(int(seed))
    scene_seq, run_seq, rise_seq = root.spawn(3)
    written: dict[str, Any] = {}
    if output is not None:
        n_frames = frames or scenes.simulation_frames(session, recording_frames(session))
        written = _write_run(
            scenes.with_frames(session, n_frames),
            host,
            scene_seq,
            run_seq,
            output,
            output_kind,
            compress,
            seed,
        )
    hardware = scenes.draw_realisations(session, scene_seq, n_real)
    plan = [
        ids
        for _, ids in (
            scenes.scene_activation(session) or ((0, frozenset(p.id for p in session.interferers)),)
        )
    ]
    est = realisation_rises(
        host,
        hardware,
        plan,
        frames_per_step=fps,
        seed=rise_seq,
        progress=lambda it: progress(it, "hardware realisations", length=n_real),
    )
    steps = [{k: v for k, v in st.items() if k != "rise_by_realisation_db"} for st in est["steps"]]
    report = {
        **written,
        "layout": session.name,
        "seed": int(seed),
        "carrier_policy": scenes.carrier_policy_of(session),
        "realisations": n_real,
        "frames_per_step": fps,
        "n_chirps": host.waveform.n_chirps,
        "n_interferers": len(session.interferers),
        "noise_power_dbm": float(10 * np.log10(host.noise_power_w / 1e-3)),
        "noise_floor_average": "power within a realisation, mean of dB over realisations",
        "steps": steps,
    }
    if as_json:
        emit_json(report)
        return
    if written:
        click.echo(
            f"wrote {written['output']} ({written['kind']}, {written['n_frames']} frames, "
            f"layout {session.name})",
            err=True,
        )
    click.echo(
        f"{session.name}: noise-floor rise over {n_real} hardware realisations x {fps} frames per step "
        f"(carriers {report['carrier_policy']}), dB"
    )
    click.echo("active  rise  +-SE  spread  closed form")
    for st in steps:
        click.echo(
            f"{st['n_active']:>6}  {st['rise_db']:5.2f}  {st['se_db']:4.2f}  {st['spread_db']:6.2f}  "
            f"{st['closed_form_db']:6.2f}"
        )


def _write_run(
    session: Any,
    host: Any,
    scene_seq: np.random.SeedSequence,
    run_seq: np.random.SeedSequence,
    output: Path,
    output_kind: str,
    compress: bool,
    seed: int,
) -> dict[str, Any]:
    """Simulate realisation 0 of ``session`` for its ``[simulation] n_frames`` and write it."""
    from radarlab.io import H5_OVERHEAD_BYTES, require_free_space, write_netcdf
    from radarlab.sim import scenes
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.twin import is_detection_radar, twin_chain_config

    n_frames = scenes.simulation_frames(session)
    w = host.waveform
    n_bytes = n_frames * w.n_chirps * w.n_rx * w.n_samples * 8
    kind = output_kind
    if kind == "auto":
        kind = "detections" if is_detection_radar(session) else "adc"
    # compressed, the size is not known before writing: write_netcdf's guard alone holds
    if kind == "adc" and not compress:
        require_free_space(
            output,
            n_bytes + H5_OVERHEAD_BYTES,
            fix="free disk space, or write to another disk with -o; or simulate fewer frames (--frames), "
            "or leave -o out to print the rises only",
        )
    scene = scenes.draw_realisations(session, scene_seq, 1)[0]
    run_rng = np.random.default_rng(run_seq)
    lazy = n_bytes > LAZY_BYTES
    ds = simulate_adc(
        host,
        scene,
        n_frames=n_frames,
        rng=run_rng,
        progress=lambda it: progress(it, "simulating frames", length=n_frames),
        attrs={"seed": int(seed)},
        lazy=lazy,
    )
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
        path = write_netcdf(out_ds, output, compress=compress)
    return {"output": str(path), "kind": kind, "n_frames": n_frames}
