"""Signal-level interference mitigation on raw ADC samples, applied before the range FFT.

``mitigate(adc, method)`` finds the interference bursts of every chirp
(:func:`radarlab.chain.bursts.detect_bursts`, unless a ``mask`` is given) and repairs the hit
samples with one of :data:`MITIGATIONS`:

``"zero"``
    set the hit samples to zero.
``"taper"``
    zero them and ramp the samples around each burst down to zero with raised-cosine (Tukey)
    edges of ``taper_samples`` samples on each side, so the gating does not spread the target
    tones' energy over the range profile (default 8 samples).
``"ar"``
    reconstruct the hit samples by autoregressive (linear-prediction) extrapolation from both
    sides: an AR(``ar_order``) model (default 12) is fitted by forward-backward least squares
    (the modified covariance method; one model shared by all channels) on up to
    ``ar_context`` clean samples (default 64) on each side of the gap, its poles are pulled
    onto the unit circle where they lie outside it, and the forward prediction from the left
    and the backward prediction from the right are blended with a linear cross-fade. A gap with
    too little clean data around it (fewer than ``3 * order`` samples on both sides together,
    after reducing the order) is zeroed instead.

The result has the ADC's dims, dtype (complex64), coordinates and attributes; numpy and dask
blocks are both accepted (a dask input stays lazy, re-chunked to whole frames). Unknown
method names raise :class:`~radarlab.errors.InputError` listing :data:`MITIGATIONS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
import xarray as xr
from numpy.lib.stride_tricks import sliding_window_view

from radarlab.chain.bursts import DETECT_PARAMS, _adc_array, burst_runs, detect_bursts_block, mask_from_runs
from radarlab.datasets import ADC_DIMS
from radarlab.errors import InputError

__all__ = [
    "METHOD_PARAMS",
    "MITIGATIONS",
    "ar_fill_block",
    "check_method",
    "mask_from_bursts",
    "mitigate",
    "mitigate_block",
    "taper_weights",
]

#: Mitigation methods by name (the ``--mitigate NAME`` choices).
MITIGATIONS = ("zero", "taper", "ar")
#: Method parameters with their defaults (detector parameters: ``bursts.DETECT_PARAMS``).
METHOD_PARAMS: dict[str, dict[str, Any]] = {
    "zero": {},
    "taper": {"taper_samples": 8},
    "ar": {"ar_order": 12, "ar_context": 64},
}
_CORE = ADC_DIMS[1:]


def check_method(method: str) -> str:
    """Return ``method`` if it is one of :data:`MITIGATIONS`, else raise ``InputError``."""
    if method not in MITIGATIONS:
        raise InputError(
            f"unknown mitigation {method!r}; valid names: {', '.join(MITIGATIONS)}",
            fix="choose one with --mitigate NAME",
        )
    return method


def _split_params(method: str, params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    own = METHOD_PARAMS[method]
    unknown = sorted(set(params) - set(own) - set(DETECT_PARAMS))
    if unknown:
        valid = [*own, *DETECT_PARAMS]
        raise InputError(
            f"unknown parameter(s) {', '.join(unknown)} for mitigation {method!r}; valid: {', '.join(valid)}"
        )
    det = {k: v for k, v in params.items() if k in DETECT_PARAMS}
    meth = {**own, **{k: v for k, v in params.items() if k in own}}
    for key, value in meth.items():
        if int(value) != value or value < 1:
            raise InputError(f"{key} must be a positive whole number of samples, got {value!r}")
    return det, {k: int(v) for k, v in meth.items()}


# --- taper ---------------------------------------------------------------------------------
def taper_weights(mask: np.ndarray, taper_samples: int) -> np.ndarray:
    """Gain per sample (float32, same shape): 0 on hits, rising as a raised cosine over
    ``taper_samples`` samples on each side of every run of hits, 1 elsewhere."""
    m = np.asarray(mask, dtype=bool)
    n = m.shape[-1]
    idx = np.arange(n, dtype=np.int32)
    big = np.int32(4 * n + 4 * taper_samples + 4)
    last = np.where(m, idx, -big)
    last = np.maximum.accumulate(last, axis=-1)
    nxt = np.where(m, idx, big)
    nxt = np.flip(np.minimum.accumulate(np.flip(nxt, axis=-1), axis=-1), axis=-1)
    dist = np.minimum(idx - last, nxt - idx)  # samples to the nearest hit (0 on a hit)
    ramp = 0.5 * (1.0 - np.cos(np.pi * np.minimum(dist, taper_samples + 1) / (taper_samples + 1)))
    return ramp.astype(np.float32)


# --- autoregressive reconstruction ---------------------------------------------------------
def _fb_lstsq_ar(segments: list[np.ndarray], order: int) -> np.ndarray | None:
    """AR coefficients ``a`` (``a[0] = 1``) of ``x[n] + sum_k a[k] x[n-k] = e[n]`` fitted by
    forward-backward least squares over the rows of every (channel, length) segment."""
    rows, rhs = [], []
    for seg in segments:
        if seg.shape[-1] <= order:
            continue
        win = sliding_window_view(seg, order + 1, axis=-1).reshape(-1, order + 1)
        # forward: x[n] = -sum a_k x[n-k]  (window holds x[n-order] .. x[n])
        rows.append(win[:, -2::-1])
        rhs.append(win[:, -1])
        # backward: conj(x[n-order]) = -sum a_k conj(x[n-order+k])
        rows.append(np.conj(win[:, 1:]))
        rhs.append(np.conj(win[:, 0]))
    if not rows:
        return None
    a_mat = np.concatenate(rows).astype(np.complex128)
    b_vec = np.concatenate(rhs).astype(np.complex128)
    if a_mat.shape[0] < order:
        return None
    # normal equations (order x order, Hermitian), lightly loaded for rank-deficient data;
    # einsum keeps these small products off the threaded BLAS, whose start-up dominates here
    a_h = a_mat.conj()
    gram = np.einsum("ki,kj->ij", a_h, a_mat)
    gram[np.diag_indices(order)] += 1e-9 * max(float(np.trace(gram).real) / order, 1e-300)
    try:
        coef = scipy.linalg.solve(gram, np.einsum("ki,k->i", a_h, b_vec), assume_a="pos", check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(coef)):
        return None
    poly = np.concatenate(([1.0], -coef))
    roots = np.roots(poly)
    outside = np.abs(roots) > 1.0
    if np.any(outside):
        roots[outside] /= np.abs(roots[outside])
        poly = np.poly(roots)
    return poly


def _predict(history: np.ndarray, poly: np.ndarray, n: int) -> np.ndarray:
    """Continue each row of ``history`` (channel, >= order samples, oldest first) by ``n``
    samples with the AR model ``poly`` (all-pole filter run on zeros from the history's state)."""
    order = poly.shape[0] - 1
    past = history[:, ::-1][:, :order]  # most recent first
    # transposed direct-form-II state of 1 / A(z) after the outputs ``past`` (what
    # scipy.signal.lfiltic gives row by row): zi[k] = -sum_j a[k + j] y[-j]
    idx = np.arange(1, order + 1)[:, None] + np.arange(order)[None, :]
    taps = np.where(idx <= order, poly[np.minimum(idx, order)], 0.0)
    zi = -np.einsum("cj,jk->ck", past, taps)
    from scipy.signal import lfilter  # here only: scipy.signal takes seconds to import

    out, _ = lfilter([1.0], poly, np.zeros((history.shape[0], n), dtype=np.complex128), axis=-1, zi=zi)
    return out


def ar_fill_block(x: np.ndarray, mask: np.ndarray, *, ar_order: int = 12, ar_context: int = 64) -> np.ndarray:
    """Reconstruct the hit samples of a (frame, chirp, channel, sample) block in place of a
    copy; see the module docstring (method ``"ar"``)."""
    out = np.array(x, dtype=np.complex64, copy=True)
    hit = np.asarray(mask, dtype=bool).any(axis=2)  # gaps are shared by the channels
    n_s = x.shape[-1]
    rows_x = out.reshape(-1, x.shape[2], n_s)
    rows_m = hit.reshape(-1, n_s)
    row, start, stop = burst_runs(hit)
    for r, s0, s1 in zip(row.tolist(), start.tolist(), stop.tolist()):
        m = rows_m[r]
        left_lo = s0
        while left_lo > 0 and not m[left_lo - 1] and s0 - left_lo < ar_context:
            left_lo -= 1
        right_hi = s1
        while right_hi < n_s and not m[right_hi] and right_hi - s1 < ar_context:
            right_hi += 1
        seg = rows_x[r]
        left = seg[:, left_lo:s0].astype(np.complex128)
        right = seg[:, s1:right_hi].astype(np.complex128)
        n_clean = left.shape[1] + right.shape[1]
        order = min(ar_order, n_clean // 3, max(left.shape[1], right.shape[1]) - 1)
        gap = s1 - s0
        poly = _fb_lstsq_ar([left, right], order) if order >= 1 else None
        if poly is None:
            seg[:, s0:s1] = 0
            continue
        order = poly.shape[0] - 1
        use_l = left.shape[1] >= order
        use_r = right.shape[1] >= order
        fwd = _predict(left, poly, gap) if use_l else None
        bwd = _predict(np.conj(right[:, ::-1]), poly, gap)[:, ::-1].conj() if use_r else None
        if fwd is not None and bwd is not None:
            beta = np.arange(1, gap + 1) / (gap + 1.0)
            fill = (1.0 - beta) * fwd + beta * bwd
        else:
            fill = fwd if fwd is not None else bwd
        seg[:, s0:s1] = fill.astype(np.complex64)
    return out


def mitigate_block(x: np.ndarray, method: str, mask: np.ndarray | None = None, **params: Any) -> np.ndarray:
    """Mitigate a numpy (frame, chirp, channel, sample) block; returns a new complex64 array."""
    check_method(method)
    det, meth = _split_params(method, params)
    x = np.asarray(x)
    if mask is None:
        mask = detect_bursts_block(x, **{**DETECT_PARAMS, **det})
    mask = np.broadcast_to(np.asarray(mask, dtype=bool), x.shape)
    if method == "zero":
        return np.where(mask, np.complex64(0), x).astype(np.complex64, copy=False)
    if method == "taper":
        shared = mask.any(axis=2, keepdims=True)
        if np.array_equal(shared, mask.all(axis=2, keepdims=True)):
            mask = shared  # one mask for every channel: compute the window once
        return (x * taper_weights(mask, meth["taper_samples"])).astype(np.complex64, copy=False)
    return ar_fill_block(x, mask, **meth)


def mitigate(
    adc: xr.DataArray | xr.Dataset, method: str, *, mask: xr.DataArray | None = None, **params: Any
) -> xr.DataArray:
    """Mitigated copy of the ADC samples: same dims, dtype, coords and attrs.

    ``adc`` is an ADC dataset or its ``adc`` DataArray (numpy- or dask-backed; dask input stays
    lazy and is re-chunked to whole frames). ``method`` is one of :data:`MITIGATIONS`;
    ``mask`` (bool, ADC dims, or without the channel dim) marks the hit samples, detected
    with ``bursts.detect_bursts`` when omitted. ``params`` are the method's
    (:data:`METHOD_PARAMS`) and the detector's (``bursts.DETECT_PARAMS``) keywords.
    """
    check_method(method)
    _split_params(method, params)
    arr = _adc_array(adc)
    if arr.chunks is not None:
        arr = arr.chunk({d: -1 for d in _CORE})
    attrs = {**arr.attrs, "mitigation": method}
    if mask is None:
        out = xr.apply_ufunc(
            mitigate_block,
            arr,
            input_core_dims=[list(_CORE)],
            output_core_dims=[list(_CORE)],
            dask="parallelized",
            output_dtypes=[np.complex64],
            kwargs={"method": method, **params},
        )
    else:
        if not isinstance(mask, xr.DataArray) or mask.dtype != bool:
            raise InputError(
                "mask must be a boolean xarray.DataArray with the ADC dims",
                fix="use bursts.detect_bursts(adc) or mask_from_bursts(...)",
            )
        if "channel" not in mask.dims:
            mask = mask.expand_dims(channel=arr.sizes["channel"], axis=2)
        if tuple(mask.dims) != ADC_DIMS or mask.shape != arr.shape:
            raise InputError(
                f"mask has dims {tuple(mask.dims)} and shape {mask.shape}; expected {ADC_DIMS} {arr.shape}"
            )
        mask = mask.drop_vars([c for c in mask.coords if c not in arr.coords]).assign_coords(
            {d: arr[d] for d in ADC_DIMS if d in arr.coords}
        )
        if arr.chunks is not None:
            mask = mask.chunk({"frame": arr.chunks[0], **{d: -1 for d in _CORE}})
        out = xr.apply_ufunc(
            lambda x, m: mitigate_block(x, method, m, **params),
            arr,
            mask,
            input_core_dims=[list(_CORE)] * 2,
            output_core_dims=[list(_CORE)],
            dask="parallelized",
            output_dtypes=[np.complex64],
        )
    out = out.transpose(*ADC_DIMS)
    out.name = arr.name
    out.attrs = attrs
    return out


def mask_from_bursts(bursts: xr.Dataset, like: xr.DataArray | xr.Dataset, *, guard: int = 0) -> xr.DataArray:
    """Boolean mask with the dims and coords of the ADC ``like`` that is True on the samples
    ``[start_sample - guard, stop_sample + guard)`` of every burst of a
    :func:`radarlab.chain.bursts.characterise_bursts` table, on every channel."""
    arr = _adc_array(like, "like")
    for key in ("frame_of_burst", "chirp_of_burst", "start_sample", "stop_sample"):
        if key not in bursts.variables:
            raise InputError(f"burst table is missing {key!r}", fix="use bursts.characterise_bursts")
    n_f, n_c, n_ch, n_s = arr.shape
    frames = arr["frame"].values if "frame" in arr.coords else np.arange(n_f)
    f_idx = np.searchsorted(frames, bursts["frame_of_burst"].values)
    f_idx = np.clip(f_idx, 0, n_f - 1)
    ok = frames[f_idx] == bursts["frame_of_burst"].values
    row = (f_idx * n_c + bursts["chirp_of_burst"].values)[ok]
    start = bursts["start_sample"].values[ok] - guard
    stop = bursts["stop_sample"].values[ok] + guard
    hit = mask_from_runs(row, start, stop, (n_f, n_c, n_s))
    data = np.broadcast_to(hit[:, :, None, :], arr.shape)
    return xr.DataArray(
        data,
        dims=ADC_DIMS,
        coords={d: arr[d] for d in ADC_DIMS if d in arr.coords},
        name="burst_mask",
        attrs={"units": "1", "long_name": "sample hit by an interference burst"},
    )
