"""Experiment layouts: the paper's set-ups as presets, any session manifest as a layout, and
the step from a layout (positions, EIRPs, waveform kinds) to a :class:`radarlab.sim.ifsim.Scene`
(received powers, drawn waveforms, timing).

Presets (``preset_layout``):

* ``anechoic`` - Radar A; 30 USRR interferers in 6 arrays of 5 at 7 m (arrays at -25 ... +25 deg),
  one 10 dBsm corner reflector at 3.5 m; activation 0, 5, 15, 30 (one array, three, all six),
  10 frames per step.
* ``field-a`` - Radar A; 15 interferers in 3 arrays at 5, 10 and 15 m emulating 35 dBm LRRs at
  55, 110 and 165 m (R_field = R_sim sqrt(P_field / P_sim): each radiates 14.17 dBm EIRP) with
  LRR waveforms; three 10 dBsm reflectors at 20, 40 and 60 m; activated one by one, 4 frames a step.
* ``field-b`` - Radar B (an LRR-class waveform, parameters assumed: the paper gives none); 30
  interferers at 5-30 m, the first 20 with the paper's waveforms (LRR / SRR / SBZA draws), the
  last 10 with waveforms similar to the host's (slope and start within a few percent of it);
  reflectors at 20, 60, 100, 140, 180 and 200 m; activated one by one, 3 frames a step.

The one set of unknowns (the paper does not give them; chosen on physical grounds, never per
case, and used by every preset):

* ``NOISE_FIGURE_DB = 14`` - a 77 GHz CMOS receiver (TI AWR-class data sheets: 12-15 dB).
* Receive gain toward the interferers: the host's peak ``rx_gain_dbi = 14`` with no pattern -
  in both set-ups the interferer arrays stand in front of the host, inside its main beam.
* ``USRR_EIRP_DBM = RADAR_TYPES["USRR"].eirp_dbm = 16.5`` - an ultra-short-range radar transmits
  on one 10 dBm element at a time through a wide-field-of-view patch of about 6.5 dBi (+-60 deg
  FOV); this is also the class of small radar that the field set-up runs at 14.2 dBm. (A
  4-element 12.8 dBi SRR front end would give 28.8 dBm, a beam far narrower than a USRR's.)
* ``CARRIER_POLICY = "per_frame"`` - ramp starts redrawn every frame, uniform in 77-81 GHz: the
  expectation over hardware realisations (a fixed draw with five radars mostly hits nothing).
* Clock drift ``DRIFT_PPM_STD = 20`` ppm (crystal tolerance), polarisation isolation 15 dB for
  cross-polarised pairs (the paper's figure for predefined polarisation).

What this set gives (``tests/test_sim_paper.py``; Hann range window as in the chain, scene seed
2026; closed form = the model's exact expectation, simulated = 2400 frames per step):

    layout    active  paper  closed form  simulated (+- MC)
    anechoic     5     2.5      1.96        1.45 (0.34)
    anechoic    15     5.0      4.51        4.66 (0.44)
    anechoic    30     8.0      6.79        6.89 (0.38)
    field-a     15     6.5      7.24        6.88 (0.27)

All within the paper's 1.5 dB. Field-a involves no unknown beyond NF and the receive gain (its
power follows from the 35 dBm emulation); the USRR EIRP only enters the anechoic rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from radarlab.errors import InputError
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S, dbm_to_w, field_power_dbm, friis_received_power_w, undb
from radarlab.sim.host import Host, gaussian_pattern, host_from_receiver
from radarlab.sim.ifsim import Scene
from radarlab.sim.interference import CARRIER_POLICIES, DEFAULT_CARRIER_BAND_HZ, Interferer, draw_timing
from radarlab.sim.targets import PointTarget
from radarlab.waveform import RADAR_A, RADAR_TYPES, Waveform, draw_waveform

__all__ = [
    "CARRIER_POLICY",
    "DRIFT_PPM_STD",
    "MIN_INTERFERER_RANGE_M",
    "NOISE_FIGURE_DB",
    "PRESETS",
    "RADAR_B",
    "USRR_EIRP_DBM",
    "Layout",
    "PlacedInterferer",
    "build_scene",
    "layout_from_session",
    "load_layout",
    "preset_layout",
    "validate_layout",
]

NOISE_FIGURE_DB = 14.0
USRR_EIRP_DBM = RADAR_TYPES["USRR"].eirp_dbm
CARRIER_POLICY = "per_frame"
DRIFT_PPM_STD = 20.0
POLARIZATION_ISOLATION_DB = 15.0
#: An interferer closer than this would sit inside the host's housing (and outside Friis' far field).
MIN_INTERFERER_RANGE_M = 0.3
#: -3 dB beamwidths used for an interferer's pattern when it does not face the host, deg.
INTERFERER_BEAMWIDTH_DEG = {"LRR": 20.0, "SRR": 60.0, "SBZA": 90.0, "USRR": 120.0}

#: Radar B of the experiments (detection-level LRR/SRR; its waveform is not published): an
#: LRR-class ramp with a 300 m IF-limited range so that reflectors out to 200 m fit.
RADAR_B = Waveform(
    carrier_hz=77.0e9,
    slope_hz_per_s=10e12,
    sample_rate_hz=20e6,
    n_samples=256,
    chirp_duration_s=20e-6,
    pri_s=25e-6,
    n_chirps=256,
    frame_rate_hz=20.0,
    n_rx=4,
    name="radar-b",
)


@dataclass(frozen=True)
class PlacedInterferer:
    """An interferer as placed in a layout: position in host polar coordinates, EIRP, and a
    waveform (a :class:`Waveform`, or a radar type name drawn when the scene is built).
    ``boresight_deg`` is its pointing relative to the line toward the host (0: facing it);
    ``carrier_band_hz`` where its per-frame carrier redraws land."""

    id: int
    range_m: float
    eirp_dbm: float
    waveform: Waveform | str = "LRR"
    azimuth_deg: float = 0.0
    array: int = 0
    boresight_deg: float = 0.0
    polarization: str = "vertical"
    carrier_band_hz: tuple[float, float] | None = None
    emulates: tuple[float, float] | None = None  # (range_m, eirp_dbm) of the far radar it stands for


@dataclass(frozen=True)
class Layout:
    """An experiment to simulate: host, targets, placed interferers, activation plan
    ``((start_frame, ids), ...)`` and the number of frames."""

    name: str
    host: Host
    targets: tuple[PointTarget, ...]
    interferers: tuple[PlacedInterferer, ...]
    activation: tuple[tuple[int, frozenset[int]], ...] | None
    n_frames: int
    environment: str = "field"
    carrier_policy: str = CARRIER_POLICY
    drift_ppm_std: float = DRIFT_PPM_STD
    host_polarization: str = "vertical"
    description: str = ""
    source: str = "preset"
    attrs: Mapping[str, Any] = field(default_factory=dict)

    def with_frames(self, n_frames: int) -> Layout:
        return replace(self, n_frames=int(n_frames))

    def with_chirps(self, n_chirps: int) -> Layout:
        """The same layout with ``n_chirps`` chirps per host frame (quick runs)."""
        return replace(
            self, host=replace(self.host, waveform=self.host.waveform.replace(n_chirps=int(n_chirps)))
        )

    def activation_steps(self) -> list[tuple[int, int, frozenset[int]]]:
        """``(first_frame, stop_frame, ids)`` of every activation step inside the run."""
        steps = list(self.activation or [(0, frozenset(p.id for p in self.interferers))])
        out = []
        for j, (start, ids) in enumerate(steps):
            stop = steps[j + 1][0] if j + 1 < len(steps) else self.n_frames
            start, stop = max(0, start), min(stop, self.n_frames)
            if stop > start:
                out.append((start, stop, frozenset(ids)))
        return out


def _fail(field_name: str, message: str, path: Any = None, fix: str | None = None) -> InputError:
    return InputError(f"{field_name}: {message}", path=path, fix=fix)


def validate_layout(layout: Layout, *, path: Any = None) -> Layout:
    """Check a layout; raise :class:`InputError` naming the first field that is wrong."""
    if isinstance(layout.n_frames, bool) or int(layout.n_frames) < 1:
        raise _fail("n_frames", f"must be a positive integer, got {layout.n_frames!r}", path)
    if layout.carrier_policy not in CARRIER_POLICIES:
        raise _fail(
            "simulation.carrier_policy",
            f"must be one of {CARRIER_POLICIES}, got {layout.carrier_policy!r}",
            path,
        )
    for j, tgt in enumerate(layout.targets):
        if not tgt.range_m > 0:
            raise _fail(f"targets[{j}].range_m", f"must be positive, got {tgt.range_m!r}", path)
    ids = set()
    for j, itf in enumerate(layout.interferers):
        where = f"interferers[{j}]"
        if itf.id in ids:
            raise _fail(f"{where}.id", f"{itf.id} is used twice", path)
        ids.add(itf.id)
        if not math.isfinite(itf.range_m) or itf.range_m < 0:
            raise _fail(
                f"{where}.range_m",
                f"is negative ({itf.range_m!r}); ranges are distances from the host",
                path,
                "give a positive range in metres",
            )
        if itf.range_m < MIN_INTERFERER_RANGE_M:
            raise _fail(
                f"{where}.range_m",
                f"{itf.range_m!r} m puts interferer {itf.id} inside the host "
                f"(minimum {MIN_INTERFERER_RANGE_M} m)",
                path,
            )
        if not math.isfinite(itf.eirp_dbm):
            raise _fail(f"{where}.erp_dbm", "must be a finite number", path)
        if isinstance(itf.waveform, str) and itf.waveform.upper() not in RADAR_TYPES:
            raise _fail(
                f"{where}.waveform",
                f"unknown radar type {itf.waveform!r}",
                path,
                f"use one of {', '.join(sorted(RADAR_TYPES))} or an inline waveform table",
            )
        if itf.polarization not in ("vertical", "horizontal"):
            raise _fail(
                f"{where}.polarization", f"must be 'vertical' or 'horizontal', got {itf.polarization!r}", path
            )
    if layout.activation is not None:
        last = -1
        for j, (start, active) in enumerate(layout.activation):
            if start < last:
                raise _fail(f"activation[{j}].start_frame", "steps must be in increasing order", path)
            last = start
            unknown = sorted(set(active) - ids)
            if unknown:
                raise _fail(
                    f"activation[{j}].active",
                    f"names unknown interferer(s) {unknown}",
                    path,
                    f"known ids: {sorted(ids)}",
                )
    return layout


def _pattern_loss_db(itf: PlacedInterferer, kind: str) -> float:
    if itf.boresight_deg == 0.0:
        return 0.0
    bw = INTERFERER_BEAMWIDTH_DEG.get(kind.upper(), 60.0)
    return float(gaussian_pattern(bw)(np.asarray(itf.boresight_deg)))


def received_power_w(layout: Layout, itf: PlacedInterferer, kind: str = "") -> float:
    """One-way Friis power of ``itf`` at the host's antenna port, W: EIRP, its pattern toward
    the host, the host's receive gain toward it, lambda^2 / (4 pi R)^2, polarisation isolation."""
    host = layout.host
    g_r = float(undb(host.rx_gain_dbi_toward(itf.azimuth_deg)))
    loss_db = _pattern_loss_db(itf, kind)
    if itf.polarization != layout.host_polarization:
        loss_db -= POLARIZATION_ISOLATION_DB
    eirp = float(dbm_to_w(itf.eirp_dbm + loss_db))
    return float(friis_received_power_w(eirp, g_r, host.waveform.wavelength_m, itf.range_m))


def build_scene(layout: Layout, rng: np.random.Generator) -> Scene:
    """Turn a layout into a scene: draw the waveforms named by type, every interferer's frame
    phase and clock drift, and compute its received power. Same rng state, same scene."""
    validate_layout(layout)
    interferers = []
    for p in layout.interferers:
        if isinstance(p.waveform, Waveform):
            wf, kind = p.waveform, p.waveform.name or ""
        else:
            kind = p.waveform.upper()
            wf = draw_waveform(kind, rng, sample_rate_hz=layout.host.waveform.sample_rate_hz)
        start, drift = draw_timing(
            wf,
            rng,
            drift_ppm_std=layout.drift_ppm_std,
            propagation_delay_s=p.range_m / SPEED_OF_LIGHT_M_PER_S,
        )
        band = p.carrier_band_hz or DEFAULT_CARRIER_BAND_HZ
        band = (min(band[0], wf.carrier_hz), max(band[1], wf.carrier_hz + wf.sweep_bandwidth_hz))
        interferers.append(
            Interferer(
                waveform=wf,
                power_w=received_power_w(layout, p, kind),
                start_s=start,
                drift_ppm=drift,
                carrier_policy=layout.carrier_policy,
                carrier_band_hz=band,
                azimuth_deg=p.azimuth_deg,
                id=p.id,
            )
        )
    attrs = {
        "layout": layout.name,
        "environment": layout.environment,
        "carrier_policy": layout.carrier_policy,
        "layout_source": layout.source,
        **dict(layout.attrs),
    }
    return Scene(
        targets=layout.targets,
        interferers=tuple(interferers),
        activation=layout.activation,
        name=layout.name,
        attrs=attrs,
    )


# --- presets ---------------------------------------------------------------------------------
def _host(waveform: Waveform, radar: str, **kwargs: Any) -> Host:
    base = dict(tx_power_dbm=10.0, tx_gain_dbi=14.0, rx_gain_dbi=14.0, noise_figure_db=NOISE_FIGURE_DB)
    base.update(kwargs)
    return Host(waveform, radar=radar, **base)


def _stepwise(order: Sequence[int], counts: Sequence[int], frames_per_step: int) -> tuple:
    return tuple((j * frames_per_step, frozenset(order[:c])) for j, c in enumerate(counts))


def _anechoic() -> Layout:
    arrays = (-25.0, -15.0, -5.0, 5.0, 15.0, 25.0)
    itfs = tuple(
        PlacedInterferer(
            id=5 * a + k + 1,
            range_m=7.0,
            eirp_dbm=USRR_EIRP_DBM,
            waveform="USRR",
            azimuth_deg=az + 1.0 * (k - 2),
            array=a + 1,
        )
        for a, az in enumerate(arrays)
        for k in range(5)
    )
    order = [p.id for p in itfs]
    return Layout(
        name="anechoic",
        host=_host(RADAR_A, "A"),
        targets=(PointTarget(3.5, 10.0, 0.0, 0.0, "cr"),),
        interferers=itfs,
        activation=_stepwise(order, (0, 5, 15, 30), 10),
        n_frames=40,
        environment="anechoic",
        description="Anechoic chamber: 30 USRRs in 6 arrays of 5 at 7 m, one 10 dBsm corner reflector",
    )


def _field_a() -> Layout:
    itfs = []
    for a, (r_field, r_sim) in enumerate(((5.0, 55.0), (10.0, 110.0), (15.0, 165.0))):
        p_field = float(field_power_dbm(r_sim, 35.0, r_field))
        for k in range(5):
            itfs.append(
                PlacedInterferer(
                    id=5 * a + k + 1,
                    range_m=r_field,
                    eirp_dbm=p_field,
                    waveform="LRR",
                    azimuth_deg=-6.0 + 3.0 * k,
                    array=a + 1,
                    emulates=(r_sim, 35.0),
                )
            )
    order = [p.id for p in itfs]
    return Layout(
        name="field-a",
        host=_host(RADAR_A, "A"),
        targets=tuple(
            PointTarget(r, 10.0, az, 0.0, f"cr{int(r)}") for r, az in ((20.0, -5.0), (40.0, 0.0), (60.0, 5.0))
        ),
        interferers=tuple(itfs),
        activation=_stepwise(order, range(16), 4),
        n_frames=64,
        description="Field, Radar A: 15 interferers at 5/10/15 m emulating 35 dBm LRRs at 55/110/165 m",
    )


def _field_b() -> Layout:
    host_wf = RADAR_B
    itfs = []
    kinds = ("LRR", "SRR", "SBZA")
    for j in range(30):
        r = 5.0 + 5.0 * (j // 5)
        if j < 20:
            wf: Waveform | str = kinds[j % 3]
            band = None
        else:
            # similar to the host: slope within +-3 %, ramp start within +-20 MHz, same sampling
            f = 1.0 + 0.03 * ((j - 25) / 5.0)
            wf = host_wf.replace(
                slope_hz_per_s=host_wf.slope_hz_per_s * f,
                carrier_hz=host_wf.carrier_hz + 4e6 * (j - 25),
                pri_s=host_wf.pri_s * (1.0 + 0.001 * (j - 25)),
                n_rx=1,
                name="host-like",
            )
            band = (host_wf.carrier_hz - 50e6, host_wf.carrier_hz + host_wf.sweep_bandwidth_hz + 50e6)
        itfs.append(
            PlacedInterferer(
                id=j + 1,
                range_m=r,
                eirp_dbm=float(field_power_dbm(55.0, 35.0, 5.0)),
                waveform=wf,
                azimuth_deg=-10.0 + 4.0 * (j % 6),
                array=j // 5 + 1,
                carrier_band_hz=band,
            )
        )
    order = [p.id for p in itfs]
    return Layout(
        name="field-b",
        host=_host(host_wf, "B", tx_power_dbm=12.0, tx_gain_dbi=23.0, rx_gain_dbi=23.0),
        targets=tuple(
            PointTarget(r, 10.0, 0.0, 0.0, f"cr{int(r)}") for r in (20.0, 60.0, 100.0, 140.0, 180.0, 200.0)
        ),
        interferers=tuple(itfs),
        activation=_stepwise(order, range(31), 3),
        n_frames=93,
        description="Field, Radar B: 30 interferers, last 10 host-like waveforms; reflectors to 200 m",
    )


PRESETS = {"anechoic": _anechoic, "field-a": _field_a, "field-b": _field_b}


def preset_layout(name: str) -> Layout:
    """One of the paper's set-ups: ``anechoic``, ``field-a``, ``field-b``."""
    try:
        return validate_layout(PRESETS[name.lower()]())
    except KeyError:
        raise InputError(
            f"unknown layout {name!r}", fix=f"use one of {', '.join(PRESETS)} or a session"
        ) from None


# --- sessions ----------------------------------------------------------------------------------
def _session_waveform(spec: Any, host_wf: Waveform, where: str, manifest: Any) -> Waveform | str:
    if isinstance(spec, str):
        if spec.upper() not in RADAR_TYPES:
            raise _fail(
                f"{where}.waveform",
                f"unknown radar type {spec!r}",
                manifest,
                f"use one of {', '.join(sorted(RADAR_TYPES))} or an inline waveform table",
            )
        return spec.upper()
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


def layout_from_session(session: Any, *, placement: str | None = None) -> Layout:
    """The simulated twin of a recorded session (``ingest.session.Session``): same waveform,
    receiver, targets, interferers, activation plan and number of frames.

    ``placement`` (default ``[simulation] placement`` or ``"emulated"``): ``"emulated"`` puts an
    interferer with ``emulates`` at the far range and power it stands for, ``"field"`` where it
    physically stood (the received power is the same by construction of R_field). The number of
    frames is ``[simulation] n_frames`` or the recording's. ``[simulation]`` may also set
    ``carrier_policy``, ``drift_ppm_std`` and ``carrier_band_hz``."""
    manifest = getattr(session, "manifest", None)
    if session.waveform is None:
        raise _fail(
            "waveform",
            "the session has no waveform",
            manifest,
            "add a [waveform] table or recording.waveform_file",
        )
    sim = dict(session.simulation or {})
    placement = placement or str(sim.get("placement", "emulated"))
    if placement not in ("emulated", "field"):
        raise _fail("simulation.placement", f"must be 'emulated' or 'field', got {placement!r}", manifest)
    host = host_from_receiver(session.waveform, session.receiver, radar=session.radar, manifest=manifest)
    targets = []
    for j, t in enumerate(session.targets):
        if not t.range_m > 0:
            raise _fail(f"targets[{j}].range_m", f"must be positive, got {t.range_m!r}", manifest)
        targets.append(PointTarget(t.range_m, t.rcs_dbsm, t.azimuth_deg, t.velocity_mps, t.name))
    band = tuple(float(v) for v in sim.get("carrier_band_hz", DEFAULT_CARRIER_BAND_HZ))
    itfs = []
    for j, it in enumerate(session.interferers):
        where = f"interferers[{j}]"
        if not math.isfinite(it.range_m) or it.range_m < 0:
            raise _fail(f"{where}.range_m", f"is negative ({it.range_m!r})", manifest)
        r, p = it.range_m, it.erp_dbm
        emu = None
        if it.emulates is not None:
            emu = (float(it.emulates.range_m), float(it.emulates.erp_dbm))
            if placement == "emulated":
                r, p = emu
        itfs.append(
            PlacedInterferer(
                id=int(it.id),
                range_m=float(r),
                eirp_dbm=float(p),
                waveform=_session_waveform(it.waveform, session.waveform, where, manifest),
                azimuth_deg=float(it.azimuth_deg),
                array=int(it.array),
                boresight_deg=float(it.boresight_deg),
                polarization=str(it.polarization),
                carrier_band_hz=band,
                emulates=emu,
            )
        )
    frame_rate = session.waveform.frame_rate_hz
    steps = []
    for step in session.activation:
        start = (
            step.start_frame if step.start_frame is not None else int(round(step.start_time_s * frame_rate))
        )
        steps.append((int(start), frozenset(int(i) for i in step.active)))
    steps.sort(key=lambda s: s[0])
    n_frames = sim.get("n_frames")
    if n_frames is None:
        n_frames = _recording_frames(session)
    if n_frames is None:
        last = steps[-1][0] if steps else 0
        n_frames = last + 10
    layout = Layout(
        name=session.name,
        host=host,
        targets=tuple(targets),
        interferers=tuple(itfs),
        activation=tuple(steps) if steps else None,
        n_frames=int(n_frames),
        environment=session.environment,
        carrier_policy=str(sim.get("carrier_policy", CARRIER_POLICY)),
        drift_ppm_std=float(sim.get("drift_ppm_std", DRIFT_PPM_STD)),
        description=session.description,
        source=str(manifest),
        attrs={"session": session.name, "placement": placement},
    )
    return validate_layout(layout, path=manifest)


def _recording_frames(session: Any) -> int | None:
    """Frames of the session's recording, or None where it cannot be opened."""
    if session.recording is None or not session.recording.files:
        return None
    try:
        from ingest.recording import open_recording

        ds = open_recording(session.manifest, chunks={})
        return int(ds.sizes["frame"])
    except Exception:  # noqa: BLE001 - a twin without a readable recording falls back to the plan
        return None


def load_layout(spec: str | Path) -> Layout:
    """A preset name or a session (folder or ``session.toml``) -> :class:`Layout`."""
    text = str(spec)
    if text.lower() in PRESETS:
        return preset_layout(text)
    from ingest.session import is_session, load_session

    if not is_session(spec):
        raise InputError(
            f"{text!r} is neither a preset layout nor a session",
            fix=f"use one of {', '.join(PRESETS)} or a session folder / session.toml",
        )
    return layout_from_session(load_session(spec))
