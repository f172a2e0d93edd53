"""The chain's result as the data model: an ``xarray.DataTree`` with two groups, built in memory
(:func:`assemble`) or streamed block by block to a netCDF-4 file (:class:`ProcessedWriter`),
and read back with :func:`open_processed`.

``/maps``
    ``range_doppler`` float32 (frame, doppler, range), dB; ``noise_floor_db`` (frame), dB;
    ``reference_snr_db`` (frame, target), dB over the frame's noise floor, when target ranges
    were given; ``range_profile`` complex64 (frame, chirp, channel, range) when asked for.
    Coords ``frame``, ``frame_time_s``, ``active_interferers`` (frame), ``doppler`` (bin,
    0 = zero velocity), ``velocity_mps`` (doppler), ``range`` (bin), ``range_m`` (range),
    ``target`` / ``target_range_m``, ``valid_chirps`` (frame) and ``detections_withheld``
    (frame, bool: too few valid chirps, no detections emitted; root attributes
    ``withheld_frames``, ``invalid_chirps``, ``withheld_reason``, ``doppler_gain_correction``).
    Passes :func:`radarlab.datasets.validate_maps`.
``/detections``
    exactly the design's detection dataset (:func:`radarlab.datasets.detection_dataset`):
    ``detection_frame``, ``time_s``, ``range_m``, ``azimuth_deg``, ``velocity_mps``,
    ``snr_db``, ``power_db``, ``noise_db`` on dim ``detection``; ``n_detections`` and the
    coords ``frame``, ``frame_time_s``, ``active_interferers`` on dim ``frame``. Passes
    :func:`radarlab.datasets.validate_detections`.

The root holds the attributes (waveform, radar, source, chain settings) and no variable. Every
dB variable keeps ``units = "dB"`` (what the validators require) and names its reference in a
``reference`` attribute (:data:`DB_REFERENCES`).

The file is written atomically (a temporary name beside the target, renamed on success) and
its memory does not grow with the number of frames: the frame dimension is allocated up
front, the detection dimension is unlimited and grows block by block.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.chain.detections import detections_from_columns
from radarlab.datasets import DETECTION_OPTIONAL, DETECTION_REQUIRED, validate_maps
from radarlab.errors import InputError
from radarlab.io import H5_OVERHEAD_BYTES, _clean_attrs, atomic_path, guarded_h5_file, require_free_space

__all__ = [
    "DB_REFERENCES",
    "DETECTION_COLUMNS",
    "BlockResult",
    "ProcessedHeader",
    "ProcessedWriter",
    "assemble",
    "open_processed",
]

#: what 0 dB means for every dB variable of the result (the ``reference`` attribute)
DB_REFERENCES: dict[str, str] = {
    "range_doppler": "dB re 1 ADC unit^2 (noise-scaled windows: a noise-only cell reads the input noise "
    "power per sample)",
    "noise_floor_db": "dB re 1 ADC unit^2, the scale of range_doppler",
    "reference_snr_db": "dB re the frame's noise floor (noise_floor_db)",
    "snr_db": "dB re the frame's noise floor (noise_floor_db)",
    "power_db": "dB re 1 ADC unit^2, the scale of range_doppler",
    "noise_db": "dB re 1 ADC unit^2: the frame's noise floor",
}

#: per-detection columns a block hands over (``frame_pos``: position in the block's frames)
DETECTION_COLUMNS = ("frame_pos", "range_m", "velocity_mps", "azimuth_deg", "snr_db", "power_db", "noise_db")

# the detection group's columns, in the order and with the units of the data model
_DETECTION_ORDER = tuple(DETECTION_REQUIRED)
_DETECTION_UNITS = {**DETECTION_REQUIRED, **DETECTION_OPTIONAL}
_MAP_COORD_NAMES = ("frame_time_s", "active_interferers", "velocity_mps", "range_m")


@dataclass
class BlockResult:
    """What the chain makes of one block of consecutive frames (arrays in memory).

    ``start``: output position of the block's first frame; ``range_doppler_db`` float32
    (frame, doppler, range), dB; ``noise_floor_db`` (frame), dB; ``reference_snr_db``
    (frame, target), dB over the floor, or None; ``detections``: the columns of
    :data:`DETECTION_COLUMNS` (ranges m, velocities m/s, azimuth deg, SNR/power/noise dB);
    ``range_profile`` complex64 (frame, chirp, channel, range) or None; ``fixed_level_db``:
    the fixed detector's level used (dB), else None.
    """

    start: int
    range_doppler_db: np.ndarray
    noise_floor_db: np.ndarray
    reference_snr_db: np.ndarray | None
    detections: dict[str, np.ndarray]
    range_profile: np.ndarray | None = None
    fixed_level_db: float | None = None

    @property
    def n_frames(self) -> int:
        """Frames in the block."""
        return int(self.noise_floor_db.shape[0])


@dataclass
class ProcessedHeader:
    """Everything of the result that is known before the first block: the per-frame coords of
    the selected frames, the map axes, target ranges, the attributes, the shapes.

    ``frame`` (frame numbers), ``frame_time_s`` (s), ``active_interferers``; ``doppler_bins``,
    ``velocity_mps`` (m/s), ``range_m`` (m); ``target_ranges_m`` (m) or None;
    ``cell_correlation``: the maps' power correlation by lag (doppler, range), lag 0 first;
    ``attrs``: the root attributes; ``detection_attrs``: those of the detection group;
    ``profile_coords``: the chirp/channel coordinate variables when the range profile is kept.
    """

    frame: np.ndarray
    frame_time_s: np.ndarray
    active_interferers: np.ndarray
    doppler_bins: np.ndarray
    velocity_mps: np.ndarray
    range_m: np.ndarray
    target_ranges_m: tuple[float, ...] | None
    cell_correlation: tuple[np.ndarray, np.ndarray]
    noise_method: str
    attrs: dict[str, Any]
    detection_attrs: dict[str, Any]
    profile_coords: dict[str, xr.Variable] | None = None
    n_chirp: int = 0
    n_channel: int = 0
    valid_chirps: np.ndarray | None = None
    detections_withheld: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        """Frames in the result."""
        return int(self.frame.shape[0])


def _frame_coords(h: ProcessedHeader) -> dict[str, Any]:
    return {
        "frame": ("frame", np.asarray(h.frame, dtype=np.int64), {"units": "1", "long_name": "frame number"}),
        "frame_time_s": ("frame", np.asarray(h.frame_time_s, dtype=np.float64), {"units": "s"}),
        "active_interferers": (
            "frame",
            np.asarray(h.active_interferers, dtype=np.int32),
            {"units": "1", "comment": "-1 where unknown"},
        ),
    }


def _map_coords(h: ProcessedHeader) -> dict[str, Any]:
    coords: dict[str, Any] = {
        **_frame_coords(h),
        "doppler": (
            "doppler",
            h.doppler_bins,
            {"units": "1", "long_name": "Doppler bin (0 = zero velocity)"},
        ),
        "velocity_mps": (
            "doppler",
            h.velocity_mps,
            {"units": "m/s", "long_name": "radial velocity", "comment": "positive = receding"},
        ),
        "range": ("range", np.arange(h.range_m.size), {"units": "1", "long_name": "range bin"}),
        "range_m": ("range", h.range_m, {"units": "m", "long_name": "range"}),
    }
    if h.valid_chirps is not None:
        coords["valid_chirps"] = (
            "frame",
            np.asarray(h.valid_chirps, dtype=np.int32),
            {"units": "1", "long_name": "chirps of the frame holding received data"},
        )
    if h.detections_withheld is not None:
        coords["detections_withheld"] = (
            "frame",
            np.asarray(h.detections_withheld, dtype=bool),
            {
                "units": "1",
                "long_name": "frame's detections withheld: too few valid chirps",
                "comment": "below the root attribute min_valid_chirp_fraction",
            },
        )
    if h.target_ranges_m is not None:
        coords["target"] = ("target", np.arange(len(h.target_ranges_m)), {"units": "1"})
        coords["target_range_m"] = (
            "target",
            np.asarray(h.target_ranges_m, dtype=np.float64),
            {"units": "m", "long_name": "reference target range"},
        )
    if h.profile_coords is not None:
        coords.update(h.profile_coords)
    return coords


def _map_var_attrs(h: ProcessedHeader) -> dict[str, dict[str, Any]]:
    return {
        "range_doppler": {
            "units": "dB",
            "reference": DB_REFERENCES["range_doppler"],
            "long_name": "range-Doppler power, channels integrated",
            # power correlation of cells by lag (lag 0 first), what a CFAR on this map needs
            "cell_correlation_doppler": np.asarray(h.cell_correlation[0], dtype=np.float64),
            "cell_correlation_range": np.asarray(h.cell_correlation[1], dtype=np.float64),
        },
        "noise_floor_db": {
            "units": "dB",
            "reference": DB_REFERENCES["noise_floor_db"],
            "long_name": "noise floor",
            "method": h.noise_method,
        },
        "reference_snr_db": {
            "units": "dB",
            "reference": DB_REFERENCES["reference_snr_db"],
            "long_name": "reference target SNR over the noise floor",
        },
        "range_profile": {"units": "1", "long_name": "range FFT (ADC units, noise-scaled window)"},
    }


def _concat_columns(blocks: Iterable[BlockResult]) -> dict[str, np.ndarray]:
    parts = [(b.start, b.detections) for b in blocks if b.detections["frame_pos"].size]
    out = {}
    for key in DETECTION_COLUMNS:
        if not parts:
            out[key] = np.zeros(0, np.int64 if key == "frame_pos" else np.float64)
        elif key == "frame_pos":
            out[key] = np.concatenate([c[key] + start for start, c in parts])
        else:
            out[key] = np.concatenate([c[key] for _, c in parts])
    return out


def _tag_references(ds: xr.Dataset) -> xr.Dataset:
    for name in ("snr_db", "power_db", "noise_db"):
        if name in ds.variables:
            ds[name].attrs["reference"] = DB_REFERENCES[name]
    return ds


def assemble(header: ProcessedHeader, blocks: list[BlockResult]) -> xr.DataTree:
    """The result tree of the blocks (in output order, covering every frame once)."""
    h = header
    n = h.n_frames
    attrs = _map_var_attrs(h)
    if n and len(blocks) == 1:
        b = blocks[0]
        rd, floor, snr, rp = b.range_doppler_db, b.noise_floor_db, b.reference_snr_db, b.range_profile
    else:
        rd = np.concatenate([b.range_doppler_db for b in blocks]) if blocks else None
        floor = np.concatenate([b.noise_floor_db for b in blocks]) if blocks else np.zeros(0)
        snr = (
            np.concatenate([b.reference_snr_db for b in blocks])
            if blocks and blocks[0].reference_snr_db is not None
            else None
        )
        rp = (
            np.concatenate([b.range_profile for b in blocks])
            if blocks and blocks[0].range_profile is not None
            else None
        )
    if rd is None:
        rd = np.zeros((0, h.doppler_bins.size, h.range_m.size), np.float32)
    data_vars: dict[str, Any] = {
        "range_doppler": (("frame", "doppler", "range"), rd, attrs["range_doppler"]),
        "noise_floor_db": (("frame",), np.asarray(floor, dtype=np.float64), attrs["noise_floor_db"]),
    }
    if h.target_ranges_m is not None:
        if snr is None:
            snr = np.zeros((0, len(h.target_ranges_m)))
        data_vars["reference_snr_db"] = (("frame", "target"), snr, attrs["reference_snr_db"])
    if rp is not None:
        data_vars["range_profile"] = (("frame", "chirp", "channel", "range"), rp, attrs["range_profile"])
    maps = validate_maps(xr.Dataset(data_vars, coords=_map_coords(h)))
    det = detections_from_columns(
        _concat_columns(blocks),
        frame=h.frame,
        frame_time_s=h.frame_time_s,
        active_interferers=h.active_interferers,
        radar=h.detection_attrs["radar"],
        source=h.detection_attrs["source"],
        format=h.detection_attrs["format"],
        source_files=h.detection_attrs["source_files"],
        attrs=h.detection_attrs,
    )
    fixed = next((b.fixed_level_db for b in blocks if b.fixed_level_db is not None), None)
    root_attrs = dict(h.attrs)
    if fixed is not None:
        root_attrs["fixed_level_db"] = float(fixed)
        det.attrs["fixed_level_db"] = float(fixed)
    return xr.DataTree.from_dict(
        {"/": xr.Dataset(attrs=root_attrs), "/maps": maps, "/detections": _tag_references(det)}
    )


def _restore_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    value = attrs.get("source_files")
    if isinstance(value, str):
        attrs["source_files"] = [value]
    elif isinstance(value, np.ndarray):
        attrs["source_files"] = [str(v) for v in value]
    return attrs


def open_processed(path: str | Path) -> xr.DataTree:
    """Open a file written by ``radarlab process`` (:class:`ProcessedWriter`) as the result
    tree (lazily: the maps are read when used). Raises :class:`InputError` naming the file
    when it is not such a file."""
    p = Path(path)
    try:
        tree = xr.open_datatree(p, engine="h5netcdf")
    except (OSError, ValueError) as err:
        raise InputError(f"cannot open as a processed netCDF file ({err})", path=p) from None
    if "maps" not in tree.children or "detections" not in tree.children:
        raise InputError(
            "has no /maps and /detections groups",
            path=p,
            fix="write it with 'radarlab process' (files from before the data-model change: re-run it)",
        )
    maps = tree["maps"].to_dataset()
    flags = [n for n in maps.variables if maps[n].attrs.get("radarlab_dtype") == "bool"]
    if flags:
        restored = {}
        for n in flags:
            var = maps[n].variable.astype(bool)
            var.attrs = {k: v for k, v in maps[n].attrs.items() if k != "radarlab_dtype"}
            restored[n] = var
        tree["maps"] = xr.DataTree(maps.assign_coords(restored))
    tree.attrs = _restore_attrs(dict(tree.attrs))
    tree["detections"].attrs = _restore_attrs(dict(tree["detections"].attrs))
    return tree


def _write_attrs(target: Any, attrs: Mapping[str, Any]) -> None:
    for key, value in _clean_attrs(dict(attrs)).items():
        target.attrs[key] = value


class ProcessedWriter:
    """Streams a result to netCDF-4 groups (h5netcdf) block by block, atomically.

    ``with ProcessedWriter(path, header, keep_range_profile=...) as w: w.write(block)``; the
    file appears under ``path`` only when the ``with`` block ends without an error. Memory:
    one block at a time (the frame dimension is preallocated, ``detection`` is unlimited).
    """

    def __init__(self, path: str | Path, header: ProcessedHeader) -> None:
        import h5netcdf

        self.path = Path(path)
        self.header = header
        self._stack = contextlib.ExitStack()
        require_free_space(self.path, self.expected_bytes(header))
        try:
            tmp = self._stack.enter_context(atomic_path(self.path, suffix=".nc.part"))
            # HDF5 writes through a file that never reports a refused write to it: a full disk
            # becomes one error line after the close, never HDF5's crash on a half-closed file
            fileobj = self._stack.enter_context(guarded_h5_file(tmp, self.path))
            self._file = self._stack.enter_context(h5netcdf.File(fileobj, "w"))
            self._n_det = 0
            self._fixed: float | None = None
            self._counts = np.zeros(header.n_frames, dtype=np.int32)
            self._setup()
        except BaseException:
            if not self._stack.__exit__(*sys.exc_info()):
                raise

    @staticmethod
    def expected_bytes(header: ProcessedHeader) -> int:
        """Bytes the file will hold at least (the per-frame maps, the range profile when kept,
        headers); detections come on top, a few per frame."""
        h = header
        n_d, n_r = h.doppler_bins.size, h.range_m.size
        per_frame = 4 * n_d * n_r + 8 * (2 + (len(h.target_ranges_m) if h.target_ranges_m is not None else 0))
        if h.profile_coords is not None:
            per_frame += 8 * h.n_chirp * h.n_channel * n_r
        return int(h.n_frames) * per_frame + H5_OVERHEAD_BYTES

    def _put(self, group: Any, name: str, dims: tuple[str, ...], data: Any, attrs: Mapping[str, Any]) -> Any:
        arr = np.asarray(data)
        if arr.dtype == bool:  # netCDF has no bool: uint8, restored by open_processed
            arr, attrs = arr.astype(np.uint8), {**attrs, "radarlab_dtype": "bool"}
        var = group.create_variable(name, dims, arr.dtype, data=arr if arr.size else None)
        _write_attrs(var, attrs)
        return var

    def _setup(self) -> None:
        h = self.header
        f = self._file
        _write_attrs(f, h.attrs)
        maps = f.create_group("maps")
        n_d, n_r = h.doppler_bins.size, h.range_m.size
        dims = {"frame": h.n_frames, "doppler": n_d, "range": n_r}
        if h.target_ranges_m is not None:
            dims["target"] = len(h.target_ranges_m)
        if h.profile_coords is not None:
            dims["chirp"] = h.n_chirp
            dims["channel"] = h.n_channel
        maps.dimensions = dims
        for name, (dim, data, attrs) in _map_coords_tuples(h).items():
            self._put(maps, name, (dim,), data, attrs)
        va = _map_var_attrs(h)
        frame_flags = [n for n in ("valid_chirps", "detections_withheld") if getattr(h, n) is not None]
        coord_attr = " ".join((*_MAP_COORD_NAMES, *frame_flags))
        self._rd = maps.create_variable(
            "range_doppler",
            ("frame", "doppler", "range"),
            np.float32,
            chunks=(1, n_d, n_r) if h.n_frames else None,
        )
        _write_attrs(self._rd, {**va["range_doppler"], "coordinates": coord_attr})
        self._floor = maps.create_variable("noise_floor_db", ("frame",), np.float64)
        _write_attrs(
            self._floor,
            {
                **va["noise_floor_db"],
                "coordinates": " ".join(("frame_time_s active_interferers", *frame_flags)),
            },
        )
        self._snr = None
        if h.target_ranges_m is not None:
            self._snr = maps.create_variable("reference_snr_db", ("frame", "target"), np.float64)
            _write_attrs(
                self._snr,
                {**va["reference_snr_db"], "coordinates": "frame_time_s active_interferers target_range_m"},
            )
        self._rp = None
        if h.profile_coords is not None:
            self._rp = maps.create_variable(
                "range_profile",
                ("frame", "chirp", "channel", "range"),
                np.complex64,
                chunks=(1, h.n_chirp, 1, n_r) if h.n_frames else None,
            )
            _write_attrs(
                self._rp,
                {
                    **va["range_profile"],
                    "coordinates": "frame_time_s active_interferers range_m chirp_time_s tx rx",
                },
            )
        det = f.create_group("detections")
        det.dimensions = {"detection": None, "frame": h.n_frames}
        _write_attrs(det, h.detection_attrs)
        for name, (dim, data, attrs) in _frame_coords(h).items():
            self._put(det, name, (dim,), data, attrs)
        self._det_vars = {}
        for name in ("detection", *_DETECTION_ORDER, "power_db", "noise_db"):
            dtype = np.int64 if name in ("detection", "detection_frame") else np.float64
            var = det.create_variable(name, ("detection",), dtype, chunks=(4096,))
            attrs = {"units": _DETECTION_UNITS.get(name, "1")}
            if name == "detection_frame":
                attrs["long_name"] = "frame of the detection"
            if name in DB_REFERENCES:
                attrs["reference"] = DB_REFERENCES[name]
            _write_attrs(var, attrs)
            self._det_vars[name] = var
        self._ndet = det.create_variable("n_detections", ("frame",), np.int32)
        _write_attrs(self._ndet, {"units": "1", "coordinates": "frame_time_s active_interferers"})
        self._det_group = det

    def write(self, block: BlockResult) -> None:
        """Write one block (its frames at ``block.start`` onward) and append its detections."""
        a, b = block.start, block.start + block.n_frames
        self._rd[a:b] = block.range_doppler_db
        self._floor[a:b] = block.noise_floor_db
        if self._snr is not None and block.reference_snr_db is not None:
            self._snr[a:b] = block.reference_snr_db
        if self._rp is not None and block.range_profile is not None:
            self._rp[a:b] = block.range_profile
        if block.fixed_level_db is not None and self._fixed is None:
            self._fixed = float(block.fixed_level_db)
        cols = block.detections
        pos = np.asarray(cols["frame_pos"], dtype=np.int64) + a
        k = pos.size
        if k:
            h = self.header
            lo, hi = self._n_det, self._n_det + k
            self._det_group.resize_dimension("detection", hi)
            values = {
                "detection": np.arange(lo, hi),
                "detection_frame": np.asarray(h.frame, dtype=np.int64)[pos],
                "time_s": np.asarray(h.frame_time_s, dtype=np.float64)[pos],
                **{c: cols[c] for c in DETECTION_COLUMNS if c != "frame_pos"},
            }
            for name, var in self._det_vars.items():
                var[lo:hi] = values[name]
            self._n_det = hi
            np.add.at(self._counts, pos, 1)
        self._ndet[a:b] = self._counts[a:b]

    @property
    def n_detections(self) -> int:
        """Detections written so far."""
        return self._n_det

    def __enter__(self) -> ProcessedWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None and self._fixed is not None:
            self._file.attrs["fixed_level_db"] = self._fixed
            self._det_group.attrs["fixed_level_db"] = self._fixed
        self._stack.__exit__(exc_type, exc, tb)


def _map_coords_tuples(h: ProcessedHeader) -> dict[str, tuple[str, Any, dict[str, Any]]]:
    out: dict[str, tuple[str, Any, dict[str, Any]]] = {}
    for name, value in _map_coords(h).items():
        if isinstance(value, xr.Variable):
            out[name] = (value.dims[0], value.values, dict(value.attrs))
        else:
            out[name] = value
    return out
