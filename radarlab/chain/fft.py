"""Range and Doppler FFTs on xarray objects or plain arrays.

Sign conventions (shared with the simulator): the complex IF of a point target is
``x(t, m) = a * exp(j 2 pi (f_b t + 2 R_m / lambda))`` with beat frequency
``f_b = 2 |slope| R / c`` and ``R_m`` the target's range at chirp ``m``. So a target at range
``R`` peaks at range bin ``R / dR_bin`` with ``dR_bin = c f_s / (2 |slope| n_fft)``, and a target
whose range *increases* (receding) has a *positive* ``velocity_mps``; an approaching target has
a negative one.

Scaling: with ``scale="noise"`` (default) each window is divided by ``sqrt(sum(w**2))`` so that
white noise of power ``sigma**2`` per sample keeps power ``sigma**2`` per FFT cell; the noise
floor of the maps then reads ``k T0 F B`` directly. ``scale="none"`` gives the plain FFT.

Lazy inputs stay lazy: a dask-backed ``adc`` gives a dask-backed result, computed block by
block (the FFT axis is made one chunk first).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.fft
import xarray as xr

from radarlab.chain.windows import get_window
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import Waveform

__all__ = [
    "apply_fft",
    "doppler_axis_mps",
    "doppler_fft",
    "range_axis_m",
    "range_fft",
    "scaled_window",
]

_ARRAY_DIMS = {
    1: ("sample",),
    2: ("chirp", "sample"),
    3: ("chirp", "channel", "sample"),
    4: ("frame", "chirp", "channel", "sample"),
}
SCALES = ("noise", "none")


def _check_n_fft(n_fft: int | None, n: int, name: str = "n_fft") -> int:
    if n_fft is None:
        return int(n)
    if isinstance(n_fft, bool) or not isinstance(n_fft, int | np.integer) or n_fft < n:
        raise ValueError(f"{name} must be an integer >= the number of samples ({n}), got {n_fft!r}")
    return int(n_fft)


def scaled_window(
    window: str | np.ndarray | None, n: int, *, scale: str = "noise", sidelobe_db: float = 80.0
) -> np.ndarray:
    """The float32 window of length ``n`` (a name or an explicit array), divided by
    ``sqrt(sum(w**2))`` when ``scale == "noise"``."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    if isinstance(window, np.ndarray):
        w = np.asarray(window, dtype=np.float32)
        if w.shape != (n,):
            raise ValueError(f"window array has shape {w.shape}, expected ({n},)")
        if not np.all(np.isfinite(w)):
            raise ValueError("window array contains non-finite values")
    else:
        w = get_window(window, n, sidelobe_db=sidelobe_db)
    if scale == "noise":
        w = (w / np.sqrt(np.sum(w.astype(np.float64) ** 2))).astype(np.float32)
    return w


def range_axis_m(waveform: Waveform, n_fft: int, *, two_sided: bool = False) -> np.ndarray:
    """Range of each range-FFT bin, m: ``k c f_s / (2 |slope| n_fft)``.

    One-sided (default): bins ``0 .. n_fft - 1`` for a complex IF (0 .. max_range_m), the first
    ``n_fft // 2`` for a real IF. Two-sided: the fft-shifted axis with negative ranges first.
    """
    per_bin = SPEED_OF_LIGHT_M_PER_S * waveform.sample_rate_hz / (2.0 * abs(waveform.slope_hz_per_s) * n_fft)
    if two_sided:
        return scipy.fft.fftshift(scipy.fft.fftfreq(n_fft, 1.0 / n_fft)) * per_bin
    n_keep = n_fft if waveform.complex_if else n_fft // 2
    return np.arange(n_keep) * per_bin


def doppler_axis_mps(n_fft: int, chirp_period_s: float, wavelength_m: float) -> np.ndarray:
    """Centred (fft-shifted) radial velocity of each Doppler bin, m/s; positive = receding."""
    if not np.isfinite(chirp_period_s) or chirp_period_s <= 0:
        raise ValueError(f"chirp period must be positive and finite, got {chirp_period_s!r} s")
    f_d = scipy.fft.fftshift(scipy.fft.fftfreq(n_fft, chirp_period_s))
    return f_d * wavelength_m / 2.0


def apply_fft(
    x: np.ndarray,
    window: np.ndarray,
    *,
    axis: int,
    n_fft: int,
    shift: bool = False,
    keep: int | None = None,
    overwrite: bool = False,
) -> np.ndarray:
    """Window ``x`` along ``axis`` (float32 window, complex64 kept), FFT it (scipy.fft,
    all workers, zero-padded to ``n_fft``), optionally fft-shift and keep the first ``keep`` bins."""
    axis = axis % x.ndim
    shape = [1] * x.ndim
    shape[axis] = x.shape[axis]
    xw = np.multiply(x, window.reshape(shape), out=x if overwrite else None)
    if xw.dtype != np.complex64:
        xw = xw.astype(np.complex64)
    out = scipy.fft.fft(xw, n=n_fft, axis=axis, workers=-1, overwrite_x=True)
    if shift:
        out = scipy.fft.fftshift(out, axes=axis)
    if keep is not None and keep < n_fft:
        out = np.take(out, np.arange(keep), axis=axis)
    return out


def _map_along(data: Any, axis: int, n_out: int, func: Callable[[np.ndarray], np.ndarray]) -> Any:
    """Apply ``func`` (which maps ``axis`` to length ``n_out``) to a numpy or dask array."""
    if hasattr(data, "dask"):
        import dask.array as dsa

        data = data.rechunk({axis: -1})
        chunks = list(data.chunks)
        chunks[axis] = (n_out,)
        return dsa.map_blocks(func, data, dtype=np.complex64, chunks=tuple(chunks))
    return func(np.asarray(data))


def _as_adc(adc: Any, waveform: Waveform | None) -> tuple[xr.DataArray, Waveform]:
    if isinstance(adc, xr.Dataset):
        if "adc" not in adc.data_vars:
            raise ValueError("adc dataset has no 'adc' variable (expected an ADC dataset)")
        from radarlab.datasets import waveform_of

        wf = waveform or waveform_of(adc)
        da = adc["adc"]
    elif isinstance(adc, xr.DataArray):
        da = adc
        wf = waveform
        if wf is None:
            try:
                wf = Waveform.from_attrs(da.attrs)
            except ValueError:
                raise ValueError(
                    "waveform is required for an adc DataArray without waveform attributes "
                    "(pass waveform= or the whole ADC dataset)"
                ) from None
    else:
        arr = np.asarray(adc) if not hasattr(adc, "dask") else adc
        if arr.ndim not in _ARRAY_DIMS:
            raise ValueError(f"adc array must have 1 to 4 dims (samples last), got shape {arr.shape}")
        if waveform is None:
            raise ValueError("waveform is required when adc is a plain array")
        if not np.iscomplexobj(arr) and waveform.complex_if:
            arr = arr.astype(np.complex64)
        da = xr.DataArray(arr, dims=_ARRAY_DIMS[arr.ndim])
        wf = waveform
    if "sample" not in da.dims or da.dims[-1] != "sample":
        raise ValueError(f"adc must have 'sample' as its last dim, got dims {da.dims}")
    if da.sizes["sample"] != wf.n_samples:
        raise ValueError(
            f"adc has {da.sizes['sample']} samples per chirp but the waveform says {wf.n_samples}"
        )
    return da, wf


def _waveform_attrs(wf: Waveform) -> dict[str, Any]:
    return wf.to_attrs()


def range_fft(
    adc: Any,
    waveform: Waveform | None = None,
    *,
    window: str | np.ndarray | None = "hann",
    n_fft: int | None = None,
    two_sided: bool = False,
    scale: str = "noise",
    sidelobe_db: float = 80.0,
) -> xr.DataArray:
    """Range FFT over fast time: ``range_profile`` with the ``sample`` dim replaced by ``range``
    (coord ``range_m``, m; see :func:`range_axis_m`).

    ``adc`` is an ADC dataset, its ``adc`` DataArray (numpy or dask backed; lazy stays lazy) or
    a plain array with samples last (1-D sample, 2-D chirp x sample, 3-D chirp x channel x
    sample, 4-D frame x chirp x channel x sample; ``waveform`` then required). ``n_fft`` zero
    pads (>= n_samples). ``two_sided`` keeps both halves (negative ranges first).
    Returns complex64.
    """
    da, wf = _as_adc(adc, waveform)
    n = wf.n_samples
    nfft = _check_n_fft(n_fft, n)
    w = scaled_window(window, n, scale=scale, sidelobe_db=sidelobe_db)
    range_m = range_axis_m(wf, nfft, two_sided=two_sided)
    keep = None if two_sided else range_m.size
    axis = da.ndim - 1

    def func(block: np.ndarray) -> np.ndarray:
        return apply_fft(block, w, axis=-1, n_fft=nfft, shift=two_sided, keep=keep)

    data = _map_along(da.data, axis, range_m.size, func)
    coords = {k: v for k, v in da.coords.items() if "sample" not in v.dims}
    dims = (*da.dims[:-1], "range")
    bins = (
        scipy.fft.fftshift(scipy.fft.fftfreq(nfft, 1.0 / nfft)).astype(np.int64)
        if two_sided
        else np.arange(range_m.size)
    )
    coords["range"] = ("range", bins, {"units": "1", "long_name": "range bin"})
    coords["range_m"] = ("range", range_m, {"units": "m", "long_name": "range"})
    attrs = {
        "units": "1",
        "long_name": "range FFT of the IF samples",
        "range_window": str(window) if not isinstance(window, np.ndarray) else "custom",
        "range_n_fft": nfft,
        "scale": scale,
        **_waveform_attrs(wf),
    }
    return xr.DataArray(data, dims=dims, coords=coords, name="range_profile", attrs=attrs)


def _chirp_period_s(x: xr.DataArray, wf: Waveform, dim: str) -> float:
    key = "chirp_time_s" if dim == "chirp" else f"{dim}_time_s"
    if key in x.coords and x.sizes[dim] > 1:
        t = np.asarray(x.coords[key].values, dtype=np.float64)
        return float(t[1] - t[0])
    return wf.doppler_period_s


def doppler_fft(
    range_profile: xr.DataArray,
    waveform: Waveform | None = None,
    *,
    window: str | np.ndarray | None = "hann",
    n_fft: int | None = None,
    dim: str = "chirp",
    scale: str = "noise",
    sidelobe_db: float = 80.0,
) -> xr.DataArray:
    """Doppler FFT over slow time (``dim``, default ``chirp``), fft-shifted: dim ``doppler``
    with coord ``velocity_mps`` (m/s, positive = receding; see the module docstring) in place of
    ``chirp``, the other dims kept in order ((frame, doppler, channel, range) for a range
    profile). The Doppler sampling period is the ``chirp_time_s`` spacing (TDM-MIMO:
    ``n_tx * pri_s``), else the waveform's ``doppler_period_s``. Returns complex64.
    """
    if not isinstance(range_profile, xr.DataArray):
        raise ValueError(
            f"range_profile must be an xarray.DataArray (from range_fft), got {type(range_profile).__name__}"
        )
    if dim not in range_profile.dims:
        raise ValueError(f"range_profile has no dim {dim!r} (dims {range_profile.dims})")
    wf = waveform
    if wf is None:
        try:
            wf = Waveform.from_attrs(range_profile.attrs)
        except ValueError:
            raise ValueError("waveform is required: range_profile has no waveform attributes") from None
    axis = range_profile.get_axis_num(dim)
    n = range_profile.sizes[dim]
    nfft = _check_n_fft(n_fft, n)
    w = scaled_window(window, n, scale=scale, sidelobe_db=sidelobe_db)
    velocity = doppler_axis_mps(nfft, _chirp_period_s(range_profile, wf, dim), wf.wavelength_m)

    def func(block: np.ndarray) -> np.ndarray:
        return apply_fft(block, w, axis=axis, n_fft=nfft, shift=True)

    data = _map_along(range_profile.data, axis, nfft, func)
    coords = {k: v for k, v in range_profile.coords.items() if dim not in v.dims}
    coords["doppler"] = (
        "doppler",
        scipy.fft.fftshift(scipy.fft.fftfreq(nfft, 1.0 / nfft)).astype(np.int64),
        {"units": "1", "long_name": "Doppler bin (0 = zero velocity)"},
    )
    coords["velocity_mps"] = (
        "doppler",
        velocity,
        {"units": "m/s", "long_name": "radial velocity", "comment": "positive = receding (range increasing)"},
    )
    dims = tuple("doppler" if d == dim else d for d in range_profile.dims)
    attrs = dict(range_profile.attrs)
    attrs.update(
        {
            "long_name": "range-Doppler spectrum",
            "doppler_window": str(window) if not isinstance(window, np.ndarray) else "custom",
            "doppler_n_fft": nfft,
            "doppler_scale": scale,
        }
    )
    return xr.DataArray(data, dims=dims, coords=coords, name="range_doppler_cube", attrs=attrs)
