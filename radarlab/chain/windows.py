"""Tapering windows for the range, Doppler and angle FFTs (float32; periodic / DFT-even, except
Chebyshev, which is symmetric so that its sidelobes sit exactly at ``sidelobe_db``).

Names: ``"hann"``, ``"hamming"``, ``"blackman"``, ``"chebyshev"`` (Dolph-Chebyshev with a
sidelobe level ``sidelobe_db`` below the main lobe) and ``"none"`` / ``"rect"`` (all ones).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal.windows as sw

__all__ = ["WINDOW_NAMES", "cell_power_correlation", "get_window", "window_gains"]

WINDOW_NAMES = ("hann", "hamming", "blackman", "chebyshev", "none", "rect")


def get_window(name: str | None, n: int, *, sidelobe_db: float = 80.0) -> np.ndarray:
    """A length-``n`` float32 window.

    ``name`` is one of :data:`WINDOW_NAMES` (``None`` means ``"none"``); ``sidelobe_db`` (dB,
    positive) is the Chebyshev sidelobe attenuation. Raises ``ValueError`` naming the argument.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"window length n must be a positive integer, got {n!r}")
    key = "none" if name is None else str(name).lower()
    if key in ("none", "rect", "rectangular", "boxcar"):
        return np.ones(int(n), dtype=np.float32)
    if key in ("hann", "hanning"):
        w = sw.hann(int(n), sym=False)
    elif key == "hamming":
        w = sw.hamming(int(n), sym=False)
    elif key == "blackman":
        w = sw.blackman(int(n), sym=False)
    elif key in ("chebyshev", "chebwin", "cheb"):
        if not math.isfinite(sidelobe_db) or sidelobe_db <= 0:
            raise ValueError(f"sidelobe_db must be a positive finite number of dB, got {sidelobe_db!r}")
        w = sw.chebwin(int(n), at=float(sidelobe_db), sym=True) if n > 1 else np.ones(1)
    else:
        raise ValueError(f"unknown window name {name!r}; expected one of {', '.join(WINDOW_NAMES)}")
    return np.asarray(w, dtype=np.float32)


def window_gains(w: np.ndarray) -> tuple[float, float]:
    """``(coherent_gain, noise_gain)`` of window ``w``: ``mean(w)`` (amplitude gain of a tone
    on a bin centre, relative to no window) and ``mean(w**2)`` (power gain of white noise)."""
    arr = np.asarray(w, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"window w must be a non-empty 1-D array, got shape {arr.shape}")
    return float(arr.mean()), float(np.mean(arr * arr))


def cell_power_correlation(w: np.ndarray, n_fft: int, max_lag: int) -> np.ndarray:
    """Correlation coefficient of the powers of two FFT cells ``0..max_lag`` bins apart when
    white complex Gaussian noise is windowed by ``w`` and transformed with ``n_fft`` points
    (zero padding included): ``|sum_n w_n^2 exp(-2j pi lag n / n_fft)|^2 / (sum_n w_n^2)^2``.
    1 at lag 0; 0 at every other lag for the rectangular window without padding (Hann: 0.444
    and 0.028 at lags 1 and 2)."""
    arr = np.asarray(w, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"window w must be a non-empty 1-D array, got shape {arr.shape}")
    if isinstance(n_fft, bool) or not isinstance(n_fft, int | np.integer) or n_fft < arr.size:
        raise ValueError(f"n_fft must be an integer >= the window length {arr.size}, got {n_fft!r}")
    if isinstance(max_lag, bool) or not isinstance(max_lag, int | np.integer) or max_lag < 0:
        raise ValueError(f"max_lag must be a non-negative integer, got {max_lag!r}")
    w2 = arr * arr
    lags = np.arange(int(max_lag) + 1)
    phase = np.exp(-2j * np.pi * np.outer(lags, np.arange(arr.size)) / int(n_fft))
    return np.abs(phase @ w2) ** 2 / w2.sum() ** 2
