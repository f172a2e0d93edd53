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

__all__ = ["CsvBackend", "Dca1000Backend", "H5TableBackend", "MatBackend", "Mdf4Backend", "MmwcasBackend",
           "NpyBackend", "PcapBackend", "RadarlabBackend", "RosbagBackend", "SessionBackend"]


def _path(filename_or_obj: Any) -> Path | None:
    try:
        return Path(os.fspath(filename_or_obj))
    except TypeError:
        return None


class RadarlabBackend(BackendEntrypoint):
    """Opens one radarlab recording format through :func:`ingest.open_recording`."""

    format: ClassVar[str | None] = None
    description = "radarlab recording"
    url = "https://github.com/radarlab/radarlab"
    open_dataset_parameters = ("filename_or_obj", "drop_variables", "config", "options", "partial",
                               "waveform")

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
        ds = open_recording(path, format=self.format, config=config, options=options, partial=partial,
                            waveform=waveform)
        if drop_variables:
            ds = ds.drop_vars([drop_variables] if isinstance(drop_variables, str) else list(drop_variables),
                              errors="ignore")
        return ds

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        from ingest.formats import FORMATS

        path = _path(filename_or_obj)
        if path is None or self.format is None:
            return False
        return path.suffix.lower() in FORMATS[self.format].suffixes


class Dca1000Backend(RadarlabBackend):
    format = "dca1000"
    description = "TI DCA1000 raw ADC capture (adc_data.bin, *_Raw_0.bin ...)"

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        path = _path(filename_or_obj)
        return (path is not None and path.suffix.lower() == ".bin"
                and not path.name.lower().startswith(("master_", "slave")))


class PcapBackend(RadarlabBackend):
    format = "pcap"
    description = "libpcap/pcapng capture of the DCA1000 UDP data stream"


class MmwcasBackend(RadarlabBackend):
    format = "mmwcas"
    description = "TI MMWCAS 4-chip cascade capture (master_0000_data.bin ...)"

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        path = _path(filename_or_obj)
        return (path is not None and path.name.lower().startswith(("master_", "slave"))
                and path.name.lower().endswith(("_data.bin", "_idx.bin")))


class NpyBackend(RadarlabBackend):
    format = "npy"
    description = "complex ADC cube in a .npy file (e.g. OpenRadar)"


class CsvBackend(RadarlabBackend):
    format = "csv"
    description = "CSV/TSV detection log"


class Mdf4Backend(RadarlabBackend):
    format = "mdf4"
    description = "ASAM MDF4 detection log"


class RosbagBackend(RadarlabBackend):
    format = "rosbag"
    description = "ROS1/ROS2 bag or MCAP of radar detections"


class MatBackend(RadarlabBackend):
    format = "mat"
    description = "MATLAB .mat detection log"


class H5TableBackend(RadarlabBackend):
    format = "h5table"
    description = "detection tables in HDF5"

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        return False  # .h5 files go to radarlab's own HDF5 reader unless asked for by engine


class SessionBackend(RadarlabBackend):
    """A session folder or its ``session.toml``: the manifest names the format."""

    format = None
    description = "radarlab session (session.toml + raw files)"

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        path = _path(filename_or_obj)
        if path is None:
            return False
        return path.name == "session.toml" or (path.is_dir() and (path / "session.toml").is_file())
