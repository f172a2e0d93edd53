"""The experiment model: one radar-under-test, its reference targets, the interfering radars
and the activation plan, as plain frozen dataclasses with no file I/O.

A recorded session (read from ``session.toml`` by :mod:`ingest.manifest`), a preset set-up of
the paper (:mod:`radarlab.sim.presets`) and the simulated twin of a session are all a
:class:`Session`; the simulator, the twin, the figures and the rerun viewer take it as an
argument. Positions are host polar coordinates: range in m, azimuth in degrees (positive to the
left of the boresight), so ``x_m`` runs along the boresight and ``y_m`` to the left. Powers are
dBm (EIRP) and gains dBi. The manifest keys are documented in ``docs/manifest.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radarlab.errors import InputError
from radarlab.physics import field_range_m
from radarlab.waveform import Waveform

__all__ = [
    "ENVIRONMENTS",
    "STEP_SOURCES",
    "ActivationStep",
    "Emulation",
    "Interferer",
    "Receiver",
    "RecordingSpec",
    "Session",
    "Step",
    "Target",
    "plan_steps",
]

ENVIRONMENTS = ("anechoic", "field")


@dataclass(frozen=True)
class RecordingSpec:
    """The ``[recording]`` table: format, absolute file paths, waveform file and format options."""

    format: str
    files: tuple[Path, ...]
    waveform_file: Path | None = None
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Receiver:
    """What the simulated twin needs of the host radar (``[receiver]``): transmit power dBm,
    antenna gains dBi, noise figure dB. ``extra`` holds the simulator's further keys (LPF, ADC
    bits, ...), validated by :func:`radarlab.sim.host.host_from_receiver`."""

    tx_power_dbm: float = 10.0
    tx_gain_dbi: float = 14.0
    rx_gain_dbi: float = 14.0
    noise_figure_db: float = 14.0
    extra: Mapping[str, Any] = field(default_factory=dict)


class _PolarPosition:
    """x/y of something placed by ``range_m`` and ``azimuth_deg`` around the host."""

    range_m: float
    azimuth_deg: float

    @property
    def x_m(self) -> float:
        """Along the host boresight, m."""
        return self.range_m * math.cos(math.radians(self.azimuth_deg))

    @property
    def y_m(self) -> float:
        """Across the boresight (positive to the left for positive azimuth), m."""
        return self.range_m * math.sin(math.radians(self.azimuth_deg))


@dataclass(frozen=True)
class Target(_PolarPosition):
    """A reference reflector: RCS in dBsm, position in host polar coordinates, radial velocity
    in m/s (positive receding)."""

    name: str
    rcs_dbsm: float
    range_m: float
    azimuth_deg: float = 0.0
    velocity_mps: float = 0.0
    elevation_deg: float = 0.0


@dataclass(frozen=True)
class Emulation:
    """The far radar that a near, weaker field interferer stands in for: range m, EIRP dBm."""

    range_m: float
    erp_dbm: float


@dataclass(frozen=True)
class Interferer(_PolarPosition):
    """An interfering radar of the experiment, where it physically stands.

    ``waveform`` is a radar type name ("LRR", "SRR", "SBZA", "USRR": drawn from the paper's
    ranges), a mapping of :class:`~radarlab.waveform.Waveform` keys, or a ``Waveform``.
    ``erp_dbm`` is its EIRP toward the host when ``boresight_deg`` (its pointing relative to
    the line towards the host) is 0. ``carrier_band_hz`` bounds where its ramps may lie when a
    carrier is drawn (None: 77-81 GHz).
    """

    id: int
    range_m: float
    azimuth_deg: float
    erp_dbm: float
    waveform: str | Mapping[str, Any] | Waveform = "LRR"
    array: int = 0
    emulates: Emulation | None = None
    boresight_deg: float = 0.0
    polarization: str = "vertical"
    name: str = ""
    elevation_deg: float = 0.0
    carrier_band_hz: tuple[float, float] | None = None

    @property
    def emulated_field_range_m(self) -> float | None:
        """Where R_field = R_sim sqrt(P_field/P_sim) puts this radar for what it emulates, m."""
        if self.emulates is None:
            return None
        return float(field_range_m(self.emulates.range_m, self.erp_dbm, self.emulates.erp_dbm))


#: Where an activation step came from: written in a plan, marked by the operator during a live
#: capture, or proposed by the change-point detector on the noise floor.
STEP_SOURCES = ("planned", "marked", "detected")


@dataclass(frozen=True)
class ActivationStep:
    """From ``start_frame`` (or ``start_time_s``) on, exactly the interferers ``active`` are on;
    ``source`` says how the step is known (:data:`STEP_SOURCES`)."""

    active: tuple[int, ...]
    start_frame: int | None = None
    start_time_s: float | None = None
    source: str = "planned"


@dataclass(frozen=True)
class Step:
    """One activation step resolved on a run of frames: frames ``start``..``stop - 1`` (frame
    positions) with exactly the interferers ``ids`` on."""

    start: int
    stop: int
    ids: frozenset[int]

    @property
    def n_frames(self) -> int:
        return self.stop - self.start


def plan_steps(plan: Sequence[tuple[int, frozenset[int]]], n_frames: int) -> list[Step]:
    """An activation plan ``((start_frame, ids), ...)`` resolved on a run of ``n_frames``
    frames: each step lasts until the next one starts, steps are clipped to the run and empty
    ones dropped. The one definition of an activation step of a simulated or planned run."""
    plan = sorted(plan, key=lambda s: s[0])
    out = []
    for j, (start, ids) in enumerate(plan):
        stop = plan[j + 1][0] if j + 1 < len(plan) else n_frames
        start, stop = max(0, int(start)), min(int(stop), int(n_frames))
        if stop > start:
            out.append(Step(start, stop, frozenset(ids)))
    return out


@dataclass(frozen=True)
class Session:
    """One experiment: host waveform and receiver, reference targets, interferers, activation
    plan, and the free-form ``[simulation]`` / ``[analysis]`` tables. ``root`` and
    ``manifest`` are the folder and ``session.toml`` it was read from (None for a preset)."""

    name: str
    environment: str
    radar: str
    waveform: Waveform | None
    receiver: Receiver
    targets: tuple[Target, ...]
    interferers: tuple[Interferer, ...]
    activation: tuple[ActivationStep, ...]
    recording: RecordingSpec | None = None
    simulation: Mapping[str, Any] = field(default_factory=dict)
    analysis: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    root: Path | None = None
    manifest: Path | None = None

    def interferer(self, interferer_id: int) -> Interferer:
        """The interferer with this id."""
        for itf in self.interferers:
            if itf.id == interferer_id:
                return itf
        raise KeyError(interferer_id)

    def start_frames(self) -> list[int]:
        """The first frame of every activation step, in plan order (``start_time_s`` converted
        with the waveform's frame rate)."""
        out = []
        for step in self.activation:
            if step.start_frame is not None:
                out.append(int(step.start_frame))
            else:
                rate = self.waveform.frame_rate_hz if self.waveform is not None else float("nan")
                out.append(int(round(float(step.start_time_s) * rate)))  # type: ignore[arg-type]
        return out

    def steps(self, n_frames: int) -> list[Step]:
        """The activation steps inside a run of ``n_frames`` frames, in order, empty ones
        dropped. Without a plan every interferer is on for the whole run."""
        if self.activation:
            plan = list(zip(self.start_frames(), (frozenset(s.active) for s in self.activation)))
        else:
            plan = [(0, frozenset(i.id for i in self.interferers))]
        return plan_steps(plan, n_frames)

    def active_sets(
        self, frame: Sequence[int], frame_time_s: Sequence[float] | None = None
    ) -> list[tuple[int, ...]]:
        """The set of active interferer ids for each frame (empty before the first step).

        Steps are applied in order of their start; a step given by time is matched against
        ``frame_time_s`` (required then).
        """
        frames = np.asarray(frame)
        times = None if frame_time_s is None else np.asarray(frame_time_s, dtype=float)
        out: list[tuple[int, ...]] = [() for _ in range(frames.shape[0])]
        for step in self.activation:
            if step.start_frame is not None:
                on = frames >= step.start_frame
            else:
                if times is None:
                    raise InputError(
                        "the activation plan is given in time but the data has no frame times",
                        path=self.manifest,
                        fix="use start_frame in [[activation]]",
                    )
                on = times >= float(step.start_time_s)  # type: ignore[arg-type]
            for i in np.flatnonzero(on):
                out[i] = step.active
        return out

    def active_count(self, frame: Sequence[int], frame_time_s: Sequence[float] | None = None) -> np.ndarray:
        """Number of active interferers per frame (int32)."""
        return np.array([len(s) for s in self.active_sets(frame, frame_time_s)], dtype=np.int32)
