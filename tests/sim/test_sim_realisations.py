"""Interferers are radars: a stated carrier is used as stated, a fixed carrier hits the same
chirps frame after frame, clock drift slides them at its rate, a stepped-FM host keeps its
range bins and dechirps every chirp against its own carrier, and a hand-written session's
simulated rise equals its closed form.

Known answers are computed without randomness; Monte Carlo assertions are at least three
standard errors wide."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from radarlab.session import ActivationStep, Interferer, Receiver, Session, Target
from radarlab.sim.host import Host
from radarlab.sim.interference import ReceivedInterferer, frame_carriers_hz, interference_bursts
from radarlab.sim.rise import realisation_rises
from radarlab.sim.scenes import build_scene, draw_realisations, host_of
from radarlab.sim.targets import PointTarget, synthesize_targets
from radarlab.waveform import RADAR_A, Waveform

HOST_WF = RADAR_A.replace(n_chirps=64, n_rx=1)


def _cw_like(host_wf: Waveform, carrier_hz: float, n_chirps: int) -> Waveform:
    """An interferer ramping almost all the time with a nearly flat ramp at ``carrier_hz``: the
    host's sweep crosses it once per chirp, so every host chirp it overlaps in time is hit."""
    return Waveform(
        carrier_hz=carrier_hz,
        slope_hz_per_s=1e9,
        sample_rate_hz=host_wf.sample_rate_hz,
        n_samples=600,
        chirp_duration_s=26e-6,
        pri_s=host_wf.pri_s,
        n_chirps=n_chirps,
        frame_rate_hz=host_wf.frame_rate_hz,
        name="cw-like",
    )


def _hit_chirps(host: Host, itf: ReceivedInterferer, frame: int) -> np.ndarray:
    bursts = interference_bursts(host, [itf], frame_start_s=host.frame_start_s(frame))
    return np.unique(bursts.chirp)


def test_fixed_carrier_without_drift_hits_the_same_chirps_every_frame():
    host = Host(HOST_WF)
    wf = _cw_like(HOST_WF, HOST_WF.carrier_hz + 200e6, n_chirps=16)
    itf = ReceivedInterferer(wf, 1e-9, start_s=10.3 * HOST_WF.pri_s, drift_ppm=0.0)
    hits = [_hit_chirps(host, itf, f) for f in range(12)]
    assert hits[0].size >= 12  # the 16-chirp block overlaps the host frame
    for h in hits[1:]:
        assert np.array_equal(h, hits[0])
    # the carrier is the one stated, every frame, with no option
    assert frame_carriers_hz([itf], np.random.default_rng(0))[0] == wf.carrier_hz


def test_clock_drift_slides_the_hit_chirps_at_the_drift_rate():
    host = Host(HOST_WF)
    wf = _cw_like(HOST_WF, HOST_WF.carrier_hz + 200e6, n_chirps=16)
    drift_ppm = 200.0
    itf = ReceivedInterferer(wf, 1e-9, start_s=10.3 * HOST_WF.pri_s, drift_ppm=drift_ppm)
    # the interferer's frame lasts drift * T_frame longer than the host's: its chirps arrive
    # that much later every frame, i.e. drift * T_frame / PRI host chirps later
    chirps_per_frame = drift_ppm * 1e-6 * HOST_WF.frame_period_s / HOST_WF.pri_s
    first = np.array([_hit_chirps(host, itf, f)[0] for f in range(20)])
    expected = first[0] + chirps_per_frame * np.arange(20)
    assert np.all(np.abs(first - expected) <= 1.0), (first, expected)
    assert first[-1] - first[0] >= 8  # it moved by about 9.3 chirps


def test_stepped_fm_keeps_a_stationary_tone_in_its_range_bin():
    plain = Host(HOST_WF)
    stepped = replace(plain, carrier_step_hz=5e6, n_carrier_steps=0)
    tgt = PointTarget(40.0, 10.0)
    x_plain = synthesize_targets(plain, [tgt])[:, 0, :]
    x_step = synthesize_targets(stepped, [tgt])[:, 0, :]
    bins_plain = np.argmax(np.abs(np.fft.fft(x_plain, axis=1)), axis=1)
    bins_step = np.argmax(np.abs(np.fft.fft(x_step, axis=1)), axis=1)
    assert np.all(bins_step == bins_plain) and np.unique(bins_plain).size == 1
    # the per-chirp phase follows the carrier: it steps by 2 pi * step * 2R/c per chirp
    dphi = np.angle(x_step[1:, 0] * np.conj(x_step[:-1, 0]))
    expected = 2 * np.pi * 5e6 * 2 * 40.0 / 299_792_458.0
    assert np.allclose(np.angle(np.exp(1j * (dphi - expected))), 0.0, atol=1e-6)


def test_stepped_fm_interference_follows_each_chirps_carrier():
    step_hz = 20e6
    host = Host(HOST_WF, carrier_step_hz=step_hz)
    f_x = HOST_WF.carrier_hz + 700e6
    wf = _cw_like(HOST_WF, f_x, n_chirps=80)
    itf = ReceivedInterferer(wf, 1e-9, start_s=-2e-6)  # ramping over every host ADC window
    hits = set(_hit_chirps(host, itf, 0).tolist())
    # predicted from each chirp's own sweep: some sample's beat f_k + alpha u - f_x in [0, f_s)
    u = host.fast_time_s()
    beat = host.chirp_carriers_hz()[:, None] + HOST_WF.slope_hz_per_s * u[None, :] - f_x
    predicted = set(np.flatnonzero(((beat >= 0) & (beat < HOST_WF.sample_rate_hz)).any(axis=1)).tolist())
    assert hits == predicted and 15 <= len(hits) <= 30
    # the same interferer never reaches the unstepped host, whose sweep ends below f_x
    assert _hit_chirps(Host(HOST_WF), itf, 0).size == 0


def _hand_written_session() -> Session:
    """Radar A (64 chirps, 1 RX) and six interferers whose stated ramps overlap its sweep."""
    itfs = []
    for k in range(6):
        table = {
            "carrier_hz": 76.95e9 + 40e6 * k,
            "slope_hz_per_s": (9.0 + 0.5 * k) * 1e12,
            "chirp_duration_s": 15e-6,
            "pri_s": 19e-6 + 0.2e-6 * k,
            "n_chirps": 256,
            "frame_rate_hz": 25.0 + k,
        }
        itfs.append(
            Interferer(id=k + 1, range_m=20.0, azimuth_deg=-10.0 + 4 * k, erp_dbm=14.0, waveform=table)
        )
    return Session(
        name="hand-written",
        environment="field",
        radar="A",
        waveform=HOST_WF,
        receiver=Receiver(),
        targets=(Target("cr", 10.0, 30.0),),
        interferers=tuple(itfs),
        activation=(ActivationStep((), start_frame=0), ActivationStep(tuple(range(1, 7)), start_frame=4)),
    )


def test_hand_written_session_rise_equals_its_closed_form_with_carriers_as_stated():
    session = _hand_written_session()
    scenes = draw_realisations(session, 11, 32)
    stated = [76.95e9 + 40e6 * k for k in range(6)]
    for scene in scenes:
        assert [itf.waveform.carrier_hz for itf in scene.interferers] == stated
        assert {itf.carrier_policy for itf in scene.interferers} == {"fixed"}
    plan = [frozenset(), frozenset(range(1, 7))]
    out = realisation_rises(host_of(session), scenes, plan, frames_per_step=6, seed=5)
    step = out["steps"][1]
    # one hardware (carriers stated): the power mean over its frames is the long-recording rise
    sim, se, closed = step["pooled_rise_db"], step["pooled_se_db"], step["pooled_closed_form_db"]
    print(f"simulated {sim:.2f} +- {se:.2f} dB, closed form {closed:.2f} dB")
    assert closed > 5.0 and closed == pytest.approx(step["closed_form_db"], abs=1e-9)
    assert 3 * se < 1.0
    assert abs(sim - closed) < 1.0
    assert out["steps"][0]["rise_db"] == 0.0


def test_hopping_is_asked_for_and_redraws_the_ramp_start_on_77_81_ghz():
    session = _hand_written_session()
    hopping = replace(session, simulation={"carrier_policy": "hopping"})
    scene = build_scene(hopping, np.random.default_rng(1))
    assert {itf.carrier_policy for itf in scene.interferers} == {"hopping"}
    rng = np.random.default_rng(2)
    draws = np.array([frame_carriers_hz(scene.interferers, rng) for _ in range(400)])
    assert draws.min() >= 76.95e9 and draws.max() <= 81e9
    # uniform on [stated-or-77 GHz, 81 GHz]: the top tenth of the band is reached
    assert (draws > 80.6e9).mean() == pytest.approx(0.1, abs=0.04)
    assert math.isclose(scene.interferers[0].carrier_band_hz[1], 81e9)
