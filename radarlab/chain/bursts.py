"""Interference bursts in raw ADC samples: detection, characterisation and grouping into
interferers. Over 500 lines because detection, characterisation and clustering share the
burst-run representation and its tests; the design notes and measured limits are in
``docs/mitigation.md``.

An interfering LFM-CW radar shows up in the host's dechirped IF as a short chirp
``x(t) = exp(j2pi(f_m t + 0.5 alpha_m t^2))`` with ``alpha_m = alpha_v - alpha_i`` (host minus
interferer slope, Hz/s), present only while its beat frequency crosses the IF pass band
(``docs/physics.md``). Target echoes are stationary tones: at a given fast-time sample they
repeat from chirp to chirp, while bursts drift from chirp to chirp with the interferer's timing.

:func:`detect_bursts` is an order-statistic CFAR on a per-sample power: ``feature`` is what is
squared (``"notch"``, default: the sample minus the median over the frame's chirps at the same
sample, with the frame's stationary tones notched per chirp; ``"residual"``, ``"magnitude"``,
``"diff"``), ``reference`` where the noise level comes from (``"slow_time"``, ``"fast_time"``,
or ``"either"``, default: the slow-time test plus the fast-time test where the slow-time level
stands ``rescue_db`` above the chirp's own), ``share_channels`` sums the channels' powers first.
The threshold factor is the exact order-statistic CFAR law (:func:`threshold_factor`), so
``pfa`` is the per-sample false-alarm probability in noise, also for few chirps. Lost packets
(runs of at least :data:`LOST_MIN_RUN` exactly-zero samples on every channel) are never marked.
Runs of hits are cleaned per chirp (gaps up to ``max_gap`` filled, runs shorter than
``min_length`` dropped, survivors widened by ``guard`` samples).

:func:`characterise_bursts` estimates each burst's ``alpha_m`` (Hz/s) from the second-order
phase difference of its samples, refined by a weighted line fit to the dechirped phase, and
its *coherence* (1 for a clean chirp); the interferer slope is ``alpha_i = alpha_v - alpha_m``.
:func:`cluster_interferers` groups the slopes (complete linkage) into distinct interferers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.fft
import xarray as xr
from scipy.ndimage import maximum_filter1d
from scipy.special import gammainccinv, gammaincinv

from radarlab.chain.cfar import os_threshold_factor
from radarlab.datasets import ADC_DIMS, waveform_of
from radarlab.errors import InputError

__all__ = [
    "DETECT_PARAMS",
    "FEATURES",
    "REFERENCES",
    "add_burst_mask",
    "burst_runs",
    "characterise_bursts",
    "cluster_interferers",
    "detect_bursts",
    "detect_bursts_block",
    "find_interferers",
    "lost_samples",
    "notch_tones",
    "mask_from_runs",
    "slow_time_centre",
    "slow_time_residual",
    "threshold_factor",
]

FEATURES = ("notch", "residual", "magnitude", "diff")
REFERENCES = ("either", "slow_time", "fast_time")
#: Keyword arguments of :func:`detect_bursts` (besides the ADC), with their defaults.
DETECT_PARAMS: dict[str, Any] = {
    "feature": "notch",
    "reference": "either",
    "pfa": 1e-4,
    "share_channels": True,
    "max_gap": 4,
    "min_length": 3,
    "guard": 1,
    "notch_db": 6.0,
    "notch_guard": 1,
    "rescue_db": 15.0,
}
#: Fewest consecutive all-zero samples taken as a lost (zero-filled) stretch, never a burst.
LOST_MIN_RUN = 4
_CORE = ADC_DIMS[1:]  # (chirp, channel, sample): one frame is the unit of work


def _adc_array(adc: xr.DataArray | xr.Dataset, name: str = "adc") -> xr.DataArray:
    """The ``adc`` DataArray of a dataset (or the array itself), checked for ADC dims."""
    arr = adc["adc"] if isinstance(adc, xr.Dataset) else adc
    if not isinstance(arr, xr.DataArray):
        raise InputError(f"{name} must be an ADC xarray.DataArray or Dataset, got {type(adc).__name__}")
    if tuple(arr.dims) != ADC_DIMS:
        raise InputError(
            f"{name} has dims {tuple(arr.dims)}, expected {ADC_DIMS}",
            fix="pass the 'adc' variable of an ADC dataset",
        )
    if arr.dtype.kind != "c":
        raise InputError(f"{name} has dtype {arr.dtype}, expected complex IF samples")
    return arr


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise InputError(f"unknown {name} {value!r}; valid names: {', '.join(choices)}")


def threshold_factor(n_channels: int, pfa: float, n_reference: int | None = None) -> float:
    """Threshold over the reference level for a sum of ``n_channels`` exponential powers so that
    noise alone exceeds it with probability ``pfa``.

    ``n_reference=None``: the level is the true median (Gamma(n) upper quantile over its median).
    Otherwise the level is the order statistic ``n_reference // 2`` (0-based, the upper middle)
    of ``n_reference`` powers *including* the one tested, as :func:`detect_bursts_block` takes
    it: the factor ``T`` then solves the order-statistic CFAR false-alarm law exactly (for one
    channel ``prod_{i=0}^{k} (n-1-i) / (n-1-i+T) = pfa``, k = n // 2; numerically for more
    channels), which matters for few chirps: with 16 the median rule alone gives 27 times
    ``pfa``. Needs ``n_reference >= 3``.
    """
    if not 0.0 < pfa < 1.0:
        raise InputError(f"pfa must lie in (0, 1), got {pfa!r}")
    if int(n_channels) != n_channels or n_channels < 1:
        raise InputError(f"n_channels must be a positive whole number, got {n_channels!r}")
    if n_reference is None:
        return float(gammainccinv(n_channels, pfa) / gammaincinv(n_channels, 0.5))
    if int(n_reference) != n_reference or n_reference < 3:
        raise InputError(
            f"the noise level needs at least 3 reference powers, got {n_reference!r}",
            fix="use reference='fast_time' for frames of fewer than 3 chirps",
        )
    return _os_factor(int(n_channels), float(pfa), int(n_reference))


def _os_factor(n_channels: int, pfa: float, n_reference: int) -> float:
    # a power above T * level (T > 1) lies above the order statistic, which is then the
    # (k+1)-th smallest of the other n-1 powers: the OS-CFAR law of radarlab.chain.cfar with
    # n-1 training cells, rank k+1 and n_channels looks (defined there once, cached there)
    return os_threshold_factor(n_reference - 1, n_reference // 2 + 1, pfa, n_looks=n_channels)


# --- runs of hits along fast time ----------------------------------------------------------
def burst_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True along the last axis of a boolean array.

    Returns ``(row, start, stop)``: the flat index of the row over the leading axes, the first
    sample of each run and one past its last sample, ordered by row then start.
    """
    m = np.asarray(mask, dtype=bool)
    n = m.shape[-1]
    flat = m.reshape(-1, n)
    padded = np.zeros((flat.shape[0], n + 2), dtype=np.int8)
    padded[:, 1:-1] = flat
    edges = np.diff(padded, axis=1)
    row_s, start = np.nonzero(edges == 1)
    _, stop = np.nonzero(edges == -1)
    return row_s, start, stop


def mask_from_runs(
    row: np.ndarray, start: np.ndarray, stop: np.ndarray, shape: tuple[int, ...]
) -> np.ndarray:
    """Boolean array of ``shape`` that is True on ``[start, stop)`` of each row (runs may
    overlap; samples are clipped to the row)."""
    n = shape[-1]
    n_rows = int(np.prod(shape[:-1], dtype=np.int64))
    counts = np.zeros((n_rows, n + 1), dtype=np.int32)
    start = np.clip(np.asarray(start, dtype=np.int64), 0, n)
    stop = np.clip(np.asarray(stop, dtype=np.int64), 0, n)
    keep = stop > start
    np.add.at(counts, (row[keep], start[keep]), 1)
    np.add.at(counts, (row[keep], stop[keep]), -1)
    return (np.cumsum(counts, axis=1)[:, :n] > 0).reshape(shape)


def _clean_runs(hit: np.ndarray, *, max_gap: int, min_length: int, guard: int) -> np.ndarray:
    """Fill gaps <= max_gap, drop runs < min_length, widen by guard (all in samples)."""
    row, start, stop = burst_runs(hit)
    if row.size == 0:
        return np.zeros(hit.shape, dtype=bool)
    if max_gap > 0 and row.size > 1:
        gap = start[1:] - stop[:-1]
        join = (row[1:] == row[:-1]) & (gap <= max_gap)
        # a run that is joined to its predecessor does not start a new run
        first = np.concatenate(([True], ~join))
        last = np.concatenate((~join, [True]))
        row, start, stop = row[first], start[first], stop[last]
    keep = (stop - start) >= min_length
    row, start, stop = row[keep], start[keep], stop[keep]
    return mask_from_runs(row, start - guard, stop + guard, hit.shape)


# --- detection -----------------------------------------------------------------------------
def slow_time_centre(x: np.ndarray) -> np.ndarray:
    """Coordinate-wise median over the chirps (axis 1) of a (frame, chirp, channel, sample)
    complex block, keepdims (the upper middle order statistic for an even chirp count)."""
    x = np.ascontiguousarray(x, dtype=np.complex64)
    n_f, n_c = x.shape[:2]
    parts = np.moveaxis(x.view(np.float32).reshape(n_f, n_c, -1), 1, -1).copy()
    k = n_c // 2
    mid = np.partition(parts, k, axis=-1)[..., k]  # (frame, channel * sample * 2)
    return np.ascontiguousarray(mid).reshape(n_f, 1, *x.shape[2:-1], x.shape[-1] * 2).view(np.complex64)


def lost_samples(x: np.ndarray, min_run: int = LOST_MIN_RUN) -> np.ndarray:
    """(frame, chirp, 1, sample) mask of zero-filled samples of a (frame, chirp, channel,
    sample) block: runs of at least ``min_run`` samples that are exactly 0 on every channel (a
    lost packet; live ADC noise of a few counts is exactly zero on that many samples in a row
    with negligible probability)."""
    zero = ~np.any(x != 0, axis=2)  # (frame, chirp, sample)
    row, start, stop = burst_runs(zero)
    keep = (stop - start) >= min_run
    return mask_from_runs(row[keep], start[keep], stop[keep], zero.shape)[:, :, None, :]


def _upper_median(a: np.ndarray, axis: int) -> np.ndarray:
    """Order statistic ``n // 2`` (0-based) along ``axis``, keepdims (the level of the CFAR)."""
    k = a.shape[axis] // 2
    return np.take(np.partition(a, k, axis=axis), [k], axis=axis)


def notch_tones(y: np.ndarray, *, notch_db: float = 6.0, notch_guard: int = 1) -> np.ndarray:
    """Remove the stationary tones of a (frame, chirp, channel, sample) block per chirp.

    Range bins (unwindowed fast-time DFT) whose power, summed over channels, has a median over
    the chirps of the frame more than ``notch_db`` dB above the frame's spectral floor (the
    median of that over the bins) hold target echoes, whatever their chirp-to-chirp phase and
    amplitude jitter (phase noise, Doppler); they and ``notch_guard`` bins on each side are
    zeroed in every chirp and channel, and the block is transformed back. An interference burst
    sweeps across the whole IF band, so it loses only the notched share of its energy; and as a
    burst raises every bin of a chirp alike, bursts in most chirps do not make bins tonal.
    """
    spec = scipy.fft.fft(y, axis=-1, workers=1)
    power = (spec.real * spec.real + spec.imag * spec.imag).sum(axis=2, keepdims=True)
    typical = _upper_median(power, axis=1)  # (frame, 1, 1, bin)
    floor = np.median(typical, axis=-1, keepdims=True)
    tonal = typical > floor * 10.0 ** (notch_db / 10.0)
    if notch_guard > 0:
        tonal = maximum_filter1d(tonal, size=2 * int(notch_guard) + 1, axis=-1, mode="wrap")
    if not tonal.any():
        return y
    spec *= ~tonal
    return scipy.fft.ifft(spec, axis=-1, workers=1).astype(y.dtype, copy=False)


def slow_time_residual(x: np.ndarray) -> np.ndarray:
    """Each chirp of a (frame, chirp, channel, sample) complex block minus the coordinate-wise
    median of the *other* chirps of its frame (the lower middle order statistic of those
    ``n - 1``; static echoes cancel). Leaving the chirp out keeps it independent of its own
    centre, so in noise the residual powers of a frame follow the order-statistic law of
    :func:`threshold_factor` closely even for few chirps (16 chirps, pfa 1e-3: 1.2 times the
    nominal rate, against 1.9 times with the all-chirp median)."""
    x = np.ascontiguousarray(x, dtype=np.complex64)
    n_f, n_c = x.shape[:2]
    if n_c < 2:
        return np.zeros_like(x)
    parts = x.view(np.float32).reshape(n_f, n_c, -1)
    j = (n_c - 1) // 2
    # one partition along a contiguous last axis (a two-index partition, or one along the
    # chirps, is several times slower); the j-th is the largest of those below the (j+1)-th
    ordered = np.partition(np.moveaxis(parts, 1, -1).copy(), j + 1, axis=-1)
    hi = np.ascontiguousarray(ordered[:, None, :, j + 1])
    lo = ordered[:, None, :, : j + 1].max(axis=-1)
    # without chirp c the j-th smallest is the j-th of all if c ranks above it, else the (j+1)-th
    centre = np.where(parts >= hi, lo, hi)
    return np.ascontiguousarray(parts - centre).reshape(x.shape[:-1] + (2 * x.shape[-1],)).view(np.complex64)


def _feature(x: np.ndarray, feature: str, *, notch_db: float = 6.0, notch_guard: int = 1) -> np.ndarray:
    if feature == "notch":
        return notch_tones(x - slow_time_centre(x), notch_db=notch_db, notch_guard=notch_guard)
    if feature == "residual":
        return x - slow_time_centre(x)
    if feature == "diff":
        d = np.empty_like(x)
        d[..., 1:] = x[..., 1:] - x[..., :-1]
        d[..., 0] = d[..., 1] if x.shape[-1] > 1 else 0
        return d
    return x


def detect_bursts_block(
    x: np.ndarray,
    *,
    feature: str = "notch",
    reference: str = "either",
    pfa: float = 1e-4,
    share_channels: bool = True,
    max_gap: int = 4,
    min_length: int = 3,
    guard: int = 1,
    notch_db: float = 6.0,
    notch_guard: int = 1,
    rescue_db: float = 15.0,
) -> np.ndarray:
    """Burst mask of a numpy (frame, chirp, channel, sample) block; see :func:`detect_bursts`."""
    _check_choice("feature", feature, FEATURES)
    _check_choice("reference", reference, REFERENCES)
    for name, value in (
        ("max_gap", max_gap),
        ("min_length", min_length),
        ("guard", guard),
        ("notch_guard", notch_guard),
    ):
        if int(value) != value or value < 0:
            raise InputError(f"{name} must be a non-negative whole number of samples, got {value!r}")
    if x.ndim != 4:
        raise InputError(f"ADC block must have 4 dims {ADC_DIMS}, got shape {x.shape}")
    for name, value in (("notch_db", notch_db), ("rescue_db", rescue_db)):
        if not np.isfinite(value) or value <= 0:
            raise InputError(f"{name} must be a positive number of dB, got {value!r}")
    x = np.asarray(x)
    # lost packets are zero-filled: their samples carry no residual (so the notch sees no edge)
    # and are never bursts
    lost = lost_samples(x)
    y = slow_time_residual(x) if feature in ("residual", "notch") else _feature(x, feature)
    if lost.any():
        y = np.where(lost, np.complex64(0), y)
    if feature == "notch":
        y = notch_tones(y, notch_db=float(notch_db), notch_guard=int(notch_guard))
    power = (y.real * y.real + y.imag * y.imag).astype(np.float32, copy=False)
    n_dof = 1
    if share_channels:
        n_dof = power.shape[2]
        power = power.sum(axis=2, keepdims=True)
    if reference == "fast_time":
        hit = power > _upper_median(power, axis=3) * threshold_factor(n_dof, pfa, power.shape[3])
    else:
        slow_level = _upper_median(power, axis=1)
        hit = power > slow_level * threshold_factor(n_dof, pfa, power.shape[1])
        if reference == "either":
            # where the slow-time level stands far above the chirp's own level, most chirps of
            # the frame are hit at that sample (interferers in step with the host's chirps):
            # there the chirp's fast-time level decides. Chirps with zero-filled samples keep
            # the slow-time test (the zeros would pull their fast-time level down).
            fast_level = _upper_median(power, axis=3)
            rescue = slow_level > fast_level * 10.0 ** (rescue_db / 10.0)
            rescue &= ~lost.any(axis=3, keepdims=True)
            hit |= rescue & (power > fast_level * threshold_factor(n_dof, pfa, power.shape[3]))
    hit &= ~lost
    hit = _clean_runs(hit, max_gap=int(max_gap), min_length=int(min_length), guard=int(guard))
    return np.broadcast_to(hit, x.shape).copy() if share_channels else hit


def detect_bursts(adc: xr.DataArray | xr.Dataset, **params: Any) -> xr.DataArray:
    """Boolean burst mask ``hit`` (frame, chirp, channel, sample), True on interfered samples.

    ``adc`` is an ADC dataset or its ``adc`` DataArray, numpy- or dask-backed (dask blocks are
    re-chunked to whole frames; the result stays lazy). Keyword arguments and defaults:
    :data:`DETECT_PARAMS` (``feature``, ``reference``, ``pfa`` per sample, ``share_channels``,
    ``max_gap``, ``min_length`` and ``guard`` in samples, ``notch_db`` in dB over the spectral
    floor and ``notch_guard`` in range bins, ``rescue_db`` in dB); the module docstring
    explains them. The slow-time
    reference needs at least 3 chirps per frame.
    """
    unknown = sorted(set(params) - set(DETECT_PARAMS))
    if unknown:
        raise InputError(
            f"unknown burst-detection parameter(s) {', '.join(unknown)}; valid: {', '.join(DETECT_PARAMS)}"
        )
    kw = {**DETECT_PARAMS, **params}
    _check_choice("feature", kw["feature"], FEATURES)
    _check_choice("reference", kw["reference"], REFERENCES)
    arr = _adc_array(adc)
    if kw["reference"] != "fast_time":
        threshold_factor(1, kw["pfa"], arr.sizes["chirp"])
    if kw["reference"] != "slow_time":
        threshold_factor(1, kw["pfa"], arr.sizes["sample"])
    if arr.chunks is not None:
        arr = arr.chunk({d: -1 for d in _CORE})
    hit = xr.apply_ufunc(
        detect_bursts_block,
        arr,
        input_core_dims=[list(_CORE)],
        output_core_dims=[list(_CORE)],
        dask="parallelized",
        output_dtypes=[bool],
        kwargs=kw,
        keep_attrs=True,
    ).transpose(*ADC_DIMS)
    hit.name = "burst_mask"
    hit.attrs = {
        "units": "1",
        "long_name": "sample hit by an interference burst",
        **{f"detector_{k}": (int(v) if isinstance(v, bool) else v) for k, v in kw.items()},
    }
    return hit


def add_burst_mask(ds: xr.Dataset, **params: Any) -> xr.Dataset:
    """The ADC dataset with its burst mask as the variable ``burst_mask`` (same dims as
    ``adc``; :func:`detect_bursts` with ``params``). Lazy input gives a lazy mask."""
    if not isinstance(ds, xr.Dataset):
        raise InputError(f"add_burst_mask needs an ADC dataset, got {type(ds).__name__}")
    return ds.assign(burst_mask=detect_bursts(ds, **params))


# --- characterisation ----------------------------------------------------------------------
def _waveform_numbers(
    adc: xr.DataArray | xr.Dataset, slope_hz_per_s: float | None, sample_rate_hz: float | None
) -> tuple[float, float]:
    if isinstance(adc, xr.Dataset) and (slope_hz_per_s is None or sample_rate_hz is None):
        wf = waveform_of(adc)
        slope_hz_per_s = wf.slope_hz_per_s if slope_hz_per_s is None else slope_hz_per_s
        sample_rate_hz = wf.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
    if slope_hz_per_s is None or sample_rate_hz is None:
        raise InputError(
            "the host slope_hz_per_s and sample_rate_hz are needed to characterise bursts",
            fix="pass the ADC dataset (its attributes state the waveform) or both numbers",
        )
    return float(slope_hz_per_s), float(sample_rate_hz)


def _refine_alpha(p: np.ndarray, alpha0_hz_per_s: float, fs: float) -> tuple[float, float]:
    """Refine a chirp-rate estimate: dechirp the instantaneous-frequency products ``p`` with
    ``alpha0`` and fit a line (weights |p|) to their unwrapped phase. Returns ``(alpha_m,
    error)`` in Hz/s; the error is the fit's standard error from its residuals, which treats the
    phase noise of neighbouring products as independent (it is not: they share a sample) and so
    overstates the true error several times; inf when the burst is too short to tell."""
    n = np.arange(p.shape[0], dtype=np.float64)
    step = 2.0 * np.pi * alpha0_hz_per_s / (fs * fs)
    q = p * np.exp(-1j * step * n)
    w = np.abs(q)
    if p.shape[0] < 4 or np.count_nonzero(w) < 4:
        return float(alpha0_hz_per_s), float("inf")
    # unwrap around the weighted mean phase so noisy end samples do not start the unwrapping
    ref = np.angle(np.sum(q))
    phase = np.unwrap(np.angle(q * np.exp(-1j * ref)))
    coef, cov = np.polyfit(n, phase, 1, w=w, cov=True)
    to_hz_per_s = fs * fs / (2.0 * np.pi)
    return float(alpha0_hz_per_s + coef[0] * to_hz_per_s), float(np.sqrt(max(cov[0, 0], 0.0)) * to_hz_per_s)


def characterise_bursts(
    adc: xr.DataArray | xr.Dataset,
    mask: xr.DataArray | None = None,
    *,
    slope_hz_per_s: float | None = None,
    sample_rate_hz: float | None = None,
    min_length: int = 8,
    frames_per_block: int = 4,
    **detect_params: Any,
) -> xr.Dataset:
    """One row per burst (dim ``burst``): where it is and the chirp rate it carries.

    The bursts are the runs of the channel-combined mask (``mask.any("channel")``; detected
    with :func:`detect_bursts` and ``detect_params`` when not given) of at least ``min_length``
    samples. Variables: ``frame``, ``chirp``, ``start_sample``, ``stop_sample`` (one past the
    last), ``length`` (samples), ``power_db`` (mean power over the burst and channels, dB of
    ADC units squared), ``alpha_m_hz_per_s`` (host minus interferer slope), ``slope_hz_per_s``
    (interferer slope, ``alpha_v - alpha_m``) and ``coherence`` (0..1, how well one chirp
    explains the burst). Frames are processed ``frames_per_block`` at a time.
    """
    alpha_v, fs = _waveform_numbers(adc, slope_hz_per_s, sample_rate_hz)
    arr = _adc_array(adc)
    if mask is None:
        mask = detect_bursts(arr, **detect_params)
    if tuple(mask.dims) != ADC_DIMS or mask.shape != arr.shape:
        raise InputError(
            f"mask has dims {tuple(mask.dims)} and shape {mask.shape}; expected the ADC's "
            f"{ADC_DIMS} {arr.shape}"
        )
    if min_length < 3:
        raise InputError(f"min_length must be >= 3 samples (a chirp rate needs 3), got {min_length}")
    cols: dict[str, list[np.ndarray]] = {
        k: []
        for k in (
            "frame",
            "chirp",
            "start_sample",
            "stop_sample",
            "power_db",
            "alpha_m_hz_per_s",
            "alpha_std_hz_per_s",
            "coherence",
        )
    }
    n_frame, n_chirp = arr.shape[0], arr.shape[1]
    frame_labels = arr["frame"].values if "frame" in arr.coords else np.arange(n_frame)
    for f0 in range(0, n_frame, max(1, int(frames_per_block))):
        sl = slice(f0, min(n_frame, f0 + int(frames_per_block)))
        # static echoes removed (slow-time median): the phase differences then follow the burst
        x = _feature(np.asarray(arr.isel(frame=sl).values), "residual")
        hit = np.asarray(mask.isel(frame=sl).values).any(axis=2)  # (f, chirp, sample)
        row, start, stop = burst_runs(hit)
        keep = (stop - start) >= min_length
        row, start, stop = row[keep], start[keep], stop[keep]
        if row.size == 0:
            continue
        xr_ = x.reshape(-1, x.shape[2], x.shape[3])  # (f*chirp, channel, sample)
        p = np.sum(xr_[:, :, 1:] * np.conj(xr_[:, :, :-1]), axis=1)  # (rows, S-1)
        r = p[:, 1:] * np.conj(p[:, :-1])  # (rows, S-2): phase 2 pi alpha_m / fs^2
        zeros_c = np.zeros((r.shape[0], 1), dtype=np.complex128)
        zeros_f = np.zeros((r.shape[0], 1), dtype=np.float64)
        cum_r = np.concatenate((zeros_c, np.cumsum(r, axis=1, dtype=np.complex128)), axis=1)
        cum_abs = np.concatenate((zeros_f, np.cumsum(np.abs(r), axis=1, dtype=np.float64)), axis=1)
        pw = np.sum(xr_.real**2 + xr_.imag**2, axis=1)  # (rows, S)
        cum_pw = np.concatenate((zeros_f, np.cumsum(pw, axis=1, dtype=np.float64)), axis=1)
        # r[n] uses samples n..n+2, so a burst [start, stop) owns r[start : stop - 2]
        s_r = cum_r[row, stop - 2] - cum_r[row, start]
        a_r = cum_abs[row, stop - 2] - cum_abs[row, start]
        power = (cum_pw[row, stop] - cum_pw[row, start]) / ((stop - start) * x.shape[2])
        cols["frame"].append(frame_labels[sl][row // n_chirp])
        cols["chirp"].append(row % n_chirp)
        cols["start_sample"].append(start)
        cols["stop_sample"].append(stop)
        cols["power_db"].append(10.0 * np.log10(np.maximum(power, 1e-30)))
        coarse = np.angle(s_r) * fs * fs / (2.0 * np.pi)
        fits = np.array(
            [_refine_alpha(p[rw, s0 : s1 - 1], a0, fs) for rw, s0, s1, a0 in zip(row, start, stop, coarse)]
        ).reshape(-1, 2)
        cols["alpha_m_hz_per_s"].append(fits[:, 0])
        cols["alpha_std_hz_per_s"].append(fits[:, 1])
        cols["coherence"].append(np.where(a_r > 0, np.abs(s_r) / np.maximum(a_r, 1e-300), 0.0))
    data = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in cols.items()}
    n = data["frame"].shape[0]
    start = data["start_sample"].astype(np.int64)
    stop = data["stop_sample"].astype(np.int64)
    alpha_m = data["alpha_m_hz_per_s"].astype(np.float64)
    ds = xr.Dataset(
        {
            "frame_of_burst": ("burst", data["frame"].astype(np.int64), {"units": "1", "long_name": "frame"}),
            "chirp_of_burst": ("burst", data["chirp"].astype(np.int64), {"units": "1", "long_name": "chirp"}),
            "start_sample": ("burst", start, {"units": "1", "long_name": "first hit sample"}),
            "stop_sample": ("burst", stop, {"units": "1", "long_name": "one past the last hit sample"}),
            "length": ("burst", stop - start, {"units": "1", "long_name": "burst length in samples"}),
            "power_db": (
                "burst",
                data["power_db"].astype(np.float64),
                {"units": "dB", "long_name": "mean sample power over the burst (ADC units^2)"},
            ),
            "alpha_m_hz_per_s": (
                "burst",
                alpha_m,
                {"units": "Hz/s", "long_name": "chirp-rate difference host - interferer"},
            ),
            "slope_hz_per_s": (
                "burst",
                alpha_v - alpha_m,
                {"units": "Hz/s", "long_name": "estimated interferer slope"},
            ),
            "alpha_std_hz_per_s": (
                "burst",
                data["alpha_std_hz_per_s"].astype(np.float64),
                {"units": "Hz/s", "long_name": "standard error of the chirp-rate estimate"},
            ),
            "coherence": (
                "burst",
                data["coherence"].astype(np.float64),
                {"units": "1", "long_name": "|sum r| / sum |r| (1: one clean chirp)"},
            ),
        },
        coords={"burst": ("burst", np.arange(n), {"units": "1"})},
        attrs={"host_slope_hz_per_s": alpha_v, "sample_rate_hz": fs, "min_length": int(min_length)},
    )
    return ds


def cluster_interferers(
    bursts: xr.Dataset,
    *,
    tolerance_hz_per_s: float = 0.1e12,
    min_coherence: float = 0.5,
    min_bursts: int = 3,
    max_std_hz_per_s: float | None = None,
    resolution_hz_per_s: float | None = None,
) -> xr.Dataset:
    """Group bursts into interferers by their slope.

    Bursts with ``coherence >= min_coherence`` and a slope standard error (``alpha_std_hz_per_s``,
    where the table has it; a conservative figure) of at most ``max_std_hz_per_s`` (default: the
    tolerance) are clustered on ``slope_hz_per_s`` by complete
    linkage with the distance ``tolerance_hz_per_s`` (every two members of a cluster differ by
    at most that much); clusters of fewer than ``min_bursts`` bursts are dropped. The slopes are
    first rounded to ``resolution_hz_per_s`` (default tolerance / 20) so the linkage runs on the
    distinct values only. Returns a dataset on dim ``interferer`` (sorted by slope) with
    ``interferer_slope_hz_per_s`` (power-weighted median of the members),
    ``interferer_spread_hz_per_s`` (members' max - min), ``interferer_alpha_m_hz_per_s``,
    ``interferer_n_bursts``, and on dim ``burst`` the
    ``interferer_of_burst`` label (-1: not assigned). ``attrs["n_interferers"]`` is the count.
    """
    if tolerance_hz_per_s <= 0:
        raise InputError(f"tolerance_hz_per_s must be positive, got {tolerance_hz_per_s!r}")
    alpha_v = float(bursts.attrs.get("host_slope_hz_per_s", np.nan))
    slope = bursts["slope_hz_per_s"].values
    weight = 10.0 ** (bursts["power_db"].values / 10.0) * bursts["length"].values
    good = (bursts["coherence"].values >= min_coherence) & np.isfinite(slope)
    if "alpha_std_hz_per_s" in bursts:
        limit = tolerance_hz_per_s if max_std_hz_per_s is None else float(max_std_hz_per_s)
        good &= bursts["alpha_std_hz_per_s"].values <= limit
    ok = np.flatnonzero(good)
    label = np.full(slope.shape[0], -1, dtype=np.int64)
    centres: list[float] = []
    spreads: list[float] = []
    counts: list[int] = []
    if ok.size:
        res = resolution_hz_per_s or tolerance_hz_per_s / 20.0
        values, inverse = np.unique(np.round(slope[ok] / res), return_inverse=True)
        if values.size == 1:
            groups = np.zeros(1, dtype=np.int64)
        else:
            from scipy.cluster.hierarchy import fcluster, linkage  # here: only this function needs it

            z = linkage((values * res)[:, None], method="complete")
            groups = fcluster(z, t=tolerance_hz_per_s, criterion="distance") - 1
        member_group = groups[inverse]
        for g in np.unique(member_group):
            members = ok[member_group == g]
            if members.size < min_bursts:
                continue
            order = np.argsort(slope[members])
            cw = np.cumsum(weight[members][order])
            centre = slope[members][order][np.searchsorted(cw, 0.5 * cw[-1])]
            centres.append(float(centre))
            spreads.append(float(np.ptp(slope[members])))
            counts.append(int(members.size))
            label[members] = len(centres) - 1
    order = np.argsort(centres)
    remap = np.full(len(centres) + 1, -1, dtype=np.int64)
    remap[order] = np.arange(len(centres))
    label = remap[label]
    c = np.asarray(centres, dtype=np.float64)[order]
    return xr.Dataset(
        {
            "interferer_slope_hz_per_s": (
                "interferer",
                c,
                {"units": "Hz/s", "long_name": "estimated interferer slope"},
            ),
            "interferer_alpha_m_hz_per_s": (
                "interferer",
                alpha_v - c,
                {"units": "Hz/s", "long_name": "chirp-rate difference host - interferer"},
            ),
            "interferer_spread_hz_per_s": (
                "interferer",
                np.asarray(spreads, dtype=np.float64)[order],
                {"units": "Hz/s", "long_name": "max - min member slope"},
            ),
            "interferer_n_bursts": ("interferer", np.asarray(counts, dtype=np.int64)[order], {"units": "1"}),
            "interferer_of_burst": (
                "burst",
                label,
                {"units": "1", "long_name": "cluster label, -1 unassigned"},
            ),
        },
        coords={"interferer": ("interferer", np.arange(c.size), {"units": "1"}), "burst": bursts["burst"]},
        attrs={
            "n_interferers": int(c.size),
            "tolerance_hz_per_s": float(tolerance_hz_per_s),
            "min_coherence": float(min_coherence),
            "min_bursts": int(min_bursts),
        },
    )


def find_interferers(
    adc: xr.Dataset,
    mask: xr.DataArray | None = None,
    *,
    tolerance_hz_per_s: float = 0.1e12,
    min_coherence: float = 0.5,
    min_bursts: int = 3,
    min_length: int = 8,
    **detect_params: Any,
) -> xr.Dataset:
    """Detect (unless ``mask`` is given), characterise and cluster: the bursts (dim ``burst``)
    merged with the interferers seen (dim ``interferer``); ``attrs["n_interferers"]``."""
    bursts = characterise_bursts(adc, mask, min_length=min_length, **detect_params)
    groups = cluster_interferers(
        bursts, tolerance_hz_per_s=tolerance_hz_per_s, min_coherence=min_coherence, min_bursts=min_bursts
    )
    out = xr.merge([bursts, groups], combine_attrs="override")
    out.attrs.update(groups.attrs)
    out.attrs["host_slope_hz_per_s"] = bursts.attrs["host_slope_hz_per_s"]
    out.attrs["sample_rate_hz"] = bursts.attrs["sample_rate_hz"]
    return out
