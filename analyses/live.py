"""The live chamber monitor: DCA1000 stream -> capture on disk, the chain on every frame, the
rerun viewer, activation marks and detected steps -> a complete session folder.

:class:`LiveMonitor` binds the receiver (:class:`ingest.dca1000_udp.DcaReceiver`), then
:meth:`LiveMonitor.run` takes each frame as soon as the stream holds all its bytes (frames are
cut from the byte count; a frame is taken once the stream has run ``reorder_bytes`` past it,
so a late packet still lands first), decodes it, marks the chirps that lost packets touched
invalid, runs :func:`radarlab.chain.pipeline.process` on it and logs to rerun:

``series/db/noise_floor``, ``series/db/noise_floor_step``, ``series/db/snr/<target>``,
``series/count/detections``, ``series/count/invalid_chirps``, ``series/count/burst_samples``
    per processed frame (timelines ``frame`` and ``time``; ``noise_floor_step``: the running
    power mean of the floor over the current marked step, frames with lost chirps left out;
    burst samples: what the chain's burst detector marked, the collision evidence of the step
    detector); every dB series is named with what its dB are re;
``frame/range_doppler`` (``/image``, ``/detections``, ``/axes``, ``/reference``)
    the range–Doppler map in physical coordinates (x range m, y velocity m/s) with the CFAR
    detections at their (range, velocity), by :func:`radarlab.viz.rerun.log_range_doppler`;
    colour limits floor - 5 .. floor + 55 dB from the first frame with every chirp, then fixed,
    so the placement (transform, colours, axes) is logged once;
``frame/range_profile/plot/{zero_doppler,doppler_mean,noise_floor}``
    the range profile against range (m, dB) by :func:`radarlab.viz.rerun.log_range_profile`:
    the zero-Doppler cut with the frame's floor, and the power mean over Doppler;
``data/range_doppler_db``
    the range–Doppler map as a tensor (dB, dims doppler, range);
``status``
    the operator's marks and the monitor's own messages (e.g. when the chain falls behind).

The blueprint (:func:`live_blueprint`) shows the map and the profile as 2-D views with those
origins, the series below and the messages beside.

The frames waiting are processed in one call of the chain (its set-up cost is per call).
When more than ``max_lag_frames`` frames wait, it processes only the newest
``max_lag_frames`` and skips the older ones, and says so on the console and in ``status``;
the capture on disk is complete regardless.

Marks: a key press (``1``..``9``: interferer k on; ``n``: the next interferer on; ``0``: all
off) or a line in a marks file (``[FRAME] on K [K ...]``, ``[FRAME] off K``, ``[FRAME] alloff``;
without FRAME, the frame being received when the line is read). The change-point detector
(:mod:`analyses.changepoints`) runs on the floor of the frames with every chirp received and
on the burst detector's per-frame counts (:func:`radarlab.chain.bursts.detect_bursts`).

At the end (stream ended, duration reached, Ctrl-C/SIGTERM/SIGHUP, full disk) the receiver is
stopped, the sidecar written, and the session folder completed: ``session.toml`` (recording,
waveform file, layout, the set-up copied from ``setup`` and the activation plan: the marks,
or the detected steps where nothing was marked), the waveform file, the capture
``adc_data_Raw_0.bin`` with ``adc_data_Raw_0.lost.json``, and ``activation.json`` with every
step's source (``marked`` / ``detected``), the detector's proposals and the run's numbers.

Over 500 lines because the live loop, marks, rerun logging and session finalisation share the
monitor's state.
"""

from __future__ import annotations

import bisect
import contextlib
import json
import math
import re
import shutil
import signal
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyses.changepoints import detect_steps
from ingest.adclayout import decode_chirps
from ingest.dca1000 import resolve_waveform_layout
from ingest.dca1000_udp import LOOPBACK, DcaReceiver, RawCaptureWriter, chirp_valid, sidecar_path
from radarlab.chain.bursts import detect_bursts
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.chain.result import DB_REFERENCES
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.io import atomic_path

__all__ = [
    "LiveConfig",
    "LiveMonitor",
    "LiveSummary",
    "Mark",
    "activation_plan",
    "frames_to_process",
    "parse_mark",
]

CAPTURE_NAME = "adc_data_Raw_0.bin"


# --- marks -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Mark:
    """An operator's mark: from ``frame`` on, interferers ``on`` are switched on and ``off``
    off (``all_off``: every one off)."""

    frame: int
    on: tuple[int, ...] = ()
    off: tuple[int, ...] = ()
    all_off: bool = False


_MARK_RE = re.compile(r"^\s*(?:(\d+)\s+)?(on|off|alloff)\b\s*([\d\s,]*)$", re.IGNORECASE)


def parse_mark(line: str, current_frame: int, *, path: Path | None = None, line_no: int = 0) -> Mark | None:
    """One marks-file line -> :class:`Mark` (None for blank lines and ``#`` comments)."""
    text = line.split("#", 1)[0].strip()
    if not text:
        return None
    m = _MARK_RE.match(text)
    if m is None:
        raise InputError(
            f"line {line_no}: {line.strip()!r} is not a mark",
            path=path,
            fix="write '[FRAME] on K [K ...]', '[FRAME] off K' or '[FRAME] alloff'",
        )
    frame = int(m.group(1)) if m.group(1) else int(current_frame)
    ids = tuple(int(v) for v in re.split(r"[\s,]+", m.group(3).strip()) if v)
    kind = m.group(2).lower()
    if kind != "alloff" and not ids:
        raise InputError(f"line {line_no}: {line.strip()!r} names no interferer", path=path)
    if kind == "on":
        return Mark(frame, on=ids)
    if kind == "off":
        return Mark(frame, off=ids)
    return Mark(frame, all_off=True)


def key_mark(key: str, current_frame: int, active: Sequence[int]) -> Mark | None:
    """A key press -> :class:`Mark`: ``1``..``9`` interferer k on, ``n`` the next, ``0`` all off."""
    if key in "123456789" and key:
        return Mark(current_frame, on=(int(key),))
    if key.lower() == "n":
        return Mark(current_frame, on=(max(active, default=0) + 1,))
    if key == "0":
        return Mark(current_frame, all_off=True)
    return None


def activation_plan(marks: Sequence[Mark]) -> list[dict[str, Any]]:
    """The steps the marks make, in frame order: ``start_frame``, ``active`` (sorted ids),
    ``source = "marked"``; marks on the same frame are one step."""
    active: set[int] = set()
    steps: list[dict[str, Any]] = []
    for mk in sorted(marks, key=lambda m: m.frame):
        if mk.all_off:
            active = set()
        active |= set(mk.on)
        active -= set(mk.off)
        step = {"start_frame": int(mk.frame), "active": sorted(active), "source": "marked"}
        if steps and steps[-1]["start_frame"] == mk.frame:
            steps[-1] = step
        else:
            steps.append(step)
    return steps


def detected_plan(proposals: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Steps from the detector alone: each rise switches one more interferer on, each fall one
    off (the operator switches them one by one); ``source = "detected"``."""
    n = 0
    out = []
    for p in proposals:
        n = n + 1 if p["delta_db"] > 0 else max(0, n - 1)
        out.append(
            {"start_frame": int(p["start_frame"]), "active": list(range(1, n + 1)), "source": "detected"}
        )
    return out


class MarksFile:
    """A marks file read as it grows (the lines appended since the last poll)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._offset = 0
        self._line_no = 0

    def poll(self, current_frame: int) -> list[Mark]:
        """Marks in the lines added since the last call (a line without its newline waits)."""
        if not self.path.is_file():
            return []
        with open(self.path, "rb") as fh:
            fh.seek(self._offset)
            data = fh.read(1 << 20)
        text = data.decode("utf-8", "replace")
        if "\n" not in text:
            return []
        whole = text[: text.rindex("\n") + 1]
        self._offset += len(whole.encode("utf-8"))
        out = []
        for line in whole.splitlines():
            self._line_no += 1
            mk = parse_mark(line, current_frame, path=self.path, line_no=self._line_no)
            if mk is not None:
                out.append(mk)
        return out


class KeyReader:
    """Key presses from a terminal in a thread (cbreak mode, restored at the end); every read
    waits at most 0.1 s so the thread ends promptly."""

    def __init__(self, stream: Any = None):
        self.stream = stream if stream is not None else sys.stdin
        self.keys: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: Any = None

    def start(self) -> KeyReader:
        """Start reading (does nothing when the stream is not a terminal)."""
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):
            return self
        import os

        if not os.isatty(fd):
            return self
        import termios
        import tty

        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        self._thread = threading.Thread(target=self._run, args=(fd,), name="radarlab-keys", daemon=True)
        self._thread.start()
        return self

    def _run(self, fd: int) -> None:
        import os
        import select

        while not self._stop.is_set():
            r, _, _ = select.select([fd], [], [], 0.1)
            if r:
                ch = os.read(fd, 1).decode("utf-8", "replace")
                with self._lock:
                    self.keys.append(ch)

    def take(self) -> list[str]:
        """The keys pressed since the last call."""
        with self._lock:
            out, self.keys = self.keys, []
        return out

    def stop(self) -> None:
        """Stop the thread and restore the terminal."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
        if self._saved is not None:
            import termios

            with contextlib.suppress(Exception):
                termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None


# --- scheduling ------------------------------------------------------------------------------
def frames_to_process(next_frame: int, ready: int, max_lag_frames: int) -> tuple[list[int], int]:
    """Which of the ready frames ``next_frame..ready-1`` to process now (one batch), and how
    many are skipped: all of them while at most ``max_lag_frames`` wait, else the newest
    ``max_lag_frames`` (at least one), the older ones skipped."""
    waiting = ready - next_frame
    if waiting <= 0:
        return [], 0
    if waiting <= max_lag_frames:
        return list(range(next_frame, ready)), 0
    keep = max(1, max_lag_frames)
    return list(range(ready - keep, ready)), waiting - keep


# --- the viewer's layout ----------------------------------------------------------------------
def live_blueprint() -> Any:
    """The live viewer's layout: the current frame's range–Doppler map (``/frame/range_doppler``,
    x range m, y velocity m/s) and range profile (``/frame/range_profile``, x range m, y power
    dB) as the 2-D views :func:`radarlab.viz.rerun.log_range_doppler` / ``log_range_profile``
    place them in, the dB and count series below, the monitor's messages beside."""
    import rerun.blueprint as rrb

    ref = DB_REFERENCES["range_doppler"].split(" (")[0]
    frame = rrb.Horizontal(
        rrb.Spatial2DView(
            name="range–Doppler, current frame: x range (m), y velocity (m/s, + receding)",
            origin="/frame/range_doppler",
        ),
        rrb.Spatial2DView(
            name=f"range profile, current frame: x range (m), y power ({ref})", origin="/frame/range_profile"
        ),
        column_shares=[3, 2],
    )
    series = rrb.Horizontal(
        rrb.TimeSeriesView(
            name=f"noise floor ({DB_REFERENCES['noise_floor_db']}) and reference SNR (dB re the floor)",
            origin="/series/db",
        ),
        rrb.TimeSeriesView(
            name="detections, invalid chirps, burst samples per frame", origin="/series/count"
        ),
        column_shares=[2, 1],
    )
    side = rrb.Vertical(
        rrb.TextLogView(name="marks and status", origin="/status"),
        rrb.TextDocumentView(name="about this run", origin="/info"),
        row_shares=[3, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(frame, series, row_shares=[3, 2]), side, column_shares=[3, 1]),
        collapse_panels=True,
    )


# --- the monitor -----------------------------------------------------------------------------
@dataclass
class LiveConfig:
    """Settings of a live run. ``config``: the waveform configuration (SDK .cfg, Studio
    .lua/.json); ``out_dir``: the session folder made; ``host``/``port``: where to receive
    (127.0.0.1 unless the card's interface is named); ``duration_s``: stop after that long;
    ``idle_stop_s``: stop that long after the stream goes quiet; ``rrd``: write the rerun
    recording there; ``serve``: serve the web viewer on 127.0.0.1; ``setup``: a session.toml
    whose set-up (targets, interferers, receiver, environment) the session takes;
    ``marks_file``/``keys``: where marks come from; ``layout``: the ``[recording.layout]``
    options (default: the set-up's); ``target_ranges_m``: reference targets
    (default: the setup's); ``reorder_bytes``: how far the stream must run past a frame
    before it is taken (late packets)."""

    config: Path
    out_dir: Path
    host: str = LOOPBACK
    port: int = 4098
    duration_s: float | None = None
    idle_stop_s: float | None = None
    rrd: Path | None = None
    serve: bool = False
    setup: Path | None = None
    marks_file: Path | None = None
    keys: bool = False
    layout: Mapping[str, Any] = field(default_factory=dict)
    chain: ChainConfig = field(default_factory=ChainConfig)
    target_ranges_m: tuple[float, ...] | None = None
    max_lag_frames: int = 8
    reorder_bytes: int = 64 * 1456
    rollover_bytes: int | None = None
    quota_bytes: int | None = None
    name: str | None = None
    dca_address: tuple[str, int] | None = None
    dca_bind: tuple[str, int] = (LOOPBACK, 0)
    radar_port: str | None = None
    radar_baud: int = 115200


@dataclass
class LiveSummary:
    """What a run did: frames received and processed, skips, losses, why it stopped."""

    out_dir: Path
    frames_received: int = 0
    frames_processed: int = 0
    frames_skipped: int = 0
    frames_with_lost_chirps: int = 0
    packets: int = 0
    lost_packets: int = 0
    stopped_by: str = ""
    partial: bool = False
    chain_frames_per_s: float = float("nan")
    frame_rate_hz: float = float("nan")
    steps: list[dict[str, Any]] = field(default_factory=list)
    proposals: list[dict[str, Any]] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """One paragraph for the console."""
        rate = f"{self.chain_frames_per_s:.1f}" if math.isfinite(self.chain_frames_per_s) else "n/a"
        text = (
            f"{self.out_dir}: {self.frames_received} frames received, {self.frames_processed} processed "
            f"(chain {rate} frames/s, radar {self.frame_rate_hz:g} frames/s), "
            f"{self.frames_skipped} skipped by the chain, {self.packets} packets, "
            f"{self.lost_packets} lost, {self.frames_with_lost_chirps} frames with lost chirps; "
            f"stopped by {self.stopped_by}"
        )
        if self.partial:
            text += "; the session is PARTIAL (see adc_data_Raw_0.lost.json)"
        return text


def _load_setup(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    p = Path(path)
    if p.is_dir():
        p = p / "session.toml"
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("no such set-up file", path=p, fix="pass --setup SESSION.toml") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"not valid TOML ({err})", path=p) from None


class LiveMonitor:
    """One live run (see the module docstring): :meth:`start`, then :meth:`run` (blocks until
    the run ends), which finalises the session folder."""

    def __init__(self, cfg: LiveConfig, *, echo: Callable[[str], None] | None = None):
        self.cfg = cfg
        self.echo = echo or (lambda s: print(s, file=sys.stderr))
        self.config = Path(cfg.config)
        if not self.config.is_file():
            raise InputError("no such waveform configuration", path=self.config)
        self.setup = _load_setup(cfg.setup)
        # the layout given, else the set-up's [recording.layout]
        self.layout_options = dict(cfg.layout) or dict(
            self.setup.get("recording", {}).get("layout", {}) or {}
        )
        self.waveform, self.layout, _ = resolve_waveform_layout(
            self.config, None, self.config, {"layout": self.layout_options}
        )
        self.chirp_bytes = self.layout.chirp_bytes(self.waveform.n_samples)
        self.frame_bytes = self.chirp_bytes * self.waveform.n_chirps
        targets = self.setup.get("targets", [])
        self.target_ranges_m = (
            tuple(cfg.target_ranges_m)
            if cfg.target_ranges_m is not None
            else tuple(float(t["range_m"]) for t in targets if "range_m" in t)
        )
        self.target_names = [str(t.get("name", f"target{i}")) for i, t in enumerate(targets)]
        if len(self.target_names) != len(self.target_ranges_m):
            self.target_names = [f"{r:g}m" for r in self.target_ranges_m]
        self.out_dir = Path(cfg.out_dir)
        self.summary = LiveSummary(self.out_dir, frame_rate_hz=float(self.waveform.frame_rate_hz))
        self.marks: list[Mark] = []
        self.floors: dict[int, float] = {}
        self.bursts: dict[int, int] = {}
        self.receiver: DcaReceiver | None = None
        self.rec: Any = None
        self._rrd_tmp: Path | None = None
        self._served: Any = None
        self._stop = threading.Event()
        # rerun: the placement logged last (bins, colour limits) and the step floor's state
        self._limits_db: tuple[float, float] | None = None
        self._placed: Any = None
        self._plan_marks = -1
        self._step_starts: list[int] = []
        self._step_start = -1
        self._step_sum_lin = 0.0
        self._step_n = 0

    # set-up ---------------------------------------------------------------------------------
    def start(self) -> tuple[str, int]:
        """Create the session folder, bind the receiver and open the viewer; returns the
        (host, port) the receiver listens on."""
        if (self.out_dir / "session.toml").exists():
            raise InputError(
                "the output folder already holds a session",
                path=self.out_dir,
                fix="choose a new -o SESSION_DIR",
            )
        self.out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.out_dir / self.config.name) as tmp:
            shutil.copyfile(self.config, tmp)
        writer = RawCaptureWriter(
            self.out_dir / CAPTURE_NAME,
            rollover_bytes=self.cfg.rollover_bytes,
            quota_bytes=self.cfg.quota_bytes,
        )
        self.receiver = DcaReceiver(
            writer,
            host=self.cfg.host,
            port=self.cfg.port,
            idle_stop_s=self.cfg.idle_stop_s,
            duration_s=self.cfg.duration_s,
        )
        try:
            self._open_rerun()
        except BaseException:
            self.receiver.stop()
            if self._served is not None:  # the server started, connecting to it failed
                self._served.stop()
            raise
        self.receiver.start()
        try:
            self._start_hardware()
        except BaseException:
            self.receiver.stop()
            self._stop_hardware()
            self._close_rerun()
            raise
        return self.receiver.address

    def _start_hardware(self) -> None:
        """Configure the card and the radar (when asked), then start recording and chirping."""
        self._dca = self._radar = None
        if self.cfg.dca_address is not None:
            from ingest.dca1000_control import DcaControl

            self._dca = DcaControl(self.cfg.dca_address, bind=self.cfg.dca_bind)
            version = self._dca.configure()
            self.summary.messages.append(f"DCA1000 FPGA version 0x{version:04x} configured")
        if self.cfg.radar_port is not None:
            from ingest.radar_serial import RadarCli

            self._radar = RadarCli(self.cfg.radar_port, baud_rate=self.cfg.radar_baud)
            self._radar.configure(self.config)
        if self._dca is not None:
            self._dca.start_record()
        if self._radar is not None:
            self._radar.start()

    def _stop_hardware(self) -> None:
        """sensorStop, RECORD_STOP (errors reported, never raised: the session still ends)."""
        for dev, action in (
            (getattr(self, "_radar", None), "stop"),
            (getattr(self, "_dca", None), "stop_record"),
        ):
            if dev is None:
                continue
            try:
                getattr(dev, action)()
            except (InputError, OSError) as err:
                self.summary.messages.append(f"at the end: {err}")
            finally:
                with contextlib.suppress(Exception):
                    dev.close()
        self._dca = self._radar = None

    def _open_rerun(self) -> None:
        if self.cfg.rrd is None and not self.cfg.serve:
            return
        import rerun as rr

        from radarlab.viz.rerun import APPLICATION_ID

        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"live-{self.out_dir.name}")
        if self.cfg.rrd is not None:
            target = Path(self.cfg.rrd)
            target.parent.mkdir(parents=True, exist_ok=True)
            self._rrd_tmp = target.with_name(f".{target.name}.part")
            self.rec.save(str(self._rrd_tmp))
        if self.cfg.serve:
            from radarlab.viz.viewer import serve_live

            # the viewer's hardened server: 127.0.0.1 only, dies with radarlab (even by SIGKILL)
            self._served = serve_live()
            self.rec.connect_grpc(self._served.grpc_url)
            self.echo(f"live viewer: {self._served.url}")
        self.rec.log(
            "info",
            rr.TextDocument(
                f"radarlab live: {self.config.name}, {self.waveform.frame_rate_hz:g} frames/s, "
                f"{self.frame_bytes} bytes per frame; series per processed frame"
            ),
            static=True,
        )
        ref = DB_REFERENCES["noise_floor_db"]
        self.rec.log(
            "series/db/noise_floor",
            rr.SeriesLines(colors=[[255, 120, 0]], names=f"noise floor per frame ({ref})", widths=2),
            static=True,
        )
        self.rec.log(
            "series/db/noise_floor_step",
            rr.SeriesLines(
                colors=[[255, 200, 0]],
                names=f"noise floor, running power mean over the current step ({ref})",
                widths=3,
            ),
            static=True,
        )
        self.rec.send_blueprint(live_blueprint())

    # the loop -------------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask :meth:`run` to finish (thread-safe; what SIGTERM does)."""
        self._stop.set()

    def run(self) -> LiveSummary:
        """Process frames until the run ends, then finalise; always leaves no thread running."""
        assert self.receiver is not None, "call start() first"
        rx = self.receiver
        marks_file = MarksFile(self.cfg.marks_file) if self.cfg.marks_file else None
        keys = KeyReader().start() if self.cfg.keys else None
        previous: dict[int, Any] = {}
        hup: list[int] = []

        def on_signal(signum: int, _frame: Any) -> None:
            if signum == signal.SIGHUP:
                hup.append(signum)
            self._stop.set()

        if threading.current_thread() is threading.main_thread():
            # SIGTERM and SIGHUP (the terminal closed) end the run as Ctrl-C does
            for sig in (signal.SIGTERM, signal.SIGHUP):
                previous[sig] = signal.signal(sig, on_signal)
        next_frame = 0
        t_chain = 0.0
        try:
            while True:
                if self._stop.is_set():
                    self.summary.stopped_by = "SIGHUP" if hup else "SIGTERM / stop request"
                    break
                end, holes = rx.snapshot()
                live = rx.running
                ready = max(0, end - (self.cfg.reorder_bytes if live else 0)) // self.frame_bytes
                self._poll_marks(marks_file, keys, end // self.frame_bytes)
                todo, skipped = frames_to_process(next_frame, ready, self.cfg.max_lag_frames)
                if not todo:
                    if not live:
                        break
                    rx.wait(0.01)
                    continue
                if skipped:
                    self.summary.frames_skipped += skipped
                    self._say(
                        f"chain behind by {skipped + len(todo)} frames: skipping {skipped}, processing "
                        f"frames {todo[0]}..{todo[-1]} (the capture keeps every frame)"
                    )
                t = time.perf_counter()
                self._process_frames(todo, holes)
                t_chain += time.perf_counter() - t
                next_frame = todo[-1] + 1
        except KeyboardInterrupt:
            self.summary.stopped_by = "Ctrl-C"
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)
            if keys is not None:
                keys.stop()
            self._stop_hardware()
            status = rx.stop()
            if marks_file is not None:
                with contextlib.suppress(InputError):
                    self._poll_marks(marks_file, None, rx.ledger.end // self.frame_bytes)
            self.summary.stopped_by = self.summary.stopped_by or status.stopped_by
            if status.error:
                self.summary.messages.append(f"receiver error: {status.error}")
            self.summary.frames_processed = len(self.floors)
            if t_chain > 0:
                self.summary.chain_frames_per_s = self.summary.frames_processed / t_chain
            self._finalise()
        return self.summary

    def _say(self, text: str) -> None:
        self.summary.messages.append(text)
        self.echo(text)
        if self.rec is not None:
            import rerun as rr

            self.rec.log("status", rr.TextLog(text))

    def _poll_marks(self, marks_file: MarksFile | None, keys: KeyReader | None, frame: int) -> None:
        new: list[Mark] = []
        if marks_file is not None:
            new += marks_file.poll(frame)
        if keys is not None:
            for k in keys.take():
                active = activation_plan(self.marks + new)[-1]["active"] if (self.marks or new) else []
                mk = key_mark(k, frame, active)
                if mk is not None:
                    new.append(mk)
        for mk in new:
            self.marks.append(mk)
            text = f"mark at frame {mk.frame}: " + (
                "all off"
                if mk.all_off
                else " ".join([f"on {list(mk.on)}"] * bool(mk.on) + [f"off {list(mk.off)}"] * bool(mk.off))
            )
            self._say(text)

    def _process_frames(self, frames: list[int], holes: list[tuple[int, int]]) -> None:
        """Run the chain once on consecutive frames (one call amortises its set-up), then
        record and log each frame."""
        assert self.receiver is not None
        f0, n = frames[0], len(frames)
        raw = self.receiver.read(f0 * self.frame_bytes, (f0 + n) * self.frame_bytes)
        words = raw.view(np.int16).reshape(n * self.waveform.n_chirps, -1)
        cube = decode_chirps(words, self.layout, self.waveform.n_samples)
        n_tx = self.waveform.n_tx
        cube = cube.reshape(
            n, self.waveform.n_chirps // n_tx, n_tx * self.layout.n_rx, self.waveform.n_samples
        )
        valid = chirp_valid(holes, f0, n, self.frame_bytes, self.chirp_bytes, n_tx)
        ds = adc_dataset(
            cube,
            self.waveform,
            frame=frames,
            valid=valid,
            tx=np.repeat(np.asarray(self.layout.tx_order), self.layout.n_rx),
            rx=np.tile(np.asarray(self.layout.rx_mask), n_tx),
            format="dca1000",
        )
        tree = process(
            ds, self.cfg.chain, target_ranges_m=self.target_ranges_m or None, keep_range_profile=False
        )
        res, det = tree["maps"].to_dataset(), tree["detections"].to_dataset()
        floors = np.asarray(res["noise_floor_db"].values, dtype=float)
        # per-chirp collision evidence for the step detector (the burst detector, ~2 ms a frame)
        mask = detect_bursts(ds)
        burst_counts = np.asarray(mask.sum(dim=[d for d in mask.dims if d != "frame"]).values)
        # the arrays the logging reads, taken out of the datasets once per batch, not per frame
        logged = self._batch_arrays(res, det) if self.rec is not None else {}
        for i, f in enumerate(frames):
            whole = bool(valid[i].all())
            if not whole:
                self.summary.frames_with_lost_chirps += 1
            # the detector sees only frames with every chirp (zero-filled chirps pull the floor down)
            self.floors[f] = float(floors[i]) if whole else float("nan")
            self.bursts[f] = int(burst_counts[i])
            if self.rec is not None:
                self._log_frame(f, i, logged, valid[i], int(burst_counts[i]))

    @staticmethod
    def _batch_arrays(res: Any, det: Any) -> dict[str, Any]:
        """The chain's maps ``res`` and detections ``det`` of a batch as numpy arrays."""
        out = {
            "noise_floor_db": np.asarray(res["noise_floor_db"].values, dtype=float),
            "range_doppler": np.asarray(res["range_doppler"].values),  # (frame, doppler, range) dB
            "range_m": np.asarray(res["range_m"].values, dtype=np.float64),
            "velocity_mps": np.asarray(res["velocity_mps"].values, dtype=np.float64),
            "detection_frame": np.asarray(det["detection_frame"].values),
        }
        if "reference_snr_db" in res:
            out["reference_snr_db"] = np.asarray(res["reference_snr_db"].values, dtype=float)
        for k in ("range_m", "velocity_mps", "snr_db"):
            out[f"det_{k}"] = np.asarray(det[k].values)
        return out

    def _log_frame(self, f: int, i: int, a: dict[str, Any], valid: np.ndarray, burst_samples: int) -> None:
        """Log frame ``f`` (position ``i`` of the batch's arrays ``a``, :meth:`_batch_arrays`) to rerun."""
        import rerun as rr

        from radarlab.viz.rerun import log_range_doppler, log_range_profile, range_profiles

        rec = self.rec
        rec.set_time("frame", sequence=int(f))
        rec.set_time("time", duration=float(f) / float(self.waveform.frame_rate_hz))
        floor = float(a["noise_floor_db"][i])
        rec.log("series/db/noise_floor", rr.Scalars(floor))
        step_db = self._step_floor(f)
        if math.isfinite(step_db):
            rec.log("series/db/noise_floor_step", rr.Scalars(step_db))
        if "reference_snr_db" in a:
            for name, v in zip(self.target_names, a["reference_snr_db"][i]):
                rec.log(f"series/db/snr/{re.sub(r'[^A-Za-z0-9_-]', '_', name)}", rr.Scalars(float(v)))
        mine = a["detection_frame"] == f
        rec.log("series/count/detections", rr.Scalars(int(mine.sum())))
        rec.log("series/count/invalid_chirps", rr.Scalars(int((~valid).sum())))
        rec.log("series/count/burst_samples", rr.Scalars(burst_samples))
        rd = a["range_doppler"][i]  # (doppler, range) dB
        rec.log("data/range_doppler_db", rr.Tensor(rd, dim_names=("doppler", "range")))
        range_m, velocity_mps = a["range_m"], a["velocity_mps"]
        # colour limits from the first frame with every chirp (then fixed: placement is logged
        # once, not per frame); frames before it are placed with their own limits each
        limits = self._limits_db or (floor - 5.0, floor + 55.0)
        if self._limits_db is None and bool(valid.all()):
            self._limits_db = limits
        bins = (
            range_m.size,
            float(range_m[0]),
            float(range_m[-1]),
            velocity_mps.size,
            float(velocity_mps[0]),
        )
        placement = (bins, limits) != self._placed
        self._placed = (bins, limits)
        log_range_doppler(
            rec,
            "frame/range_doppler",
            rd,
            range_m,
            velocity_mps,
            limits_db=limits,
            detections={k: a[f"det_{k}"][mine] for k in ("range_m", "velocity_mps", "snr_db")},
            placement=placement,
        )
        profiles = range_profiles(rd, velocity_mps)
        log_range_profile(
            rec,
            "frame/range_profile",
            profiles["zero_doppler"],
            range_m,
            name="zero_doppler",
            noise_floor_db=floor,
            limits_db=limits,
            placement=placement,
        )
        log_range_profile(
            rec,
            "frame/range_profile",
            profiles["doppler_mean"],
            range_m,
            name="doppler_mean",
            placement=False,
        )

    def _step_floor(self, f: int) -> float:
        """The running power mean (:func:`radarlab.physics.power_mean_db`, frames with lost
        chirps left out) of the floor over the processed frames of frame ``f``'s step, from the
        step's start to ``f``: the step is the marked one holding ``f`` (frame 0 up to the first
        mark); NaN while none of its frames had every chirp. Kept as a running sum of powers,
        recomputed from the floors kept when a mark moves the step's start."""
        if len(self.marks) != self._plan_marks:
            self._plan_marks = len(self.marks)
            self._step_starts = sorted({int(st["start_frame"]) for st in activation_plan(self.marks)})
        k = bisect.bisect_right(self._step_starts, f) - 1
        start = self._step_starts[k] if k >= 0 else 0
        if start != self._step_start:  # a new step, or a mark placed in the past
            self._step_start = start
            kept = [v for g, v in self.floors.items() if start <= g < f and math.isfinite(v)]
            self._step_sum_lin = float(np.sum(np.power(10.0, np.asarray(kept, dtype=np.float64) / 10.0)))
            self._step_n = len(kept)
        v = self.floors.get(f, float("nan"))
        if math.isfinite(v):
            self._step_sum_lin += 10.0 ** (v / 10.0)
            self._step_n += 1
        return 10.0 * math.log10(self._step_sum_lin / self._step_n) if self._step_n else float("nan")

    # the end --------------------------------------------------------------------------------
    def _finalise(self) -> None:
        assert self.receiver is not None
        s = self.summary
        led = self.receiver.ledger
        s.packets, s.lost_packets = led.packets, led.lost_packets
        s.frames_received = led.end // self.frame_bytes
        s.partial = s.stopped_by in ("disk full", "error") or bool(self.receiver.status.error)
        frames = sorted(self.floors)
        floor = np.array([self.floors[f] for f in frames])
        bursts = np.array([self.bursts.get(f, 0) for f in frames])
        s.proposals = []
        if frames:
            for st in detect_steps(floor, bursts=bursts):
                s.proposals.append(
                    {
                        "start_frame": int(frames[st.start_frame]),
                        "level_db": st.level_db,
                        "delta_db": st.delta_db,
                        "kind": st.kind,
                        "hit_fraction": st.hit_fraction,
                    }
                )
        s.steps = activation_plan(self.marks) if self.marks else detected_plan(s.proposals)
        if s.frames_skipped:
            s.messages.append(
                f"the chain skipped {s.frames_skipped} frames to keep up; the capture holds every frame"
            )
        self._write_session()
        self._close_rerun()

    def _write_session(self) -> None:
        from ingest.manifest import write_session

        s = self.summary
        files = [p.name for p in self.receiver.writer.files] if self.receiver else [CAPTURE_NAME]
        setup = self.setup
        name = self.cfg.name or str(setup.get("name", self.out_dir.name))
        described = f"live capture by radarlab live from {self.config.name}"
        if s.partial:
            described += f"; PARTIAL: stopped by {s.stopped_by}, see {sidecar_path(CAPTURE_NAME).name}"
        data: dict[str, Any] = {
            "name": name,
            "environment": str(setup.get("environment", "anechoic")),
            "radar": str(setup.get("radar", "A")),
            "description": described,
            "recording": {
                "format": "dca1000",
                "files": files,
                "waveform_file": self.config.name,
                **({"layout": self.layout_options} if self.layout_options else {}),
            },
        }
        for key in ("receiver", "simulation", "analysis"):
            if isinstance(setup.get(key), dict):
                data[key] = dict(setup[key])
        if "n_frames" in data.get("simulation", {}):  # the set-up's count is not this recording's
            del data["simulation"]["n_frames"]
            if not data["simulation"]:
                del data["simulation"]
        for key in ("targets", "interferers"):
            if setup.get(key):
                data[key] = list(setup[key])
        known = {int(it["id"]) for it in setup.get("interferers", []) if "id" in it}
        used = {i for st in s.steps for i in st["active"]}
        if s.steps and used <= known:
            plan = [{"start_frame": 0, "active": []}] if s.steps[0]["start_frame"] > 0 else []
            for st in s.steps:
                plan.append(
                    {"start_frame": st["start_frame"], "active": st["active"], "source": st["source"]}
                )
            data["activation"] = plan
        elif s.steps:
            s.messages.append(
                f"the activation plan names interferers {sorted(used - known)} that the set-up does not "
                "describe; it is in activation.json only "
                "(pass --setup SESSION.toml with their [[interferers]])"
            )
        doc = {
            "steps": s.steps,
            "detected": s.proposals,
            "marks": [
                {"frame": m.frame, "on": list(m.on), "off": list(m.off), "all_off": m.all_off}
                for m in self.marks
            ],
            "frames_received": s.frames_received,
            "frames_processed": s.frames_processed,
            "frames_skipped": s.frames_skipped,
            "frames_with_lost_chirps": s.frames_with_lost_chirps,
            "chain_frames_per_s": s.chain_frames_per_s if math.isfinite(s.chain_frames_per_s) else None,
            "frame_rate_hz": s.frame_rate_hz,
            "stopped_by": s.stopped_by,
            "partial": s.partial,
            "messages": s.messages,
        }
        with atomic_path(self.out_dir / "activation.json", suffix=".json.part") as tmp:
            tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        write_session(data, self.out_dir / "session.toml")

    def _close_rerun(self) -> None:
        if self.rec is None:
            return
        with contextlib.suppress(Exception):
            self.rec.flush()  # blocks until sent (rerun-sdk 0.41: flush(*, timeout_sec))
        with contextlib.suppress(Exception):
            self.rec.disconnect()
        if self._rrd_tmp is not None and self._rrd_tmp.exists() and self.cfg.rrd is not None:
            self._rrd_tmp.replace(self.cfg.rrd)
        if self._served is not None:
            self._served.stop()
        self.rec = None
