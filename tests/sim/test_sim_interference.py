"""Sparse dechirped interference against the dense reference, burst geometry, closed form."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.dense import synthesize_interference_dense
from radarlab.sim.host import Host, IFFilter
from radarlab.sim.interference import (
    ReceivedInterferer,
    draw_timing,
    expected_inr,
    frame_carriers_hz,
    interference_bursts,
    synthesize_interference,
)
from radarlab.waveform import RADAR_A, draw_waveform

HOST_WF = RADAR_A.replace(n_chirps=64)


def _random_layout(rng, n, *, band=(76.6e9, 77.8e9)):
    out = []
    for i in range(n):
        kind = ("LRR", "SRR", "SBZA")[i % 3]
        wf = draw_waveform(kind, rng, carrier_hz=rng.uniform(band[0], band[1] - 0.6e9))
        start, drift = draw_timing(wf, rng, drift_ppm_std=30.0)
        # start inside the host frame so that every interferer has chirps in it
        start = rng.uniform(-wf.frame_duration_s * 0.5, HOST_WF.frame_duration_s * 0.5)
        out.append(
            ReceivedInterferer(
                wf,
                float(10 ** rng.uniform(-9, -7)),
                start,
                drift,
                "per_frame",
                band,
                azimuth_deg=float(rng.uniform(-40, 40)),
                id=i,
            )
        )
    return out


def _rel_err(x, y):
    return float(np.linalg.norm(x - y) / np.linalg.norm(y))


@pytest.mark.parametrize("n", [1, 5, 30])
@pytest.mark.parametrize("shape", ["ideal", "butterworth"])
def test_sparse_equals_dense(n, shape, rng):
    host = Host(HOST_WF, if_filter=IFFilter(0.0, 25e6, shape=shape, order=3, floor_db=-70.0))
    for trial in range(3):
        its = _random_layout(rng, n)
        carriers = frame_carriers_hz(its, rng)
        frame_start = trial * HOST_WF.frame_period_s
        bursts = interference_bursts(host, its, frame_start_s=frame_start, carriers_hz=carriers)
        sparse = synthesize_interference(host, its, frame_start_s=frame_start, carriers_hz=carriers)
        dense = synthesize_interference_dense(host, its, frame_start_s=frame_start, carriers_hz=carriers)
        if not np.any(dense):
            assert len(bursts) == 0 and not np.any(sparse)
            continue
        assert _rel_err(sparse, dense) < 1e-5
        # the sparse path touched only in-band samples
        touched = int(np.count_nonzero(np.abs(dense[:, 0, :]) > 0))
        assert bursts.total_samples == touched if n == 1 else bursts.total_samples >= touched


def test_bursts_at_chirp_and_band_edges():
    """Constructed edge cases: an interferer chirp that begins/ends inside the ADC window and
    beats that enter/leave the band exactly at the window ends."""
    host = Host(HOST_WF)
    w = HOST_WF
    cases = []
    for tau in (-10e-6, -1e-9, 0.0, 3e-6, 18.0e-6, 18.87e-6):
        for f_off in (0.0, 25e6, -5e6, 1e6):
            wf = w.replace(
                slope_hz_per_s=20e12, carrier_hz=w.carrier_hz + f_off, n_chirps=64, pri_s=w.pri_s * 1.001
            )
            cases.append(ReceivedInterferer(wf, 1e-8, tau, 0.0, azimuth_deg=10.0))
    for itf in cases:
        sparse = synthesize_interference(host, [itf])
        dense = synthesize_interference_dense(host, [itf])
        if np.any(dense):
            assert _rel_err(sparse, dense) < 1e-5
        else:
            assert not np.any(sparse)


def test_burst_duration_and_position():
    """One interferer: the burst lasts B_LPF / |alpha_m| and sits where the beat crosses the band."""
    w = RADAR_A.replace(n_chirps=4)
    host = Host(w)
    alpha_m = -4e12  # host 26 MHz/us, interferer 30 MHz/us
    wf = w.replace(slope_hz_per_s=w.slope_hz_per_s - alpha_m, n_chirps=4, carrier_hz=w.carrier_hz - 40e6)
    x = synthesize_interference(host, [ReceivedInterferer(wf, 1e-8, 0.0)], channels=False)
    nz = np.flatnonzero(np.abs(x[0]) > 0)
    f_m = 40e6  # tau = 0: f_v - f_i
    u_enter = (25e6 - f_m) / alpha_m  # the beat falls through f_s at 3.75 us
    u_leave = (0.0 - f_m) / alpha_m  # and through 0 Hz at 10 us
    ts = 1 / w.sample_rate_hz
    assert nz[0] * ts == pytest.approx(u_enter, abs=ts)
    assert (nz[-1] + 1) * ts == pytest.approx(u_leave, abs=ts)
    assert (nz[-1] + 1 - nz[0]) * ts == pytest.approx(25e6 / abs(alpha_m), abs=1.01 * ts)
    assert np.all(np.abs(x[0, nz[0] : nz[-1] + 1]) > 0)  # one contiguous burst
    # 20 MHz above the host the beat starts at -20 MHz and falls: never in band, nothing synthesised
    wf_above = wf.replace(carrier_hz=w.carrier_hz + 20e6)
    assert not np.any(
        synthesize_interference(host, [ReceivedInterferer(wf_above, 1e-8, 0.0)], channels=False)
    )


def test_expected_inr_matches_physics_notes_form():
    """Ideal filter, sweep fully inside the host's: INR = P eta B_ov / (k T0 F B_i B_v)."""
    host = Host(RADAR_A)
    wf = RADAR_A.replace(
        slope_hz_per_s=10e12,
        chirp_duration_s=15e-6,
        pri_s=19e-6,
        n_chirps=400,
        frame_rate_hz=25.0,
        n_samples=375,
        carrier_hz=RADAR_A.carrier_hz + 100e6,
    )
    itf = ReceivedInterferer(wf, 1e-9)
    b_i = wf.sweep_bandwidth_hz
    b_v = RADAR_A.sweep_bandwidth_hz
    kt0f = host.noise_density_w_per_hz
    eta = 15e-6 * 400 * 25.0
    closed = 1e-9 * eta * b_i / (kt0f * b_i * b_v)  # B_ov = B_i: interferer sweep inside the host's
    assert expected_inr(host, itf) == pytest.approx(closed, rel=0.06)  # edge effect of width f_s


def test_clock_drift_walks_tau_and_channels_carry_the_steering_phase():
    """Same nominal PRI as the host, 50 ppm fast/slow clock: tau walks by PRI * drift per chirp;
    every RX channel sees the burst with the one-way phase of the interferer's azimuth."""
    w = RADAR_A.replace(n_chirps=64)
    host = Host(w)
    # f_m = -10 MHz + 30 MHz/us * 2 us = 50 MHz, falling at 4 MHz/us through the band
    wf = w.replace(slope_hz_per_s=30e12, carrier_hz=w.carrier_hz + 10e6, n_chirps=64)
    for drift in (50.0, -50.0):
        itf = ReceivedInterferer(wf, 1e-8, 2e-6, drift, azimuth_deg=25.0)
        b = interference_bursts(host, [itf])
        assert len(b) == w.n_chirps
        order = np.argsort(b.chirp)
        steps = np.diff(b.tau_s[order]) / np.diff(b.chirp[order])
        assert np.allclose(steps, w.pri_s * drift * 1e-6, rtol=1e-6, atol=1e-15)
    x = synthesize_interference(host, [itf])
    ch = x[:, :, :].reshape(w.n_chirps, w.n_rx, -1)
    k, n = np.argwhere(np.abs(ch[:, 0]) > 0)[0]
    ratio = ch[k, :, n] / ch[k, 0, n]
    assert np.allclose(ratio, host.rx_steering(25.0), atol=1e-9)
    assert np.allclose(np.angle(ratio[1]), -np.pi * np.sin(np.radians(25.0)), atol=1e-9)


def test_down_chirp_interferer_closed_form_and_sparse():
    """A down-chirping interferer: the closed form integrates its sweep below its ramp start, and
    the sparse synthesis still equals the dense one."""
    host = Host(HOST_WF)
    up = HOST_WF.replace(
        slope_hz_per_s=10e12,
        chirp_duration_s=15e-6,
        pri_s=19e-6,
        n_chirps=64,
        n_samples=375,
        carrier_hz=77.0e9,
    )
    down = up.replace(slope_hz_per_s=-10e12, carrier_hz=77.0e9 + up.sweep_bandwidth_hz)  # same RF span
    inr_up = expected_inr(host, ReceivedInterferer(up, 1e-9))
    inr_down = expected_inr(host, ReceivedInterferer(down, 1e-9))
    assert inr_up > 0 and inr_down == pytest.approx(inr_up, rel=1e-9)
    itf = ReceivedInterferer(down, 1e-8, 1e-6, 10.0)
    sparse = synthesize_interference(host, [itf])
    dense = synthesize_interference_dense(host, [itf])
    assert np.any(dense) and _rel_err(sparse, dense) < 1e-5
