"""The four MOSARIM interference-mitigation techniques as transformations of the radars'
waveforms, timing and polarisation, so one simulation evaluates all of them.

Every technique acts on the *same* traffic, radars and waveform draws; only what is listed
below changes.

``none``
    Every radar's ramp start is drawn once, uniformly in 77-81 GHz (ramp kept inside), and kept
    for the whole scenario (a configured property of the radar, like its slope and PRI; a
    per-frame redraw would be frequency hopping, itself a mitigation), free-running frame
    clocks (random phase, clock drift), every radar vertically polarised.

``predefined_frequency`` (MOSARIM: frequency bands by mounting position)
    77-81 GHz is split into sub-bands by ``frequency_plan`` (:data:`FREQUENCY_PLANS`):
    ``"mount"`` (default, the paper's "bands based on radar placement": 7 bands of 571 MHz,
    front LRR, front SRR, rear SRR and the four corners each their own), ``"class"`` (front
    centre, front corners, rear centre, rear corners, 1 GHz each) or ``"direction"`` (the
    class bands once per direction of travel, 8 bands of 500 MHz, so oncoming front radars,
    which face each other, never share a band). Every radar, the host included, keeps its
    ramp start at the same relative place inside its sub-band as it has in 77-81 GHz without
    mitigation. A sweep wider than the sub-band is shortened to fit (same slope, shorter
    ramp): the bandwidth cost -- range resolution coarsens and the echo energy (samples per
    chirp) falls by the bandwidth ratio, an SNR cost of 10 log10(ratio) dB. Neighbouring
    sub-bands are ``subband_guard_hz`` (50 MHz) apart, at least the receivers' 25 MHz complex
    IF bandwidth, so a ramp ending at the top of one band does not beat inside the IF band of
    a radar starting at the bottom of the next.

``predefined_polarization``
    Forward-facing radars transmit and receive vertical, backward-facing ones horizontal
    polarisation. Between orthogonal polarisations a direct path is attenuated by
    ``polarization_isolation_db`` (15 dB, the paper) on boresight; off boresight the
    antennas' cross-polar discrimination falls, linearly with the larger of the two
    off-boresight angles, to ``offaxis_isolation_db`` (5 dB) at 90 deg. A wall reflection
    depolarises: after one bounce at most ``reflected_isolation_db`` (5 dB) is left (an
    assumption: the paper says only that reflections limit the technique); co-polarised pairs
    stay at 0 dB.

``time_dithering``
    The host delays each chirp by a random amount, uniform in [0, ``dither_fraction`` x the
    idle time PRI - T_c), drawn afresh for every chirp of every frame. Relative timing with
    every interferer is what matters, so dithering the host (the receiver) randomises the
    interferers' chirp offsets as dithering the transmitters would; the interferers' API
    (:mod:`radarlab.sim.interference`) keeps its regular chirp trains.

``time_frequency_coding`` (synchronised orthogonal time-frequency resources, e.g. GNSS time)
    All radars share one frame period ``tf_frame_period_s`` (40 ms = 25 FPS, inside the
    paper's 25-30) cut into ``tf_time_slots`` slots, and 77-81 GHz cut into
    ``tf_subbands`` sub-bands: ``tf_time_slots x tf_subbands`` orthogonal resources. A radar's
    resource is fixed by its lane (GNSS lane-level position) and its position class:
    ``r = lane * n_classes + class``, slot ``r % tf_time_slots``, sub-band
    ``r // tf_time_slots`` (6 lanes x 4 classes = 24 = 4 slots x 6 sub-bands). Frames start at
    their slot's start with no drift (disciplined clocks) and are shortened to fit the slot
    (``n_chirps`` cut, guard ``tf_guard_s``), the sub-bands ``subband_guard_hz`` apart as
    above; sweeps wider than a sub-band (617 MHz usable) are
    shortened (the SBZA pays that bandwidth cost). Radars on different resources cannot
    overlap in time or in frequency; only same-lane same-class radars share one, and those
    face away from each other -- but a same-lane neighbour a few metres away still reaches
    the host through a back lobe (-25 dB) with the same slot, sub-band and nearly the same
    slope, a coherent collision in every frame of the drop: the residual loss of this
    technique (mostly for the SBZA host), which a plan keyed also on the position along the
    lane would remove.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarlab.sim.highway.topology import MOUNTS, RadarSet
from radarlab.waveform import Waveform

__all__ = [
    "FREQUENCY_CLASSES",
    "FREQUENCY_PLANS",
    "TECHNIQUES",
    "MitigationPlan",
    "check_technique",
    "dither_offsets_s",
    "frequency_band",
    "fit_sweep",
    "host_polarization",
    "polarization_factor",
    "radar_polarization",
    "subband_hz",
    "tf_resource",
    "transform_radars",
]

TECHNIQUES = (
    "none",
    "predefined_frequency",
    "predefined_polarization",
    "time_dithering",
    "time_frequency_coding",
)
#: position classes in sub-band order (predefined frequency, time-frequency coding)
FREQUENCY_CLASSES = ("front", "front_corner", "rear", "rear_corner")
BAND_HZ = (77e9, 81e9)
#: predefined-frequency band plans: "mount" one band per mounting position (7, the paper's
#: "bands based on radar placement"); "class" one per position class (4); "direction" one per
#: (direction of travel, position class) (8), so radars that face each other across the
#: carriageways never share a band
FREQUENCY_PLANS = ("mount", "class", "direction")
POL_V, POL_H = 0, 1


def check_technique(name: str) -> str:
    """``name`` if it is one of :data:`TECHNIQUES`, else ValueError naming the choices."""
    if name not in TECHNIQUES:
        raise ValueError(f"unknown technique {name!r}; expected one of {', '.join(TECHNIQUES)}")
    return name


@dataclass(frozen=True)
class MitigationPlan:
    """Parameters of the techniques (see the module docstring)."""

    frequency_subbands: int = len(FREQUENCY_CLASSES)
    frequency_plan: str = "mount"  # or "class" (4 bands) or "direction" (8 bands); see FREQUENCY_PLANS
    polarization_isolation_db: float = 15.0
    reflected_isolation_db: float = 5.0
    offaxis_isolation_db: float = 5.0
    dither_fraction: float = 1.0
    tf_frame_period_s: float = 0.04
    tf_time_slots: int = 4
    tf_subbands: int = 6
    tf_guard_s: float = 0.2e-3
    subband_guard_hz: float = 50e6

    def __post_init__(self) -> None:
        if self.frequency_subbands < len(FREQUENCY_CLASSES):
            raise ValueError(
                f"frequency_subbands must be >= {len(FREQUENCY_CLASSES)} (one per position class)"
            )
        if self.frequency_plan not in FREQUENCY_PLANS:
            raise ValueError(
                f"frequency_plan must be one of {', '.join(FREQUENCY_PLANS)}, got {self.frequency_plan!r}"
            )
        if not 0.0 <= self.dither_fraction <= 1.0:
            raise ValueError(f"dither_fraction must lie in [0, 1], got {self.dither_fraction}")
        if self.tf_time_slots < 1 or self.tf_subbands < 1:
            raise ValueError("tf_time_slots and tf_subbands must be >= 1")
        if (
            not 0.0
            <= self.subband_guard_hz
            < (BAND_HZ[1] - BAND_HZ[0]) / max(self.frequency_subbands, len(MOUNTS), self.tf_subbands)
        ):
            raise ValueError(f"subband_guard_hz must lie in [0, one sub-band), got {self.subband_guard_hz}")

    @property
    def tf_slot_s(self) -> float:
        """Length of one time slot, s."""
        return self.tf_frame_period_s / self.tf_time_slots


def class_index(mount_ids: np.ndarray) -> np.ndarray:
    """Position-class index (into :data:`FREQUENCY_CLASSES`) of each mount id."""
    table = np.array([FREQUENCY_CLASSES.index(m.position_class) for m in MOUNTS])
    return table[np.asarray(mount_ids, dtype=int)]


def frequency_band(
    mount_ids: np.ndarray, plan: MitigationPlan, heading: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Predefined-frequency sub-band edges (lo, hi), Hz, of each mount: one band per mounting
    position (``plan.frequency_plan == "mount"``, 7 bands of 571 MHz), by position class
    (``"class"``, ``frequency_subbands`` bands), or by direction of travel and position class
    (``"direction"``, 8 bands of 500 MHz: the +x carriageway (``heading`` +1) the lower 2 GHz,
    the -x one the upper; ``heading`` None counts as +1)."""
    mids = np.asarray(mount_ids, dtype=int)
    if plan.frequency_plan == "mount":
        return subband_hz(mids, len(MOUNTS), plan.subband_guard_hz)
    if plan.frequency_plan == "direction":
        back = np.zeros(mids.shape, dtype=int) if heading is None else (np.asarray(heading) < 0).astype(int)
        n_cls = len(FREQUENCY_CLASSES)
        return subband_hz(back * n_cls + class_index(mids), 2 * n_cls, plan.subband_guard_hz)
    return subband_hz(class_index(mids), plan.frequency_subbands, plan.subband_guard_hz)


def subband_hz(index: np.ndarray, n_subbands: int, guard_hz: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Edges (lo, hi) of sub-band ``index`` when 77-81 GHz is cut into ``n_subbands``, Hz, each
    narrowed by ``guard_hz / 2`` on both sides (so neighbours are ``guard_hz`` apart)."""
    width = (BAND_HZ[1] - BAND_HZ[0]) / n_subbands
    lo = BAND_HZ[0] + np.asarray(index, dtype=float) * width
    return lo + 0.5 * guard_hz, lo + width - 0.5 * guard_hz


def tf_resource(
    lane: np.ndarray, mount_ids: np.ndarray, plan: MitigationPlan
) -> tuple[np.ndarray, np.ndarray]:
    """(time slot, sub-band) of radars by lane and mount (time-frequency coding)."""
    r = np.asarray(lane, dtype=int) * len(FREQUENCY_CLASSES) + class_index(mount_ids)
    n_res = plan.tf_time_slots * plan.tf_subbands
    r = r % n_res
    return r % plan.tf_time_slots, r // plan.tf_time_slots


def fit_sweep(
    slope_hz_per_s: np.ndarray, chirp_duration_s: np.ndarray, band_width_hz: np.ndarray
) -> np.ndarray:
    """Ramp durations shortened (same slope) so the sweep fits ``band_width_hz``, s."""
    max_tc = (
        np.asarray(band_width_hz, dtype=float) / np.abs(np.asarray(slope_hz_per_s, dtype=float)) * (1 - 1e-9)
    )
    return np.minimum(np.asarray(chirp_duration_s, dtype=float), max_tc)


def transform_radars(
    technique: str,
    radars: RadarSet,
    mount_ids: np.ndarray,
    lane: np.ndarray,
    plan: MitigationPlan,
    heading: np.ndarray | None = None,
) -> tuple[RadarSet, dict[str, np.ndarray]]:
    """Apply ``technique`` to the radars' waveforms and timing (``heading``: +1 / -1 per
    radar's vehicle, used by the ``"direction"`` band plan).

    Returns the transformed :class:`RadarSet` (carrier band, ramp length, chirps and frame rate
    as the technique sets them) and timing fields: ``synchronized`` (bool: frame starts fixed
    by the resource, no drift), ``slot`` (time slot, -1 when free-running).
    """
    check_technique(technique)
    n = len(radars)
    timing = {"synchronized": np.zeros(n, dtype=bool), "slot": np.full(n, -1)}
    if technique == "predefined_frequency":
        lo, hi = frequency_band(mount_ids, plan, heading)
        tc = fit_sweep(radars.slope_hz_per_s, radars.chirp_duration_s, hi - lo)
        return radars.replace(carrier_lo_hz=lo, carrier_hi_hz=hi, chirp_duration_s=tc), timing
    if technique == "time_frequency_coding":
        slot, band = tf_resource(lane, mount_ids, plan)
        lo, hi = subband_hz(band, plan.tf_subbands, plan.subband_guard_hz)
        tc = fit_sweep(radars.slope_hz_per_s, radars.chirp_duration_s, hi - lo)
        usable = plan.tf_slot_s - plan.tf_guard_s
        n_chirps = np.minimum(radars.n_chirps, np.floor(usable / radars.pri_s).astype(int))
        timing = {"synchronized": np.ones(n, dtype=bool), "slot": slot}
        return radars.replace(
            carrier_lo_hz=lo,
            carrier_hi_hz=hi,
            chirp_duration_s=tc,
            n_chirps=n_chirps,
            frame_rate_hz=np.full(n, 1.0 / plan.tf_frame_period_s),
        ), timing
    return radars, timing


def radar_polarization(technique: str, mount_ids: np.ndarray) -> np.ndarray:
    """POL_V (0) or POL_H (1) per radar: all vertical unless the technique is
    predefined polarisation, which makes backward-facing mounts horizontal."""
    mids = np.asarray(mount_ids, dtype=int)
    if technique != "predefined_polarization":
        return np.full(mids.shape, POL_V)
    backward = np.array([not m.faces_forward for m in MOUNTS])[mids]
    return np.where(backward, POL_H, POL_V)


def host_polarization(technique: str, mount_id: int) -> int:
    """Polarisation of the host's radar under ``technique``."""
    return int(radar_polarization(technique, np.array([mount_id]))[0])


def polarization_factor(
    tx_pol: np.ndarray,
    rx_pol: int,
    reflected: np.ndarray,
    plan: MitigationPlan,
    off_boresight_rad: np.ndarray | None = None,
) -> np.ndarray:
    """Power factor of the polarisation mismatch on each path: 1 when co-polarised; else the
    cross-polar isolation, ``polarization_isolation_db`` on boresight falling linearly with the
    larger off-boresight angle of the two antennas (``off_boresight_rad``) to
    ``offaxis_isolation_db`` at 90 deg (patch antennas lose cross-polar discrimination off axis),
    and ``reflected_isolation_db`` after a wall bounce."""
    cross = np.asarray(tx_pol) != rx_pol
    iso_db = np.full(cross.shape, float(plan.polarization_isolation_db))
    if off_boresight_rad is not None:
        frac = np.clip(np.abs(np.asarray(off_boresight_rad, dtype=float)) / (np.pi / 2), 0.0, 1.0)
        iso_db = iso_db - (plan.polarization_isolation_db - plan.offaxis_isolation_db) * frac
    iso_db = np.where(
        np.asarray(reflected, dtype=bool), np.minimum(iso_db, plan.reflected_isolation_db), iso_db
    )
    return np.where(cross, 10.0 ** (-iso_db / 10.0), 1.0)


def dither_offsets_s(
    waveform: Waveform, idle_s: float, rng: np.random.Generator, plan: MitigationPlan
) -> np.ndarray:
    """Random per-chirp delays of one frame, uniform in [0, dither_fraction x idle_s), s."""
    return rng.uniform(0.0, plan.dither_fraction * max(idle_s, 0.0), waveform.n_chirps)
