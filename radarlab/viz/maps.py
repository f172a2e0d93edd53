"""The three signal maps of a frame, as the viewer and the figures show them.

For every frame of an ADC dataset:

* **time–chirp**: ``|adc|`` of one channel, (chirp, sample), ADC units (linear magnitude);
* **range–chirp**: ``20 log10 |range FFT|`` of the same channel, (chirp, range), dB;
* **range–Doppler**: the chain's map (:func:`radarlab.chain.pipeline.process`, channels
  integrated non-coherently), (doppler, range), dB.

The maps come from the project's chain, so what is drawn is exactly what is processed. The
colour scale of each map is fixed once per recording (:func:`map_scales`), from the noise floor
of an interference-free reference frame plus a dynamic range, so that frames can be compared by
eye while scrubbing (an interfered frame looks brighter, not re-normalised).

Display convention of the figures (:mod:`radarlab.viz.figures`, :func:`display_array`): slow
time (chirp, Doppler) runs along x, fast time (sample, range) along y with the first sample /
nearest range at the bottom. A chirp hit by interference is then a vertical stripe in the
time–chirp and range–chirp maps, and its energy spreads into horizontal bands after the
Doppler FFT. The rerun view (:mod:`radarlab.viz.rerun`) instead places each map's own
(slow, fast) array in physical coordinates: fast time / range along x, chirp time / velocity
along y.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from radarlab.chain.fft import apply_fft
from radarlab.chain.integrate import abs2
from radarlab.chain.pipeline import ChainConfig, plan_chain, process
from radarlab.datasets import is_adc

__all__ = [
    "FrameMaps",
    "MapScales",
    "RANGE_CHIRP_REFERENCE",
    "channel_range_profile",
    "colorize",
    "colour_index",
    "colour_table",
    "complete_frames",
    "display_array",
    "frame_blocks",
    "frame_maps",
    "load_frames",
    "map_scales",
    "maps_of_result",
    "pick_compare_frames",
]

#: Names of the three stages, in chain order.
STAGES = ("time_chirp", "range_chirp", "range_doppler")
#: what 0 dB means in the range–chirp map (one channel's range FFT, the chain's noise-scaled window)
RANGE_CHIRP_REFERENCE = "dB re 1 ADC unit^2 (one channel's range FFT, noise-scaled window)"
STAGE_TITLES = {
    "time_chirp": "time–chirp |ADC|",
    "range_chirp": "range–chirp (dB)",
    "range_doppler": "range–Doppler (dB)",
}


@dataclass(frozen=True)
class MapScales:
    """Fixed colour-scale limits of the three maps for one recording.

    ``time_chirp`` in ADC magnitude units (linear), the other two in dB.
    """

    time_chirp: tuple[float, float]
    range_chirp_db: tuple[float, float]
    range_doppler_db: tuple[float, float]
    reference_frame: int = -1

    def of(self, stage: str) -> tuple[float, float]:
        """The limits of ``stage`` (one of :data:`STAGES`)."""
        return {
            "time_chirp": self.time_chirp,
            "range_chirp": self.range_chirp_db,
            "range_doppler": self.range_doppler_db,
        }[stage]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (lists of two floats)."""
        return {
            "time_chirp": list(self.time_chirp),
            "range_chirp_db": list(self.range_chirp_db),
            "range_doppler_db": list(self.range_doppler_db),
            "reference_frame": self.reference_frame,
        }


@dataclass(frozen=True)
class FrameMaps:
    """The maps of one frame (float32 DataArrays) and the chain's per-frame results."""

    frame: int
    frame_time_s: float
    active_interferers: int
    channel: int
    time_chirp: xr.DataArray  # (chirp, sample), |adc|, ADC units
    range_chirp_db: xr.DataArray  # (chirp, range), dB
    range_doppler_db: xr.DataArray  # (doppler, range), dB, the chain's output
    noise_floor_db: float
    detections: xr.Dataset | None = None  # the chain's detections of this frame (dim "detection")
    valid_chirps: np.ndarray | None = None  # (chirp,) bool: received chirps (None: all)

    def stage(self, name: str) -> xr.DataArray:
        """The map of stage ``name`` (one of :data:`STAGES`)."""
        return {
            "time_chirp": self.time_chirp,
            "range_chirp": self.range_chirp_db,
            "range_doppler": self.range_doppler_db,
        }[name]


def _values(ds: xr.Dataset, name: str, dims: tuple[str, ...]) -> np.ndarray:
    """The values of variable ``name`` with its dimensions in the order ``dims`` (a view where
    they already are; transposing the Variable, not a DataArray with all its coordinates)."""
    return np.asarray(ds.variables[name].transpose(*dims).values)


def frame_blocks(n: int, block: int) -> Iterator[slice]:
    """Consecutive slices of at most ``block`` positions covering ``range(n)``."""
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block!r}")
    for start in range(0, n, block):
        yield slice(start, min(start + block, n))


def load_frames(ds: xr.Dataset, positions: Sequence[int] | np.ndarray) -> xr.Dataset:
    """The frames at ``positions`` (sorted, unique), loaded into memory run by run: each run of
    consecutive positions is read as one slice, so a lazy recording never reads the frames in
    between (a fancy index would make some backends read the whole covering range)."""
    pos = np.unique(np.asarray(positions, dtype=np.int64))
    if pos.size == 0:
        raise ValueError("no frame positions given")
    runs = np.split(pos, np.flatnonzero(np.diff(pos) != 1) + 1)
    parts = [ds.isel(frame=slice(int(r[0]), int(r[-1]) + 1)).load() for r in runs]
    return (
        parts[0]
        if len(parts) == 1
        else xr.concat(
            parts,
            dim="frame",
            data_vars="minimal",
            coords="minimal",
            compat="override",
            join="override",
            combine_attrs="override",
        )
    )


def frame_maps(
    ds: xr.Dataset,
    config: ChainConfig | None = None,
    *,
    channel: int = 0,
    target_ranges_m: Sequence[float] | None = None,
) -> list[FrameMaps]:
    """The maps of every frame of ``ds`` (an ADC dataset; load only the frames you want:
    ``ds.isel(frame=...)``), computed by the project's chain with ``config``.

    ``channel`` is the position along ``channel`` used for the single-channel maps. To
    take frames of a long lazy recording, pass ``load_frames(ds, positions)``.
    """
    if not is_adc(ds):
        raise ValueError("frame_maps needs an ADC dataset (variable 'adc'); detection logs have no maps")
    n_channel = ds.sizes["channel"]
    if not 0 <= channel < n_channel:
        raise ValueError(f"channel must be in 0..{n_channel - 1}, got {channel!r}")
    ds = ds.load()
    proc = process(
        ds,
        config or ChainConfig(),
        keep_range_profile=True,
        target_ranges_m=list(target_ranges_m) if target_ranges_m else None,
    )
    return maps_of_result(ds, proc, channel=channel)


def channel_range_profile(
    ds: xr.Dataset, config: ChainConfig | None, *, channel: int = 0, positions: Sequence[int] | None = None
) -> np.ndarray:
    """The complex range FFT (frame, chirp, range) of one channel (position ``channel``) of the
    frames at ``positions`` (default all) of a loaded ADC dataset, exactly as
    :func:`~radarlab.chain.pipeline.process` computes its ``range_profile`` with ``config``
    (same window, FFT length, shift and kept bins; chirps marked invalid zeroed), at a quarter
    of the cost on four channels. Raises ValueError for a config with a mitigation (which acts
    on all channels together: use ``process(..., keep_range_profile=True)`` then)."""
    cfg = config or ChainConfig()
    if cfg.mitigation:
        raise ValueError(
            "a mitigated range profile needs every channel: run process with keep_range_profile=True"
        )
    plan = plan_chain(ds, cfg)
    idx = np.arange(ds.sizes["frame"]) if positions is None else np.asarray(positions, dtype=np.int64)
    adc = _values(ds, "adc", ("frame", "chirp", "channel", "sample"))
    x = np.asarray(adc[idx, :, channel, :], dtype=np.complex64)
    if "valid" in ds.variables:
        valid = np.asarray(_values(ds, "valid", ("frame", "chirp")), dtype=bool)[idx]
        if not valid.all():
            x = np.where(valid[:, :, None], x, np.complex64(0)).astype(np.complex64)
    return apply_fft(
        x,
        plan.window_range,
        axis=-1,
        n_fft=plan.range_n_fft,
        shift=cfg.two_sided,
        keep=None if cfg.two_sided else plan.n_range,
        overwrite=True,
    )


def maps_of_result(
    ds: xr.Dataset,
    proc: xr.DataTree,
    *,
    channel: int = 0,
    positions: Sequence[int] | None = None,
    config: ChainConfig | None = None,
) -> list[FrameMaps]:
    """The maps of the frames at ``positions`` (default all) of a loaded ADC dataset ``ds``
    from its chain result ``proc`` (:func:`~radarlab.chain.pipeline.process` on the same
    frames). The range–chirp map comes from the result's ``range_profile`` when it has one
    (``keep_range_profile=True``), else from :func:`channel_range_profile` with ``config``
    (the config ``proc`` was made with)."""
    det = proc["detections"].to_dataset()
    proc = proc["maps"].to_dataset()
    if proc.sizes["frame"] != ds.sizes["frame"]:
        raise ValueError(
            f"the chain result has {proc.sizes['frame']} frames, the dataset {ds.sizes['frame']}"
        )
    idx = list(range(ds.sizes["frame"])) if positions is None else [int(i) for i in positions]
    if "range_profile" in proc:
        rp_values = proc["range_profile"].isel(channel=channel, frame=idx).values
    else:
        rp_values = channel_range_profile(ds, config, channel=channel, positions=idx)
    rc_db = np.maximum(abs2(rp_values), np.float32(1e-30))
    np.log10(rc_db, out=rc_db)
    rc_db *= np.float32(10.0)
    rc_db = rc_db.astype(np.float32, copy=False)
    var = proc.variables  # Variables, not DataArrays: no coordinates assembled per lookup
    range_m = np.asarray(var["range_m"].values)
    adc = _values(ds, "adc", ("frame", "chirp", "channel", "sample"))
    mag = np.abs(adc[idx, :, channel, :]).astype(np.float32, copy=False)
    valid = (
        np.asarray(_values(ds, "valid", ("frame", "chirp")), dtype=bool) if "valid" in ds.variables else None
    )
    # everything per frame is sliced from arrays taken once, and each frame's DataArrays are
    # shallow copies of one template per map (building a DataArray and its indexes per frame
    # costs more than the maps themselves)
    ds_var = ds.variables
    chirp, chirp_t = ds_var["chirp"].values, ds_var["chirp_time_s"].values
    sample, fast_t = ds_var["sample"].values, ds_var["fast_time_s"].values
    rd_var = proc["range_doppler"]
    rd_all = np.asarray(rd_var.values, dtype=np.float32)
    rd_coords = {
        "doppler": var["doppler"].values,
        "velocity_mps": ("doppler", var["velocity_mps"].values, var["velocity_mps"].attrs),
        "range": var["range"].values,
        "range_m": ("range", range_m, var["range_m"].attrs),
    }
    frames = np.asarray(ds_var["frame"].values)
    times = np.asarray(ds_var["frame_time_s"].values, dtype=np.float64)
    active = np.asarray(ds_var["active_interferers"].values)
    floors = np.asarray(var["noise_floor_db"].values, dtype=np.float64)
    channel_number = int(ds_var["channel"].values[channel])
    det_var = det.variables
    det_keys = [k for k in det.data_vars if det_var[k].dims == ("detection",)]
    det_vars = {k: np.asarray(det_var[k].values) for k in det_keys}
    det_attrs = {k: det_var[k].attrs for k in det_keys}
    det_frame = np.asarray(det_var["detection_frame"].values)
    out = []
    if not idx:
        return out
    i0 = idx[0]
    tc_template = xr.DataArray(
        mag[0],
        dims=("chirp", "sample"),
        coords={
            "chirp": chirp,
            "chirp_time_s": ("chirp", chirp_t),
            "sample": sample,
            "fast_time_s": ("sample", fast_t),
        },
        name="time_chirp",
        attrs={"units": "1", "long_name": "|ADC|"},
    )
    rc_template = xr.DataArray(
        rc_db[0],
        dims=("chirp", "range"),
        coords={"chirp": chirp, "chirp_time_s": ("chirp", chirp_t), "range_m": ("range", range_m)},
        name="range_chirp_db",
        attrs={"units": "dB", "reference": RANGE_CHIRP_REFERENCE, "long_name": "range profile power"},
    )
    rd_template = xr.DataArray(
        rd_all[i0], dims=("doppler", "range"), coords=rd_coords, name=rd_var.name, attrs=dict(rd_var.attrs)
    )
    for k, i in enumerate(idx):
        frame = int(frames[i])
        # deep=False: the coordinates are shared, the attrs copied per frame
        tc = tc_template.copy(deep=False, data=mag[k])
        rc = rc_template.copy(deep=False, data=rc_db[k])
        rd = rd_template.copy(deep=False, data=rd_all[i])
        rows = np.flatnonzero(det_frame == frame)
        detections = xr.Dataset(
            {key: ("detection", val[rows], det_attrs[key]) for key, val in det_vars.items()}, attrs=det.attrs
        )
        out.append(
            FrameMaps(
                frame=frame,
                frame_time_s=float(times[i]),
                active_interferers=int(active[i]),
                channel=channel_number,
                time_chirp=tc,
                range_chirp_db=rc,
                range_doppler_db=rd,
                noise_floor_db=float(floors[i]),
                detections=detections,
                valid_chirps=None if valid is None else valid[i],
            )
        )
    return out


def map_scales(
    reference: FrameMaps,
    *,
    dynamic_range_db: float = 60.0,
    below_floor_db: float = 10.0,
    magnitude_factor: float = 4.0,
) -> MapScales:
    """Fixed colour limits from an interference-free reference frame.

    range–Doppler: [noise floor - ``below_floor_db``, noise floor + ``dynamic_range_db``];
    range–chirp: the same span about the map's median (its noise level, dB);
    time–chirp: [0, ``magnitude_factor`` x the RMS magnitude], so noise and targets sit in the
    lower part and an interference burst saturates. Only the reference's valid chirps
    (``valid_chirps``) count: zero-filled lost chirps would pull the limits to -300 dB.
    """
    if not np.isfinite(dynamic_range_db) or dynamic_range_db <= 0:
        raise ValueError(f"dynamic_range_db must be positive, got {dynamic_range_db!r}")
    nf = reference.noise_floor_db
    if not np.isfinite(nf):
        nf = float(np.median(reference.range_doppler_db.values))
    rc = np.asarray(reference.range_chirp_db.values)
    tc = np.asarray(reference.time_chirp.values)
    keep = reference.valid_chirps
    if keep is not None and np.any(keep):
        rc, tc = rc[np.asarray(keep, dtype=bool)], tc[np.asarray(keep, dtype=bool)]
    rc_level = float(np.median(rc))
    rms = float(np.sqrt(np.mean(np.square(tc, dtype=np.float64))))
    top = magnitude_factor * rms if rms > 0 else 1.0
    return MapScales(
        time_chirp=(0.0, top),
        range_chirp_db=(rc_level - below_floor_db, rc_level + dynamic_range_db),
        range_doppler_db=(nf - below_floor_db, nf + dynamic_range_db),
        reference_frame=reference.frame,
    )


def complete_frames(ds: xr.Dataset) -> np.ndarray:
    """True for the frames whose every chirp holds received data (``valid`` all True; every
    frame where the dataset has no ``valid`` coordinate)."""
    if "valid" not in ds.variables:
        return np.ones(ds.sizes["frame"], dtype=bool)
    return np.asarray(ds["valid"].all("chirp").values, dtype=bool)


def pick_compare_frames(
    active_interferers: np.ndarray,
    noise_floor_db: np.ndarray | None = None,
    complete: np.ndarray | None = None,
) -> tuple[int | None, int | None]:
    """Positions of the interference-free and the interfered frame to compare.

    Known activation: the first frame with none active, and among the frames with the most
    active the one with the highest noise floor (the first of them without ``noise_floor_db``;
    interference hits some frames and misses others); ``None`` where there is no such frame.
    Unknown activation (all -1): the frames of the lowest and the highest noise floor when
    ``noise_floor_db`` is given. ``complete`` (bool per frame, see :func:`complete_frames`)
    keeps frames with lost chirps out wherever a complete candidate exists (zero-filled
    chirps would draw stripes of their own).
    """
    act = np.asarray(active_interferers)
    if act.size == 0:
        return None, None
    ok = np.ones(act.shape, dtype=bool) if complete is None else np.asarray(complete, dtype=bool)
    nf = None if noise_floor_db is None else np.asarray(noise_floor_db, dtype=float)

    def prefer_complete(candidates: np.ndarray) -> np.ndarray:
        full = candidates[ok[candidates]]
        return full if full.size else candidates

    known = act >= 0
    if known.any():
        clean = prefer_complete(np.flatnonzero(act == 0))
        top = int(act[known].max())
        hit = prefer_complete(np.flatnonzero(act == top)) if top > 0 else np.array([], dtype=int)
        if hit.size and nf is not None and np.isfinite(nf[hit]).any():
            hit = hit[[int(np.nanargmax(nf[hit]))]]
        return (int(clean[0]) if clean.size else None), (int(hit[0]) if hit.size else None)
    if nf is None or not np.isfinite(nf).any() or nf.size < 2:
        return None, None
    cand = prefer_complete(np.arange(act.size))
    cand = cand[np.isfinite(nf[cand])] if np.isfinite(nf[cand]).any() else cand
    return int(cand[np.nanargmin(nf[cand])]), int(cand[np.nanargmax(nf[cand])])


def display_array(map2d: xr.DataArray) -> np.ndarray:
    """A (slow, fast) map as an image array: rows = fast time / range with the first bin at the
    bottom (last row), columns = chirp / Doppler."""
    return np.ascontiguousarray(np.asarray(map2d.values).T[::-1])


def colour_index(img: np.ndarray, limits: tuple[float, float], n_colours: int = 256) -> np.ndarray:
    """The colour-table index (uint8 for up to 256 colours) of every value of ``img``, as a
    matplotlib colour map with ``n_colours`` entries picks it: ``floor(norm * N)`` with
    ``norm`` = the value clipped to ``limits`` and scaled to [0, 1] (float32), the top value
    in the last entry; NaN gets index 0 (see :func:`colorize`)."""
    lo, hi = float(limits[0]), float(limits[1])
    if not hi > lo:
        raise ValueError(f"limits must be increasing, got {limits!r}")
    x = np.asarray(img, dtype=np.float32)
    norm = np.subtract(x, np.float32(lo), dtype=np.float32)
    norm *= np.float32(1.0 / (hi - lo))
    # clip below at 0 with NaN to 0 in one in-place pass: fmax returns the number where the
    # other operand is NaN (np.clip would keep the NaN)
    np.fmax(norm, np.float32(0.0), out=norm)
    norm *= np.float32(n_colours)
    # the clip at 1 and the top value's move into the last entry in one cap: for v >= 0,
    # floor(min(v, N - 1)) = min(floor(min(v / N, 1) * N), N - 1) (any v > N, inf included,
    # lands on N - 1 either way); then one truncating cast straight to the small integer type
    np.fmin(norm, np.float32(n_colours - 1), out=norm)
    return norm.astype(np.uint8 if n_colours <= 256 else np.uint16)


def colorize(img: np.ndarray, limits: tuple[float, float], cmap: str = "turbo") -> np.ndarray:
    """An (H, W) value image as (H, W, 3) uint8 RGB through a matplotlib colour map, values
    clipped to ``limits``; NaN is black. The same colours as ``matplotlib.colormaps[cmap](norm,
    bytes=True)`` (its table indexed by :func:`colour_index`), without its float RGBA
    intermediate."""
    lut = colour_table(cmap)
    rgb = lut.take(colour_index(img, limits, lut.shape[0]), axis=0)
    bad = np.isnan(np.asarray(img, dtype=np.float32))
    if bad.any():
        rgb[bad] = 0
    return rgb


@functools.lru_cache(maxsize=8)
def colour_table(cmap: str) -> np.ndarray:
    """The (N, 3) uint8 RGB table of a matplotlib colour map (read-only)."""
    import matplotlib

    cm = matplotlib.colormaps[cmap]
    table = np.ascontiguousarray(cm(np.arange(cm.N), bytes=True)[:, :3])
    table.flags.writeable = False
    return table
