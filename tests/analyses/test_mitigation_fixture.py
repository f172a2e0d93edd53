"""Burst detection against strong echoes with receiver impairments and few chirps: the bundled
``anechoic-radar-a`` session (16 chirps x 1 RX, a 10 dBsm reflector at 3.5 m about 28 dB above
the noise per sample, phase noise, I/Q imbalance, lost packets), and hand-made frames of a
phase-noisy, amplitude-jittered tone with and without a burst on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ingest
from analyses.mitigation_eval import mitigation_frames, mitigation_steps
from radarlab.chain import bursts
from radarlab.chain.mitigation import MITIGATIONS

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "anechoic-radar-a"


@pytest.fixture(scope="module")
def fixture_eval():
    from ingest.manifest import load_session

    session = load_session(FIXTURE)
    ds = ingest.open_recording(FIXTURE).load()
    frames = mitigation_frames(ds, target_ranges_m=[t.range_m for t in session.targets], frames_per_block=150)
    return ds, frames, mitigation_steps(frames)


def test_fixture_interference_free_frames_are_left_alone(fixture_eval):
    ds, frames, steps = fixture_eval
    clean = frames["active_interferers"].values == 0
    assert clean.sum() == 150
    # every frame without interference: (almost) nothing marked
    hit = frames["hit_fraction"].values[clean]
    print("hit fraction of the clean frames: max", float(hit.max()))
    assert np.all(hit < 0.01)
    rise0 = steps["noise_rise_db"].sel(step=0)
    print("clean-step floor change (dB):", {m: round(float(rise0.sel(mitigation=m)), 3) for m in MITIGATIONS})
    for m in MITIGATIONS:
        assert abs(float(rise0.sel(mitigation=m))) < 0.5
        # frame by frame as well, against the same frame unmitigated
        nf = frames["noise_floor_db"].isel(frame=np.flatnonzero(clean))
        assert np.all(np.abs(nf.sel(mitigation=m) - nf.sel(mitigation="none")) < 0.5)


def test_fixture_rise_at_30_interferers_still_drops(fixture_eval):
    _, _, steps = fixture_eval
    last = int(np.flatnonzero(steps["n_active"].values == 30)[0])
    rise = steps["noise_rise_db"].isel(step=last)
    red = steps["rise_reduction_db"].isel(step=last)
    print(
        "rise at 30 interferers (dB):",
        {m: round(float(rise.sel(mitigation=m)), 2) for m in rise.mitigation.values},
    )
    print("rise reduction (dB):", {m: round(float(red.sel(mitigation=m)), 2) for m in MITIGATIONS})
    # measured: unmitigated 7.5 dB; zero / taper / ar reduce it by 7.1 / 7.3 / 7.5 dB
    assert float(rise.sel(mitigation="none")) > 5.0
    for m in MITIGATIONS:
        assert float(red.sel(mitigation=m)) > 4.0
    # the reflector's range bin does not move
    pk = steps["peak_range_m"].isel(target=0)
    assert np.all(pk == pk.sel(mitigation="none").isel(step=0))


def test_fixture_lost_packets_are_not_bursts(fixture_eval):
    ds, _, _ = fixture_eval
    x = ds["adc"].values
    lost = bursts.lost_samples(x)
    # three lost DCA1000 packets: whole and partial chirps zero-filled
    assert lost.sum() > 472
    hit = bursts.detect_bursts_block(x)
    assert not np.any(hit & lost)


def _tone_frames(
    rng: np.random.Generator, snr_db: float, phase_noise: float, *, n_frames: int = 8, n_chirps: int = 16
):
    """A strong tone per chirp with a Wiener phase (``phase_noise`` rad per sqrt sample; the
    fixture has 2e-3), 2 % chirp-to-chirp amplitude jitter and unit-power noise; 1 channel."""
    n_s = 472
    shape = (n_frames, n_chirps, 1, n_s)
    t = np.arange(n_s)
    phase = np.cumsum(rng.standard_normal(shape) * phase_noise, axis=-1)
    amp = 10 ** (snr_db / 20) * (1 + 0.02 * rng.standard_normal((*shape[:3], 1)))
    start = rng.uniform(0, 2 * np.pi, (n_frames, 1, 1, 1))
    noise = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)
    return amp * np.exp(1j * (2 * np.pi * 0.024 * t + phase + start)) + noise


def test_phase_noisy_strong_echo_is_not_a_burst(rng):
    # 50 dB above the noise per sample, five times the fixture's phase noise
    x = _tone_frames(rng, 50.0, 1e-2).astype(np.complex64)
    # the bare slow-time residual marks the echo (this is the defect the notch removes)
    assert float(bursts.detect_bursts_block(x, feature="residual").mean()) > 0.005
    assert float(bursts.detect_bursts_block(x).mean()) < 1e-3


def test_burst_across_a_phase_noisy_strong_echo_is_found(rng):
    # 40 dB echo with the fixture's phase noise; the burst sweeps across the echo's frequency
    x = _tone_frames(rng, 40.0, 2e-3)
    assert float(bursts.detect_bursts_block(x.astype(np.complex64)).mean()) < 1e-3
    # a dechirped interference burst, 20 dB above the noise, on chirp 5 of frame 2
    n = np.arange(80)
    burst = 10.0 * np.exp(1j * 2 * np.pi * (-0.2 * n + 0.5 * 0.005 * n**2))
    x[2, 5, 0, 200:280] += burst
    hit = bursts.detect_bursts_block(x.astype(np.complex64))
    assert hit[2, 5, 0, 200:280].mean() > 0.9
    others = np.ones(hit.shape, bool)
    others[2, 5, 0, 190:290] = False
    assert hit[others].mean() < 1e-3


def test_notch_removes_tonal_bins_only():
    n_s = 256
    t = np.arange(n_s)
    rng = np.random.default_rng(3)
    shape = (1, 16, 1, n_s)
    noise = ((rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)).astype(np.complex64)
    tone = (100.0 * np.exp(2j * np.pi * 20 * t / n_s)).astype(np.complex64)  # on bin 20 exactly
    out = bursts.notch_tones(noise + tone, notch_db=6.0, notch_guard=1)
    spec_out = np.fft.fft(out, axis=-1)
    np.testing.assert_allclose(spec_out[..., 19:22], 0, atol=1e-2)
    keep = np.r_[0:19, 22:n_s]
    spec_in = np.fft.fft(noise, axis=-1)
    np.testing.assert_allclose(spec_out[..., keep], spec_in[..., keep], rtol=1e-3, atol=1e-3)
    # noise alone: nothing is tonal, returned unchanged
    assert bursts.notch_tones(noise) is noise


def test_lost_samples_known_answer():
    x = np.ones((1, 2, 2, 12), np.complex64)
    x[0, 0, :, 2:6] = 0  # 4 zeros on both channels: lost
    x[0, 1, :, 3:6] = 0  # 3 zeros: live samples can be zero that often
    x[0, 1, 0, 8:12] = 0  # zero on one channel only
    lost = bursts.lost_samples(x)
    assert lost.shape == (1, 2, 1, 12)
    expect = np.zeros((1, 2, 1, 12), bool)
    expect[0, 0, 0, 2:6] = True
    np.testing.assert_array_equal(lost, expect)


def test_leave_one_out_residual_against_brute_force(rng):
    x = (rng.standard_normal((2, 16, 2, 30)) + 1j * rng.standard_normal((2, 16, 2, 30))).astype(np.complex64)
    expect = np.empty_like(x)
    for c in range(16):
        others = np.delete(x, c, axis=1)  # 15 chirps: the median is the 8th smallest
        centre = np.sort(others.real, axis=1)[:, 7] + 1j * np.sort(others.imag, axis=1)[:, 7]
        expect[:, c] = x[:, c] - centre
    np.testing.assert_array_equal(bursts.slow_time_residual(x), expect)
    # a static echo cancels exactly, however strong
    static = x + np.complex64(1e4 + 2e4j)
    np.testing.assert_allclose(bursts.slow_time_residual(static), expect, atol=5e-3)


def test_burst_in_every_chirp_is_found_through_the_fast_time_rescue(rng):
    # an interferer in step with the host: the same burst in all 16 chirps (random phases),
    # so the slow-time level at its samples is the burst itself
    shape = (2, 16, 1, 472)
    x = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)
    n = np.arange(40)
    burst = 30.0 * np.exp(1j * 2 * np.pi * (-0.1 * n + 0.5 * 0.005 * n**2))
    x[1, :, 0, 250:290] += burst * np.exp(1j * rng.uniform(0, 2 * np.pi, (16, 1)))
    x = x.astype(np.complex64)
    # (the bare residual: a burst repeated in most chirps has a steady spectrum, which the
    # notch would take for an echo -- a documented limit)
    assert (
        bursts.detect_bursts_block(x, feature="residual", reference="slow_time")[1, :, 0, 250:290].mean()
        < 0.2
    )
    hit = bursts.detect_bursts_block(x, feature="residual")
    assert hit[1, :, 0, 250:290].mean() > 0.95
    assert hit[0].mean() < 1e-3  # the frame without it stays clean


def test_field_session_in_step_interferers_are_mitigated():
    from ingest.manifest import load_session

    path = FIXTURE.parent / "field-radar-a"
    session = load_session(path)
    ds = ingest.open_recording(path)
    frames = np.flatnonzero(np.isin(ds["active_interferers"].values, (0, 15)))
    out = mitigation_steps(
        mitigation_frames(
            ds, target_ranges_m=[t.range_m for t in session.targets], frames=frames, frames_per_block=45
        )
    )
    rise = out["noise_rise_db"].sel(step=1)
    print(
        "field-radar-a rise at 15 interferers (dB):",
        {m: round(float(rise.sel(mitigation=m)), 2) for m in rise.mitigation.values},
    )
    # measured: 4.5 dB unmitigated (the typical hardware set: at 9 interferers nothing overlaps)
    assert float(rise.sel(mitigation="none")) > 3.0
    for m in MITIGATIONS:
        assert abs(float(rise.sel(mitigation=m))) < 1.0
        assert abs(float(out["noise_rise_db"].sel(step=0, mitigation=m))) < 0.5
