"""From an experiment (:class:`radarlab.session.Session`) to a drawn
:class:`radarlab.sim.ifsim.Scene`: the host radar, received interferer powers (one-way Friis,
W), every interferer's waveform, frame phase and clock drift.

The simulator's settings come from the session's ``[simulation]`` table (``docs/manifest.md``):
``n_frames``, ``placement`` ("emulated": an interferer with ``emulates`` stands at the far range
and power it stands for; "field": where it physically stood), ``carrier_policy`` ("fixed", the
default: every radar keeps its carrier for the recording; "hopping": frequency hopping, the
carrier redrawn every frame), ``drift_ppm_std``, ``carrier_band_hz`` (where drawn ramp starts
lie), ``realisations`` and ``frames_per_step`` (how many hardware draws, and frames of each
step per draw, estimate the expectation). The defaults below are the one parameter set every
experiment uses; ``docs/physics.md`` gives their reasons.

A scene is one hardware realisation: every interferer's waveform (the stated one, or one drawn
from its type's ranges), carrier (stated carriers are always used as stated), frame phase and
clock drift. :func:`draw_realisations` draws several from one root seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from radarlab.errors import InputError
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, dbm_to_w, friis_received_power_w, undb
from radarlab.session import ActivationStep, Interferer, Session, Step
from radarlab.sim.host import Host, gaussian_pattern, host_from_receiver
from radarlab.sim.ifsim import Scene
from radarlab.sim.interference import (
    DEFAULT_CARRIER_BAND_HZ,
    ReceivedInterferer,
    carrier_policy_name,
    draw_timing,
)
from radarlab.sim.targets import PointTarget
from radarlab.waveform import RADAR_TYPES, Waveform, draw_waveform

__all__ = [
    "CARRIER_POLICY",
    "DRIFT_PPM_STD",
    "MIN_INTERFERER_RANGE_M",
    "PLACEMENTS",
    "POLARIZATION_ISOLATION_DB",
    "DEFAULT_FRAMES_PER_STEP",
    "DEFAULT_REALISATIONS",
    "SIMULATION_KEYS",
    "build_scene",
    "carrier_policy_of",
    "draw_realisations",
    "frames_per_step_of",
    "host_of",
    "interferer_waveform",
    "realisations_of",
    "received_power_w",
    "scene_activation",
    "simulation_frames",
    "validate_for_simulation",
    "with_activation",
    "with_chirps",
    "with_frames",
]

CARRIER_POLICY = "fixed"
DRIFT_PPM_STD = 20.0
#: Hardware realisations and frames of every step per realisation, when ``[simulation]`` does
#: not say: 32 draws put the standard error of a step's mean rise near 0.5 dB even at 5
#: interferers, where most draws hit nothing (``docs/physics.md``).
DEFAULT_REALISATIONS = 32
DEFAULT_FRAMES_PER_STEP = 4
POLARIZATION_ISOLATION_DB = 15.0
PLACEMENTS = ("emulated", "field")
#: Every key of a session's ``[simulation]`` table (the manifest refuses any other); add a key
#: here when the simulator starts reading one. ``seed`` is accepted but not used by the twin.
SIMULATION_KEYS = (
    "n_frames",
    "placement",
    "carrier_policy",
    "drift_ppm_std",
    "carrier_band_hz",
    "seed",
    "realisations",
    "frames_per_step",
)
#: An interferer closer than this would sit inside the host's housing (and outside Friis' far field).
MIN_INTERFERER_RANGE_M = 0.3
#: -3 dB beamwidths used for an interferer's pattern when it does not face the host, deg.
INTERFERER_BEAMWIDTH_DEG = {"LRR": 20.0, "SRR": 60.0, "SBZA": 90.0, "USRR": 120.0}
#: Frames a run without ``[simulation] n_frames`` or a recording gets after its last step.
FRAMES_AFTER_LAST_STEP = 10


def _fail(field_name: str, message: str, path: Any = None, fix: str | None = None) -> InputError:
    return InputError(f"{field_name}: {message}", path=path, fix=fix)


def _setting(session: Session, key: str, default: Any) -> Any:
    return dict(session.simulation or {}).get(key, default)


def placement_of(session: Session) -> str:
    """The session's ``[simulation] placement`` (default "emulated")."""
    placement = str(_setting(session, "placement", "emulated"))
    if placement not in PLACEMENTS:
        raise _fail(
            "simulation.placement", f"must be 'emulated' or 'field', got {placement!r}", session.manifest
        )
    return placement


def carrier_policy_of(session: Session) -> str:
    """The session's ``[simulation] carrier_policy`` ("fixed" unless it asks for "hopping")."""
    try:
        return carrier_policy_name(str(_setting(session, "carrier_policy", CARRIER_POLICY)))
    except ValueError as err:
        raise _fail(
            "simulation.carrier_policy", str(err), session.manifest, "use 'fixed' or 'hopping'"
        ) from None


def _positive_int(session: Session, key: str, default: int) -> int:
    n = _setting(session, key, default)
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
        raise _fail(f"simulation.{key}", f"must be a positive integer, got {n!r}", session.manifest)
    return int(n)


def realisations_of(session: Session) -> int:
    """Hardware realisations to simulate: ``[simulation] realisations`` (default
    :data:`DEFAULT_REALISATIONS`)."""
    return _positive_int(session, "realisations", DEFAULT_REALISATIONS)


def frames_per_step_of(session: Session) -> int:
    """Frames of every activation step per realisation: ``[simulation] frames_per_step``
    (default :data:`DEFAULT_FRAMES_PER_STEP`)."""
    return _positive_int(session, "frames_per_step", DEFAULT_FRAMES_PER_STEP)


def simulation_frames(session: Session, recording_frames: int | None = None) -> int:
    """Frames to simulate: ``[simulation] n_frames``, else the recording's frame count (passed
    by the caller), else the last activation step plus ``FRAMES_AFTER_LAST_STEP``."""
    n = _setting(session, "n_frames", None)
    if n is None:
        n = recording_frames
    if n is None:
        starts = session.start_frames()
        n = (max(starts) if starts else 0) + FRAMES_AFTER_LAST_STEP
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
        raise _fail("simulation.n_frames", f"must be a positive integer, got {n!r}", session.manifest)
    return int(n)


def with_frames(session: Session, n_frames: int) -> Session:
    """The same experiment simulated for ``n_frames`` frames."""
    return replace(session, simulation={**dict(session.simulation or {}), "n_frames": int(n_frames)})


def with_chirps(session: Session, n_chirps: int) -> Session:
    """The same experiment with ``n_chirps`` chirps per host frame (quick runs)."""
    if session.waveform is None:
        raise _fail("waveform", "the session has no waveform", session.manifest)
    return replace(session, waveform=session.waveform.replace(n_chirps=int(n_chirps)))


def with_activation(session: Session, steps: tuple[tuple[int, frozenset[int]], ...]) -> Session:
    """The same experiment with the plan ``((start_frame, ids), ...)``."""
    plan = tuple(ActivationStep(tuple(sorted(ids)), start_frame=int(s)) for s, ids in steps)
    return replace(session, activation=plan)


def scene_activation(session: Session) -> tuple[tuple[int, frozenset[int]], ...] | None:
    """The plan as the scene takes it, ``((start_frame, ids), ...)`` sorted; None: no plan
    (every interferer on in every frame)."""
    if not session.activation:
        return None
    steps = zip(session.start_frames(), (frozenset(int(i) for i in s.active) for s in session.activation))
    return tuple(sorted(steps, key=lambda s: s[0]))


def steps_of(session: Session, n_frames: int) -> list[Step]:
    """The activation steps of a simulated run (:meth:`Session.steps`)."""
    return session.steps(n_frames)


def host_of(session: Session) -> Host:
    """The host radar: the session's waveform and ``[receiver]``."""
    if session.waveform is None:
        raise _fail(
            "waveform",
            "the session has no waveform",
            session.manifest,
            "add a [waveform] table or recording.waveform_file",
        )
    return host_from_receiver(
        session.waveform, session.receiver, radar=session.radar, manifest=session.manifest
    )


def interferer_waveform(
    spec: Any, host_wf: Waveform, where: str = "interferer", manifest: Any = None
) -> Waveform | str:
    """An interferer's waveform: a ``Waveform`` as is, a radar type name upper-cased (drawn when
    the scene is built), or a table of waveform keys (sample rate defaulting to the host's)."""
    if isinstance(spec, Waveform):
        return spec
    if isinstance(spec, str):
        if spec.upper() not in RADAR_TYPES:
            raise _fail(
                f"{where}.waveform",
                f"unknown radar type {spec!r}",
                manifest,
                f"use one of {', '.join(sorted(RADAR_TYPES))} or an inline waveform table",
            )
        return spec.upper()
    if not isinstance(spec, Mapping):
        raise _fail(f"{where}.waveform", "must be a radar type name or a table", manifest)
    table = dict(spec)
    table.setdefault("sample_rate_hz", host_wf.sample_rate_hz)
    if "n_samples" not in table and "chirp_duration_s" in table:
        table["n_samples"] = max(
            1, int(float(table["chirp_duration_s"]) * float(table["sample_rate_hz"]) * 0.999)
        )
    try:
        return Waveform.from_attrs(table)
    except (TypeError, ValueError) as err:
        raise _fail(f"{where}.waveform", str(err), manifest) from None


def validate_for_simulation(session: Session) -> Session:
    """Check what the simulator needs of a session; raise :class:`InputError` naming the
    first field that is wrong."""
    path = session.manifest
    host_of(session)
    carrier_policy_of(session)
    realisations_of(session)
    frames_per_step_of(session)
    placement_of(session)
    for j, tgt in enumerate(session.targets):
        if not tgt.range_m > 0:
            raise _fail(f"targets[{j}].range_m", f"must be positive, got {tgt.range_m!r}", path)
    ids: set[int] = set()
    for j, itf in enumerate(session.interferers):
        where = f"interferers[{j}]"
        if itf.id in ids:
            raise _fail(f"{where}.id", f"{itf.id} is used twice", path)
        ids.add(itf.id)
        for r in (itf.range_m, *((itf.emulates.range_m,) if itf.emulates else ())):
            if not math.isfinite(r) or r < 0:
                raise _fail(
                    f"{where}.range_m",
                    f"is negative ({r!r}); ranges are distances from the host",
                    path,
                    "give a positive range in metres",
                )
            if r < MIN_INTERFERER_RANGE_M:
                raise _fail(
                    f"{where}.range_m",
                    f"{r!r} m puts interferer {itf.id} inside the host (minimum {MIN_INTERFERER_RANGE_M} m)",
                    path,
                )
        if not math.isfinite(itf.erp_dbm):
            raise _fail(f"{where}.erp_dbm", "must be a finite number", path)
        interferer_waveform(itf.waveform, session.waveform, where, path)  # type: ignore[arg-type]
        if itf.polarization not in ("vertical", "horizontal"):
            raise _fail(
                f"{where}.polarization", f"must be 'vertical' or 'horizontal', got {itf.polarization!r}", path
            )
    last = -1
    for j, (start, step) in enumerate(zip(session.start_frames(), session.activation)):
        if start < last:
            raise _fail(f"activation[{j}].start_frame", "steps must be in increasing order", path)
        last = start
        unknown = sorted(set(step.active) - ids)
        if unknown:
            raise _fail(
                f"activation[{j}].active",
                f"names unknown interferer(s) {unknown}",
                path,
                f"known ids: {sorted(ids)}",
            )
    return session


def _pattern_loss_db(itf: Interferer, kind: str) -> float:
    if itf.boresight_deg == 0.0:
        return 0.0
    bw = INTERFERER_BEAMWIDTH_DEG.get(kind.upper(), 60.0)
    return float(gaussian_pattern(bw)(np.asarray(itf.boresight_deg)))


def placed_range_power(itf: Interferer, placement: str) -> tuple[float, float]:
    """``(range_m, eirp_dbm)`` of an interferer as simulated: what it emulates under
    "emulated" placement, where it stands otherwise."""
    if itf.emulates is not None and placement == "emulated":
        return float(itf.emulates.range_m), float(itf.emulates.erp_dbm)
    return float(itf.range_m), float(itf.erp_dbm)


def received_power_w(host: Host, itf: Interferer, kind: str = "", *, placement: str = "field") -> float:
    """One-way Friis power of ``itf`` at the host's antenna port, W: EIRP, its pattern toward
    the host, the host's receive gain toward it, lambda^2 / (4 pi R)^2, polarisation isolation
    (``POLARIZATION_ISOLATION_DB`` for a pair that is cross-polarised; the host is vertical)."""
    range_m, eirp_dbm = placed_range_power(itf, placement)
    g_r = float(undb(host.rx_gain_dbi_toward(itf.azimuth_deg)))
    loss_db = _pattern_loss_db(itf, kind)
    if itf.polarization != "vertical":
        loss_db -= POLARIZATION_ISOLATION_DB
    eirp = float(dbm_to_w(eirp_dbm + loss_db))
    return float(friis_received_power_w(eirp, g_r, host.waveform.wavelength_m, range_m))


def draw_realisations(session: Session, seed: int | np.random.SeedSequence, n: int) -> list[Scene]:
    """``n`` independent hardware realisations of the experiment, realisation ``r`` drawn from
    the ``r``-th child of ``numpy.random.SeedSequence(seed)`` (the same ``seed``, the same
    scenes; realisation ``r`` does not depend on ``n``)."""
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    out = []
    for r, child in enumerate(root.spawn(int(n))):
        scene = build_scene(session, np.random.default_rng(child))
        out.append(replace(scene, attrs={**scene.attrs, "realisation": r}))
    return out


def build_scene(session: Session, rng: np.random.Generator) -> Scene:
    """Turn an experiment into one hardware realisation: draw the waveforms named by type (a
    stated ``carrier_hz`` is kept), every interferer's frame phase and clock drift, and compute
    its received power. Same rng state, same scene."""
    validate_for_simulation(session)
    host = host_of(session)
    placement = placement_of(session)
    policy = carrier_policy_of(session)
    drift_std = float(_setting(session, "drift_ppm_std", DRIFT_PPM_STD))
    default_band = tuple(float(v) for v in _setting(session, "carrier_band_hz", DEFAULT_CARRIER_BAND_HZ))
    if len(default_band) != 2 or not default_band[1] >= default_band[0]:
        raise _fail("simulation.carrier_band_hz", "must be [low, high] in Hz", session.manifest)
    interferers = []
    for p in session.interferers:
        spec = interferer_waveform(p.waveform, host.waveform, manifest=session.manifest)
        drawn = not isinstance(spec, Waveform)
        if isinstance(spec, Waveform):
            wf, kind = spec, spec.name or ""
        else:
            kind = spec
            wf = draw_waveform(kind, rng, sample_rate_hz=host.waveform.sample_rate_hz)
        range_m, _ = placed_range_power(p, placement)
        start, drift = draw_timing(
            wf, rng, drift_ppm_std=drift_std, propagation_delay_s=range_m / SPEED_OF_LIGHT_M_PER_S
        )
        band = tuple(float(v) for v in (p.carrier_band_hz or default_band))
        if drawn and band != DEFAULT_CARRIER_BAND_HZ:
            # a drawn radar whose ramp start the manifest bounds: drawn once, inside that band
            wf = wf.replace(carrier_hz=float(rng.uniform(*band)))
        band = (min(band[0], wf.carrier_hz), max(band[1], wf.carrier_hz))
        interferers.append(
            ReceivedInterferer(
                waveform=wf,
                power_w=received_power_w(host, p, kind, placement=placement),
                start_s=start,
                drift_ppm=drift,
                carrier_policy=policy,
                carrier_band_hz=band,
                azimuth_deg=p.azimuth_deg,
                id=p.id,
            )
        )
    attrs = {
        "layout": session.name,
        "environment": session.environment,
        "carrier_policy": policy,
        "layout_source": "preset" if session.manifest is None else str(session.manifest),
        "placement": placement,
    }
    if session.manifest is not None:
        attrs["session"] = session.name
    targets = tuple(
        PointTarget(t.range_m, t.rcs_dbsm, t.azimuth_deg, t.velocity_mps, t.name) for t in session.targets
    )
    return Scene(
        targets=targets,
        interferers=tuple(interferers),
        activation=scene_activation(session),
        name=session.name,
        attrs=attrs,
    )
