"""The registry of recording formats: name -> the module and function that opens it.

An opener has the signature::

    open_xxx(paths: list[Path], *, waveform: Waveform | None = None, config: Path | None = None,
             options: Mapping[str, Any] | None = None, partial: bool = False) -> xr.Dataset

``paths`` are the recording's files in stream order; ``waveform`` comes from the manifest's
``[waveform]`` table, ``config`` is a waveform configuration file (SDK .cfg, Studio .lua or
.json); ``options`` is the manifest's ``[recording]`` table without ``format``, ``files`` and
``waveform_file`` (for ADC formats its ``layout`` sub-table, for detection logs ``columns``,
``units`` and the framing options). The returned dataset follows :mod:`radarlab.datasets`, with
its data lazily readable (nothing large is read until indexed).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from radarlab.errors import InputError

__all__ = ["FORMATS", "FormatSpec", "get_opener", "guess_format"]


@dataclass(frozen=True)
class FormatSpec:
    """One recording format."""

    name: str
    module: str
    function: str
    kind: str  # "adc", "detections" or "any"
    suffixes: tuple[str, ...]
    description: str


FORMATS: dict[str, FormatSpec] = {
    spec.name: spec
    for spec in (
        FormatSpec(
            "dca1000",
            "ingest.dca1000",
            "open_dca1000",
            "adc",
            (".bin",),
            "TI DCA1000 raw ADC file(s): adc_data.bin, *_Raw_0.bin, *_Raw_1.bin ...",
        ),
        FormatSpec(
            "pcap",
            "ingest.pcap",
            "open_pcap",
            "adc",
            (".pcap", ".pcapng"),
            "libpcap capture of the DCA1000 UDP data stream",
        ),
        FormatSpec(
            "mmwcas",
            "ingest.mmwcas",
            "open_mmwcas",
            "adc",
            (),
            "TI MMWCAS 4-chip cascade: master_0000_data.bin, slave*_0000_data.bin, *_idx.bin",
        ),
        FormatSpec(
            "npy",
            "ingest.npycube",
            "open_npy_cube",
            "adc",
            (".npy",),
            "an already organised complex cube in a .npy file (e.g. OpenRadar)",
        ),
        FormatSpec(
            "netcdf",
            "ingest.hdf5",
            "open_netcdf",
            "any",
            (".nc",),
            "radarlab's own netCDF (ADC, detections or maps)",
        ),
        FormatSpec(
            "hdf5",
            "ingest.hdf5",
            "open_hdf5",
            "any",
            (".h5", ".hdf5", ".he5"),
            "radarlab HDF5 (h5py) ADC files, or detection tables in HDF5",
        ),
        FormatSpec(
            "h5table",
            "ingest.h5table",
            "open_h5table",
            "detections",
            (),
            "detection tables in HDF5 (compound datasets or column datasets)",
        ),
        FormatSpec(
            "csv",
            "ingest.csvlog",
            "open_csv",
            "detections",
            (".csv", ".tsv", ".txt"),
            "CSV / TSV detection logs with a column map",
        ),
        FormatSpec(
            "mdf4",
            "ingest.mdf4",
            "open_mdf4",
            "detections",
            (".mf4", ".mdf"),
            "ASAM MDF4 logs (asammdf) with a signal-name map",
        ),
        FormatSpec(
            "rosbag",
            "ingest.rosbag",
            "open_rosbag",
            "detections",
            (".bag", ".db3", ".mcap"),
            "ROS1 / ROS2 bags and MCAP with PointCloud2 or radar detection messages",
        ),
        FormatSpec(
            "mat",
            "ingest.matlog",
            "open_mat",
            "detections",
            (".mat",),
            "MATLAB .mat detection logs (v5 via scipy.io, v7.3 via h5py)",
        ),
    )
}


def guess_format(path: str | Path) -> str:
    """The format of a file from its name (and, for .bin, its companions)."""
    p = Path(path)
    name = p.name.lower()
    if name.startswith(("master_", "slave")) and name.endswith(("_data.bin", "_idx.bin")):
        return "mmwcas"
    suffix = p.suffix.lower()
    for spec in FORMATS.values():
        if suffix in spec.suffixes:
            return spec.name
    known = ", ".join(f"{s.name} ({' '.join(s.suffixes) or 'by name'})" for s in FORMATS.values())
    raise InputError(
        f"cannot tell the format from the file name; known formats: {known}",
        path=p,
        fix="pass --format NAME or use a session.toml with [recording] format",
    )


def get_opener(format_name: str) -> Any:
    """The opener function of ``format_name``."""
    spec = FORMATS.get(format_name)
    if spec is None:
        raise InputError(f"unknown format {format_name!r}; known formats: {', '.join(FORMATS)}")
    module = importlib.import_module(spec.module)
    return getattr(module, spec.function)
