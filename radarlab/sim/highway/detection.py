"""The reference target's clean margin over the CA-CFAR threshold, and the CA-CFAR decision
at the few cells the study tests, with its per-shape constants cached (windows, FFT lengths,
training-variance factor: once per dwell shape and worker, not every dwell).

``margin = SNR_clean - 10 log10 alpha``: the target's post-processing SNR in a clean full dwell
of the host without mitigation (on its range bin, Hann windows) minus the interior CA-CFAR
threshold factor for the window's training cells, correlated by the windows. Units: dB, dBsm.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.fft

from radarlab.chain.cfar import cfar_threshold_factor, training_counts, training_variance_factor
from radarlab.chain.fft import scaled_window
from radarlab.chain.pipeline import map_cell_correlation
from radarlab.sim.highway.study import TARGETS, StudySettings, host_draw, make_host
from radarlab.sim.targets import PointTarget, target_power_w
from radarlab.waveform import Waveform

__all__ = ["cfar_constants", "cfar_hits", "clean_margin_db", "clean_snr_db", "target_rcs_dbsm"]


def _window_gain(n_samples: int, n_chirps: int) -> float:
    """Coherent processing gain of the Hann range and Doppler windows (noise-normalised)."""
    wr = scaled_window("hann", n_samples, scale="none").astype(float)
    wd = scaled_window("hann", n_chirps, scale="none").astype(float)
    return float(wr.sum() ** 2 / (wr**2).sum() * wd.sum() ** 2 / (wd**2).sum())


def clean_snr_db(
    host_type: str,
    waveform: Waveform | None = None,
    noise_figure_db: float = 14.0,
    rcs_dbsm: float | None = None,
) -> float:
    """Post-processing SNR of the reference target (``rcs_dbsm``, default :data:`TARGETS`) in a
    clean full dwell of ``waveform`` (default: drop 0's low-density host), on its range bin,
    Hann windows, dB."""
    if waveform is None:
        waveform = host_draw(0, "low", host_type, 0)[0]
    host = make_host(waveform, host_type, noise_figure_db=noise_figure_db)
    rng_m, rcs = TARGETS[host_type]
    p = target_power_w(host, PointTarget(rng_m, rcs if rcs_dbsm is None else rcs_dbsm))
    gain = _window_gain(waveform.n_samples, waveform.n_chirps)
    return float(10 * math.log10(p * gain / host.noise_power_w))


@functools.lru_cache(maxsize=64)
def cfar_constants(
    n_chirps: int, n_samples: int, guard: tuple[int, int], train: tuple[int, int], pfa: float
) -> tuple[np.ndarray, np.ndarray, int, int, float]:
    """Per-shape CA-CFAR constants of a dwell (computed once per shape and worker, not every
    dwell): the Hann windows, the FFT lengths, and the threshold factor of the interior window
    for the windows' correlated cells (``alpha`` of :func:`radarlab.chain.cfar.ca_cfar`)."""
    w_r = scaled_window("hann", n_samples)
    w_d = scaled_window("hann", n_chirps)
    n_range_fft = scipy.fft.next_fast_len(n_samples)
    n_doppler_fft = scipy.fft.next_fast_len(n_chirps)
    correlation = map_cell_correlation(w_d, w_r, n_doppler_fft, n_range_fft, guard, train)
    return w_r, w_d, n_range_fft, n_doppler_fft, training_variance_factor(guard, train, correlation)


@functools.lru_cache(maxsize=64)
def _cell_alpha(
    n_doppler: int, n_range: int, guard: tuple[int, int], train: tuple[int, int], pfa: float, factor: float
) -> tuple[np.ndarray, np.ndarray]:
    """Training-cell count and ``alpha / count`` of every range cell of a (Doppler, range) map
    (Doppler wraps, so they do not depend on the Doppler cell)."""
    counts = training_counts((n_doppler, n_range), (0, 1), guard, train, (True, False))[0]
    alpha = np.asarray(cfar_threshold_factor(counts / factor, pfa), dtype=float)
    return counts, alpha / counts


def cfar_hits(
    power: np.ndarray,
    doppler: int,
    range_bins: np.ndarray,
    guard: tuple[int, int],
    train: tuple[int, int],
    pfa: float,
    factor: float,
) -> np.ndarray:
    """bool per cell ``(doppler, range_bins[k])`` of a (Doppler, range) power map: does the 2-D
    CA-CFAR fire there? The same decision as :func:`radarlab.chain.cfar.ca_cfar` with
    ``axes=(-2, -1)`` (Doppler wraps, range shrinks at the edges) and training-variance factor
    ``factor``, evaluated at these cells only (the study needs three cells, not the map)."""
    n_d, n_r = power.shape
    _, scale = _cell_alpha(n_d, n_r, guard, train, pfa, factor)
    gd, gr = guard
    td, tr_ = train
    out = np.zeros(len(range_bins), dtype=bool)
    rows_outer = np.arange(doppler - gd - td, doppler + gd + td + 1) % n_d
    rows_inner = np.arange(doppler - gd, doppler + gd + 1) % n_d
    p64 = power.astype(np.float64, copy=False)
    for k, r in enumerate(np.asarray(range_bins, dtype=int)):
        lo_o, hi_o = max(r - gr - tr_, 0), min(r + gr + tr_, n_r - 1) + 1
        lo_i, hi_i = max(r - gr, 0), min(r + gr, n_r - 1) + 1
        total = p64[rows_outer, lo_o:hi_o].sum() - p64[rows_inner, lo_i:hi_i].sum()
        out[k] = p64[doppler, r] > max(total, 0.0) * scale[r]
    return out


def clean_margin_db(
    settings: StudySettings, scenario: str, host_type: str, drop: int, rcs_dbsm: float
) -> float:
    """The reference target's clean margin in drop ``drop``: its post-processing SNR in a full
    dwell of the host without mitigation minus the interior CA-CFAR threshold
    ``10 log10 alpha`` (training cells correlated by the windows), dB."""
    wf = host_draw(settings.root_seed, scenario, host_type, drop)[0]
    snr = clean_snr_db(host_type, wf, settings.noise_figure_db, rcs_dbsm)
    *_, factor = cfar_constants(wf.n_chirps, wf.n_samples, settings.guard, settings.train, settings.pfa)
    n_train = float(np.prod([2 * (g + t) + 1 for g, t in zip(settings.guard, settings.train)]))
    n_train -= float(np.prod([2 * g + 1 for g in settings.guard]))
    alpha = float(cfar_threshold_factor(n_train / factor, settings.pfa))
    return snr - 10 * math.log10(alpha)


def target_rcs_dbsm(settings: StudySettings, scenario: str, host_type: str, drop: int) -> tuple[float, float]:
    """(RCS in dBsm, clean margin in dB) of the reference target in drop ``drop``: the RCS of
    :data:`TARGETS`, or the RCS that gives ``settings.target_margin_db``."""
    built = TARGETS[host_type][1]
    margin = clean_margin_db(settings, scenario, host_type, drop, built)
    if settings.target_margin_db is None:
        return built, margin
    return built + settings.target_margin_db - margin, float(settings.target_margin_db)
