"""Radar installation topologies, antenna patterns and the fitting of radars to vehicles.

Topologies (paper, Fig. "interference topology"):

* ``front``   -- 1 radar: a forward LRR at the front centre.
* ``partial`` -- 3 radars: the LRR plus two rear-corner SBZA angled 45 deg outwards
  (boresights 135 and -135 deg in the vehicle frame).
* ``full``    -- 7 radars: the partial set plus a forward SRR at the front centre, a backward
  SRR at the rear centre, and two front-corner SBZA at +-45 deg.

Vehicle frame: x forward, y to the left, origin at the body centre; mounts sit on the outline
(front face x = +L/2, rear face x = -L/2, corners at y = +-W/2).

Antenna patterns (stated here because the paper gives only the gains): a parabolic main lobe
in dB with a floor, the 3GPP TR 38.901 element shape,
``G(theta) = G0 - min(12 (theta / HPBW)^2, A_max)``, with ``A_max = 25 dB`` and half-power
beamwidths LRR 20 deg, SRR 70 deg, SBZA 90 deg, i.e. fields of view (-3 dB) of +-10, +-35 and
+-45 deg. ``G0`` is the type's gain from the paper's table (14, 12.8, 12.8 dBi), used both to
receive (host) and, through the EIRP (P_t + G + 10 log10 #elements: 34.8, 31.8, 28.8 dBm), to
transmit.

Waveforms come from :func:`radarlab.waveform.draw_radar` (uniform within the paper's ranges).
Radars are fitted per vehicle: a vehicle carries its topology's full set with probability
equal to the penetration rate (one uniform number per vehicle, so a higher penetration keeps
every radar of a lower one: the draws are nested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarlab.waveform import RADAR_TYPES, draw_radar

__all__ = [
    "ANTENNAS",
    "HOST_MOUNT",
    "MOUNTS",
    "TOPOLOGIES",
    "AntennaSpec",
    "Mount",
    "RadarSet",
    "antenna_gain_db",
    "draw_mount_waveforms",
    "mount_positions",
]


@dataclass(frozen=True)
class AntennaSpec:
    """Antenna of one radar type: peak gain ``gain_dbi``, half-power beamwidth ``hpbw_deg``,
    floor ``max_attenuation_db`` below the peak (side and back lobes)."""

    gain_dbi: float
    hpbw_deg: float
    max_attenuation_db: float = 25.0

    @property
    def fov_deg(self) -> float:
        """Half-width of the -3 dB field of view, deg."""
        return 0.5 * self.hpbw_deg


ANTENNAS: dict[str, AntennaSpec] = {
    "LRR": AntennaSpec(RADAR_TYPES["LRR"].gain_dbi, 20.0),
    "SRR": AntennaSpec(RADAR_TYPES["SRR"].gain_dbi, 70.0),
    "SBZA": AntennaSpec(RADAR_TYPES["SBZA"].gain_dbi, 90.0),
}
TYPE_NAMES = ("LRR", "SRR", "SBZA")


def antenna_gain_db(kind_code: np.ndarray, off_boresight_rad: np.ndarray) -> np.ndarray:
    """Gain relative to the peak (<= 0 dB) of radars of type codes ``kind_code`` (index into
    ``TYPE_NAMES``) at angles ``off_boresight_rad`` from their boresights."""
    hpbw = np.array([ANTENNAS[k].hpbw_deg for k in TYPE_NAMES])[np.asarray(kind_code, dtype=int)]
    floor = np.array([ANTENNAS[k].max_attenuation_db for k in TYPE_NAMES])[np.asarray(kind_code, dtype=int)]
    theta_deg = np.degrees(np.abs(np.angle(np.exp(1j * np.asarray(off_boresight_rad, dtype=float)))))
    return -np.minimum(12.0 * (theta_deg / hpbw) ** 2, floor)


@dataclass(frozen=True)
class Mount:
    """One mounting position: radar type, where on the outline (``x_side`` +1 front / -1 rear,
    ``y_side`` +1 left / 0 centre / -1 right), boresight in the vehicle frame (deg), the
    position class the predefined-frequency and -polarization plans key on, and whether it
    faces forward."""

    name: str
    radar_type: str
    x_side: int
    y_side: int
    boresight_deg: float
    position_class: str

    @property
    def faces_forward(self) -> bool:
        """True when the boresight points into the forward half-plane."""
        return abs(((self.boresight_deg + 180.0) % 360.0) - 180.0) < 90.0


#: every mounting position of the full topology, in a fixed order (index = mount id)
MOUNTS: tuple[Mount, ...] = (
    Mount("front_lrr", "LRR", +1, 0, 0.0, "front"),
    Mount("rear_left_sbza", "SBZA", -1, +1, 135.0, "rear_corner"),
    Mount("rear_right_sbza", "SBZA", -1, -1, -135.0, "rear_corner"),
    Mount("front_srr", "SRR", +1, 0, 0.0, "front"),
    Mount("rear_srr", "SRR", -1, 0, 180.0, "rear"),
    Mount("front_left_sbza", "SBZA", +1, +1, 45.0, "front_corner"),
    Mount("front_right_sbza", "SBZA", +1, -1, -45.0, "front_corner"),
)
MOUNT_INDEX = {m.name: i for i, m in enumerate(MOUNTS)}

#: topology -> mount ids it fits
TOPOLOGIES: dict[str, tuple[int, ...]] = {
    "front": (0,),
    "partial": (0, 1, 2),
    "full": (0, 1, 2, 3, 4, 5, 6),
}

#: where the host's radar under test sits, by its type: the LRR and SRR at the front centre
#: looking ahead, the SBZA at the rear-right corner (towards the inner lanes and the opposite
#: carriageway) looking back at 45 deg.
HOST_MOUNT: dict[str, int] = {"LRR": 0, "SRR": 3, "SBZA": 2}


def mount_positions(
    x_m: np.ndarray,
    y_m: np.ndarray,
    length_m: np.ndarray,
    width_m: np.ndarray,
    heading: np.ndarray,
    mount_ids: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Global positions (N, 2), m, and boresight azimuths (N,), rad, of mounts ``mount_ids`` on
    vehicles with centres (x_m, y_m), sizes and ``heading`` (+1 towards +x, -1 towards -x);
    all arrays (N,)."""
    mids = np.asarray(mount_ids, dtype=int)
    xs = np.array([m.x_side for m in MOUNTS], dtype=float)[mids]
    ys = np.array([m.y_side for m in MOUNTS], dtype=float)[mids]
    bore = np.radians(np.array([m.boresight_deg for m in MOUNTS]))[mids]
    h = np.asarray(heading, dtype=float)
    pos = np.stack(
        [
            np.asarray(x_m) + h * xs * 0.5 * np.asarray(length_m),
            np.asarray(y_m) + h * ys * 0.5 * np.asarray(width_m),
        ],
        axis=1,
    )
    azimuth = np.where(h > 0, bore, bore + np.pi)
    return pos, np.angle(np.exp(1j * azimuth))


@dataclass(frozen=True)
class RadarSet:
    """Waveform parameters of many radars as arrays (one row per radar), SI units.

    ``kind`` is the index into ``TYPE_NAMES``; ``carrier_lo_hz``/``carrier_hi_hz`` the range
    the ramp start may take (where in it a radar's ramp starts is drawn once per drop,
    :mod:`radarlab.sim.highway.study`); ``eirp_dbm`` the type's EIRP.
    """

    kind: np.ndarray
    slope_hz_per_s: np.ndarray
    chirp_duration_s: np.ndarray
    pri_s: np.ndarray
    n_chirps: np.ndarray
    frame_rate_hz: np.ndarray
    carrier_hz: np.ndarray
    carrier_lo_hz: np.ndarray
    carrier_hi_hz: np.ndarray
    eirp_dbm: np.ndarray

    def take(self, index: np.ndarray) -> RadarSet:
        """The radars at ``index``."""
        return RadarSet(*(getattr(self, f)[index] for f in self.__dataclass_fields__))

    def replace(self, **arrays: np.ndarray) -> RadarSet:
        """A copy with some arrays replaced."""
        fields = {f: getattr(self, f) for f in self.__dataclass_fields__}
        fields.update(arrays)
        return RadarSet(**fields)

    def __len__(self) -> int:
        return len(self.kind)

    @property
    def sweep_hz(self) -> np.ndarray:
        """Swept RF bandwidth of each ramp, Hz."""
        return np.abs(self.slope_hz_per_s) * self.chirp_duration_s


def draw_mount_waveforms(n_vehicles: int, rng: np.random.Generator) -> RadarSet:
    """Waveforms for every mount of every vehicle, drawn with :func:`draw_radar` (rows ordered
    vehicle-major: row = vehicle * len(MOUNTS) + mount)."""
    rows = []
    for _ in range(n_vehicles):
        for mount in MOUNTS:
            wf, eirp = draw_radar(mount.radar_type, rng)
            rows.append(
                (
                    TYPE_NAMES.index(mount.radar_type),
                    wf.slope_hz_per_s,
                    wf.chirp_duration_s,
                    wf.pri_s,
                    wf.n_chirps,
                    wf.frame_rate_hz,
                    wf.carrier_hz,
                    eirp,
                )
            )
    return radar_set_from_rows(rows)


def radar_set_from_rows(rows: list[tuple]) -> RadarSet:
    """A :class:`RadarSet` from tuples (kind, slope, T_c, PRI, n_chirps, FPS, carrier, EIRP)."""
    arr = np.array(rows, dtype=float).reshape(-1, 8)
    kind = arr[:, 0].astype(int)
    lo = np.array([RADAR_TYPES[k].carrier_range_hz[0] for k in TYPE_NAMES])[kind]
    hi = np.array([RADAR_TYPES[k].carrier_range_hz[1] for k in TYPE_NAMES])[kind]
    return RadarSet(
        kind=kind,
        slope_hz_per_s=arr[:, 1],
        chirp_duration_s=arr[:, 2],
        pri_s=arr[:, 3],
        n_chirps=arr[:, 4].astype(int),
        frame_rate_hz=arr[:, 5],
        carrier_hz=arr[:, 6],
        carrier_lo_hz=lo,
        carrier_hi_hz=hi,
        eirp_dbm=arr[:, 7],
    )
