"""LFM-CW (FMCW) waveforms: parameters, derived quantities, the Radar A preset and the
paper's LRR / SRR / SBZA parameter ranges with seeded random draws.

Conventions (``docs/physics.md``):

* ``carrier_hz`` is the ramp **start** frequency; the ramp rises at ``slope_hz_per_s`` for
  ``chirp_duration_s`` (T_c), one chirp every ``pri_s``.
* Sampling starts ``adc_start_s`` after the ramp start and takes ``n_samples`` at
  ``sample_rate_hz``; the swept bandwidth that sets the range resolution is the one over the
  sampled part of the ramp.
* The IF is complex (I/Q) with a pass band [0, f_s) unless ``complex_if`` is False, in which
  case it is real with a pass band [0, f_s/2).
* ``n_chirps`` counts every chirp of a frame; with TDM-MIMO over ``n_tx`` transmitters the
  Doppler FFT runs over ``n_chirps // n_tx`` loops of period ``n_tx * pri_s``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S

__all__ = [
    "RADAR_A",
    "RADAR_TYPES",
    "RadarTypeSpec",
    "Waveform",
    "draw_radar",
    "draw_waveform",
]

#: Waveform fields that are written as attributes of an ADC dataset (the manifest's
#: ``[waveform]`` keys are the same names).
WAVEFORM_KEYS = (
    "carrier_hz",
    "slope_hz_per_s",
    "sample_rate_hz",
    "n_samples",
    "chirp_duration_s",
    "pri_s",
    "n_chirps",
    "frame_rate_hz",
    "n_rx",
    "n_tx",
    "adc_start_s",
    "complex_if",
)


def _is_number(value: object) -> bool:
    """A finite real number (a bool is not one: ``True`` would read as 1)."""
    return (
        not isinstance(value, bool | np.bool_)
        and isinstance(value, int | float | np.floating | np.integer)
        and math.isfinite(value)
    )


@dataclass(frozen=True)
class Waveform:
    """One LFM-CW radar waveform, in SI units.

    Construction validates every field and raises ``ValueError`` naming the first one that is
    wrong (non-finite, not positive, a chirp that does not fit its PRI, sampling that does not
    fit the chirp, chirps that do not fit the frame).
    """

    carrier_hz: float
    slope_hz_per_s: float
    sample_rate_hz: float
    n_samples: int
    chirp_duration_s: float
    pri_s: float
    n_chirps: int
    frame_rate_hz: float
    n_rx: int = 1
    n_tx: int = 1
    adc_start_s: float = 0.0
    complex_if: bool = True
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for key in ("carrier_hz", "sample_rate_hz", "chirp_duration_s", "pri_s", "frame_rate_hz"):
            value = getattr(self, key)
            if not _is_number(value):
                raise ValueError(f"waveform {key} must be a finite number, got {value!r}")
            if value <= 0:
                raise ValueError(f"waveform {key} must be positive, got {value!r}")
            object.__setattr__(self, key, float(value))
        slope = self.slope_hz_per_s
        if not _is_number(slope):
            raise ValueError(f"waveform slope_hz_per_s must be a finite number, got {slope!r}")
        if slope == 0:
            raise ValueError("waveform slope_hz_per_s must be non-zero")
        object.__setattr__(self, "slope_hz_per_s", float(slope))
        for key in ("n_samples", "n_chirps", "n_rx", "n_tx"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"waveform {key} must be a positive integer, got {value!r}")
            object.__setattr__(self, key, int(value))
        if not _is_number(self.adc_start_s) or self.adc_start_s < 0:
            raise ValueError(f"waveform adc_start_s must be >= 0, got {self.adc_start_s!r}")
        object.__setattr__(self, "adc_start_s", float(self.adc_start_s))
        if not isinstance(self.complex_if, bool | np.bool_):
            raise ValueError(f"waveform complex_if must be true or false, got {self.complex_if!r}")
        object.__setattr__(self, "complex_if", bool(self.complex_if))
        if self.chirp_duration_s > self.pri_s * (1 + 1e-9):
            raise ValueError(
                f"waveform chirp_duration_s ({self.chirp_duration_s * 1e6:.3f} us) does not fit its "
                f"pri_s ({self.pri_s * 1e6:.3f} us)"
            )
        if self.adc_start_s + self.sampling_duration_s > self.chirp_duration_s * (1 + 1e-6):
            raise ValueError(
                f"waveform sampling (adc_start_s + n_samples / sample_rate_hz = "
                f"{(self.adc_start_s + self.sampling_duration_s) * 1e6:.3f} us) does not fit "
                f"chirp_duration_s ({self.chirp_duration_s * 1e6:.3f} us)"
            )
        if self.frame_duration_s > self.frame_period_s * (1 + 1e-9):
            raise ValueError(
                f"waveform n_chirps * pri_s ({self.frame_duration_s * 1e3:.3f} ms) does not fit the "
                f"frame period 1 / frame_rate_hz ({self.frame_period_s * 1e3:.3f} ms)"
            )
        if self.n_chirps % self.n_tx:
            raise ValueError(
                f"waveform n_chirps ({self.n_chirps}) must be a multiple of n_tx ({self.n_tx}) for TDM-MIMO"
            )

    # --- derived quantities ------------------------------------------------------------
    @property
    def sampling_duration_s(self) -> float:
        """Time spanned by the ADC samples of one chirp, s."""
        return self.n_samples / self.sample_rate_hz

    @property
    def bandwidth_hz(self) -> float:
        """Swept bandwidth over the sampled part of the chirp, Hz (sets the range resolution)."""
        return abs(self.slope_hz_per_s) * self.sampling_duration_s

    @property
    def sweep_bandwidth_hz(self) -> float:
        """Swept bandwidth over the whole ramp (T_c), Hz (sets the RF occupancy)."""
        return abs(self.slope_hz_per_s) * self.chirp_duration_s

    @property
    def centre_frequency_hz(self) -> float:
        """RF frequency at the middle of the sampled part of the ramp, Hz."""
        return self.carrier_hz + self.slope_hz_per_s * (self.adc_start_s + 0.5 * self.sampling_duration_s)

    @property
    def wavelength_m(self) -> float:
        """Wavelength at :attr:`centre_frequency_hz`, m."""
        return SPEED_OF_LIGHT_M_PER_S / self.centre_frequency_hz

    @property
    def range_resolution_m(self) -> float:
        """c / (2 B) with B the sampled swept bandwidth, m."""
        return SPEED_OF_LIGHT_M_PER_S / (2.0 * self.bandwidth_hz)

    @property
    def if_bandwidth_hz(self) -> float:
        """Width of the IF pass band: f_s for complex I/Q sampling, f_s / 2 for real, Hz."""
        return self.sample_rate_hz if self.complex_if else 0.5 * self.sample_rate_hz

    @property
    def max_range_m(self) -> float:
        """IF-limited (unambiguous) range: the beat frequency reaches the IF band edge, m."""
        return self.if_bandwidth_hz * SPEED_OF_LIGHT_M_PER_S / (2.0 * abs(self.slope_hz_per_s))

    @property
    def n_loops(self) -> int:
        """Chirps per transmitter per frame (the Doppler FFT length before zero padding)."""
        return self.n_chirps // self.n_tx

    @property
    def doppler_period_s(self) -> float:
        """Time between two chirps of the same transmitter, s."""
        return self.pri_s * self.n_tx

    @property
    def velocity_resolution_mps(self) -> float:
        """lambda / (2 N_loops T_loop), m/s."""
        return self.wavelength_m / (2.0 * self.n_loops * self.doppler_period_s)

    @property
    def max_velocity_mps(self) -> float:
        """Unambiguous radial velocity, ± lambda / (4 T_loop), m/s."""
        return self.wavelength_m / (4.0 * self.doppler_period_s)

    @property
    def frame_duration_s(self) -> float:
        """Active part of a frame: n_chirps * PRI, s."""
        return self.n_chirps * self.pri_s

    @property
    def frame_period_s(self) -> float:
        """1 / frame rate, s."""
        return 1.0 / self.frame_rate_hz

    @property
    def chirp_duty_cycle(self) -> float:
        """T_c / PRI: fraction of a chirp period spent ramping."""
        return self.chirp_duration_s / self.pri_s

    @property
    def frame_duty_cycle(self) -> float:
        """n_chirps * PRI * FPS: fraction of time spent in a frame's chirp sequence."""
        return self.frame_duration_s * self.frame_rate_hz

    @property
    def transmit_duty_cycle(self) -> float:
        """n_chirps * T_c * FPS: fraction of time the radar is ramping (eta in the physics notes)."""
        return self.n_chirps * self.chirp_duration_s * self.frame_rate_hz

    @property
    def n_virtual(self) -> int:
        """Virtual channels: n_tx * n_rx."""
        return self.n_tx * self.n_rx

    # --- conversions ---------------------------------------------------------------------
    def replace(self, **changes: Any) -> Waveform:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_attrs(self) -> dict[str, Any]:
        """The waveform as dataset attributes (unit-suffixed names, plain Python scalars)."""
        out: dict[str, Any] = {k: getattr(self, k) for k in WAVEFORM_KEYS}
        out["complex_if"] = int(self.complex_if)  # netCDF has no bool attribute
        if self.name:
            out["waveform_name"] = self.name
        return out

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> Waveform:
        """Rebuild a waveform from dataset attributes or a manifest ``[waveform]`` table.

        Raises ``ValueError`` naming the missing or unknown key.
        """
        required = (
            "carrier_hz",
            "slope_hz_per_s",
            "sample_rate_hz",
            "n_samples",
            "chirp_duration_s",
            "pri_s",
            "n_chirps",
            "frame_rate_hz",
        )
        missing = [k for k in required if k not in attrs]
        if missing:
            raise ValueError(f"waveform is missing {', '.join(missing)}")
        kwargs: dict[str, Any] = {}
        for key in WAVEFORM_KEYS:
            if key in attrs:
                value = attrs[key]
                if isinstance(value, np.generic):
                    value = value.item()
                kwargs[key] = value
        for key in ("n_samples", "n_chirps", "n_rx", "n_tx"):
            if key in kwargs and isinstance(kwargs[key], float) and kwargs[key].is_integer():
                kwargs[key] = int(kwargs[key])
        flag = kwargs.get("complex_if")
        if not isinstance(flag, bool) and isinstance(flag, int) and flag in (0, 1):
            kwargs["complex_if"] = bool(flag)  # stored as 0 / 1 (netCDF has no bool attribute)
        name = attrs.get("waveform_name", attrs.get("name", ""))
        return cls(**kwargs, name=str(name))

    def summary(self) -> str:
        """One line: carrier, slope, sampling, chirps, frame rate and the derived resolutions."""
        return (
            f"{self.carrier_hz / 1e9:.3f} GHz start, {self.slope_hz_per_s / 1e12:.3f} MHz/us, "
            f"{self.n_samples} samples at {self.sample_rate_hz / 1e6:.3f} MHz, {self.n_chirps} chirps "
            f"(PRI {self.pri_s * 1e6:.2f} us, T_c {self.chirp_duration_s * 1e6:.2f} us), "
            f"{self.frame_rate_hz:g} FPS, {self.n_tx} TX x {self.n_rx} RX; "
            f"dR {self.range_resolution_m:.3f} m, R_max {self.max_range_m:.1f} m, "
            f"dv {self.velocity_resolution_mps:.3f} m/s, v_max ±{self.max_velocity_mps:.2f} m/s"
        )


#: Radar A of the paper (Table "Radar A waveform"): 472 complex samples per chirp at 25 MHz,
#: ramp starting at 76.889 GHz, 4 RX.
RADAR_A = Waveform(
    carrier_hz=76.889e9,
    slope_hz_per_s=26e12,
    sample_rate_hz=25e6,
    n_samples=472,
    chirp_duration_s=18.88e-6,
    pri_s=27.4e-6,
    n_chirps=512,
    frame_rate_hz=15.0,
    n_rx=4,
    n_tx=1,
    name="radar-a",
)


@dataclass(frozen=True)
class RadarTypeSpec:
    """Parameter ranges of one radar type (paper, Table "Radar waveform parameters").

    Every ``*_range`` is ``(min, max)`` in SI units; draws are uniform within them.
    """

    name: str
    pri_range_s: tuple[float, float]
    slope_range_hz_per_s: tuple[float, float]
    chirp_duration_range_s: tuple[float, float]
    carrier_range_hz: tuple[float, float]
    n_chirps_range: tuple[int, int]
    frame_rate_range_hz: tuple[float, float]
    n_elements: int
    element_power_dbm: float
    gain_dbi: float

    @property
    def eirp_dbm(self) -> float:
        """EIRP = P_t + G + 10 log10(#elements), dBm (LRR 34.8, SRR 31.8, SBZA 28.8)."""
        return self.element_power_dbm + self.gain_dbi + 10.0 * math.log10(self.n_elements)


_US = 1e-6
_MHZ_PER_US = 1e12
RADAR_TYPES: dict[str, RadarTypeSpec] = {
    "LRR": RadarTypeSpec(
        "LRR",
        (18 * _US, 20 * _US),
        (9 * _MHZ_PER_US, 11 * _MHZ_PER_US),
        (14 * _US, 16 * _US),
        (77e9, 81e9),
        (256, 512),
        (25.0, 30.0),
        12,
        10.0,
        14.0,
    ),
    "SRR": RadarTypeSpec(
        "SRR",
        (22 * _US, 27 * _US),
        (27 * _MHZ_PER_US, 33 * _MHZ_PER_US),
        (15 * _US, 20 * _US),
        (77e9, 81e9),
        (128, 256),
        (25.0, 30.0),
        8,
        10.0,
        12.8,
    ),
    "SBZA": RadarTypeSpec(
        "SBZA",
        (30 * _US, 35 * _US),
        (35 * _MHZ_PER_US, 39 * _MHZ_PER_US),
        (20 * _US, 25 * _US),
        (77e9, 81e9),
        (128, 256),
        (25.0, 30.0),
        4,
        10.0,
        12.8,
    ),
}
#: The paper's anechoic interferers are ultra-short-range radars running "waveforms consistent
#: with the simulation settings": SRR ramps, transmitted on one 10 dBm element at a time through
#: a wide-field-of-view patch of about 6.5 dBi (+-60 deg), so EIRP 16.5 dBm. (A 4-element
#: 12.8 dBi SRR front end would give 28.8 dBm, a beam far narrower than a USRR's.)
RADAR_TYPES["USRR"] = dataclasses.replace(RADAR_TYPES["SRR"], name="USRR", n_elements=1, gain_dbi=6.5)


def draw_waveform(
    kind: str,
    rng: np.random.Generator,
    *,
    sample_rate_hz: float = 25e6,
    n_rx: int = 1,
    carrier_hz: float | None = None,
) -> Waveform:
    """Draw one waveform of radar type ``kind`` ("LRR", "SRR", "SBZA", "USRR") uniformly within
    the paper's ranges.

    The ramp start is drawn uniformly on the type's carrier range (77-81 GHz), as the paper's
    table states it (the sweep may end above 81 GHz). The ADC of a drawn radar samples the whole
    ramp at ``sample_rate_hz`` (``n_samples = floor(T_c * f_s)``).
    ``carrier_hz`` fixes the ramp start instead of drawing it.
    """
    try:
        spec = RADAR_TYPES[kind.upper()]
    except KeyError:
        raise ValueError(f"unknown radar type {kind!r}; expected one of {sorted(RADAR_TYPES)}") from None
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator (seed it for reproducible draws)")
    pri = rng.uniform(*spec.pri_range_s)
    slope = rng.uniform(*spec.slope_range_hz_per_s)
    t_c = min(rng.uniform(*spec.chirp_duration_range_s), pri)
    n_chirps = int(rng.integers(spec.n_chirps_range[0], spec.n_chirps_range[1] + 1))
    fps_hi = min(spec.frame_rate_range_hz[1], 1.0 / (n_chirps * pri))
    fps = rng.uniform(min(spec.frame_rate_range_hz[0], fps_hi), fps_hi)
    f_lo, f_hi = spec.carrier_range_hz
    fc = rng.uniform(f_lo, f_hi) if carrier_hz is None else float(carrier_hz)
    n_samples = max(1, int(math.floor(t_c * sample_rate_hz * (1 - 1e-9))))
    return Waveform(
        carrier_hz=fc,
        slope_hz_per_s=slope,
        sample_rate_hz=sample_rate_hz,
        n_samples=n_samples,
        chirp_duration_s=t_c,
        pri_s=pri,
        n_chirps=n_chirps,
        frame_rate_hz=fps,
        n_rx=n_rx,
        name=spec.name,
    )


def draw_radar(kind: str, rng: np.random.Generator, **kwargs: Any) -> tuple[Waveform, float]:
    """Draw a waveform of type ``kind`` and return it with the type's EIRP in dBm."""
    waveform = draw_waveform(kind, rng, **kwargs)
    return waveform, RADAR_TYPES[kind.upper()].eirp_dbm
