"""xarray backends: ``xr.open_dataset(path, engine="radarlab_<format>")`` for every recording
format, registered as ``xarray.backends`` entry points in ``pyproject.toml``.

Each backend is a thin subclass of :class:`RadarlabBackend` that calls
:func:`ingest.open_recording` with its format, so the data are lazily indexed (and dask arrays
with ``chunks=``) exactly as from ``open_recording``. Keyword arguments: ``config`` (waveform
configuration file), ``options`` (the manifest's ``[recording]`` options, e.g.
``{"layout": {...}}``), ``partial`` and ``waveform`` (a :class:`~radarlab.waveform.Waveform`).
Pass ``chunks=`` for long captures: without it xarray caches a variable in memory once its
values are read.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import xarray as xr
from xarray.backends import BackendEntrypoint

from ingest.formats import FORMATS, guess_format
from radarlab.errors import InputError

__all__ = [
    "CsvBackend",
    "Dca1000Backend",
    "H5TableBackend",
    "MatBackend",
    "Mdf4Backend",
    "MmwcasBackend",
    "NpyBackend",
    "PcapBackend",
    "RadarlabBackend",
    "RosbagBackend",
    "SessionBackend",
]


def _path(filename_or_obj: Any) -> Path | None:
    try:
        return Path(os.fspath(filename_or_obj))
    except TypeError:
        return None


class RadarlabBackend(BackendEntrypoint):
    """Opens one radarlab recording format through :func:`ingest.open_recording`."""

    format: ClassVar[str | None] = None
    description = "radarlab recording"
    open_dataset_parameters = (
        "filename_or_obj",
        "drop_variables",
        "config",
        "options",
        "partial",
        "waveform",
    )

    def open_dataset(  # type: ignore[override]
        self,
        filename_or_obj: Any,
        *,
        drop_variables: str | Iterable[str] | None = None,
        config: str | os.PathLike | None = None,
        options: Mapping[str, Any] | None = None,
        partial: bool = False,
        waveform: Any = None,
    ) -> xr.Dataset:
        from ingest.recording import open_recording

        path = _path(filename_or_obj)
        if path is None:
            kind = type(filename_or_obj).__name__
            raise TypeError(f"{type(self).__name__} opens files by path, got {kind}")
        ds = open_recording(
            path, format=self.format, config=config, options=options, partial=partial, waveform=waveform
        )
        if drop_variables:
            ds = ds.drop_vars(
                [drop_variables] if isinstance(drop_variables, str) else list(drop_variables), errors="ignore"
            )
        return ds

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        path = _path(filename_or_obj)
        if path is None or self.format is None:
            return False
        try:
            return guess_format(path) == self.format
        except InputError:
            return False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.format is not None:
            cls.description = FORMATS[cls.format].description


# One engine per format; description and file-name rules come from the registry
# (ingest.formats), so a backend can never disagree with open_recording about a file.
class Dca1000Backend(RadarlabBackend):
    format = "dca1000"


class PcapBackend(RadarlabBackend):
    format = "pcap"


class MmwcasBackend(RadarlabBackend):
    format = "mmwcas"


class NpyBackend(RadarlabBackend):
    format = "npy"


class CsvBackend(RadarlabBackend):
    format = "csv"


class Mdf4Backend(RadarlabBackend):
    format = "mdf4"


class RosbagBackend(RadarlabBackend):
    format = "rosbag"


class MatBackend(RadarlabBackend):
    format = "mat"


class H5TableBackend(RadarlabBackend):
    """Only by ``engine=``: an .h5 file goes to radarlab's own HDF5 reader, which hands
    detection tables on to this one."""

    format = "h5table"


class SessionBackend(RadarlabBackend):
    """A session folder or its ``session.toml``: the manifest names the format."""

    format = None
    description = "radarlab session (session.toml + raw files)"

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        path = _path(filename_or_obj)
        if path is None:
            return False
        return path.name == "session.toml" or (path.is_dir() and (path / "session.toml").is_file())
