"""Already organised complex ADC cubes in ``.npy`` files (e.g. the OpenRadar tutorial cubes).

The array's axes are named by option ``dims`` (default by rank: 2-D ``(chirp, sample)``, 3-D
``(chirp, channel, sample)``, 4-D ``(frame, chirp, channel, sample)``). Cubes whose real and
imaginary parts hold the uint16 bit patterns of int16 samples (values in [0, 65535], as
OpenRadar's) are reinterpreted as int16 (option ``uint16_bits``: ``"auto"`` (default), true or
false). The file carries no waveform: its stated parameters come from ``waveform`` or
``config``. The array is memory-mapped and converted frame by frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.lazy import lazy_variable, warn_non_finite_adc
from radarlab.datasets import ADC_DIMS, adc_dataset
from radarlab.errors import InputError, one_line
from radarlab.waveform import Waveform

__all__ = ["open_npy_cube"]

_DEFAULT_DIMS = {2: ("chirp", "sample"), 3: ("chirp", "channel", "sample"), 4: ADC_DIMS}


def _uint16_bits(arr: np.ndarray) -> bool:
    """True if every part is an integer in [0, 65535] and some exceed the int16 range."""
    probe = np.asarray(arr[: min(len(arr), 64)])
    parts = [probe.real, probe.imag] if np.iscomplexobj(probe) else [probe]
    lo = min(float(p.min()) for p in parts)
    hi = max(float(p.max()) for p in parts)
    integral = all(np.array_equal(p, np.round(p)) for p in parts)
    return integral and lo >= 0 and hi <= 65535 and hi > 32767


def _to_int16(x: np.ndarray) -> np.ndarray:
    return np.round(x).astype(np.int64).astype(np.uint16).view(np.int16).astype(np.float32)


@dataclass
class NpyCubeReader:
    path: Path
    order: tuple[int, ...]  # transpose to (frame, chirp, channel, sample) after expansion
    expand: tuple[int, ...]  # axes added (length 1) before transposing
    reinterpret: bool
    file_shape: tuple[int, ...]

    def __post_init__(self) -> None:
        self._array: np.ndarray | None = None

    def __getstate__(self) -> dict:  # pickled without the memory map (dask workers reopen it)
        state = self.__dict__.copy()
        state["_array"] = None
        return state

    @property
    def array(self) -> np.ndarray:
        if self._array is None:
            self._array = np.load(self.path, mmap_mode="r", allow_pickle=False)
        return self._array

    @property
    def shape(self) -> tuple[int, int, int, int]:
        shape = list(self.file_shape)
        for ax in self.expand:
            shape.insert(ax, 1)
        return tuple(shape[i] for i in self.order)  # type: ignore[return-value]

    def read_frames(self, start: int, stop: int) -> np.ndarray:
        a = self.array
        for ax in self.expand:
            a = np.expand_dims(a, ax)
        a = np.transpose(a, self.order)[start:stop]
        if self.reinterpret:
            if np.iscomplexobj(a):
                return (_to_int16(a.real) + 1j * _to_int16(a.imag)).astype(np.complex64)
            return _to_int16(a).astype(np.complex64)
        return np.asarray(a, dtype=np.complex64)


def open_npy_cube(
    paths: Sequence[str | Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open a ``.npy`` cube (see the module docstring) as a lazy ADC dataset."""
    from ingest.tiprofile import read_waveform_config

    if len(paths) != 1:
        raise InputError(f"a .npy cube is one file, got {len(paths)}")
    path = Path(paths[0])
    opts = dict(options or {})
    if waveform is None:
        if config is None:
            raise InputError(
                "a .npy cube carries no waveform",
                path=path,
                fix="pass --config (SDK .cfg / Studio .lua) or a session [waveform] with its "
                "stated parameters",
            )
        waveform, _ = read_waveform_config(config)
    try:
        if path.stat().st_size == 0:
            raise InputError("the .npy file is empty (0 bytes)", path=path)
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as err:  # numpy's header parser raises ValueError, SyntaxError, TokenError ...
        if isinstance(err, InputError):
            raise
        raise InputError(f"not a readable .npy array: {one_line(str(err), 160)}", path=path) from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "biufc" or arr.dtype.names:
        kind = getattr(arr, "dtype", type(arr).__name__)
        raise InputError(
            f"the .npy array holds {kind} values, not numbers: it is not an ADC cube",
            path=path,
            fix="save the cube as a complex or integer array",
        )
    if arr.size == 0:
        raise InputError(f"the .npy array is empty (shape {arr.shape})", path=path)
    dims = tuple(opts.get("dims", _DEFAULT_DIMS.get(arr.ndim, ())))
    if len(dims) != arr.ndim or len(set(dims)) != len(dims) or not set(dims) <= set(ADC_DIMS):
        raise InputError(
            f"cannot name the {arr.ndim} axes of shape {arr.shape} as {list(dims)}",
            path=path,
            fix="give option dims, e.g. dims = ['chirp', 'channel', 'sample']",
        )
    expand = []
    named = list(dims)
    for i, d in enumerate(ADC_DIMS):
        if d not in named:
            named.insert(i, d)
            expand.append(i)
    order = tuple(named.index(d) for d in ADC_DIMS)
    flag = opts.get("uint16_bits", "auto")
    reinterpret = _uint16_bits(arr.reshape(-1)) if flag == "auto" else bool(flag)
    reader = NpyCubeReader(path, order, tuple(expand), reinterpret, tuple(arr.shape))
    n_samples = reader.shape[3]
    if n_samples != waveform.n_samples:
        raise InputError(
            f"the cube has {n_samples} samples per chirp but the waveform states {waveform.n_samples}",
            path=path,
            fix="check the stated parameters or option dims",
        )
    ds = adc_dataset(
        lazy_variable(reader),
        waveform,
        format="npy",
        source_files=[str(path)],
        attrs={
            "uint16_bits_reinterpreted": int(reinterpret),
            "source_dims": list(dims),
            "config_file": str(config) if config else "",
        },
    )
    if arr.dtype.kind in "fc":
        warn_non_finite_adc(ds, path)
    return ds
