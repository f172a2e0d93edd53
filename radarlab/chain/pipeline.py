"""The processing chain end to end: ADC dataset -> range-Doppler maps, noise floor per frame,
reference-target SNR and a detection list, in ONE dataset.

The work goes frame block by frame block: each block of the (possibly lazy, dask- or
backend-array-backed) ``adc`` is read, optionally mitigated
(:func:`radarlab.chain.mitigation.mitigate`), windowed (range and Doppler windows applied in one
pass), range- and Doppler-transformed with scipy.fft, integrated non-coherently over channels,
and reduced to the map, the noise floor and the detections. Peak memory is one block's cube
plus the output maps (float32 (frame, doppler, range)); the input cube is never loaded whole.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.fft
import xarray as xr

from radarlab.chain.cfar import ca_cfar, os_cfar
from radarlab.chain.detections import detection_columns, detections_from_columns
from radarlab.chain.fft import doppler_axis_mps, range_axis_m, scaled_window
from radarlab.chain.noise import NOISE_METHODS, noise_floor_db, reference_snr_db
from radarlab.chain.peaks import group_peaks
from radarlab.chain.threshold import calibrate_fixed_threshold
from radarlab.chain.windows import cell_power_correlation
from radarlab.datasets import validate_adc, validate_detections, validate_maps, waveform_of
from radarlab.waveform import Waveform

__all__ = [
    "DETECTION_RENAMES",
    "DETECTORS",
    "ChainConfig",
    "detections_of",
    "map_cell_correlation",
    "process",
    "range_doppler_block",
]

DETECTORS = ("ca_cfar", "os_cfar", "fixed", "none")
#: bytes of complex cube per block the chain aims at when ``block_frames`` is not given
BLOCK_BYTES = 256 * 2**20


@dataclass(frozen=True)
class ChainConfig:
    """Settings of the processing chain (every length in cells, every level in dB).

    ``guard`` / ``train`` are (doppler, range) cells on each side of the cell under test.
    ``detector``: "ca_cfar", "os_cfar", "fixed" (level ``fixed_level_db``, or calibrated as
    ``fixed_margin_db`` above ``fixed_reference_db``; without either, above the noise floor of
    the first processed frame, set once like a deployed radar) or "none".
    ``cfar_correlation``: the CA-CFAR threshold accounts for the correlation that the range and
    Doppler windows put between neighbouring cells, so the design ``pfa`` holds with tapering
    windows (:mod:`radarlab.chain.cfar`); False gives the textbook factor for independent cells.
    """

    range_window: str = "hann"
    doppler_window: str = "hann"
    sidelobe_db: float = 80.0
    range_n_fft: int | None = None
    doppler_n_fft: int | None = None
    two_sided: bool = False
    detector: str = "ca_cfar"
    guard: tuple[int, int] = (2, 2)
    train: tuple[int, int] = (4, 8)
    pfa: float = 1e-4
    cfar_correlation: bool = True
    os_rank: int | None = None
    fixed_level_db: float | None = None
    fixed_margin_db: float = 15.0
    fixed_reference_db: float | None = None
    group_peaks: bool = True
    noise_method: str = "mean"
    exclude_range_m: tuple[float, ...] = ()
    exclude_guard_m: float = 1.0
    exclude_zero_doppler_bins: int | None = 1
    edge_fraction: float = 0.05
    angle_n_fft: int = 64
    spacing_wavelengths: float = 0.5
    mitigation: str | None = None
    block_frames: int | None = None

    def __post_init__(self) -> None:
        if self.detector not in DETECTORS:
            raise ValueError(f"detector must be one of {DETECTORS}, got {self.detector!r}")
        if self.noise_method not in NOISE_METHODS:
            raise ValueError(f"noise_method must be one of {NOISE_METHODS}, got {self.noise_method!r}")
        if not (isinstance(self.pfa, float | int) and 0.0 < float(self.pfa) < 1.0):
            raise ValueError(f"pfa must be in (0, 1), got {self.pfa!r}")
        for key in ("guard", "train"):
            v = getattr(self, key)
            if np.ndim(v) == 0:
                object.__setattr__(self, key, (int(v), int(v)))
            elif len(v) != 2:
                raise ValueError(f"{key} must be (doppler, range) cells, got {v!r}")
            else:
                object.__setattr__(self, key, (int(v[0]), int(v[1])))
        object.__setattr__(
            self, "exclude_range_m", tuple(float(r) for r in np.atleast_1d(self.exclude_range_m))
        )
        if self.block_frames is not None and int(self.block_frames) < 1:
            raise ValueError(f"block_frames must be >= 1, got {self.block_frames!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ChainConfig:
        """Build from a mapping (e.g. a TOML ``[chain]`` table); unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(
                f"unknown chain setting(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        return cls(**dict(values))

    def to_json(self) -> str:
        """The settings as a JSON string (stored in the output's ``chain_config`` attribute)."""
        return json.dumps(dataclasses.asdict(self), default=str)


def range_doppler_block(
    x: np.ndarray,
    w_range: np.ndarray,
    w_doppler: np.ndarray,
    *,
    range_n_fft: int,
    doppler_n_fft: int,
    n_range: int,
    two_sided: bool = False,
    workers: int = -1,
) -> tuple[np.ndarray, np.ndarray]:
    """Range and Doppler FFT of a (frame, chirp, channel, sample) complex64 block.

    Both windows are applied in one pass (float32), then ``scipy.fft`` along samples (the
    contiguous axis) and along chirps, in place (``workers``: scipy.fft threads; -1 = all
    CPUs, 1 when the caller already runs one process per core, e.g. dask workers). Returns
    ``(cube, power)``: the complex cube (frame, doppler, channel, range) in FFT order along
    Doppler (not shifted) and the channel-integrated power (frame, doppler, range), float32,
    fft-shifted along Doppler.
    """
    w2 = (w_doppler[:, None, None] * w_range[None, None, :]).astype(np.float32)
    spec = np.multiply(x, w2[None], dtype=np.complex64)
    spec = scipy.fft.fft(spec, n=range_n_fft, axis=-1, workers=workers, overwrite_x=True)
    if two_sided:
        spec = scipy.fft.fftshift(spec, axes=-1)
    elif n_range < range_n_fft:
        spec = spec[..., :n_range]
    spec = scipy.fft.fft(spec, n=doppler_n_fft, axis=1, workers=workers, overwrite_x=True)
    # |X|^2 summed over channels on the float32 (re, im) view: one pass, no temporaries
    flat = spec.view(np.float32)
    power = np.einsum("fdcr,fdcr->fdr", flat, flat)
    power = power.reshape(*power.shape[:-1], -1, 2).sum(axis=-1) / np.float32(spec.shape[2])
    return spec, scipy.fft.fftshift(power, axes=1)


def _frame_selection(n_frame: int, frames: Any) -> np.ndarray:
    if frames is None:
        return np.arange(n_frame)
    if isinstance(frames, slice):
        return np.arange(n_frame)[frames]
    if (
        isinstance(frames, tuple)
        and len(frames) == 2
        and all(v is None or isinstance(v, int) for v in frames)
    ):
        return np.arange(n_frame)[slice(*frames)]
    idx = np.asarray(frames)
    if idx.ndim != 1 or idx.dtype.kind not in "iu":
        raise ValueError(
            f"frames must be a slice, (start, stop) or a list of frame positions, got {frames!r}"
        )
    if idx.size and (idx.min() < -n_frame or idx.max() >= n_frame):
        raise ValueError(f"frames {frames!r} out of range for {n_frame} frames")
    return np.unique(idx % n_frame)


def _blocks(positions: np.ndarray, block: int) -> Iterator[np.ndarray]:
    """Runs of consecutive positions, at most ``block`` long."""
    if positions.size == 0:
        return
    breaks = np.nonzero(np.diff(positions) != 1)[0] + 1
    for run in np.split(positions, breaks):
        for i in range(0, run.size, block):
            yield run[i : i + block]


def _default_block(ds: xr.Dataset, frame_bytes: int) -> int:
    chunks = ds["adc"].chunks
    by_budget = max(1, BLOCK_BYTES // max(1, frame_bytes))
    if chunks:
        chunk = int(chunks[0][0])
        return max(1, (by_budget // chunk) * chunk) if by_budget >= chunk else chunk
    return by_budget


def map_cell_correlation(
    doppler_window: np.ndarray,
    range_window: np.ndarray,
    doppler_n_fft: int,
    range_n_fft: int,
    guard: Any,
    train: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Power correlation by lag of the (doppler, range) cells of a map made with these windows
    and FFT lengths, out to the widest lag a CFAR window of ``guard``/``train`` spans."""
    g = np.broadcast_to(np.asarray(guard, dtype=int), (2,))
    t = np.broadcast_to(np.asarray(train, dtype=int), (2,))
    return (
        cell_power_correlation(doppler_window, doppler_n_fft, int(2 * (g[0] + t[0]))),
        cell_power_correlation(range_window, range_n_fft, int(2 * (g[1] + t[1]))),
    )


def _detect(
    power: np.ndarray,
    power_db: np.ndarray,
    cfg: ChainConfig,
    n_looks: int,
    fixed_level: float | None,
    correlation: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    if cfg.detector == "none":
        return np.zeros(power.shape, dtype=bool)
    if cfg.detector == "fixed":
        return power_db > fixed_level
    if cfg.detector == "ca_cfar":
        mask, _ = ca_cfar(
            power,
            guard=cfg.guard,
            train=cfg.train,
            pfa=cfg.pfa,
            axes=(-2, -1),
            n_looks=n_looks,
            cell_correlation=correlation if cfg.cfar_correlation else None,
        )
    else:
        mask, _ = os_cfar(
            power,
            guard=cfg.guard,
            train=cfg.train,
            pfa=cfg.pfa,
            rank=cfg.os_rank,
            axes=(-2, -1),
            n_looks=n_looks,
        )
    return mask


def process(
    ds: xr.Dataset,
    config: ChainConfig | None = None,
    *,
    frames: Any = None,
    target_ranges_m: Sequence[float] | None = None,
    keep_range_profile: bool = False,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
    waveform: Waveform | None = None,
) -> xr.Dataset:
    """Run the chain on an ADC dataset; return one dataset with ``range_doppler`` (frame,
    doppler, range; dB, float32), ``noise_floor_db`` (frame), ``reference_snr_db`` (frame,
    target; when ``target_ranges_m`` is given) and the detection variables on dim
    ``detection``. The detections' ``range_m`` / ``velocity_mps`` are stored as
    ``detection_range_m`` / ``detection_velocity_mps`` because the plain names are the maps'
    coordinates; :func:`detections_of` returns the detection dataset with its own names. The
    result passes :func:`validate_maps`; ``detections_of(result)`` passes
    :func:`validate_detections`. Detection ``snr_db`` is over the frame's noise floor; the CFAR
    uses ``n_looks`` = the number of channels integrated.

    ``frames``: a slice, ``(start, stop)`` or frame positions. ``keep_range_profile`` also
    returns the complex ``range_profile`` (frame, chirp, channel, range; memory-heavy).
    ``progress(iterable, n_blocks)`` wraps the block loop (e.g. a click progress bar).
    """
    cfg = config or ChainConfig()
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"ds must be an ADC xarray.Dataset, got {type(ds).__name__}")
    validate_adc(ds)
    wf = waveform or waveform_of(ds)
    adc = ds["adc"]
    n_frame, n_chirp, n_channel, n_sample = (
        int(adc.sizes[d]) for d in ("frame", "chirp", "channel", "sample")
    )
    rng_nfft = cfg.range_n_fft or n_sample
    dop_nfft = cfg.doppler_n_fft or n_chirp
    if rng_nfft < n_sample:
        raise ValueError(f"range_n_fft ({rng_nfft}) must be >= n_samples ({n_sample})")
    if dop_nfft < n_chirp:
        raise ValueError(f"doppler_n_fft ({dop_nfft}) must be >= the chirps per frame ({n_chirp})")
    w_r = scaled_window(cfg.range_window, n_sample, sidelobe_db=cfg.sidelobe_db)
    w_d = scaled_window(cfg.doppler_window, n_chirp, sidelobe_db=cfg.sidelobe_db)
    correlation = map_cell_correlation(w_d, w_r, dop_nfft, rng_nfft, cfg.guard, cfg.train)
    range_m = range_axis_m(wf, rng_nfft, two_sided=cfg.two_sided)
    n_range = range_m.size
    t_chirp = np.asarray(ds["chirp_time_s"].values, dtype=np.float64)
    chirp_period = float(t_chirp[1] - t_chirp[0]) if n_chirp > 1 else wf.doppler_period_s
    velocity = doppler_axis_mps(dop_nfft, chirp_period, wf.wavelength_m)
    doppler_bins = scipy.fft.fftshift(scipy.fft.fftfreq(dop_nfft, 1.0 / dop_nfft)).astype(np.int64)
    unshift = scipy.fft.fftshift(np.arange(dop_nfft))  # map row -> FFT-order row of the cube
    order = np.argsort(
        np.asarray(ds["tx"].values) * (int(ds["rx"].values.max()) + 1) + np.asarray(ds["rx"].values),
        kind="stable",
    )
    n_looks = n_channel

    positions = _frame_selection(n_frame, frames)
    block = int(cfg.block_frames or _default_block(ds, n_chirp * n_channel * max(rng_nfft, n_sample) * 8))
    blocks = list(_blocks(positions, block))
    n_out = positions.size
    rd_db = np.empty((n_out, dop_nfft, n_range), dtype=np.float32)
    rp = np.empty((n_out, n_chirp, n_channel, n_range), dtype=np.complex64) if keep_range_profile else None
    floors = np.empty(n_out)
    ref_snr = np.empty((n_out, len(target_ranges_m))) if target_ranges_m is not None else None
    det_cols: list[dict[str, np.ndarray]] = []
    fixed_level = cfg.fixed_level_db
    if cfg.detector == "fixed" and fixed_level is None and cfg.fixed_reference_db is not None:
        fixed_level = calibrate_fixed_threshold(cfg.fixed_reference_db, cfg.fixed_margin_db)
    exclude = tuple(cfg.exclude_range_m) + tuple(target_ranges_m or ())
    noise_kw = {
        "exclude_range_m": exclude,
        "guard_m": cfg.exclude_guard_m,
        "exclude_zero_doppler_bins": cfg.exclude_zero_doppler_bins,
        "edge_fraction": cfg.edge_fraction,
    }
    map_coords = {
        "doppler": ("doppler", doppler_bins),
        "velocity_mps": ("doppler", velocity),
        "range_m": ("range", range_m),
    }
    mitigate = None
    if cfg.mitigation:
        from radarlab.chain.mitigation import mitigate

    out_pos = 0
    iterator: Iterable[np.ndarray] = progress(blocks, len(blocks)) if progress else blocks
    for idx in iterator:
        a, b = int(idx[0]), int(idx[-1]) + 1
        block_da = adc.isel(frame=slice(a, b))
        if mitigate is not None:
            block_da = mitigate(block_da, cfg.mitigation)
        x = np.ascontiguousarray(np.asarray(block_da.values), dtype=np.complex64)
        if rp is not None:
            from radarlab.chain.fft import apply_fft

            prof = apply_fft(
                x, w_r, axis=-1, n_fft=rng_nfft, shift=cfg.two_sided, keep=None if cfg.two_sided else n_range
            )
            rp[out_pos : out_pos + x.shape[0]] = prof
        cube, power = range_doppler_block(
            x,
            w_r,
            w_d,
            range_n_fft=rng_nfft,
            doppler_n_fft=dop_nfft,
            n_range=n_range,
            two_sided=cfg.two_sided,
        )
        del x
        if not np.all(np.isfinite(power)):
            bad = a + int(np.nonzero(~np.isfinite(power).reshape(power.shape[0], -1).all(axis=1))[0][0])
            raise ValueError(
                f"adc frame {int(ds['frame'].values[bad])} contains NaN or infinite samples "
                f"(repair or drop those frames with frames=)"
            )
        with np.errstate(divide="ignore"):
            power_db = (10.0 * np.log10(np.maximum(power, np.finfo(np.float32).tiny))).astype(np.float32)
        n = power.shape[0]
        rd = xr.DataArray(
            power,
            dims=("frame", "doppler", "range"),
            coords=map_coords,
            attrs={"units": "1", "n_looks": n_looks},
        )
        floor = noise_floor_db(rd, method=cfg.noise_method, **noise_kw).values
        if cfg.detector == "fixed" and fixed_level is None:
            fixed_level = calibrate_fixed_threshold(floor[0], cfg.fixed_margin_db)
        mask = _detect(power, power_db, cfg, n_looks, fixed_level, correlation)
        if cfg.group_peaks and mask.any():
            mask = group_peaks(mask, power)
        cols = (
            detection_columns(
                power,
                mask,
                range_m=range_m,
                velocity_mps=velocity,
                noise_power=10.0 ** (floor / 10.0),
                cube=cube[:, :, order, :],
                doppler_index=unshift,
                angle_n_fft=cfg.angle_n_fft,
                spacing_wavelengths=cfg.spacing_wavelengths,
            )
            if mask.any()
            else None
        )
        if cols is not None:
            cols["frame_pos"] = cols["frame_pos"] + out_pos
            det_cols.append(cols)
        if ref_snr is not None:
            ref_snr[out_pos : out_pos + n] = reference_snr_db(
                rd, target_ranges_m, noise_floor_db=xr.DataArray(floor, dims=("frame",))
            ).values
        rd_db[out_pos : out_pos + n] = power_db
        floors[out_pos : out_pos + n] = floor
        out_pos += n
        del cube
    return _assemble(
        ds,
        wf,
        cfg,
        positions,
        rd_db,
        floors,
        ref_snr,
        target_ranges_m,
        det_cols,
        rp,
        map_coords,
        doppler_bins,
        n_looks,
        fixed_level,
        correlation,
    )


def _assemble(
    ds: xr.Dataset,
    wf: Waveform,
    cfg: ChainConfig,
    positions: np.ndarray,
    rd_db: np.ndarray,
    floors: np.ndarray,
    ref_snr: np.ndarray | None,
    target_ranges_m: Sequence[float] | None,
    det_cols: list[dict[str, np.ndarray]],
    rp: np.ndarray | None,
    map_coords: dict[str, Any],
    doppler_bins: np.ndarray,
    n_looks: int,
    fixed_level: float | None,
    correlation: tuple[np.ndarray, np.ndarray],
) -> xr.Dataset:
    sel = ds.isel(frame=positions)
    frame = np.asarray(sel["frame"].values)
    ft = np.asarray(sel["frame_time_s"].values, dtype=np.float64)
    act = np.asarray(sel["active_interferers"].values)
    keys = ("frame_pos", "range_m", "velocity_mps", "azimuth_deg", "snr_db", "power_db", "noise_db")
    cols = {
        k: np.concatenate([c[k] for c in det_cols])
        if det_cols
        else np.zeros(0, np.int64 if k == "frame_pos" else np.float64)
        for k in keys
    }
    attrs = {
        **wf.to_attrs(),
        "radar": ds.attrs.get("radar", "A"),
        "source": ds.attrs.get("source", "recording"),
        "format": ds.attrs.get("format", "unknown"),
        "source_files": list(ds.attrs.get("source_files", [""])),
        "chain_config": cfg.to_json(),
        "detector": cfg.detector,
        "pfa": float(cfg.pfa),
        "noise_method": cfg.noise_method,
        "n_looks_count": int(n_looks),
    }
    if fixed_level is not None:
        attrs["fixed_level_db"] = float(fixed_level)
    det = detections_from_columns(
        cols,
        frame=frame,
        frame_time_s=ft,
        active_interferers=act,
        radar=attrs["radar"],
        source=attrs["source"],
        format=attrs["format"],
        source_files=attrs["source_files"],
    )
    data_vars: dict[str, Any] = {
        "range_doppler": (
            ("frame", "doppler", "range"),
            rd_db,
            {
                "units": "dB",
                "long_name": "range-Doppler power, channels integrated",
                "comment": "noise-scaled windows: noise cells read the input noise power per sample",
                # power correlation of cells by lag (lag 0 first), what a CFAR on this map needs
                "cell_correlation_doppler": np.asarray(correlation[0], dtype=np.float64),
                "cell_correlation_range": np.asarray(correlation[1], dtype=np.float64),
            },
        ),
        "noise_floor_db": (
            ("frame",),
            floors,
            {"units": "dB", "long_name": "noise floor", "method": cfg.noise_method},
        ),
    }
    coords: dict[str, Any] = {
        "doppler": ("doppler", doppler_bins, {"units": "1", "long_name": "Doppler bin (0 = zero velocity)"}),
        "velocity_mps": (
            "doppler",
            map_coords["velocity_mps"][1],
            {"units": "m/s", "long_name": "radial velocity", "comment": "positive = receding"},
        ),
        "range": ("range", np.arange(rd_db.shape[2]), {"units": "1", "long_name": "range bin"}),
        "range_m": ("range", map_coords["range_m"][1], {"units": "m", "long_name": "range"}),
    }
    if ref_snr is not None:
        data_vars["reference_snr_db"] = (
            ("frame", "target"),
            ref_snr,
            {"units": "dB", "long_name": "reference target SNR over the noise floor"},
        )
        coords["target"] = ("target", np.arange(len(target_ranges_m or ())), {"units": "1"})
        coords["target_range_m"] = (
            "target",
            np.asarray(target_ranges_m, dtype=np.float64),
            {"units": "m", "long_name": "reference target range"},
        )
    if rp is not None:
        data_vars["range_profile"] = (
            ("frame", "chirp", "channel", "range"),
            rp,
            {"units": "1", "long_name": "range FFT"},
        )
        for key in ("chirp", "chirp_time_s", "channel", "tx", "rx"):
            coords[key] = ds[key].variable
    maps = xr.Dataset(data_vars, coords=coords)
    det = det.rename({k: v for k, v in DETECTION_RENAMES.items()})
    out = xr.merge(
        [
            det,
            maps.assign_coords(
                frame=det["frame"],
                frame_time_s=det["frame_time_s"],
                active_interferers=det["active_interferers"],
            ),
        ],
        compat="override",
        join="exact",
        combine_attrs="override",
    )
    out.attrs = attrs
    validate_maps(out)
    validate_detections(detections_of(out))
    return out


#: detection columns whose names collide with the maps' coordinates (``range_m`` on ``range``,
#: ``velocity_mps`` on ``doppler``) are stored under these names in the chain's result
DETECTION_RENAMES = {"range_m": "detection_range_m", "velocity_mps": "detection_velocity_mps"}


def detections_of(result: xr.Dataset) -> xr.Dataset:
    """The detection dataset inside a :func:`process` result (the per-detection variables and
    the per-frame coords, with ``detection_range_m`` / ``detection_velocity_mps`` named
    ``range_m`` / ``velocity_mps`` again). Passes :func:`validate_detections`."""
    back = {v: k for k, v in DETECTION_RENAMES.items()}
    if any(name not in result.variables for name in back):
        if (
            "detection" in result.dims
            and "range_m" in result.variables
            and result["range_m"].dims == ("detection",)
        ):
            return validate_detections(result)
        raise ValueError("result has no detection variables (expected the output of radarlab.chain.process)")
    keep = [
        name
        for name, var in result.data_vars.items()
        if var.dims in (("detection",), ("frame",)) and name != "noise_floor_db"
    ]
    det = result[keep]
    det = det.drop_vars([c for c in det.coords if not set(det[c].dims) <= {"detection", "frame"}]).rename(
        back
    )
    det.attrs = dict(result.attrs)
    return validate_detections(det)
