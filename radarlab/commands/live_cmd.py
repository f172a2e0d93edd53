"""``radarlab live``, ``radarlab replay`` and ``radarlab steps``: the live chamber monitor, the
DCA1000 stream replayed on loopback, and the activation steps of a recording found offline.

See :mod:`analyses.live`, :mod:`ingest.replay` and :mod:`analyses.changepoints`.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import click

from radarlab.commands.common import emit_json, json_option, output_path
from radarlab.errors import InputError

__all__ = ["live", "replay", "steps"]


def _address(text: str, default_port: int, what: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep:
        return text, default_port
    try:
        return host, int(port)
    except ValueError:
        raise InputError(f"{what} {text!r} is not HOST or HOST:PORT") from None


@click.command("live")
@click.option(
    "--config",
    "config_path",
    required=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="The radar's waveform configuration (SDK .cfg, Studio .lua or .json).",
)
@click.option(
    "-o",
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    callback=output_path,
    help="Session folder.",
)
@click.option(
    "--dca",
    default=None,
    metavar="ADDR[:PORT]",
    help="Configure the DCA1000 at ADDR (config port 4096) and start/stop its recording.",
)
@click.option(
    "--bind",
    default="127.0.0.1",
    show_default=True,
    help="Interface to receive on (the card sends to 192.168.33.30 on a real set-up).",
)
@click.option("--port", type=click.IntRange(0, 65535), default=4098, show_default=True, help="UDP data port.")
@click.option(
    "--radar-port",
    default=None,
    metavar="DEVICE",
    help="The radar's CLI serial port: send the .cfg, then sensorStart.",
)
@click.option("--serve", is_flag=True, help="Serve the live web viewer on 127.0.0.1.")
@click.option(
    "--rrd",
    "rrd_path",
    type=click.Path(dir_okay=False, path_type=Path),
    callback=output_path,
    default=None,
    help="Write the live .rrd.",
)
@click.option("--duration", "duration_s", type=float, default=None, help="Stop after S seconds.")
@click.option(
    "--idle-stop", "idle_stop_s", type=float, default=None, help="Stop S seconds after the stream goes quiet."
)
@click.option(
    "--setup",
    type=click.Path(exists=True, path_type=Path),
    default=None,
    help="session.toml of the set-up (targets, interferers, layout) the session takes.",
)
@click.option(
    "--marks",
    "marks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="A marks file read as it grows ('[FRAME] on K', '[FRAME] off K', '[FRAME] alloff').",
)
@click.option("--keys/--no-keys", default=True, show_default=True, help="Marks by key press (1-9, n, 0).")
@click.option(
    "--max-lag", "max_lag_frames", type=click.IntRange(min=0), default=8, show_default=True,
    help="Frames the chain may fall behind; past that it processes the newest this many, skipping older.",
)  # fmt: skip
@json_option
def live(
    config_path: Path,
    out_dir: Path,
    dca: str | None,
    bind: str,
    port: int,
    radar_port: str | None,
    serve: bool,
    rrd_path: Path | None,
    duration_s: float | None,
    idle_stop_s: float | None,
    setup: Path | None,
    marks_file: Path | None,
    keys: bool,
    max_lag_frames: int,
    as_json: bool,
) -> None:
    """Receive a DCA1000 stream into a session folder while the chain, the rerun viewer and the
    step detector follow it live; Ctrl-C or SIGTERM ends it cleanly."""
    from analyses.live import LiveConfig, LiveMonitor

    cfg = LiveConfig(
        config=config_path,
        out_dir=out_dir,
        host=bind,
        port=port,
        duration_s=duration_s,
        idle_stop_s=idle_stop_s,
        rrd=rrd_path,
        serve=serve,
        setup=setup,
        marks_file=marks_file,
        keys=keys,
        max_lag_frames=max_lag_frames,
        dca_address=_address(dca, 4096, "--dca") if dca else None,
        dca_bind=(bind, 0),
        radar_port=radar_port,
    )
    mon = LiveMonitor(cfg, echo=lambda s: click.echo(s, err=True))
    host, bound = mon.start()
    click.echo(
        f"receiving on udp {host}:{bound}; marks: keys 1-9 = interferer on, n = next on, 0 = all off; "
        "Ctrl-C to end",
        err=True,
    )
    summary = mon.run()
    click.echo(summary.describe(), err=True)
    for text in summary.messages[-3:]:
        click.echo(text, err=True)
    if as_json:
        emit_json(
            {
                "session": str(out_dir),
                "frames_received": summary.frames_received,
                "frames_processed": summary.frames_processed,
                "frames_skipped": summary.frames_skipped,
                "packets": summary.packets,
                "lost_packets": summary.lost_packets,
                "chain_frames_per_s": summary.chain_frames_per_s,
                "frame_rate_hz": summary.frame_rate_hz,
                "stopped_by": summary.stopped_by,
                "partial": summary.partial,
                "steps": summary.steps,
                "detected": summary.proposals,
            }
        )


def _parse_rate(text: str) -> float | None:
    t = text.strip().lower()
    if t in ("max", "inf", "0"):
        return None
    try:
        value = float(t[1:] if t.startswith("x") else t)
    except ValueError:
        raise InputError(
            f"--rate {text!r} is not x<factor> or max", fix="e.g. --rate x1, --rate x4, --rate max"
        ) from None
    if value <= 0:
        raise InputError(f"--rate {text!r} must be positive")
    return value


@click.command("replay")
@click.argument("capture", type=click.Path(exists=True, path_type=Path))
@click.option("--to", "destination", default="127.0.0.1:4098", show_default=True, help="Loopback HOST:PORT.")
@click.option(
    "--rate", "rate_text", default="x1", show_default=True, help="x<factor> of the real rate, or max."
)
@click.option("--drop", "drop_p", type=float, default=0.0, show_default=True, help="Lose each packet with P.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the losses.")
@click.option(
    "--config",
    "config_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Waveform configuration (for the real rate; found beside the capture when there is one).",
)
@json_option
def replay(
    capture: Path,
    destination: str,
    rate_text: str,
    drop_p: float,
    seed: int,
    config_path: Path | None,
    as_json: bool,
) -> None:
    """Play CAPTURE (DCA1000 .bin, .pcap/.pcapng, or a session of one) as DCA1000 packets."""
    from ingest.replay import load_replay_source, parse_destination
    from ingest.replay import replay as send

    dest = parse_destination(destination)
    rate = _parse_rate(rate_text)
    source = load_replay_source(capture, config=config_path)
    try:
        rep = send(source, dest, rate=rate, drop_p=drop_p, seed=seed)
    except KeyboardInterrupt:
        click.echo("replay interrupted", err=True)
        raise SystemExit(130) from None
    click.echo(
        f"{capture}: sent {rep.sent} of {source.n_packets} packets ({len(rep.dropped)} dropped) to "
        f"{dest[0]}:{dest[1]} in {rep.elapsed_s:.2f} s "
        f"({rep.payload_rate_bytes_per_s / 1e6:.1f} MB/s payload)",
        err=True,
    )
    if as_json:
        emit_json(
            {
                "packets": source.n_packets,
                "sent": rep.sent,
                "dropped": len(rep.dropped),
                "elapsed_s": rep.elapsed_s,
                "payload_bytes_per_s": rep.payload_rate_bytes_per_s,
            }
        )


@click.command("steps")
@click.argument("recording", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--config",
    "config_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Waveform configuration file (SDK .cfg, Studio .lua or .json).",
)
@click.option("--min-step-db", type=float, default=0.5, show_default=True, help="Smallest step kept, dB.")
@click.option(
    "--min-frames", type=click.IntRange(min=1), default=10, show_default=True, help="Shortest level, frames."
)
@json_option
def steps(
    recording: Path, config_path: Path | None, min_step_db: float, min_frames: int, as_json: bool
) -> None:
    """Activation steps proposed from the noise floor and the interference bursts of RECORDING
    (for recordings made without a log); with a session's own plan, which of its steps change
    the data at all and whether each was found."""
    from analyses.changepoints import plan_visibility, recording_evidence, steps_of_recording
    from ingest.manifest import is_session, load_session
    from ingest.recording import open_recording

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(recording, config=config_path)
    if "adc" not in ds:
        raise InputError(
            "steps needs ADC data (a detection log has no noise floor per frame)", path=recording
        )
    session = load_session(recording) if is_session(recording) else None
    targets = [t.range_m for t in session.targets] if session is not None else None
    floor, bursts = recording_evidence(ds, target_ranges_m=targets)
    found = steps_of_recording(floor, bursts, min_step_db=min_step_db, min_frames=min_frames)
    plan = []
    if session is not None:
        plan = [
            {"start_frame": s.start_frame, "active": list(s.active)}
            for s in session.activation
            if s.start_frame is not None
        ]
    checked = []
    if len(plan) > 1:
        checked = plan_visibility(
            floor,
            [p["start_frame"] for p in plan],
            bursts=bursts,
            detected=found,
            min_step_db=min_step_db,
            min_frames=min_frames,
        )
    n_visible = sum(c["visible"] for c in checked)
    if as_json:
        emit_json(
            {
                "recording": str(recording),
                "detected": found,
                "plan": plan,
                "plan_steps": checked,
                "plan_steps_visible": n_visible,
            }
        )
        return
    click.echo(
        f"{recording}: {len(found)} step(s) proposed from the noise floor and the bursts "
        f"({ds.sizes['frame']} frames)"
    )
    for s in found:
        extra = f", {s['hit_fraction']:.0%} of frames hit" if s["hit_fraction"] is not None else ""
        click.echo(
            f"  frame {s['start_frame']:>6}: {s['kind']:<10} {s['delta_db']:+.2f} dB -> "
            f"{s['level_db']:.2f} dB{extra}"
        )
    if checked:
        click.echo(
            f"the session's plan: {len(checked)} step(s) after the first; {n_visible} change the data "
            "(floor level, or the fraction of frames with collisions at G >= 9), the others leave it "
            "as it was and no detector can find them:"
        )
        for c in checked:
            if c["visible"]:
                found_text = (
                    f"found at frame {c['found_frame']} ({c['lag_frames']:+d} from the plan)"
                    if c["found_frame"] is not None
                    else "NOT found"
                )
                what = (
                    f"collisions {c['hit_fraction_before']:.0%} -> {c['hit_fraction']:.0%} of frames, "
                    f"G = {c['g']:.1f}, first at frame {c['evidence_frame']}"
                    if c["evidence"] == "collisions"
                    else f"level {c['level_delta_db']:+.2f} dB ({c['level_z']:.1f} SE)"
                )
                click.echo(f"  frame {c['start_frame']:>6}: changes the data ({what}); {found_text}")
            else:
                click.echo(
                    f"  frame {c['start_frame']:>6}: no change in the data (level "
                    f"{c['level_delta_db']:+.2f} dB, {c['level_z']:.1f} SE; collisions "
                    f"{c['hit_fraction_before']:.0%} -> {c['hit_fraction']:.0%} of frames, G = {c['g']:.1f})"
                )
    elif plan:
        click.echo(
            "the session's plan: "
            + ", ".join(f"frame {p['start_frame']}: {len(p['active'])} on" for p in plan)
        )
