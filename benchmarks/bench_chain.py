"""Benchmark of the processing chain on one Radar A frame (512 chirps x 472 samples x 16
channels, complex64): window, range FFT, Doppler FFT, non-coherent integration, 2-D CA-CFAR
and noise floor.

Reports, measured in the same run (median of repeated runs after a warm-up):

* ``chain``: :func:`radarlab.chain.pipeline.range_doppler_block` + 2-D :func:`ca_cfar` +
  :func:`noise_floor_db` (what :func:`radarlab.chain.pipeline.process` does per frame);
* ``floor``: the two bare ``scipy.fft.fft`` calls (range over samples, Doppler over chirps,
  ``workers=-1``) on the same cube - nothing can be faster than this;
* ``baseline``: a straightforward numpy version (``np.fft``, float64 windows, ``np.abs(x)**2``,
  CA-CFAR as a naive sum of shifted copies of the map, one per training-window offset).

Targets: chain / floor <= 1.5 and baseline / chain >= 5.

Run: ``python benchmarks/bench_chain.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import scipy.fft
import xarray as xr

from radarlab.chain.cfar import ca_cfar, cfar_threshold_factor
from radarlab.chain.fft import scaled_window
from radarlab.chain.noise import noise_floor_db
from radarlab.chain.pipeline import range_doppler_block
from radarlab.waveform import RADAR_A

N_CHIRPS, N_CHANNELS, N_SAMPLES = 512, 16, 472
GUARD, TRAIN, PFA = (2, 2), (4, 8), 1e-4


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


def chain(x: np.ndarray, w_r: np.ndarray, w_d: np.ndarray) -> tuple[np.ndarray, float]:
    _, power = range_doppler_block(
        x[None], w_r, w_d, range_n_fft=N_SAMPLES, doppler_n_fft=N_CHIRPS, n_range=N_SAMPLES
    )
    mask, _ = ca_cfar(power[0], guard=GUARD, train=TRAIN, pfa=PFA, axes=(-2, -1), n_looks=N_CHANNELS)
    rd = xr.DataArray(power[0], dims=("doppler", "range"), attrs={"units": "1", "n_looks": N_CHANNELS})
    floor = float(noise_floor_db(rd).values)
    return mask, floor


def bare_ffts(x: np.ndarray) -> np.ndarray:
    y = scipy.fft.fft(x, axis=-1, workers=-1)
    return scipy.fft.fft(y, axis=0, workers=-1)


def baseline(x: np.ndarray) -> tuple[np.ndarray, float]:
    w_r = np.hanning(N_SAMPLES + 1)[:-1]
    w_d = np.hanning(N_CHIRPS + 1)[:-1]
    y = np.fft.fft(x * w_r[None, None, :], axis=-1)
    y = np.fft.fft(y * w_d[:, None, None], axis=0)
    y /= np.sqrt(np.sum(w_r**2) * np.sum(w_d**2))
    power = np.fft.fftshift(np.mean(np.abs(y) ** 2, axis=1), axes=0)
    # CA-CFAR: sum of shifted copies (wrap along Doppler, zero outside the range axis)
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
    n_edge = int(np.ceil(0.05 * N_SAMPLES))
    keep = np.ones(power.shape, bool)
    keep[[-1, 0, 1], :] = False  # zero Doppler +-1 (after fftshift: rows n/2-1..n/2+1)
    keep = np.roll(keep, N_CHIRPS // 2, axis=0)
    keep[:, :n_edge] = False
    keep[:, N_SAMPLES - n_edge :] = False
    floor = float(10 * np.log10(power[keep].mean()))
    return mask, floor


def timeit(funcs: dict[str, Callable[[], object]], repeat: int) -> dict[str, tuple[float, float]]:
    """(best, median) seconds of each function, run round-robin so that load from other
    processes on a shared machine hits all of them alike."""
    for func in funcs.values():
        func()
    times: dict[str, list[float]] = {k: [] for k in funcs}
    for i in range(repeat):
        for key, func in funcs.items():
            if key == "baseline" and i % 4:
                continue
            t0 = time.perf_counter()
            func()
            times[key].append(time.perf_counter() - t0)
    return {k: (min(v), statistics.median(v)) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=40)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    x = make_cube(rng)
    w_r = scaled_window("hann", N_SAMPLES)
    w_d = scaled_window("hann", N_CHIRPS)
    mask_c, floor_c = chain(x, w_r, w_d)
    mask_b, floor_b = baseline(x)
    agree = float(np.mean(mask_c == mask_b))
    res = timeit(
        {"floor": lambda: bare_ffts(x), "chain": lambda: chain(x, w_r, w_d), "baseline": lambda: baseline(x)},
        args.repeat,
    )
    (t_floor, m_floor), (t_chain, m_chain), (t_base, m_base) = res["floor"], res["chain"], res["baseline"]
    print(
        f"Radar A frame {N_CHIRPS} chirps x {N_SAMPLES} samples x {N_CHANNELS} channels complex64 "
        f"({RADAR_A.name}); best (median) of {args.repeat} round-robin runs"
    )
    print(f"  bare scipy.fft x2 (floor) : {t_floor * 1e3:8.2f} ms ({m_floor * 1e3:.2f})")
    print(f"  chain                     : {t_chain * 1e3:8.2f} ms ({m_chain * 1e3:.2f})")
    print(f"  straightforward numpy     : {t_base * 1e3:8.2f} ms ({m_base * 1e3:.2f})")
    print(
        f"  chain / floor             : {t_chain / t_floor:6.2f}x ({m_chain / m_floor:.2f})   (target <= 1.5)"
    )
    print(f"  baseline / chain          : {t_base / t_chain:6.2f}x ({m_base / m_chain:.2f})   (target >= 5)")
    print(
        f"  check: noise floor chain {floor_c:.4f} dB vs baseline {floor_b:.4f} dB; "
        f"CFAR masks agree on {agree * 100:.4f} % of cells ({int(mask_c.sum())} vs {int(mask_b.sum())} hits)"
    )


if __name__ == "__main__":
    main()
