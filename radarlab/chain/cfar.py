"""Constant false-alarm rate detectors: cell-averaging (CA) and ordered-statistic (OS),
1-D or 2-D, with guard and training cells and a threshold derived from a design P_fa.

Noise model: each cell of the (square-law) power map is the mean of ``n_looks`` independent
exponential powers (``n_looks = 1``: one complex Gaussian channel; ``n_looks = C`` after
non-coherent integration over C channels), i.e. Gamma(n_looks) distributed.

* CA: threshold ``alpha * mean(training cells)``. For one look ``alpha = N (P_fa^(-1/N) - 1)``;
  in general ``X / (X + S)`` is Beta(L, N L) distributed, so ``alpha`` comes from the inverse
  regularized incomplete beta function.
* OS: threshold ``alpha * X_(k)``, the k-th smallest of the N training cells. For one look
  ``P_fa = prod_{i<k} (N - i) / (N - i + alpha)`` (Rohling); for L looks the P_fa integral is
  evaluated numerically. ``alpha`` is solved with a bracketing root finder.

Correlated cells (``cell_correlation``, CA only): a tapering window makes neighbouring cells of
the power map correlated (Hann: power correlation 0.44 between adjacent bins), so the sum of
the N training cells varies more than for N independent cells and the textbook ``alpha``
lets through too many false alarms (1.45-1.6x the design P_fa for Hann x Hann with guard
(1, 2) and train (4, 8)). Given the power correlation by lag along each CFAR axis
(:func:`radarlab.chain.windows.cell_power_correlation`), the sum is matched to a Gamma
distribution of the same mean and variance, i.e. to ``N_eff = N / F`` independent cells with
``F = sum_ij rho(o_i - o_j) / N`` over the interior window's training cells (the same F is
used at the edges); ``alpha`` is then that of ``N_eff`` cells. Correlation between the cell
under test and its training cells is neglected (the guard cells keep them apart). Measured on
4-5 M cells of windowed white noise (four seeds): 0.92-1.02x the design P_fa.

Edges (the design P_fa holds on every cell): along a *wrapped* axis (default: the Doppler axis
of a 2-D map, which is circular) the window wraps around; along the other axes the window
shrinks at the map edges and every cell uses its own training-cell count N (and, for OS, its
own effective rank) in the threshold factor. Sliding sums use :mod:`scipy.ndimage` (no Python
loops over cells). Axes: ``axes=(-1,)`` for 1-D, ``axes=(-2, -1)`` for a (Doppler, range) map;
leading dims (e.g. frames) are independent.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.ndimage as ndi
import scipy.special as sps

__all__ = [
    "ca_cfar",
    "cfar_threshold_factor",
    "os_cfar",
    "os_pfa",
    "os_threshold_factor",
    "training_counts",
    "training_variance_factor",
]


def _check_pfa(pfa: float) -> float:
    if (
        isinstance(pfa, bool)
        or not isinstance(pfa, int | float | np.floating)
        or not math.isfinite(pfa)
        or not 0.0 < pfa < 1.0
    ):
        raise ValueError(f"pfa must be a finite number in (0, 1), got {pfa!r}")
    return float(pfa)


def _check_looks(n_looks: Any) -> int:
    if isinstance(n_looks, bool) or not isinstance(n_looks, int | np.integer) or n_looks < 1:
        raise ValueError(f"n_looks must be a positive integer, got {n_looks!r}")
    return int(n_looks)


def cfar_threshold_factor(n_train: Any, pfa: float, *, n_looks: int = 1) -> Any:
    """CA-CFAR threshold factor ``alpha`` (threshold = alpha x mean of the training cells) for
    ``n_train`` training cells (int or array) and design ``pfa``; ``n_looks`` as in the module
    docstring. ``n_looks = 1`` gives ``N (pfa^(-1/N) - 1)``."""
    pfa = _check_pfa(pfa)
    looks = _check_looks(n_looks)
    n = np.asarray(n_train)
    if n.dtype.kind not in "iuf" or np.any(~np.isfinite(n)) or np.any(n < 1):
        raise ValueError(f"n_train must be positive (training cells), got {n_train!r}")
    n = n.astype(np.float64)
    if looks == 1:
        alpha = n * np.expm1(-np.log(pfa) / n)
    else:
        x = sps.betainccinv(looks, n * looks, pfa)
        alpha = n * x / (1.0 - x)
    return float(alpha) if alpha.ndim == 0 else alpha


def os_pfa(alpha: float, n_train: int, rank: int, *, n_looks: int = 1) -> float:
    """False-alarm probability of OS-CFAR with threshold ``alpha * X_(rank)`` over
    ``n_train`` training cells (``rank`` 1-based, 1 = smallest)."""
    n, k = int(n_train), int(rank)
    if not 1 <= k <= n:
        raise ValueError(f"rank must be in 1..n_train ({n}), got {rank!r}")
    if n_looks == 1:
        i = np.arange(k)
        return float(np.exp(np.sum(np.log(n - i) - np.log(n - i + alpha))))
    looks = int(n_looks)
    log_coef = math.log(k) + sps.gammaln(n + 1) - sps.gammaln(k + 1) - sps.gammaln(n - k + 1)

    def integrand(y: float) -> float:
        cdf = sps.gammainc(looks, y)
        if cdf <= 0.0 or cdf >= 1.0:
            return 0.0
        log_pdf = (looks - 1) * math.log(y) - y - sps.gammaln(looks) if y > 0 else -math.inf
        return math.exp(
            log_coef + (k - 1) * math.log(cdf) + (n - k) * math.log1p(-cdf) + log_pdf
        ) * sps.gammaincc(looks, alpha * y)

    hi = float(sps.gammaincinv(looks, 1 - 1e-15)) * 1.5
    mode = float(sps.gammaincinv(looks, k / (n + 1)))
    from scipy import integrate  # OS-CFAR only: scipy.integrate takes ~0.5 s to import

    val, _ = integrate.quad(integrand, 0.0, hi, points=[mode], limit=200, epsabs=0.0, epsrel=1e-10)
    return float(val)


def os_threshold_factor(n_train: int, rank: int, pfa: float, *, n_looks: int = 1) -> float:
    """OS-CFAR threshold factor: ``alpha`` with ``os_pfa(alpha, n_train, rank) == pfa`` (the
    one OS-CFAR false-alarm law of the project; :mod:`radarlab.chain.bursts` uses it too).
    Cached."""
    pfa = _check_pfa(pfa)
    looks = _check_looks(n_looks)
    if isinstance(n_train, bool) or int(n_train) != n_train or n_train < 1:
        raise ValueError(f"n_train must be a positive integer, got {n_train!r}")
    if isinstance(rank, bool) or int(rank) != rank or not 1 <= rank <= n_train:
        raise ValueError(f"rank must be an integer in 1..{int(n_train)}, got {rank!r}")
    return _os_threshold_factor(int(n_train), int(rank), pfa, looks)


@functools.lru_cache(maxsize=1024)
def _os_threshold_factor(n_train: int, rank: int, pfa: float, looks: int) -> float:
    target = math.log(pfa)

    def f(log_alpha: float) -> float:
        p = os_pfa(math.exp(log_alpha), n_train, rank, n_looks=looks)
        return (math.log(p) if p > 0 else -1e3) - target

    lo, hi = -20.0, 2.0
    while f(hi) > 0 and hi < 40:
        hi += 2.0
    from scipy import optimize  # OS-CFAR only: scipy.optimize takes ~0.3 s to import

    return float(math.exp(optimize.brentq(f, lo, hi, xtol=1e-12, rtol=1e-12)))


def _per_axis(value: Any, n_axes: int, name: str) -> tuple[int, ...]:
    vals = (value,) * n_axes if np.ndim(value) == 0 else tuple(value)
    if len(vals) != n_axes:
        raise ValueError(
            f"{name} must be an int or a sequence of {n_axes} ints (one per CFAR axis), got {value!r}"
        )
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
            raise ValueError(f"{name} must be non-negative integers, got {value!r}")
        out.append(int(v))
    return tuple(out)


def _prepare(
    power: Any, guard: Any, train: Any, axes: Sequence[int], wrap: Any
) -> tuple[np.ndarray, tuple[int, ...], tuple[int, ...], tuple[int, ...], tuple[bool, ...]]:
    arr = np.asarray(power)
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"power must be a real (square-law) power map, got dtype {arr.dtype}")
    axes_t = tuple(int(a) for a in (axes if isinstance(axes, Sequence) else (axes,)))
    if not 1 <= len(axes_t) <= 2:
        raise ValueError(f"axes must name 1 or 2 axes (1-D or 2-D CFAR), got {axes!r}")
    if arr.ndim < len(axes_t):
        raise ValueError(f"power has {arr.ndim} dims, fewer than the {len(axes_t)} CFAR axes {axes_t}")
    ax = tuple(a % arr.ndim for a in axes_t)
    if len(set(ax)) != len(ax):
        raise ValueError(f"axes must be distinct, got {axes!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("power contains NaN or infinite values")
    if np.any(arr < 0):
        raise ValueError("power must be non-negative (linear power, not dB)")
    g = _per_axis(guard, len(ax), "guard")
    t = _per_axis(train, len(ax), "train")
    if sum(t) == 0:
        raise ValueError("train must give at least one training cell")
    if wrap is None:
        wraps = (True, False) if len(ax) == 2 else (False,)
    else:
        wraps = (bool(wrap),) * len(ax) if np.ndim(wrap) == 0 else tuple(bool(w) for w in wrap)
        if len(wraps) != len(ax):
            raise ValueError(f"wrap must be a bool or one bool per CFAR axis, got {wrap!r}")
    for a, gi, ti in zip(ax, g, t):
        span = 2 * (gi + ti) + 1
        if span > arr.shape[a]:
            raise ValueError(
                f"CFAR window (guard {gi} + train {ti} each side = {span} cells) is larger "
                f"than the map along axis {a} ({arr.shape[a]} cells); reduce guard/train"
            )
    # float32 maps stay float32 (ndimage sums in double internally), anything else float64
    dtype = np.float32 if arr.dtype == np.float32 else np.float64
    return arr.astype(dtype, copy=False), ax, g, t, wraps


def _box_sum(
    x: np.ndarray, axes: tuple[int, ...], half: tuple[int, ...], wraps: tuple[bool, ...]
) -> np.ndarray:
    out = x
    for a, h, w in zip(axes, half, wraps):
        if h:
            out = ndi.uniform_filter1d(out, 2 * h + 1, axis=a, mode="wrap" if w else "constant", cval=0.0)
            out *= 2 * h + 1  # a new array: the filter never returns its input
    return out


def training_counts(
    shape: Sequence[int],
    axes: tuple[int, ...],
    guard: tuple[int, ...],
    train: tuple[int, ...],
    wraps: tuple[bool, ...],
) -> np.ndarray:
    """Number of training cells of every cell's window (broadcastable to ``shape``)."""
    ndim = len(shape)
    outer = np.ones([1] * ndim)
    inner = np.ones([1] * ndim)
    for a, g, t, w in zip(axes, guard, train, wraps):
        n = shape[a]
        bshape = [1] * ndim
        bshape[a] = n
        if w:
            c_out = np.full(1, 2 * (g + t) + 1.0)
            c_in = np.full(1, 2 * g + 1.0)
            bshape[a] = 1
        else:
            idx = np.arange(n)
            c_out = (np.minimum(idx + g + t, n - 1) - np.maximum(idx - g - t, 0) + 1).astype(np.float64)
            c_in = (np.minimum(idx + g, n - 1) - np.maximum(idx - g, 0) + 1).astype(np.float64)
        outer = outer * c_out.reshape(bshape)
        inner = inner * c_in.reshape(bshape)
    return outer - inner


def training_variance_factor(
    guard: Sequence[int], train: Sequence[int], cell_correlation: Sequence[Any]
) -> float:
    """``F = sum_ij rho(o_i - o_j) / N`` over the N training cells of an interior CFAR window
    (``guard``/``train`` per axis, ``cell_correlation[a][lag]`` the power correlation along
    axis a, lag 0 first; lags beyond the array count as uncorrelated). 1 for independent
    cells; the variance of the training sum is F times that of N independent cells. Cached:
    it depends only on the window and the correlation, never on the map."""
    if not (len(guard) == len(train) == len(cell_correlation)):
        raise ValueError(
            f"cell_correlation needs one array per CFAR axis ({len(guard)}), got {len(cell_correlation)}"
        )
    key = tuple(tuple(np.asarray(r, dtype=np.float64).ravel().tolist()) for r in cell_correlation)
    return _variance_factor(tuple(int(g) for g in guard), tuple(int(t) for t in train), key)


def _pair_counts(mask: np.ndarray) -> np.ndarray:
    """Full N-D autocorrelation of the 0/1 ``mask`` (shape ``2 * n - 1`` per axis, lag ``k - (n
    - 1)`` at index ``k``): how many pairs of ones lie at every offset. Integers, exact: the
    FFT product's rounding error is far below 1/2 for these sizes, and ``rint`` removes it.
    Equal to ``rint(scipy.signal.correlate(mask, mask, "full"))``, without importing
    scipy.signal (seconds at start-up)."""
    shape = [2 * k - 1 for k in mask.shape]
    axes = tuple(range(mask.ndim))
    spectrum = np.fft.rfftn(mask, shape, axes=axes)
    corr = np.fft.irfftn(spectrum * np.conj(spectrum), shape, axes=axes)
    # circular lag j sits at index j mod size; full order puts lag -(n - 1) first
    corr = np.roll(corr, [k - 1 for k in mask.shape], axis=axes)
    return np.rint(corr)


@functools.lru_cache(maxsize=128)
def _variance_factor(
    guard: tuple[int, ...], train: tuple[int, ...], cell_correlation: tuple[tuple[float, ...], ...]
) -> float:
    mask = np.ones([2 * (g + t) + 1 for g, t in zip(guard, train)])
    mask[tuple(slice(t, t + 2 * g + 1) for g, t in zip(guard, train))] = 0.0
    # pairs of training cells at every offset (lags -span..span per axis)
    pairs = _pair_counts(mask)
    rho = np.ones([1] * mask.ndim)
    for axis, (g, t, r) in enumerate(zip(guard, train, cell_correlation)):
        r = np.asarray(r, dtype=np.float64).ravel()
        bad = r.size == 0 or not np.all(np.isfinite(r)) or np.any(np.abs(r) > 1 + 1e-9)
        if bad or abs(r[0] - 1.0) > 1e-9:
            raise ValueError("cell_correlation arrays must start with 1 at lag 0 and lie in [-1, 1]")
        span = 2 * (g + t)
        by_lag = np.zeros(span + 1)
        by_lag[: min(r.size, span + 1)] = r[: span + 1]
        full = np.concatenate([by_lag[:0:-1], by_lag])  # lags -span..span
        shape = [1] * mask.ndim
        shape[axis] = full.size
        rho = rho * full.reshape(shape)
    return float((pairs * rho).sum() / mask.sum())


def ca_cfar(
    power: Any,
    *,
    guard: Any = 2,
    train: Any = 8,
    pfa: float = 1e-4,
    axes: Sequence[int] = (-1,),
    wrap: Any = None,
    n_looks: int = 1,
    cell_correlation: Sequence[Any] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell-averaging CFAR on a linear power map. Returns ``(mask, threshold)`` with the map's
    shape: ``mask`` True where the cell exceeds ``threshold = alpha(N) * mean(training cells)``.

    ``guard``/``train``: cells on each side of the cell under test, per CFAR axis (int or one per
    axis). ``wrap``: per-axis circular edges (default: Doppler axis of a 2-D map wraps, others
    shrink). ``cell_correlation``: per CFAR axis, the power correlation of cells by lag (lag 0
    first), e.g. from :func:`radarlab.chain.windows.cell_power_correlation` for the window the
    map was made with; ``alpha`` then holds the design P_fa for correlated training cells
    (module docstring). None: cells independent. Raises ``ValueError`` naming the argument
    for bad input.
    """
    pfa = _check_pfa(pfa)
    looks = _check_looks(n_looks)
    arr, ax, g, t, wraps = _prepare(power, guard, train, axes, wrap)
    outer = _box_sum(arr, ax, tuple(gi + ti for gi, ti in zip(g, t)), wraps)
    inner = _box_sum(arr, ax, g, wraps)
    factor = 1.0 if cell_correlation is None else training_variance_factor(g, t, cell_correlation)
    shape = tuple(n if i in ax else 1 for i, n in enumerate(arr.shape))
    scale = _ca_scale(shape, ax, g, t, wraps, pfa, looks, factor, arr.dtype.str)
    threshold = np.subtract(outer, inner, out=outer)
    np.maximum(threshold, 0.0, out=threshold)
    threshold *= scale
    return arr > threshold, threshold


@functools.lru_cache(maxsize=64)
def _ca_scale(
    shape: tuple[int, ...],
    ax: tuple[int, ...],
    g: tuple[int, ...],
    t: tuple[int, ...],
    wraps: tuple[bool, ...],
    pfa: float,
    looks: int,
    factor: float,
    dtype: str,
) -> np.ndarray:
    """``alpha(N) / N`` of every cell (broadcastable to the map; depends only on the CFAR
    axes' lengths and the settings, so it is made once)."""
    counts = training_counts(shape, ax, g, t, wraps)
    uniq, inverse = np.unique(counts, return_inverse=True)
    alpha = np.asarray(cfar_threshold_factor(uniq / factor, pfa, n_looks=looks))
    out = (alpha[inverse].reshape(counts.shape) / counts).astype(dtype)
    out.flags.writeable = False
    return out


def os_cfar(
    power: Any,
    *,
    guard: Any = 2,
    train: Any = 8,
    pfa: float = 1e-4,
    rank: int | None = None,
    axes: Sequence[int] = (-1,),
    wrap: Any = None,
    n_looks: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Ordered-statistic CFAR: threshold ``alpha * X_(rank)`` over the training cells (rank
    1-based among the full window's N cells; default ``round(3 N / 4)``). Returns
    ``(mask, threshold)``. Edges as in :func:`ca_cfar`: at a shrunken edge window the missing
    cells count as -inf (rank > half) or +inf (rank <= half), and each cell's alpha uses its own
    count and effective rank, so the design P_fa holds there too.
    """
    pfa = _check_pfa(pfa)
    looks = _check_looks(n_looks)
    arr, ax, g, t, wraps = _prepare(power, guard, train, axes, wrap)
    # the footprint: outer box minus the guard box, over the CFAR axes only
    fshape = [1] * arr.ndim
    for a, gi, ti in zip(ax, g, t):
        fshape[a] = 2 * (gi + ti) + 1
    footprint = np.ones(fshape, dtype=bool)
    inner = tuple(
        slice(ti, ti + 2 * gi + 1) if i in ax else slice(None)
        for i, (gi, ti) in enumerate(_expand(arr.ndim, ax, g, t))
    )
    footprint[inner] = False
    n_full = int(footprint.sum())
    if rank is None:
        k = max(1, round(0.75 * n_full))
    elif isinstance(rank, bool) or not isinstance(rank, int | np.integer) or not 1 <= rank <= n_full:
        raise ValueError(
            f"rank must be an integer in 1..{n_full} (training cells of the window), got {rank!r}"
        )
    else:
        k = int(rank)
    counts = training_counts(arr.shape, ax, g, t, wraps)
    missing = n_full - counts
    use_low = k > missing.max()  # pad with -inf: effective rank k - missing
    if not use_low and k > counts.min():
        raise ValueError(
            f"rank {k} cannot be kept at the map edges (only {int(counts.min())} training "
            f"cells there); choose rank <= {int(counts.min())} or > {int(missing.max())}"
        )
    fill = -np.inf if use_low else np.inf
    pad = []
    for i in range(arr.ndim):
        if i in ax:
            j = ax.index(i)
            pad.append((g[j] + t[j],) * 2)
        else:
            pad.append((0, 0))
    padded = arr
    for i, (p, _) in enumerate(pad):
        if p == 0:
            continue
        j = ax.index(i)
        widths = [(0, 0)] * arr.ndim
        widths[i] = (p, p)
        padded = (
            np.pad(padded, widths, mode="wrap")
            if wraps[j]
            else np.pad(padded, widths, mode="constant", constant_values=fill)
        )
    ranked = ndi.rank_filter(padded, k - 1, footprint=footprint, mode="nearest")
    crop = tuple(slice(p, p + arr.shape[i]) for i, (p, _) in enumerate(pad))
    order_stat = ranked[crop]
    k_eff = (k - missing) if use_low else np.broadcast_to(np.float64(k), missing.shape)
    pairs = np.stack(np.broadcast_arrays(counts, k_eff), axis=-1).reshape(-1, 2)
    uniq, inverse = np.unique(pairs, axis=0, return_inverse=True)
    alphas = np.array([os_threshold_factor(int(n), int(kk), pfa, n_looks=looks) for n, kk in uniq])
    alpha = alphas[inverse.reshape(-1)].reshape(np.broadcast_shapes(counts.shape, k_eff.shape))
    threshold = order_stat * alpha
    return arr > threshold, threshold


def _expand(ndim: int, ax: tuple[int, ...], g: tuple[int, ...], t: tuple[int, ...]) -> list[tuple[int, int]]:
    out = [(0, 0)] * ndim
    for a, gi, ti in zip(ax, g, t):
        out[a] = (gi, ti)
    return out
