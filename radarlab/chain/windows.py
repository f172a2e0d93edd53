"""Tapering windows for the range, Doppler and angle FFTs (float32; periodic / DFT-even, except
Chebyshev, which is symmetric so that its sidelobes sit exactly at ``sidelobe_db``).

Names: ``"hann"``, ``"hamming"``, ``"blackman"``, ``"chebyshev"`` (Dolph-Chebyshev with a
sidelobe level ``sidelobe_db`` below the main lobe) and ``"none"`` / ``"rect"`` (all ones).
"""

from __future__ import annotations

import math

import numpy as np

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
        w = _periodic_cosine_sum(int(n), (0.5, 0.5))
    elif key == "hamming":
        w = _periodic_cosine_sum(int(n), (0.54, 1.0 - 0.54))  # as scipy writes it: not 0.46
    elif key == "blackman":
        w = _periodic_cosine_sum(int(n), (0.42, 0.50, 0.08))
    elif key in ("chebyshev", "chebwin", "cheb"):
        if not math.isfinite(sidelobe_db) or sidelobe_db <= 0:
            raise ValueError(f"sidelobe_db must be a positive finite number of dB, got {sidelobe_db!r}")
        if n > 1:
            import scipy.signal.windows as sw  # here only: scipy.signal takes seconds to import

            w = sw.chebwin(int(n), at=float(sidelobe_db), sym=True)
        else:
            w = np.ones(1)
    else:
        raise ValueError(f"unknown window name {name!r}; expected one of {', '.join(WINDOW_NAMES)}")
    return np.asarray(w, dtype=np.float32)


def _periodic_cosine_sum(n: int, a: tuple[float, ...]) -> np.ndarray:
    """The periodic (DFT-even) length-``n`` window ``sum_k a_k cos(k x)`` (float64), computed
    as ``scipy.signal.windows.general_cosine(n, a, sym=False)`` does, operation for operation
    (so equal to it bit for bit), without importing scipy.signal (seconds at start-up)."""
    if n <= 1:
        return np.ones(n, dtype=np.float64)
    fac = np.linspace(-np.pi, np.pi, n + 1, dtype=np.float64)  # n + 1 points, the last dropped
    w = np.zeros(n + 1, dtype=np.float64)
    for k, coef in enumerate(a):
        w += coef * np.cos(k * fac)
    return w[:-1]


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
