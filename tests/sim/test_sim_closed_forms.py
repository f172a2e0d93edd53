"""The simulator against closed forms: thermal floor, radar-equation SNR plus processing gain,
and the mean noise-floor rise of random layouts against 10 log10(1 + sum INR_i)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarlab.chain.noise import average_noise_floor_db
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.physics import BOLTZMANN_J_PER_K, T0_K, radar_received_power_w
from radarlab.sim.host import Host
from radarlab.sim.ifsim import Scene, simulate_adc
from radarlab.sim.interference import ReceivedInterferer, draw_timing
from radarlab.sim.rise import noise_floors_db, rise_by_step
from radarlab.sim.targets import PointTarget
from radarlab.waveform import RADAR_A, draw_waveform


@pytest.mark.parametrize("noise_figure_db, receive_gain_db", [(14.0, 0.0), (10.0, 30.0)])
def test_noise_only_floor_is_kt0f_fs_gain(noise_figure_db, receive_gain_db):
    host = Host(
        RADAR_A.replace(n_chirps=32), noise_figure_db=noise_figure_db, receive_gain_db=receive_gain_db
    )
    ds = simulate_adc(host, Scene(), n_frames=4, rng=np.random.default_rng(5))
    floors = process(ds, ChainConfig(detector="none"))["maps"]["noise_floor_db"].values
    expected = (
        10 * math.log10(BOLTZMANN_J_PER_K * T0_K * 10 ** (noise_figure_db / 10) * 25e6) + receive_gain_db
    )
    # about 1.3e4 cells of 4 looks per frame: the mean is good to ~0.02 dB
    assert average_noise_floor_db(floors) == pytest.approx(expected, abs=0.05)


def test_target_snr_is_radar_equation_plus_processing_gain():
    wf = RADAR_A.replace(n_chirps=64)
    host = Host(wf)
    bin_m = 3e8 * wf.sample_rate_hz / (2 * wf.slope_hz_per_s * wf.n_samples)
    r = 196 * 299_792_458.0 * wf.sample_rate_hz / (2 * wf.slope_hz_per_s * wf.n_samples)  # on a bin centre
    target = PointTarget(r, 10.0, 0.0, 0.0, "cr")
    ds = simulate_adc(host, Scene(targets=(target,)), n_frames=8, rng=np.random.default_rng(9))
    out = process(
        ds, ChainConfig(detector="none", range_window="rect", doppler_window="rect"), target_ranges_m=[r]
    )
    snr = average_noise_floor_db(out["maps"]["reference_snr_db"].values[:, 0])
    p_r = radar_received_power_w(0.01, 10**1.4, 10**1.4, wf.wavelength_m, 10.0, r)
    snr_in = 10 * math.log10(p_r / host.noise_power_w)
    gain = 10 * math.log10(wf.n_samples * wf.n_chirps)
    # the peak cell holds signal + noise: add the noise's share (~0.01 dB at 26 dB)
    expected = 10 * math.log10(10 ** ((snr_in + gain) / 10) + 1)
    assert 20 < expected < 32 and abs(bin_m - 0.3055) < 1e-3  # a 10 dBsm reflector at 59.9 m
    assert snr == pytest.approx(expected, abs=0.3)


def _random_layout(rng: np.random.Generator, n: int, host: Host) -> Scene:
    """n interferers of random types, powers and timing whose per-frame carriers land near the
    host's sweep (so that most frames are hit and the Monte Carlo error stays small)."""
    band = (76.80e9, 77.60e9)
    itfs = []
    for i in range(n):
        wf = draw_waveform(("LRR", "SRR", "SBZA")[i % 3], rng, carrier_hz=77.0e9)
        start, drift = draw_timing(wf, rng, drift_ppm_std=30.0)
        sweep = wf.sweep_bandwidth_hz
        itfs.append(
            ReceivedInterferer(
                wf,
                float(10 ** rng.uniform(-10.0, -9.0)) / n,
                start,
                drift,
                "per_frame",
                (band[0], max(band[1], band[0] + sweep)),
                azimuth_deg=float(rng.uniform(-30, 30)),
                id=i + 1,
            )
        )
    return Scene(interferers=tuple(itfs), activation=None, name=f"random-{n}")


@pytest.mark.parametrize("n, seed, n_frames", [(1, 1, 800), (5, 2, 600), (30, 3, 300)])
def test_mean_rise_equals_closed_form(n, seed, n_frames):
    host = Host(RADAR_A.replace(n_chirps=8, n_rx=1))
    scene = _random_layout(np.random.default_rng(seed), n, host)
    floor, base, active = noise_floors_db(
        host, scene, n_frames=n_frames, rng=np.random.default_rng(seed + 10), block_frames=200
    )
    assert np.all(active == n)
    (step,) = rise_by_step(host, scene, floor, base)
    # Monte Carlo standard error of the power-averaged rise, from the spread of frame powers
    ratio = 10 ** ((floor - base) / 10)
    se_db = 10 / math.log(10) * ratio.std(ddof=1) / math.sqrt(n_frames) / ratio.mean()
    closed = step["closed_form_rise_db"]
    print(f"{n} interferers: simulated {step['rise_db']:.2f} dB +- {se_db:.2f}, closed form {closed:.2f} dB")
    assert closed > 0.5
    assert abs(step["rise_db"] - closed) < 3 * se_db + 0.05, (step["rise_db"], closed, se_db)
    # averaging dB instead of power reads lower whenever frames differ
    assert step["rise_db_mean_of_db"] <= step["rise_db"] + 1e-9
