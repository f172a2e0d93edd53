"""Physical constants and closed-form radar relations, in SI units.

Powers in W unless the name says dBm; gains and losses linear unless the name says dB/dBi.
Everything here is vectorised over numpy arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

SPEED_OF_LIGHT_M_PER_S = 299_792_458.0
BOLTZMANN_J_PER_K = 1.380649e-23
T0_K = 290.0

#: Concrete at 76.7 GHz (3 cm plate), the paper's wall model.
CONCRETE_INDEX_77GHZ = complex(2.52, -0.076)

__all__ = [
    "BOLTZMANN_J_PER_K",
    "CONCRETE_INDEX_77GHZ",
    "SPEED_OF_LIGHT_M_PER_S",
    "T0_K",
    "db",
    "dbm_to_w",
    "field_power_dbm",
    "field_range_m",
    "fresnel_te",
    "fresnel_tm",
    "friis_received_power_w",
    "max_range_m",
    "max_range_scale",
    "noise_rise_from_range_loss_db",
    "radar_received_power_w",
    "range_loss_fraction",
    "sim_range_m",
    "thermal_noise_power_w",
    "power_mean_db",
    "undb",
    "w_to_dbm",
    "wavelength_m",
]


def _finite(name: str, value: ArrayLike) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _positive(name: str, value: ArrayLike) -> np.ndarray:
    arr = _finite(name, value)
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return arr


def _out(arr: np.ndarray):
    return arr.item() if arr.ndim == 0 else arr


def db(power_ratio: ArrayLike) -> np.ndarray | float:
    """10 log10 of a power ratio."""
    return _out(10.0 * np.log10(np.asarray(power_ratio, dtype=float)))


def undb(value_db: ArrayLike) -> np.ndarray | float:
    """Power ratio from dB."""
    return _out(10.0 ** (np.asarray(value_db, dtype=float) / 10.0))


def power_mean_db(
    values_db: ArrayLike, axis: int | None = None, *, skipna: bool = False
) -> np.ndarray | float:
    """The dB power average: 10 log10 of the mean of 10^(x/10) over ``axis`` (all values when
    None), in the dB of the input; ``skipna`` leaves NaN out."""
    x = np.asarray(values_db, dtype=float)
    mean = np.nanmean if skipna else np.mean
    with np.errstate(invalid="ignore", divide="ignore"):
        return _out(10.0 * np.log10(mean(10.0 ** (x / 10.0), axis=axis)))


def dbm_to_w(power_dbm: ArrayLike) -> np.ndarray | float:
    """W from dBm."""
    return _out(1e-3 * 10.0 ** (np.asarray(power_dbm, dtype=float) / 10.0))


def w_to_dbm(power_w: ArrayLike) -> np.ndarray | float:
    """dBm from W."""
    return _out(10.0 * np.log10(np.asarray(power_w, dtype=float) / 1e-3))


def wavelength_m(frequency_hz: ArrayLike) -> np.ndarray | float:
    """c / f, m."""
    return _out(SPEED_OF_LIGHT_M_PER_S / _positive("frequency_hz", frequency_hz))


def friis_received_power_w(
    eirp_w: ArrayLike, rx_gain: ArrayLike, wavelength_m: ArrayLike, range_m: ArrayLike
) -> np.ndarray | float:
    """One-way Friis: P_r = EIRP * G_r * lambda^2 / (4 pi R)^2, W."""
    lam = _positive("wavelength_m", wavelength_m)
    r = _positive("range_m", range_m)
    return _out(_finite("eirp_w", eirp_w) * _finite("rx_gain", rx_gain) * lam**2 / (4 * np.pi * r) ** 2)


def radar_received_power_w(
    tx_power_w: ArrayLike,
    tx_gain: ArrayLike,
    rx_gain: ArrayLike,
    wavelength_m: ArrayLike,
    rcs_m2: ArrayLike,
    range_m: ArrayLike,
) -> np.ndarray | float:
    """Monostatic radar equation: P_r = P_t G_t G_r lambda^2 sigma / ((4 pi)^3 R^4), W."""
    lam = _positive("wavelength_m", wavelength_m)
    r = _positive("range_m", range_m)
    num = _finite("tx_power_w", tx_power_w) * _finite("tx_gain", tx_gain) * _finite("rx_gain", rx_gain)
    return _out(num * lam**2 * _finite("rcs_m2", rcs_m2) / ((4 * np.pi) ** 3 * r**4))


def thermal_noise_power_w(
    noise_figure_db: ArrayLike, bandwidth_hz: ArrayLike, temperature_k: float = T0_K
) -> np.ndarray | float:
    """k T0 F B, W."""
    f = 10.0 ** (_finite("noise_figure_db", noise_figure_db) / 10.0)
    return _out(
        BOLTZMANN_J_PER_K
        * _positive("temperature_k", temperature_k)
        * f
        * _positive("bandwidth_hz", bandwidth_hz)
    )


def max_range_m(
    tx_power_w: ArrayLike,
    tx_gain: ArrayLike,
    rx_gain: ArrayLike,
    wavelength_m: ArrayLike,
    rcs_m2: ArrayLike,
    noise_power_w: ArrayLike,
    snr_min_db: ArrayLike,
    processing_gain_db: ArrayLike = 0.0,
) -> np.ndarray | float:
    """Range at which the post-processing SNR falls to ``snr_min_db``, m.

    R_max = (P_t G_t G_r lambda^2 sigma G_p / ((4 pi)^3 N SNR_min))^(1/4), with N the noise
    power in the receiver bandwidth (k T0 F B) and G_p the coherent processing gain.
    """
    lam = _positive("wavelength_m", wavelength_m)
    n = _positive("noise_power_w", noise_power_w)
    snr = 10.0 ** (_finite("snr_min_db", snr_min_db) / 10.0)
    gp = 10.0 ** (_finite("processing_gain_db", processing_gain_db) / 10.0)
    num = _finite("tx_power_w", tx_power_w) * _finite("tx_gain", tx_gain) * _finite("rx_gain", rx_gain)
    return _out((num * lam**2 * _finite("rcs_m2", rcs_m2) * gp / ((4 * np.pi) ** 3 * n * snr)) ** 0.25)


def max_range_scale(noise_rise_db: ArrayLike) -> np.ndarray | float:
    """Factor on R_max after the noise floor (or SNR loss) rises by ``noise_rise_db``: 10^(-dNF/40)."""
    return _out(10.0 ** (-_finite("noise_rise_db", noise_rise_db) / 40.0))


def range_loss_fraction(noise_rise_db: ArrayLike) -> np.ndarray | float:
    """Fractional loss of R_max for a noise-floor rise: 1 - 10^(-dNF/40) (6.5 dB -> 0.312)."""
    return _out(1.0 - np.asarray(max_range_scale(noise_rise_db)))


def noise_rise_from_range_loss_db(range_scale: ArrayLike) -> np.ndarray | float:
    """Inverse of :func:`max_range_scale`: the noise rise (dB) that scales R_max by ``range_scale``."""
    return _out(-40.0 * np.log10(_positive("range_scale", range_scale)))


def field_range_m(sim_range_m: ArrayLike, field_power_dbm: ArrayLike, sim_power_dbm: ArrayLike):
    """R_field = R_sim * sqrt(P_field / P_sim), m: where a radar of power P_field must stand to
    deliver the power of a radar of power P_sim at R_sim (one-way Friis)."""
    r = _positive("sim_range_m", sim_range_m)
    p_field = _finite("field_power_dbm", field_power_dbm)
    ratio = 10.0 ** ((p_field - _finite("sim_power_dbm", sim_power_dbm)) / 10)
    return _out(r * np.sqrt(ratio))


def sim_range_m(field_range_m: ArrayLike, field_power_dbm: ArrayLike, sim_power_dbm: ArrayLike):
    """Inverse of :func:`field_range_m`: R_sim = R_field * sqrt(P_sim / P_field), m."""
    r = _positive("field_range_m", field_range_m)
    p_sim = _finite("sim_power_dbm", sim_power_dbm)
    ratio = 10.0 ** ((p_sim - _finite("field_power_dbm", field_power_dbm)) / 10)
    return _out(r * np.sqrt(ratio))


def field_power_dbm(sim_range_m: ArrayLike, sim_power_dbm: ArrayLike, field_range_m: ArrayLike):
    """P_field = P_sim (R_field / R_sim)^2, dBm (55 m at 35 dBm -> 5 m at 14.17 dBm)."""
    rs = _positive("sim_range_m", sim_range_m)
    rf = _positive("field_range_m", field_range_m)
    return _out(_finite("sim_power_dbm", sim_power_dbm) + 20.0 * np.log10(rf / rs))


def _fresnel_check(n: complex | ArrayLike, theta_rad: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    nn = np.asarray(n, dtype=complex)
    th = _finite("theta_rad", theta_rad)
    if np.any(th < 0) or np.any(th > np.pi / 2 + 1e-12):
        raise ValueError(f"theta_rad (incidence from the normal) must lie in [0, pi/2], got {theta_rad!r}")
    if not np.all(np.isfinite(nn)) or np.any(nn == 0):
        raise ValueError(f"refractive index n must be finite and non-zero, got {n!r}")
    return nn, th


def fresnel_tm(n: complex | ArrayLike, theta_rad: ArrayLike) -> np.ndarray | complex:
    """Parallel-polarised (TM) amplitude reflection coefficient, air to a medium of complex
    index ``n``, for incidence ``theta_rad`` from the normal (the paper's R'_p):

    R_p = (n^2 cos(theta) - sqrt(n^2 - sin^2 theta)) / (n^2 cos(theta) + sqrt(n^2 - sin^2 theta)).
    """
    nn, th = _fresnel_check(n, theta_rad)
    root = np.sqrt(nn**2 - np.sin(th) ** 2)
    r = (nn**2 * np.cos(th) - root) / (nn**2 * np.cos(th) + root)
    return r.item() if np.ndim(r) == 0 else r


def fresnel_te(n: complex | ArrayLike, theta_rad: ArrayLike) -> np.ndarray | complex:
    """Perpendicular-polarised (TE) amplitude reflection coefficient:
    R_s = (cos(theta) - sqrt(n^2 - sin^2 theta)) / (cos(theta) + sqrt(n^2 - sin^2 theta)).

    A vertically polarised radar in front of a vertical wall sees this case (E normal to the
    plane of incidence); the paper uses :func:`fresnel_tm`.
    """
    nn, th = _fresnel_check(n, theta_rad)
    root = np.sqrt(nn**2 - np.sin(th) ** 2)
    r = (np.cos(th) - root) / (np.cos(th) + root)
    return r.item() if np.ndim(r) == 0 else r
