"""The processing chain end to end: ADC dataset -> range-Doppler maps, noise floor per frame,
reference-target SNR and a detection list, as the data model's result tree
(:mod:`radarlab.chain.result`: groups ``/maps`` and ``/detections``).

The work goes frame block by frame block: each block of the (possibly lazy, dask- or
backend-array-backed) ``adc`` is read, optionally mitigated
(:func:`radarlab.chain.mitigation.mitigate`), windowed (range and Doppler windows applied in one
pass), range- and Doppler-transformed with scipy.fft, integrated non-coherently over channels,
and reduced to the map, the noise floor and the detections (:func:`process_block`: arrays in,
arrays out). What depends only on the shapes, the windows and the settings (windows, cell
correlation, CFAR factors, noise cells) is made once per call (:class:`ChainPlan`) and the
costly parts are cached across calls.

:func:`process` keeps the blocks in memory and returns the tree; :func:`process_to_netcdf`
streams them to a file as they go (memory: about one block, whatever the capture length),
locally or on a dask.distributed cluster.

Over 500 lines because the chain's plan, block function and its local and cluster runs share
the plan.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pickle
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.fft
import xarray as xr

from radarlab.chain.angle import virtual_order
from radarlab.chain.cfar import ca_cfar, os_cfar
from radarlab.chain.detections import detection_columns
from radarlab.chain.fft import apply_fft, doppler_axis_mps, range_axis_m, scaled_window
from radarlab.chain.noise import NOISE_METHODS, floor_db_of_cells, noise_cell_mask, reference_snr_db
from radarlab.chain.peaks import group_peaks, peak_cells
from radarlab.chain.result import (
    DETECTION_COLUMNS,
    BlockResult,
    ProcessedHeader,
    ProcessedWriter,
    assemble,
    open_processed,
)
from radarlab.chain.threshold import calibrate_fixed_threshold
from radarlab.chain.windows import cell_power_correlation
from radarlab.datasets import validate_adc, waveform_of
from radarlab.waveform import Waveform

__all__ = [
    "DETECTORS",
    "ChainConfig",
    "ChainPlan",
    "doppler_gain_correction",
    "map_cell_correlation",
    "open_processed",
    "plan_chain",
    "process",
    "process_block",
    "process_to_netcdf",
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
    ``min_valid_chirp_fraction``: frames whose share of valid chirps (the ADC's ``valid``
    coordinate) is below this keep their maps but emit no detections and no floor (withheld,
    counted in the result); lost chirps are zeroed before the Doppler FFT and the frame's power
    is scaled back by the window's lost noise gain (:func:`doppler_gain_correction`).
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
    min_valid_chirp_fraction: float = 0.5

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
        if not 0.0 <= float(self.min_valid_chirp_fraction) <= 1.0:
            raise ValueError(
                f"min_valid_chirp_fraction must be in [0, 1], got {self.min_valid_chirp_fraction!r}"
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
    window_2d: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Range and Doppler FFT of a (frame, chirp, channel, sample) complex64 block.

    Both windows are applied in one pass (float32; ``window_2d`` is their (chirp, 1, sample)
    product when the caller has it already), then ``scipy.fft`` along samples (the contiguous
    axis) and along chirps, in place (``workers``: scipy.fft threads; -1 = all CPUs, 1 when the
    caller already runs one process per core, e.g. dask workers). Returns ``(cube, power)``:
    the complex cube (frame, doppler, channel, range) in FFT order along Doppler (not shifted)
    and the channel-integrated power (frame, doppler, range), float32, fft-shifted along
    Doppler, in the input's power unit (noise-scaled windows: noise reads its power per sample).
    """
    w2 = window_2d if window_2d is not None else _window_2d(w_doppler, w_range)
    spec = np.multiply(x, w2[None], dtype=np.complex64)
    spec = scipy.fft.fft(spec, n=range_n_fft, axis=-1, workers=workers, overwrite_x=True)
    if two_sided:
        spec = scipy.fft.fftshift(spec, axes=-1)
    elif n_range < range_n_fft:
        spec = spec[..., :n_range]
    spec = scipy.fft.fft(spec, n=doppler_n_fft, axis=1, workers=workers, overwrite_x=True)
    # |X|^2 summed over channels on the float32 (re, im) view: one pass, no temporaries
    flat = spec.view(np.float32)
    both = np.einsum("fdcr,fdcr->fdr", flat, flat)
    # re^2 + im^2 of each cell: a strided add of the interleaved halves (a sum over a length-2
    # axis is the same two-term float32 sum, ~15x slower in numpy's reduction)
    power = np.add(both[..., 0::2], both[..., 1::2])
    power /= np.float32(spec.shape[2])
    return spec, scipy.fft.fftshift(power, axes=1)


#: what the per-frame power correction for lost chirps is (root attribute ``doppler_gain_correction``)
GAIN_CORRECTION = (
    "frames with invalid chirps: those chirps zeroed before the Doppler FFT and the frame's power "
    "multiplied by sum(w_doppler^2) / sum(w_doppler^2 over valid chirps) (= n_chirps / n_valid for a "
    "rectangular window), so the noise floor stays calibrated; a target's coherent gain still drops "
    "with the lost chirps"
)
WITHHELD_REASON = (
    "detections withheld in frames with fewer than min_valid_chirp_fraction of their chirps valid "
    "(partial frames: Doppler processing over lost chirps smears targets across the Doppler bins)"
)


def doppler_gain_correction(valid: np.ndarray, w_doppler: np.ndarray) -> np.ndarray:
    """Per frame of a (frame, chirp) ``valid`` mask, the factor that restores the noise power of
    a Doppler map whose invalid chirps are zeroed: sum(w^2) / sum(w^2 over the valid chirps);
    exactly 1.0 for complete frames and for frames with no valid chirp (nothing to restore)."""
    w2 = np.square(np.asarray(w_doppler, dtype=np.float64))
    kept = np.asarray(valid, dtype=bool) @ w2
    gain = np.ones(kept.shape, dtype=np.float64)
    partial = ~np.asarray(valid, dtype=bool).all(axis=1) & (kept > 0)
    gain[partial] = w2.sum() / kept[partial]
    return gain


def partial_frames(
    valid: np.ndarray, w_doppler: np.ndarray, min_valid_chirp_fraction: float
) -> tuple[np.ndarray, np.ndarray]:
    """How the chain treats the frames of a (frame, chirp) ``valid`` mask: ``(gain, withheld)``,
    the noise-gain correction of :func:`doppler_gain_correction` and whether the frame has
    fewer than ``min_valid_chirp_fraction`` of its chirps valid (no detections, no floor)."""
    valid = np.asarray(valid, dtype=bool)
    gain = doppler_gain_correction(valid, w_doppler)
    return gain, valid.sum(axis=1) < min_valid_chirp_fraction * valid.shape[1]


def _window_2d(w_doppler: np.ndarray, w_range: np.ndarray) -> np.ndarray:
    return (w_doppler[:, None, None] * w_range[None, None, :]).astype(np.float32)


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


def _default_block(ds: xr.Dataset, frame_bytes: int, budget_bytes: int = 0) -> int:
    """Frames per block: ``budget_bytes`` (default :data:`BLOCK_BYTES`) of cube, rounded to
    whole dask chunks of ``adc`` when it has them."""
    chunks = ds["adc"].chunks
    by_budget = max(1, (budget_bytes or BLOCK_BYTES) // max(1, frame_bytes))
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


@functools.lru_cache(maxsize=32)
def _windows(
    range_window: str,
    doppler_window: str,
    sidelobe_db: float,
    n_sample: int,
    n_chirp: int,
    range_n_fft: int,
    doppler_n_fft: int,
    guard: tuple[int, int],
    train: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """(range window, Doppler window, their (chirp, 1, sample) product, cell correlation by
    lag (doppler, range)): depends only on names, lengths and the CFAR span; read-only."""
    w_r = scaled_window(range_window, n_sample, sidelobe_db=sidelobe_db)
    w_d = scaled_window(doppler_window, n_chirp, sidelobe_db=sidelobe_db)
    w2 = _window_2d(w_d, w_r)
    corr = map_cell_correlation(w_d, w_r, doppler_n_fft, range_n_fft, guard, train)
    for arr in (w_r, w_d, w2, *corr):
        arr.flags.writeable = False
    return w_r, w_d, w2, corr


@dataclass(frozen=True, eq=False)
class ChainPlan:
    """What the chain needs that depends only on the cube's shape, the waveform and the
    settings: made once per :func:`process` call (the costly parts cached across calls), and
    sent once to each worker of a cluster.

    Windows are float32 and noise-scaled; ``range_m`` in m, ``velocity_mps`` in m/s (centred),
    ``doppler_bins`` the centred Doppler bin numbers, ``unshift[d]`` the FFT-order cube row of
    map row ``d``, ``channel_order`` the channels in virtual-array order (for the azimuth of the
    detections only), ``target_ranges_m`` in m, ``fft_workers`` the scipy.fft threads.
    """

    config: ChainConfig
    n_chirp: int
    n_channel: int
    n_sample: int
    range_n_fft: int
    doppler_n_fft: int
    window_range: np.ndarray
    window_doppler: np.ndarray
    window_2d: np.ndarray
    correlation: tuple[np.ndarray, np.ndarray]
    range_m: np.ndarray
    velocity_mps: np.ndarray
    doppler_bins: np.ndarray
    unshift: np.ndarray
    channel_order: np.ndarray
    target_ranges_m: tuple[float, ...] | None = None
    keep_range_profile: bool = False
    fft_workers: int = -1

    @property
    def n_range(self) -> int:
        """Range bins of the maps."""
        return int(self.range_m.size)

    @property
    def n_looks(self) -> int:
        """Channels integrated non-coherently (the CFAR's and the noise floor's looks)."""
        return self.n_channel

    @functools.cached_property
    def map_coords(self) -> dict[str, Any]:
        """The coords of a (frame, doppler, range) power map of this plan."""
        return {
            "doppler": ("doppler", self.doppler_bins),
            "velocity_mps": ("doppler", self.velocity_mps),
            "range_m": ("range", self.range_m),
        }

    @functools.cached_property
    def noise_kw(self) -> dict[str, Any]:
        """Keyword arguments of :func:`noise_floor_db` (targets and configured ranges excluded)."""
        cfg = self.config
        return {
            "method": cfg.noise_method,
            "exclude_range_m": tuple(cfg.exclude_range_m) + tuple(self.target_ranges_m or ()),
            "guard_m": cfg.exclude_guard_m,
            "exclude_zero_doppler_bins": cfg.exclude_zero_doppler_bins,
            "edge_fraction": cfg.edge_fraction,
        }

    @functools.cached_property
    def noise_cells(self) -> np.ndarray:
        """Flat (doppler * range) positions of the map cells the noise floor uses
        (:func:`radarlab.chain.noise.noise_cell_mask` with :attr:`noise_kw`), in C order."""
        kw = tuple((k, v) for k, v in self.noise_kw.items() if k != "method")
        return _noise_cells(
            tuple(self.doppler_bins.tolist()),
            tuple(self.velocity_mps.tolist()),
            tuple(self.range_m.tolist()),
            kw,
        )


@functools.lru_cache(maxsize=32)
def _noise_cells(
    doppler_bins: tuple[int, ...],
    velocity_mps: tuple[float, ...],
    range_m: tuple[float, ...],
    noise_kw: tuple[tuple[str, Any], ...],
) -> np.ndarray:
    """Flat positions of the noise cells of a map with these axes (read-only; cached: the
    template map costs milliseconds of xarray per call and depends only on the axes)."""
    template = xr.DataArray(
        np.broadcast_to(np.float32(0), (len(doppler_bins), len(range_m))),
        dims=("doppler", "range"),
        coords={
            "doppler": ("doppler", np.asarray(doppler_bins, dtype=np.int64)),
            "velocity_mps": ("doppler", np.asarray(velocity_mps, dtype=np.float64)),
            "range_m": ("range", np.asarray(range_m, dtype=np.float64)),
        },
    )
    cells = np.flatnonzero(noise_cell_mask(template, **dict(noise_kw)).values)
    cells.flags.writeable = False
    return cells


def plan_chain(
    ds: xr.Dataset,
    config: ChainConfig | None = None,
    *,
    target_ranges_m: Sequence[float] | None = None,
    keep_range_profile: bool = False,
    waveform: Waveform | None = None,
) -> ChainPlan:
    """The :class:`ChainPlan` of an ADC dataset (validated) with ``config``. Raises ValueError
    naming the setting when the FFT lengths or the CFAR window do not fit the cube."""
    cfg = config or ChainConfig()
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"ds must be an ADC xarray.Dataset, got {type(ds).__name__}")
    validate_adc(ds)
    wf = waveform or waveform_of(ds)
    adc = ds["adc"]
    n_chirp, n_channel, n_sample = (int(adc.sizes[d]) for d in ("chirp", "channel", "sample"))
    rng_nfft = cfg.range_n_fft or n_sample
    dop_nfft = cfg.doppler_n_fft or n_chirp
    if rng_nfft < n_sample:
        raise ValueError(f"range_n_fft ({rng_nfft}) must be >= n_samples ({n_sample})")
    if dop_nfft < n_chirp:
        raise ValueError(f"doppler_n_fft ({dop_nfft}) must be >= the chirps per frame ({n_chirp})")
    w_r, w_d, w2, corr = _windows(
        cfg.range_window,
        cfg.doppler_window,
        float(cfg.sidelobe_db),
        n_sample,
        n_chirp,
        rng_nfft,
        dop_nfft,
        cfg.guard,
        cfg.train,
    )
    t_chirp = np.asarray(ds["chirp_time_s"].values, dtype=np.float64)
    chirp_period = float(t_chirp[1] - t_chirp[0]) if n_chirp > 1 else wf.doppler_period_s
    return ChainPlan(
        config=cfg,
        n_chirp=n_chirp,
        n_channel=n_channel,
        n_sample=n_sample,
        range_n_fft=rng_nfft,
        doppler_n_fft=dop_nfft,
        window_range=w_r,
        window_doppler=w_d,
        window_2d=w2,
        correlation=corr,
        range_m=range_axis_m(wf, rng_nfft, two_sided=cfg.two_sided),
        velocity_mps=doppler_axis_mps(dop_nfft, chirp_period, wf.wavelength_m),
        doppler_bins=scipy.fft.fftshift(scipy.fft.fftfreq(dop_nfft, 1.0 / dop_nfft)).astype(np.int64),
        unshift=scipy.fft.fftshift(np.arange(dop_nfft)),
        channel_order=virtual_order(adc),
        target_ranges_m=None if target_ranges_m is None else tuple(float(r) for r in target_ranges_m),
        keep_range_profile=bool(keep_range_profile),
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


def _grouped(mask: np.ndarray, power: np.ndarray) -> np.ndarray:
    """:func:`group_peaks` of a (frame, doppler, range) mask: on a sparse mask (a CFAR's,
    under 1/16 of the cells) through :func:`peak_cells`, which keeps exactly the same cells
    visiting only the detected ones; on a dense one the full-map maximum filter is cheaper."""
    if np.count_nonzero(mask) * 16 > mask.size:
        return group_peaks(mask, power)
    peaks = np.zeros_like(mask)
    peaks[peak_cells(mask, power)] = True
    return peaks


def process_block(
    x: np.ndarray,
    plan: ChainPlan,
    *,
    start: int = 0,
    fixed_level_db: float | None = None,
    frame_numbers: Sequence[int] | None = None,
    valid: np.ndarray | None = None,
) -> BlockResult:
    """The chain on one (frame, chirp, channel, sample) complex64 block: maps (dB), noise floor
    per frame (dB), reference SNR (dB over the floor), detections (SNR over the frame's floor;
    the CFAR uses ``n_looks`` = channels integrated). ``start``: the block's output position;
    ``fixed_level_db``: the fixed detector's level once known (else set here, see
    :class:`ChainConfig`); ``frame_numbers`` name bad frames in errors; ``valid``: the block's
    (frame, chirp) bool mask of received chirps (None: all valid). Invalid chirps are zeroed, the
    power of partial frames is scaled by :func:`doppler_gain_correction`, and frames below
    ``min_valid_chirp_fraction`` emit no detections. Complete frames: the same numbers as without
    ``valid``."""
    cfg = plan.config
    x = np.ascontiguousarray(x, dtype=np.complex64)
    n = x.shape[0]
    gain = withheld = None
    if valid is not None:
        valid = np.asarray(valid, dtype=bool).reshape(n, plan.n_chirp)
        if not valid.all():
            x = np.where(valid[:, :, None, None], x, np.complex64(0)).astype(np.complex64)
            gain, withheld = partial_frames(valid, plan.window_doppler, cfg.min_valid_chirp_fraction)
    profile = None
    if plan.keep_range_profile:
        profile = apply_fft(
            x,
            plan.window_range,
            axis=-1,
            n_fft=plan.range_n_fft,
            shift=cfg.two_sided,
            keep=None if cfg.two_sided else plan.n_range,
        )
    cube, power = range_doppler_block(
        x,
        plan.window_range,
        plan.window_doppler,
        range_n_fft=plan.range_n_fft,
        doppler_n_fft=plan.doppler_n_fft,
        n_range=plan.n_range,
        two_sided=cfg.two_sided,
        workers=plan.fft_workers,
        window_2d=plan.window_2d,
    )
    if not np.isfinite(power).all():
        bad = int(np.nonzero(~np.isfinite(power).reshape(n, -1).all(axis=1))[0][0])
        name = int(frame_numbers[bad]) if frame_numbers is not None else start + bad
        raise ValueError(
            f"adc frame {name} contains NaN or infinite samples (repair or drop those frames with frames=)"
        )
    if gain is not None:
        for f in np.flatnonzero(gain != 1.0):
            power[f] *= np.float32(gain[f])
    power_db = np.maximum(power, np.finfo(np.float32).tiny)
    np.log10(power_db, out=power_db)
    power_db *= np.float32(10.0)
    # the floor of noise_floor_db, on the plan's cached noise cells (no DataArray, no mask)
    cells = np.take(power.reshape(n, -1), plan.noise_cells, axis=-1)
    floor = np.asarray(
        floor_db_of_cells(cells, method=cfg.noise_method, n_looks=plan.n_looks), dtype=np.float64
    )
    del cells
    level = fixed_level_db
    if cfg.detector == "fixed" and level is None:
        if cfg.fixed_level_db is not None:
            level = float(cfg.fixed_level_db)
        elif cfg.fixed_reference_db is not None:
            level = calibrate_fixed_threshold(cfg.fixed_reference_db, cfg.fixed_margin_db)
        else:
            level = calibrate_fixed_threshold(floor[0], cfg.fixed_margin_db)
    mask = _detect(power, power_db, cfg, plan.n_looks, level, plan.correlation)
    if withheld is not None and withheld.any():
        mask[withheld] = False
    if cfg.group_peaks and mask.any():
        mask = _grouped(mask, power)
    cols = detection_columns(
        power,
        mask,
        range_m=plan.range_m,
        velocity_mps=plan.velocity_mps,
        noise_power=10.0 ** (floor / 10.0),
        cube=cube,
        doppler_index=plan.unshift,
        channel_order=plan.channel_order,
        angle_n_fft=cfg.angle_n_fft,
        spacing_wavelengths=cfg.spacing_wavelengths,
    )
    del cube
    if withheld is not None and withheld.any():
        # too few chirps for a floor to mean anything (the gain correction can reach +36 dB at
        # a window's edge): the frame's floor and SNR are NaN, left out of every average
        floor = floor.copy()
        floor[withheld] = np.nan
    snr = None
    if plan.target_ranges_m is not None:
        rd = xr.DataArray(
            power,
            dims=("frame", "doppler", "range"),
            coords=plan.map_coords,
            attrs={"units": "1", "n_looks": plan.n_looks},
        )
        snr = reference_snr_db(
            rd, plan.target_ranges_m, noise_floor_db=xr.DataArray(floor, dims=("frame",))
        ).values
    return BlockResult(
        start=start,
        range_doppler_db=power_db,
        noise_floor_db=floor,
        reference_snr_db=snr,
        detections={k: cols[k] for k in DETECTION_COLUMNS},
        range_profile=profile,
        fixed_level_db=level if cfg.detector == "fixed" else None,
    )


def _valid_mask(ds: xr.Dataset) -> np.ndarray | None:
    """The (frame, chirp) ``valid`` mask of an ADC dataset, None when it has none or all is valid."""
    if "valid" not in ds.variables:
        return None
    valid = np.asarray(ds["valid"].transpose("frame", "chirp").values, dtype=bool)
    return None if valid.all() else valid


def _header(ds: xr.Dataset, plan: ChainPlan, positions: np.ndarray, wf: Waveform) -> ProcessedHeader:
    cfg = plan.config
    valid = _valid_mask(ds)
    n_valid = (
        np.full(positions.size, plan.n_chirp, dtype=np.int32)
        if valid is None
        else valid[positions].sum(axis=1).astype(np.int32)
    )
    withheld = n_valid < cfg.min_valid_chirp_fraction * plan.n_chirp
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
        "n_looks_count": int(plan.n_looks),
        "min_valid_chirp_fraction": float(cfg.min_valid_chirp_fraction),
        "invalid_chirps": int(positions.size * plan.n_chirp - int(n_valid.sum())),
        "partial_frames": int(np.count_nonzero(n_valid < plan.n_chirp)),
        "withheld_frames": int(np.count_nonzero(withheld)),
        "doppler_gain_correction": GAIN_CORRECTION,
    }
    if withheld.any():
        attrs["withheld_reason"] = WITHHELD_REASON
    if cfg.fixed_level_db is not None:
        attrs["fixed_level_db"] = float(cfg.fixed_level_db)
    profile_coords = None
    if plan.keep_range_profile:
        profile_coords = {
            key: ds[key].variable.load() for key in ("chirp", "chirp_time_s", "channel", "tx", "rx")
        }
    det_attrs = {k: attrs[k] for k in ("radar", "source", "format", "source_files", "detector", "pfa")}
    return ProcessedHeader(
        frame=np.asarray(ds["frame"].values)[positions],
        frame_time_s=np.asarray(ds["frame_time_s"].values, dtype=np.float64)[positions],
        active_interferers=np.asarray(ds["active_interferers"].values)[positions],
        doppler_bins=plan.doppler_bins,
        velocity_mps=plan.velocity_mps,
        range_m=plan.range_m,
        target_ranges_m=plan.target_ranges_m,
        cell_correlation=plan.correlation,
        noise_method=cfg.noise_method,
        attrs=attrs,
        detection_attrs=det_attrs,
        profile_coords=profile_coords,
        n_chirp=plan.n_chirp,
        n_channel=plan.n_channel,
        valid_chirps=n_valid,
        detections_withheld=withheld,
    )


def _read_block(adc: xr.DataArray, a: int, b: int, mitigation: str | None) -> np.ndarray:
    """Frames ``a:b`` of ``adc`` in memory (mitigated when asked), complex64."""
    block = adc.isel(frame=slice(a, b))
    if mitigation:
        from radarlab.chain.mitigation import mitigate

        block = mitigate(block, mitigation)
    return np.ascontiguousarray(np.asarray(block.values), dtype=np.complex64)


@dataclass(frozen=True)
class _Run:
    plan: ChainPlan
    header: ProcessedHeader
    specs: list[tuple[int, int, int]]  # (first frame position, stop position, output start)


def _prepare_run(
    ds: xr.Dataset,
    config: ChainConfig | None,
    frames: Any,
    target_ranges_m: Sequence[float] | None,
    keep_range_profile: bool,
    waveform: Waveform | None,
    block_bytes: int,
) -> _Run:
    plan = plan_chain(
        ds, config, target_ranges_m=target_ranges_m, keep_range_profile=keep_range_profile, waveform=waveform
    )
    wf = waveform or waveform_of(ds)
    positions = _frame_selection(int(ds.sizes["frame"]), frames)
    frame_bytes = plan.n_chirp * plan.n_channel * max(plan.range_n_fft, plan.n_sample) * 8
    block = int(plan.config.block_frames or _default_block(ds, frame_bytes, block_bytes))
    specs, out = [], 0
    for idx in _blocks(positions, block):
        specs.append((int(idx[0]), int(idx[-1]) + 1, out))
        out += idx.size
    return _Run(plan, _header(ds, plan, positions, wf), specs)


def _local_results(ds: xr.Dataset, run: _Run) -> Iterator[BlockResult]:
    adc = ds["adc"]
    frame_numbers = np.asarray(ds["frame"].values)
    valid = _valid_mask(ds)
    level = None
    for a, b, start in run.specs:
        x = _read_block(adc, a, b, run.plan.config.mitigation)
        res = process_block(
            x,
            run.plan,
            start=start,
            fixed_level_db=level,
            frame_numbers=frame_numbers[a:b],
            valid=None if valid is None else valid[a:b],
        )
        del x
        level = res.fixed_level_db
        yield res


def process(
    ds: xr.Dataset,
    config: ChainConfig | None = None,
    *,
    frames: Any = None,
    target_ranges_m: Sequence[float] | None = None,
    keep_range_profile: bool = False,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
    waveform: Waveform | None = None,
) -> xr.DataTree:
    """Run the chain on an ADC dataset; return the result tree (:mod:`radarlab.chain.result`):
    ``tree["maps"]`` with ``range_doppler`` (frame, doppler, range; dB, float32),
    ``noise_floor_db`` (frame; dB), ``reference_snr_db`` (frame, target; dB over the floor,
    when ``target_ranges_m`` in m is given); ``tree["detections"]``, the design's detection
    dataset (:func:`radarlab.datasets.validate_detections`). Detection ``snr_db`` is over the
    frame's noise floor; the CFAR uses ``n_looks`` = the number of channels integrated.

    ``frames``: a slice, ``(start, stop)`` or frame positions. ``keep_range_profile`` also
    returns the complex ``range_profile`` (frame, chirp, channel, range; memory-heavy) in
    ``/maps``. ``progress(iterable, n_blocks)`` wraps the block loop (e.g. a progress bar).
    Everything stays in memory: for long captures use :func:`process_to_netcdf`.
    """
    run = _prepare_run(ds, config, frames, target_ranges_m, keep_range_profile, waveform, BLOCK_BYTES)
    results: Iterable[BlockResult] = _local_results(ds, run)
    if progress is not None:
        results = progress(results, len(run.specs))
    return assemble(run.header, list(results))


#: bytes of complex cube per block when streaming to a file (peak memory ~3 blocks)
STREAM_BLOCK_BYTES = 64 * 2**20


@functools.lru_cache(maxsize=2)
def _opened(opener: bytes) -> xr.Dataset:
    """The ADC dataset an opener gives, opened once per worker process."""
    return pickle.loads(opener)()


def _remote_block(
    opener: bytes,
    a: int,
    b: int,
    start: int,
    plan: ChainPlan,
    level: float | None,
    frame_numbers: np.ndarray,
    valid: np.ndarray | None = None,
) -> BlockResult:
    ds = _opened(opener)
    x = _read_block(ds["adc"], a, b, plan.config.mitigation)
    return process_block(x, plan, start=start, fixed_level_db=level, frame_numbers=frame_numbers, valid=valid)


def _cluster_results(
    ds: xr.Dataset, run: _Run, client: Any, opener: Callable[[], xr.Dataset], max_in_flight: int | None
) -> Iterator[BlockResult]:
    """Blocks processed on a dask.distributed cluster, yielded in order; at most
    ``max_in_flight`` blocks (default: 2 per worker) are queued or held at a time."""
    payload = pickle.dumps(opener)
    n_workers = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
    limit = max(1, int(max_in_flight or 2 * n_workers))
    (plan_future,) = client.scatter([run.plan], broadcast=True)
    frame_numbers = np.asarray(ds["frame"].values)
    valid = _valid_mask(ds)
    level = None
    pending: deque[Any] = deque()
    specs = iter(run.specs)

    def submit(spec: tuple[int, int, int]) -> None:
        a, b, start = spec
        pending.append(
            client.submit(
                _remote_block,
                payload,
                a,
                b,
                start,
                plan_future,
                level,
                frame_numbers[a:b],
                None if valid is None else valid[a:b],
                pure=False,
            )
        )

    if run.plan.config.detector == "fixed" and run.specs:
        # the fixed level is set on the first frame, like a deployed radar: that block first
        submit(next(specs))
        first = pending.popleft().result()
        level = first.fixed_level_db
        yield first
    for spec in specs:
        submit(spec)
        if len(pending) >= limit:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


def process_to_netcdf(
    ds: xr.Dataset,
    path: str | Path,
    config: ChainConfig | None = None,
    *,
    frames: Any = None,
    target_ranges_m: Sequence[float] | None = None,
    keep_range_profile: bool = False,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
    waveform: Waveform | None = None,
    client: Any = None,
    opener: Callable[[], xr.Dataset] | None = None,
    max_in_flight: int | None = None,
) -> xr.DataTree:
    """Run the chain and stream each block to the netCDF-4 file ``path`` as it is done
    (groups ``/maps`` and ``/detections``, written atomically); return the file opened lazily
    (:func:`open_processed`). Memory: a few blocks of ~``STREAM_BLOCK_BYTES`` of cube (or
    ``config.block_frames``), not growing with the capture.

    ``client``: a ``dask.distributed.Client``; the blocks then run on its workers, each
    opening the recording with ``opener()`` (a picklable callable, e.g. a
    ``functools.partial`` of a module-level function, that returns ``ds`` again), at most
    ``max_in_flight`` blocks at a time (default 2 per worker). Same numbers as the local run.
    """
    run = _prepare_run(ds, config, frames, target_ranges_m, keep_range_profile, waveform, STREAM_BLOCK_BYTES)
    if client is not None:
        if opener is None:
            raise ValueError("a cluster run needs opener=, a picklable callable that opens the recording")
        results: Iterable[BlockResult] = _cluster_results(ds, run, client, opener, max_in_flight)
    else:
        results = _local_results(ds, run)
    if progress is not None:
        results = progress(results, len(run.specs))
    with ProcessedWriter(path, run.header) as writer:
        for res in results:
            writer.write(res)
    return open_processed(path)
