"""Benchmark of the processing chain on Radar A frames (512 chirps x 16 channels x 472 samples,
complex64): window, range FFT, Doppler FFT, non-coherent integration, 2-D CA-CFAR, noise floor.

Measured in the same run (round-robin, best of repeated runs after a warm-up):

* ``floor``: the bare Hann-windowed ``scipy.fft`` range and Doppler FFTs of the frame (one
  window multiply into a new array, two in-place ``scipy.fft.fft`` calls, ``workers=-1``):
  what any chain must do, done the fastest way;
* ``blocks``: :func:`radarlab.chain.pipeline.range_doppler_block` + 2-D :func:`ca_cfar` +
  :func:`noise_floor_db` on plain arrays;
* ``process``: the public :func:`radarlab.chain.pipeline.process` on a 1-frame dataset and,
  per frame, on a 16-frame dataset (maps, floor, detections with azimuth, the result tree);
* ``plain numpy``: a plain numpy chain written for the purpose (complex64, ``np.fft``,
  CA-CFAR with ``scipy.ndimage.uniform_filter``, the same noise cells);
* ``naive numpy`` (labelled as such, reported only): complex128 and CFAR as ~200 shifted copies
  of the map, the baseline this benchmark used to quote.

Targets (rows for ``benchmarks/run.py``, format in ``benchmarks/_common.py``): blocks / floor,
process / floor (1 frame) and process / floor (per frame, 16 frames) each <= 1.5; process must
beat the plain numpy chain (plain / process > 1).

Run: ``python benchmarks/bench_chain.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.fft
import scipy.ndimage as ndi
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, emit, round_robin  # noqa: E402

from radarlab.chain.cfar import ca_cfar, cfar_threshold_factor  # noqa: E402
from radarlab.chain.fft import scaled_window  # noqa: E402
from radarlab.chain.noise import noise_floor_db  # noqa: E402
from radarlab.chain.pipeline import ChainConfig, map_cell_correlation, process, range_doppler_block  # noqa: E402
from radarlab.datasets import adc_dataset  # noqa: E402
from radarlab.waveform import RADAR_A  # noqa: E402

N_CHIRPS, N_CHANNELS, N_SAMPLES = 512, 16, 472
N_MANY = 16
GUARD, TRAIN, PFA = (2, 2), (4, 8), 1e-4
WF = RADAR_A.replace(n_rx=4, n_tx=4)


def make_cube(rng: np.random.Generator) -> np.ndarray:
    """One frame (chirp, channel, sample) of complex Gaussian noise plus a few tones."""
    shape = (N_CHIRPS, N_CHANNELS, N_SAMPLES)
    x = rng.standard_normal(shape, dtype=np.float32) + 1j * rng.standard_normal(shape, dtype=np.float32)
    n = np.arange(N_SAMPLES)
    m = np.arange(N_CHIRPS)
    for k_r, k_d in ((60, 0), (150, 40), (300, -100)):
        x += 3.0 * np.exp(
            2j * np.pi * (k_r * n[None, None, :] / N_SAMPLES + k_d * m[:, None, None] / N_CHIRPS)
        )
    return x.astype(np.complex64)


def floor_ffts(x: np.ndarray, w2: np.ndarray) -> np.ndarray:
    """The bare Hann-windowed range and Doppler FFTs of one (chirp, channel, sample) frame, done
    the fastest way (one windowed copy, both FFTs in place): nothing can be faster."""
    y = np.multiply(x, w2, dtype=np.complex64)
    y = scipy.fft.fft(y, axis=-1, workers=-1, overwrite_x=True)
    return scipy.fft.fft(y, axis=0, workers=-1, overwrite_x=True)


def blocks(x: np.ndarray, w_r: np.ndarray, w_d: np.ndarray, corr: tuple) -> tuple[np.ndarray, float]:
    """The block functions on plain arrays: what process() does per frame, minus bookkeeping."""
    _, power = range_doppler_block(
        x[None], w_r, w_d, range_n_fft=N_SAMPLES, doppler_n_fft=N_CHIRPS, n_range=N_SAMPLES
    )
    mask, _ = ca_cfar(
        power[0], guard=GUARD, train=TRAIN, pfa=PFA, axes=(-2, -1), n_looks=N_CHANNELS, cell_correlation=corr
    )
    rd = xr.DataArray(power[0], dims=("doppler", "range"), attrs={"units": "1", "n_looks": N_CHANNELS})
    floor = float(noise_floor_db(rd).values)
    return mask, floor


def _noise_cells() -> np.ndarray:
    n_edge = int(np.ceil(0.05 * N_SAMPLES))
    keep = np.ones((N_CHIRPS, N_SAMPLES), bool)
    keep[[-1, 0, 1], :] = False  # zero Doppler +-1 (before fftshift)
    keep = np.roll(keep, N_CHIRPS // 2, axis=0)
    keep[:, :n_edge] = False
    keep[:, N_SAMPLES - n_edge :] = False
    return keep


def plain_numpy(
    x: np.ndarray, w2: np.ndarray, alpha: np.ndarray, keep: np.ndarray
) -> tuple[np.ndarray, float]:
    """A plain numpy chain: complex64 throughout, np.fft, uniform_filter CA-CFAR (Doppler
    wraps, range shrinks at the edges: per-cell training counts), mean over the noise cells."""
    y = np.fft.fft(x * w2, axis=-1)
    y = np.fft.fft(y, axis=0)
    power = np.fft.fftshift((y.real**2 + y.imag**2).mean(axis=1), axes=0)
    gd, gr = GUARD
    td, tr = TRAIN
    modes = ("wrap", "constant")
    outer = ndi.uniform_filter(power, (2 * (gd + td) + 1, 2 * (gr + tr) + 1), mode=modes) * (
        (2 * (gd + td) + 1) * (2 * (gr + tr) + 1)
    )
    inner = ndi.uniform_filter(power, (2 * gd + 1, 2 * gr + 1), mode=modes) * ((2 * gd + 1) * (2 * gr + 1))
    mask = power > (outer - inner) * alpha
    return mask, float(10 * np.log10(power[keep].mean(dtype=np.float64)))


def _plain_alpha(corr: tuple) -> np.ndarray:
    """alpha / N per cell for the plain chain (same design P_fa and correlation as the chain)."""
    from radarlab.chain.cfar import training_counts, training_variance_factor

    counts = training_counts((N_CHIRPS, N_SAMPLES), (0, 1), GUARD, TRAIN, (True, False))
    factor = training_variance_factor(GUARD, TRAIN, corr)
    return (cfar_threshold_factor(counts / factor, PFA, n_looks=N_CHANNELS) / counts).astype(np.float32)


def naive_numpy(x: np.ndarray) -> tuple[np.ndarray, float]:
    """The deliberately naive version (labelled as such): complex128, CFAR as ~200 shifted copies."""
    w_r = np.hanning(N_SAMPLES + 1)[:-1]
    w_d = np.hanning(N_CHIRPS + 1)[:-1]
    y = np.fft.fft(x * w_r[None, None, :], axis=-1)
    y = np.fft.fft(y * w_d[:, None, None], axis=0)
    y /= np.sqrt(np.sum(w_r**2) * np.sum(w_d**2))
    power = np.fft.fftshift(np.mean(np.abs(y) ** 2, axis=1), axes=0)
    gd, gr = GUARD
    td, tr = TRAIN
    padded = np.pad(power, ((0, 0), (gr + tr, gr + tr)))
    ones = np.pad(np.ones_like(power), ((0, 0), (gr + tr, gr + tr)))
    total = np.zeros_like(power)
    count = np.zeros_like(power)
    for dd in range(-(gd + td), gd + td + 1):
        for dr in range(-(gr + tr), gr + tr + 1):
            if abs(dd) <= gd and abs(dr) <= gr:
                continue
            sl = slice(gr + tr + dr, gr + tr + dr + N_SAMPLES)
            total += np.roll(padded[:, sl], -dd, axis=0)
            count += ones[:, sl]
    alpha = cfar_threshold_factor(count, PFA, n_looks=N_CHANNELS)
    mask = power > alpha * total / count
    return mask, float(10 * np.log10(power[_noise_cells()].mean()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="rounds of the 1-frame comparison")
    parser.add_argument("--repeat-many", type=int, default=3, help="rounds of the 16-frame comparison")
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    x = make_cube(rng)
    w_r = scaled_window("hann", N_SAMPLES)
    w_d = scaled_window("hann", N_CHIRPS)
    w2 = (w_d[:, None, None] * w_r[None, None, :]).astype(np.float32)
    corr = map_cell_correlation(w_d, w_r, N_CHIRPS, N_SAMPLES, GUARD, TRAIN)
    alpha = _plain_alpha(corr)
    keep = _noise_cells()
    cfg = ChainConfig(guard=GUARD, train=TRAIN, pfa=PFA)
    one = adc_dataset(x[None], WF, radar="A", source="simulation", format="simulation")
    many = adc_dataset(
        np.repeat(x[None], N_MANY, axis=0), WF, radar="A", source="simulation", format="simulation"
    )

    mask_c, floor_c = blocks(x, w_r, w_d, corr)
    mask_p, floor_p = plain_numpy(x, w2, alpha, keep)
    tree = process(one, cfg)
    floor_proc = float(tree["maps"]["noise_floor_db"].values[0])
    agree = float(np.mean(mask_c == mask_p))

    res = round_robin(
        {
            "floor": lambda: floor_ffts(x, w2),
            "blocks": lambda: blocks(x, w_r, w_d, corr),
            "process": lambda: process(one, cfg),
            "plain": lambda: plain_numpy(x, w2, alpha, keep),
        },
        args.repeat,
    )
    naive = round_robin({"naive": lambda: naive_numpy(x)}, max(1, args.repeat // 5))["naive"]
    res_many = round_robin(
        {"floor": lambda: [floor_ffts(x, w2) for _ in range(N_MANY)], "process": lambda: process(many, cfg)},
        args.repeat_many,
    )
    t = {k: v[0] for k, v in res.items()}
    t_many = {k: v[0] / N_MANY for k, v in res_many.items()}
    print(
        f"Radar A frame {N_CHIRPS} chirps x {N_CHANNELS} channels x {N_SAMPLES} samples complex64; "
        f"best of {args.repeat} round-robin runs (16 frames: {args.repeat_many})"
    )
    for k in ("floor", "blocks", "process", "plain"):
        print(f"  {k:8s}: {t[k] * 1e3:8.2f} ms per frame")
    print(f"  naive   : {naive[0] * 1e3:8.2f} ms (labelled baseline only)")
    print(
        f"  16 frames: floor {t_many['floor'] * 1e3:.2f} ms, "
        f"process {t_many['process'] * 1e3:.2f} ms per frame"
    )
    print(
        f"  check: noise floor blocks {floor_c:.4f} / process {floor_proc:.4f} / "
        f"plain numpy {floor_p:.4f} dB; CFAR masks of blocks and plain numpy agree on "
        f"{agree * 100:.4f} % of cells"
    )
    emit(
        [
            Row("floor: windowed range + Doppler FFTs", t["floor"] * 1e3, "ms", None, "one frame, scipy.fft"),
            Row(
                "blocks / floor",
                t["blocks"] / t["floor"],
                "x",
                "<= 1.5",
                "range_doppler_block + ca_cfar + floor",
            ),
            Row("process() / floor, 1-frame dataset", t["process"] / t["floor"], "x", "<= 1.5"),
            Row(
                f"process() / floor, per frame of {N_MANY}",
                t_many["process"] / t_many["floor"],
                "x",
                "<= 1.5",
            ),
            Row(
                "plain numpy / process()",
                t["plain"] / t["process"],
                "x",
                "> 1",
                "complex64, uniform_filter CFAR",
            ),
            Row("plain numpy / blocks", t["plain"] / t["blocks"], "x", None),
            Row(
                "naive numpy / blocks",
                naive[0] / t["blocks"],
                "x",
                None,
                "labelled naive: complex128, shifted copies",
            ),
        ]
    )


if __name__ == "__main__":
    main()
