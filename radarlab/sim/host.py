"""The simulated host radar: waveform, link budget, receive chain and virtual array.

Units and conventions (``docs/physics.md``):

* IF samples are complex amplitudes in sqrt(W) referred to the receiver input and multiplied
  by ``sqrt(receive_gain)``: a signal of power ``P`` W at the antenna port gives samples of
  mean power ``P * receive_gain``; thermal noise per complex sample is
  ``k * T0 * F * f_s * receive_gain`` (:attr:`Host.noise_power_w`).
* The dechirped IF is ``tx * conj(rx)``: an echo from range ``R`` beats at ``+slope * 2R/c``
  (inside the complex pass band [0, f_s)), an interferer at ``f_v - f_i + alpha_i * tau``.
* :class:`IFFilter` is the IF band and its low-pass model: an ideal band ``[band_low_hz,
  band_high_hz)`` or a Butterworth of order ``n`` centred on the band (``|H|^2 = 1 / (1 +
  ((f - f_mid) / (B/2))^(2n))``, -3 dB at the band edges; the complex-IF equivalent of the
  high-pass + low-pass pair of an I/Q front end with image rejection). The response is taken as
  exactly zero where it falls below ``floor_db``: that bounds where interference is synthesised.
* Channels: ``rx_positions_m`` / ``tx_positions_m`` along the array axis (default half-wavelength
  RX spacing and TX spacing ``n_rx`` half-wavelengths, the usual TDM-MIMO virtual ULA). A
  plane wave from azimuth ``theta`` (positive toward +x) reaches an element at ``x`` earlier by
  ``x sin(theta) / c``, which in ``tx * conj(rx)`` is the phase ``exp(-j 2 pi x sin(theta) / lambda)``.
* Antenna patterns are optional callables ``azimuth_deg -> gain relative to the peak, dB``
  (:func:`gaussian_pattern` builds one); without a pattern the gain is the peak gain everywhere.
* Stepped FM: ``carrier_step_hz`` (0: a plain chirp sequence) moves the carrier of chirp ``k``
  (time order) to ``carrier_hz + (k mod n_carrier_steps) * carrier_step_hz``
  (``n_carrier_steps = 0``: every chirp of the frame its own step) (:meth:`Host.chirp_carriers_hz`).
  The slope, sampling and timing are those of the waveform.
* ADC: ``adc_bits`` (None: no quantisation) and ``adc_full_scale`` (amplitude per rail, same
  units as the samples; None: no clipping). Clipping happens where I or Q exceeds full scale.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from radarlab.errors import InputError
from radarlab.physics import BOLTZMANN_J_PER_K, T0_K, dbm_to_w, undb
from radarlab.waveform import Waveform

__all__ = ["FILTER_SHAPES", "Host", "IFFilter", "gaussian_pattern", "host_from_receiver"]

FILTER_SHAPES = ("ideal", "butterworth")

Pattern = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class IFFilter:
    """IF pass band ``[band_low_hz, band_high_hz)`` and its shape (ideal or Butterworth order n).

    ``floor_db`` (negative) is where the Butterworth response is cut to zero; it sets the
    frequency support over which interference is synthesised (:meth:`support_hz`).
    """

    band_low_hz: float
    band_high_hz: float
    shape: str = "ideal"
    order: int = 4
    floor_db: float = -80.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.band_low_hz) and math.isfinite(self.band_high_hz)):
            raise ValueError("if_filter band_low_hz / band_high_hz must be finite")
        if self.band_high_hz <= self.band_low_hz:
            raise ValueError(
                f"if_filter band_high_hz ({self.band_high_hz}) must exceed band_low_hz ({self.band_low_hz})"
            )
        if self.shape not in FILTER_SHAPES:
            raise ValueError(f"if_filter shape must be one of {FILTER_SHAPES}, got {self.shape!r}")
        if isinstance(self.order, bool) or int(self.order) != self.order or self.order < 1:
            raise ValueError(f"if_filter order must be a positive integer, got {self.order!r}")
        if not self.floor_db < 0:
            raise ValueError(f"if_filter floor_db must be negative, got {self.floor_db!r}")

    @property
    def bandwidth_hz(self) -> float:
        """Width of the pass band, Hz (B_LPF)."""
        return self.band_high_hz - self.band_low_hz

    @property
    def centre_hz(self) -> float:
        return 0.5 * (self.band_low_hz + self.band_high_hz)

    def support_hz(self) -> tuple[float, float]:
        """Frequencies outside which the response is exactly zero, Hz."""
        if self.shape == "ideal":
            return self.band_low_hz, self.band_high_hz
        half = 0.5 * self.bandwidth_hz
        reach = half * (10.0 ** (-self.floor_db / 10.0) - 1.0) ** (1.0 / (2 * self.order))
        return self.centre_hz - reach, self.centre_hz + reach

    def response(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Amplitude response |H(f)| (0 outside :meth:`support_hz`), float64 array."""
        f = np.asarray(frequency_hz, dtype=np.float64)
        if self.shape == "ideal":
            return ((f >= self.band_low_hz) & (f < self.band_high_hz)).astype(np.float64)
        lo, hi = self.support_hz()
        x = (f - self.centre_hz) / (0.5 * self.bandwidth_hz)
        h = 1.0 / np.sqrt(1.0 + x ** (2 * self.order))
        return np.where((f >= lo) & (f < hi), h, 0.0)

    def power_integral(self, frequency_hz: np.ndarray) -> np.ndarray:
        """G(x) = integral of |H(f)|^2 from -inf to x, Hz (the closed-form INR uses it)."""
        x = np.asarray(frequency_hz, dtype=np.float64)
        lo, hi = self.support_hz()
        if self.shape == "ideal":
            return np.clip(x - lo, 0.0, hi - lo)
        grid, g, _ = _integral_tables(self)
        return np.interp(x, grid, g, left=0.0, right=g[-1])

    def power_integral2(self, frequency_hz: np.ndarray) -> np.ndarray:
        """The antiderivative of :meth:`power_integral` (zero below the support), Hz^2; it gives
        the average of G over uniformly distributed offsets in closed form."""
        x = np.asarray(frequency_hz, dtype=np.float64)
        lo, hi = self.support_hz()
        if self.shape == "ideal":
            width = hi - lo
            d = np.clip(x - lo, 0.0, None)
            return np.where(d <= width, 0.5 * d * d, width * d - 0.5 * width * width)
        grid, g, gg = _integral_tables(self)
        inside = np.interp(x, grid, gg, left=0.0, right=gg[-1])
        return np.where(x > grid[-1], gg[-1] + g[-1] * (x - grid[-1]), inside)


@functools.lru_cache(maxsize=64)
def _integral_tables(filt: IFFilter) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid over the support, G and its antiderivative on it (trapezoidal), cached per filter."""
    lo, hi = filt.support_hz()
    grid = np.linspace(lo, hi, 20001)
    h2 = filt.response(grid) ** 2
    dx = np.diff(grid)
    g = np.concatenate([[0.0], np.cumsum(0.5 * (h2[1:] + h2[:-1]) * dx)])
    gg = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * dx)])
    return grid, g, gg


def gaussian_pattern(
    beamwidth_deg: float, *, sidelobe_db: float = -25.0, boresight_deg: float = 0.0
) -> Pattern:
    """A Gaussian main beam with a flat sidelobe floor: gain relative to peak (dB) at azimuth
    ``az`` is ``max(-12 ((az - boresight) / beamwidth)^2, sidelobe_db)`` (-3 dB at half the
    ``beamwidth_deg`` either side)."""
    if not beamwidth_deg > 0:
        raise ValueError(f"beamwidth_deg must be positive, got {beamwidth_deg!r}")

    def pattern(azimuth_deg: np.ndarray) -> np.ndarray:
        d = (np.asarray(azimuth_deg, dtype=np.float64) - boresight_deg) / beamwidth_deg
        return np.maximum(-12.0 * d**2, sidelobe_db)

    return pattern


@dataclass(frozen=True)
class Host:
    """The radar under test as the simulator sees it (see the module docstring for units)."""

    waveform: Waveform
    tx_power_dbm: float = 10.0
    tx_gain_dbi: float = 14.0
    rx_gain_dbi: float = 14.0
    noise_figure_db: float = 14.0
    receive_gain_db: float = 0.0
    if_filter: IFFilter | None = None
    adc_bits: int | None = None
    adc_full_scale: float | None = None
    rx_positions_m: tuple[float, ...] | None = None
    tx_positions_m: tuple[float, ...] | None = None
    tx_pattern: Pattern | None = field(default=None, compare=False)
    rx_pattern: Pattern | None = field(default=None, compare=False)
    drift_ppm: float = 0.0
    radar: str = "A"
    carrier_step_hz: float = 0.0
    n_carrier_steps: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.waveform, Waveform):
            raise ValueError("host waveform must be a radarlab.waveform.Waveform")
        for key in (
            "tx_power_dbm",
            "tx_gain_dbi",
            "rx_gain_dbi",
            "noise_figure_db",
            "receive_gain_db",
            "drift_ppm",
            "carrier_step_hz",
        ):
            value = getattr(self, key)
            if not isinstance(value, int | float | np.floating) or not math.isfinite(value):
                raise ValueError(f"host {key} must be a finite number, got {value!r}")
        if self.waveform.slope_hz_per_s <= 0:
            raise ValueError(
                "host waveform slope_hz_per_s must be positive (an up-chirp: echoes beat inside the "
                "complex IF band [0, f_s))"
            )
        steps = self.n_carrier_steps
        if isinstance(steps, bool) or int(steps) != steps or steps < 0:
            raise ValueError(f"host n_carrier_steps must be an integer >= 0, got {steps!r}")
        if self.noise_figure_db < 0:
            raise ValueError(f"host noise_figure_db must be >= 0, got {self.noise_figure_db!r}")
        if self.if_filter is None:
            object.__setattr__(self, "if_filter", IFFilter(0.0, self.waveform.if_bandwidth_hz))
        bits = self.adc_bits
        if bits is not None and (isinstance(bits, bool) or not 2 <= int(bits) <= 32):
            raise ValueError(f"host adc_bits must be an integer in [2, 32] or None, got {self.adc_bits!r}")
        if self.adc_full_scale is not None and not self.adc_full_scale > 0:
            raise ValueError(f"host adc_full_scale must be positive or None, got {self.adc_full_scale!r}")
        if self.adc_bits is not None and self.adc_full_scale is None:
            raise ValueError("host adc_bits needs adc_full_scale (the amplitude of a full-scale rail)")
        half_lambda = 0.5 * self.waveform.wavelength_m
        if self.rx_positions_m is None:
            object.__setattr__(self, "rx_positions_m", tuple(half_lambda * np.arange(self.waveform.n_rx)))
        if self.tx_positions_m is None:
            object.__setattr__(
                self,
                "tx_positions_m",
                tuple(half_lambda * self.waveform.n_rx * np.arange(self.waveform.n_tx)),
            )
        if len(self.rx_positions_m) != self.waveform.n_rx:
            raise ValueError(
                f"host rx_positions_m has {len(self.rx_positions_m)} entries, the waveform has "
                f"n_rx = {self.waveform.n_rx}"
            )
        if len(self.tx_positions_m) != self.waveform.n_tx:
            raise ValueError(
                f"host tx_positions_m has {len(self.tx_positions_m)} entries, the waveform has "
                f"n_tx = {self.waveform.n_tx}"
            )

    # --- link budget ---------------------------------------------------------------------
    @property
    def receive_gain(self) -> float:
        """Power gain from the antenna port to the ADC sample units (linear)."""
        return float(undb(self.receive_gain_db))

    @property
    def noise_power_w(self) -> float:
        """Thermal noise per complex sample: k T0 F f_s times the receive gain (W-equivalent)."""
        f = float(undb(self.noise_figure_db))
        return BOLTZMANN_J_PER_K * T0_K * f * self.waveform.sample_rate_hz * self.receive_gain

    @property
    def noise_density_w_per_hz(self) -> float:
        """k T0 F, W/Hz (input-referred)."""
        return BOLTZMANN_J_PER_K * T0_K * float(undb(self.noise_figure_db))

    @property
    def tx_power_w(self) -> float:
        return float(dbm_to_w(self.tx_power_dbm))

    def rx_gain_dbi_toward(self, azimuth_deg: Any) -> np.ndarray:
        """Receive antenna gain toward ``azimuth_deg``, dBi (peak plus the pattern)."""
        az = np.asarray(azimuth_deg, dtype=np.float64)
        rel = self.rx_pattern(az) if self.rx_pattern is not None else np.zeros_like(az)
        return self.rx_gain_dbi + rel

    def tx_gain_dbi_toward(self, azimuth_deg: Any) -> np.ndarray:
        """Transmit antenna gain toward ``azimuth_deg``, dBi."""
        az = np.asarray(azimuth_deg, dtype=np.float64)
        rel = self.tx_pattern(az) if self.tx_pattern is not None else np.zeros_like(az)
        return self.tx_gain_dbi + rel

    # --- array ---------------------------------------------------------------------------
    def rx_steering(self, azimuth_deg: float, wavelength_m: float | None = None) -> np.ndarray:
        """Per-RX phase of a one-way plane wave from ``azimuth_deg``: (n_rx,) complex128."""
        lam = self.waveform.wavelength_m if wavelength_m is None else wavelength_m
        x = np.asarray(self.rx_positions_m)
        return np.exp(-2j * np.pi * x * math.sin(math.radians(azimuth_deg)) / lam)

    def virtual_steering(self, azimuth_deg: float) -> np.ndarray:
        """Two-way phase of an echo from ``azimuth_deg`` on every virtual channel, (n_tx, n_rx)."""
        lam = self.waveform.wavelength_m
        s = math.sin(math.radians(azimuth_deg))
        x = np.add.outer(np.asarray(self.tx_positions_m), np.asarray(self.rx_positions_m))
        return np.exp(-2j * np.pi * x * s / lam)

    # --- timing --------------------------------------------------------------------------
    @property
    def clock_scale(self) -> float:
        """1 + drift: how much longer every host period lasts in true time."""
        return 1.0 + 1e-6 * self.drift_ppm

    def frame_start_s(self, frame: int) -> float:
        """True time at which host frame ``frame`` starts, s."""
        return frame * self.waveform.frame_period_s * self.clock_scale

    def chirp_starts_s(self, frame_start_s: float) -> np.ndarray:
        """Start times of every chirp of a frame (all TX, time order), s: (n_chirps,)."""
        w = self.waveform
        return frame_start_s + np.arange(w.n_chirps) * (w.pri_s * self.clock_scale)

    @property
    def stepped(self) -> bool:
        """True for a stepped-FM host (the carrier changes from chirp to chirp)."""
        return self.carrier_step_hz != 0.0

    def chirp_carriers_hz(self) -> np.ndarray:
        """Ramp start of every chirp of a frame (time order), Hz: (n_chirps,)."""
        w = self.waveform
        k = np.arange(w.n_chirps)
        period = int(self.n_carrier_steps) or w.n_chirps
        return w.carrier_hz + (k % period) * float(self.carrier_step_hz)

    def fast_time_s(self) -> np.ndarray:
        """Sample times within a chirp, measured from the ramp start, s: (n_samples,)."""
        w = self.waveform
        return w.adc_start_s + np.arange(w.n_samples) / w.sample_rate_hz

    # --- ADC -----------------------------------------------------------------------------
    def digitise(self, samples: np.ndarray) -> np.ndarray:
        """Clip I and Q at the full scale and quantise to ``adc_bits`` (in place where possible)."""
        if self.adc_full_scale is None:
            return samples
        fs = float(self.adc_full_scale)
        re = np.clip(samples.real, -fs, fs)
        im = np.clip(samples.imag, -fs, fs)
        if self.adc_bits is not None:
            step = 2.0 * fs / 2 ** int(self.adc_bits)
            top = fs - step
            re = np.clip(np.round(re / step) * step, -fs, top)
            im = np.clip(np.round(im / step) * step, -fs, top)
        out = np.empty_like(samples)
        out.real = re
        out.imag = im
        return out

    def to_dataset_layout(self, cube: np.ndarray) -> np.ndarray:
        """(n_chirps [time order], n_rx, n_samples) -> the ADC dataset's (chirp, channel, sample).

        Chirp ``t`` fires TX ``t % n_tx``; for TDM-MIMO the chirp axis becomes the ``n_loops``
        loops and each loop's ``n_tx`` chirps fold TX-major into the ``n_tx * n_rx`` channels."""
        w = self.waveform
        if w.n_tx == 1:
            return cube
        return cube.reshape(w.n_loops, w.n_tx * w.n_rx, cube.shape[-1])

    def chirp_tx(self) -> np.ndarray:
        """Which TX fires each chirp of a frame (time order): ``t % n_tx``."""
        return np.arange(self.waveform.n_chirps) % self.waveform.n_tx


_RECEIVER_FILTER_KEYS = ("if_band_low_hz", "if_band_high_hz", "lpf_shape", "lpf_order", "lpf_floor_db")
_RECEIVER_EXTRA_KEYS = set(_RECEIVER_FILTER_KEYS) | {
    "receive_gain_db",
    "adc_bits",
    "adc_full_scale",
    "drift_ppm",
    "rx_beamwidth_deg",
    "tx_beamwidth_deg",
    "rx_positions_m",
    "tx_positions_m",
    "carrier_step_hz",
    "n_carrier_steps",
}


def host_from_receiver(waveform: Waveform, receiver: Any, *, radar: str = "A", manifest: Any = None) -> Host:
    """Build a :class:`Host` from a session's ``[receiver]`` table (an
    ``radarlab.session.Receiver``) and waveform. Extra keys (``receiver.extra``):
    ``if_band_low_hz``, ``if_band_high_hz``, ``lpf_shape`` ("ideal" | "butterworth"),
    ``lpf_order``, ``lpf_floor_db``, ``receive_gain_db``, ``adc_bits``, ``adc_full_scale``,
    ``drift_ppm``, ``rx_beamwidth_deg``, ``tx_beamwidth_deg``, ``rx_positions_m``, ``tx_positions_m``,
    ``carrier_step_hz`` and ``n_carrier_steps`` (a stepped-FM host, see :class:`Host`).
    Raises :class:`InputError` naming the ``receiver.<key>`` that is wrong."""
    extra: Mapping[str, Any] = dict(getattr(receiver, "extra", {}) or {})
    unknown = sorted(set(extra) - _RECEIVER_EXTRA_KEYS)
    if unknown:
        raise InputError(
            f"receiver.{unknown[0]} is not a simulator key",
            path=manifest,
            fix=f"use one of {', '.join(sorted(_RECEIVER_EXTRA_KEYS))}",
        )
    try:
        lo = float(extra.get("if_band_low_hz", 0.0))
        hi = float(extra.get("if_band_high_hz", waveform.if_bandwidth_hz))
        filt = IFFilter(
            lo,
            hi,
            shape=str(extra.get("lpf_shape", "ideal")),
            order=int(extra.get("lpf_order", 4)),
            floor_db=float(extra.get("lpf_floor_db", -80.0)),
        )
    except (TypeError, ValueError) as err:
        raise InputError(
            f"receiver IF filter keys: {err}",
            path=manifest,
            fix="check receiver.if_band_low_hz / if_band_high_hz / lpf_shape / lpf_order",
        ) from None
    kwargs: dict[str, Any] = {}
    for key in ("rx_positions_m", "tx_positions_m"):
        if key in extra:
            kwargs[key] = tuple(float(v) for v in extra[key])
    if "rx_beamwidth_deg" in extra:
        kwargs["rx_pattern"] = gaussian_pattern(float(extra["rx_beamwidth_deg"]))
    if "tx_beamwidth_deg" in extra:
        kwargs["tx_pattern"] = gaussian_pattern(float(extra["tx_beamwidth_deg"]))
    try:
        return Host(
            waveform=waveform,
            tx_power_dbm=float(receiver.tx_power_dbm),
            tx_gain_dbi=float(receiver.tx_gain_dbi),
            rx_gain_dbi=float(receiver.rx_gain_dbi),
            noise_figure_db=float(receiver.noise_figure_db),
            receive_gain_db=float(extra.get("receive_gain_db", 0.0)),
            if_filter=filt,
            adc_bits=None if extra.get("adc_bits") is None else int(extra["adc_bits"]),
            adc_full_scale=None if extra.get("adc_full_scale") is None else float(extra["adc_full_scale"]),
            drift_ppm=float(extra.get("drift_ppm", 0.0)),
            radar=str(radar),
            carrier_step_hz=float(extra.get("carrier_step_hz", 0.0)),
            n_carrier_steps=int(extra.get("n_carrier_steps", 0)),
            **kwargs,
        )
    except (TypeError, ValueError) as err:
        raise InputError(f"receiver: {err}", path=manifest) from None
