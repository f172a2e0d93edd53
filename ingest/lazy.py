"""Lazily indexed ADC cubes: an xarray ``BackendArray`` that decodes only the frames asked for.

A reader is any object with ``shape`` (frame, chirp, channel, sample) and
``read_frames(start, stop) -> complex64 array`` of frames ``[start, stop)``. Wrapped in
:func:`lazy_variable` it becomes ``indexing.LazilyIndexedArray`` data for an xarray variable:
opening costs nothing, indexing decodes the frames the key touches, and ``.chunk()`` /
``xr.open_dataset(..., chunks=...)`` gives dask arrays whose chunks each decode their frames.
Integer keys drop axes (xarray's BASIC indexing sends ints, e.g. ``isel(frame=1, channel=2)``);
the key is applied with numpy's own basic indexing after decoding, which drops them alike.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from xarray.backends import BackendArray
from xarray.core import indexing

__all__ = [
    "NON_FINITE_PROBE_BYTES",
    "FrameReader",
    "FrameBackendArray",
    "lazy_variable",
    "warn_non_finite_adc",
]

#: bytes of an opened ADC cube scanned for NaN / Inf samples (the first frames)
NON_FINITE_PROBE_BYTES = 64 << 20


class FrameReader(Protocol):
    shape: tuple[int, int, int, int]

    def read_frames(self, start: int, stop: int) -> np.ndarray: ...


class FrameBackendArray(BackendArray):
    """BASIC-indexable view of a :class:`FrameReader` (complex64)."""

    def __init__(self, reader: FrameReader, max_block_frames: int = 64):
        self.reader = reader
        self.shape = tuple(int(s) for s in reader.shape)
        self.dtype = np.dtype(np.complex64)
        self.max_block_frames = max_block_frames

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._raw_getitem
        )

    def _raw_getitem(self, key: tuple[Any, ...]) -> np.ndarray:
        key = tuple(key) + (slice(None),) * (4 - len(key))
        fkey, rest = key[0], key[1:]
        n_frames = self.shape[0]
        if isinstance(fkey, int | np.integer):
            f = int(fkey) + (n_frames if fkey < 0 else 0)
            if not 0 <= f < n_frames:
                raise IndexError(f"frame index {fkey} out of range for {n_frames} frames")
            return np.asarray(self._read(f, f + 1)[(0, *rest)])
        start, stop, step = fkey.indices(n_frames)
        frames = range(start, stop, step)
        if len(frames) == 0:
            empty = np.broadcast_to(np.zeros((), np.complex64), self.shape)
            return np.array(empty[key])
        if step == 1:
            block = self._read(start, stop)
            return np.asarray(block[(slice(None), *rest)])
        parts = [self._read(f, f + 1)[(slice(None), *rest)] for f in frames]
        return np.concatenate(parts, axis=0)

    def _read(self, start: int, stop: int) -> np.ndarray:
        if stop - start <= self.max_block_frames:
            return self.reader.read_frames(start, stop)
        out = np.empty((stop - start, *self.shape[1:]), np.complex64)
        for a in range(start, stop, self.max_block_frames):
            b = min(stop, a + self.max_block_frames)
            out[a - start : b - start] = self.reader.read_frames(a, b)
        return out


def lazy_variable(reader: FrameReader) -> indexing.LazilyIndexedArray:
    """Data for an xarray variable that decodes frames on demand."""
    return indexing.LazilyIndexedArray(FrameBackendArray(reader))


def warn_non_finite_adc(ds: Any, path: Any) -> int:
    """Warn if the first :data:`NON_FINITE_PROBE_BYTES` of ``ds["adc"]`` hold NaN or Inf
    samples (an FFT spreads one over its whole chirp); returns how many were found. Datasets
    without an ``adc`` variable, or with an integer one, cost nothing."""
    import warnings

    if "adc" not in getattr(ds, "data_vars", {}) or ds["adc"].dtype.kind not in "fc" or ds["adc"].size == 0:
        return 0
    adc = ds["adc"]
    per_frame = max(1, int(adc.size // max(1, adc.shape[0])) * adc.dtype.itemsize)
    n = max(1, min(adc.shape[0], NON_FINITE_PROBE_BYTES // per_frame))
    block = np.asarray(adc[:n].values)
    bad = int(np.count_nonzero(~np.isfinite(block)))
    if bad:
        scope = "all frames" if n == adc.shape[0] else f"the first {n} frames"
        warnings.warn(
            f"{path}: {bad} NaN or Inf ADC samples in {scope}; the chain's FFTs spread each over its chirp",
            stacklevel=3,
        )
    return bad
