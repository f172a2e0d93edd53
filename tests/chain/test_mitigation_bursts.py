"""Burst detection and characterisation (radarlab.chain.bursts): known answers on hand-made
masks and noise, then precision / recall and slope estimates against the simulator's truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis.extra import numpy as hnp

from analyses.mitigation_eval import detection_scores
from radarlab.chain import bursts
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.waveform import RADAR_A
from tests._mitigation_sim import scene, simulate, small_host, usrr_interferers

SLOPES = (28e12, 30.5e12, 32e12)


@pytest.fixture(scope="module")
def session():
    host = small_host(128)
    sc = scene(usrr_interferers(host, SLOPES, inr_db=30.0), clean_frames=1)
    ds, truth = simulate(host, sc, n_frames=10, seed=3)
    return host, sc, ds, truth


def test_runs_round_trip_and_known_runs():
    m = np.zeros((2, 12), bool)
    m[0, 2:5] = True
    m[0, 7:8] = True
    m[1, 9:12] = True
    row, start, stop = bursts.burst_runs(m)
    assert row.tolist() == [0, 0, 1]
    assert start.tolist() == [2, 7, 9]
    assert stop.tolist() == [5, 8, 12]
    np.testing.assert_array_equal(bursts.mask_from_runs(row, start, stop, m.shape), m)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(bool, hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=12)))
def test_runs_round_trip_property(m):
    row, start, stop = bursts.burst_runs(m)
    assert np.all(stop > start)
    np.testing.assert_array_equal(bursts.mask_from_runs(row, start, stop, m.shape), m)


def test_clean_runs_fills_gaps_drops_short_runs_and_guards():
    m = np.zeros((1, 30), bool)
    m[0, 3:6] = True  # joined to the next run through a gap of 2
    m[0, 8:10] = True
    m[0, 20:21] = True  # a single sample: dropped by min_length=2
    out = bursts._clean_runs(m, max_gap=2, min_length=2, guard=1)
    expect = np.zeros((1, 30), bool)
    expect[0, 2:11] = True
    np.testing.assert_array_equal(out, expect)


def test_threshold_factor_known_answer():
    # one channel: exponential power, median = ln 2, upper quantile = -ln(pfa)
    assert bursts.threshold_factor(1, 1e-3) == pytest.approx(-math.log(1e-3) / math.log(2.0), rel=1e-9)
    with pytest.raises(InputError, match="pfa"):
        bursts.threshold_factor(1, 1.5)


@pytest.mark.parametrize("n_chirps", [16, 256])
@pytest.mark.parametrize("feature", bursts.FEATURES)
def test_false_alarm_rate_in_noise_matches_pfa(feature, n_chirps, rng):
    wf = RADAR_A.replace(n_chirps=n_chirps)
    n_frames = 4096 // n_chirps
    shape = (n_frames, n_chirps, 1, wf.n_samples)
    x = ((rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)).astype(np.complex64)
    ds = adc_dataset(x, wf, frame=np.arange(n_frames), source="simulation")
    pfa = 1e-2
    hit = bursts.detect_bursts(
        ds, feature=feature, pfa=pfa, share_channels=False, max_gap=0, min_length=1, guard=0
    )
    rate = float(hit.mean())
    # 1.9 M samples: binomial sd of the rate 7e-5; the threshold solves the order-statistic
    # law for this many chirps (with the median rule alone 16 chirps would give 0.044)
    assert rate == pytest.approx(pfa, rel=0.15)


def test_order_statistic_threshold_known_answer():
    # 3 chirps, 1 channel: the level is the 2nd smallest power; a power above T times it has
    # the smaller of the other two as level, so pfa = 2/(2+T) * 1/(1+T)
    pfa = 1e-2
    expect = (-3.0 + math.sqrt(1.0 + 8.0 / pfa)) / 2.0
    assert bursts.threshold_factor(1, pfa, 3) == pytest.approx(expect, rel=1e-8)
    # more channels: the numerical law; 4 Gamma(4) chirp-powers in a million draws
    rng = np.random.default_rng(5)
    p = rng.gamma(4.0, size=(400_000, 16))
    t4 = bursts.threshold_factor(4, pfa, 16)
    level = np.partition(p, 8, axis=1)[:, 8]
    assert float(np.mean(p[:, 0] > t4 * level)) == pytest.approx(pfa, rel=0.05)
    with pytest.raises(InputError, match="at least 3"):
        bursts.threshold_factor(1, pfa, 2)


def test_unknown_detector_options_are_input_errors(session):
    _, _, ds, _ = session
    with pytest.raises(InputError, match="notch, residual, magnitude, diff"):
        bursts.detect_bursts(ds, feature="nope")
    with pytest.raises(InputError, match="unknown burst-detection parameter"):
        bursts.detect_bursts(ds, threshold=3)
    with pytest.raises(InputError, match="dims"):
        bursts.detect_bursts(ds["adc"].transpose("frame", "chirp", "sample", "channel"))


def test_detection_precision_recall_against_simulator_truth(session):
    _, _, ds, truth = session
    hit = bursts.detect_bursts(ds)
    assert hit.dims == ds["adc"].dims and hit.dtype == bool
    # the interference-free first frame is (almost) untouched
    assert float(hit.isel(frame=0).mean()) < 1e-3
    scores = detection_scores(hit, truth)
    print("burst detection at INR 30 dB:", {k: round(float(scores[k]), 4) for k in scores.data_vars})
    assert int(scores["n_true"]) > 2000 and int(scores["n_true_bursts"]) > 20
    assert float(scores["precision"]) >= 0.9
    assert float(scores["recall"]) >= 0.9
    assert float(scores["burst_recall"]) >= 0.9


def test_lazy_input_gives_the_same_mask(session):
    _, _, ds, _ = session
    eager = bursts.detect_bursts(ds)
    lazy = bursts.detect_bursts(ds.chunk({"frame": 2, "chirp": 64}))
    assert lazy.chunks is not None
    xr.testing.assert_equal(lazy.compute(), eager)
    # the mask rides along in the dataset, which stays a valid ADC dataset
    from radarlab.datasets import validate_adc

    with_mask = bursts.add_burst_mask(ds)
    validate_adc(with_mask)
    xr.testing.assert_equal(with_mask["burst_mask"], eager)


def test_estimated_slopes_match_the_simulated_interferers(session):
    host, sc, ds, _ = session
    found = bursts.find_interferers(ds)
    est = found["interferer_slope_hz_per_s"].values
    true = np.array([itf.waveform.slope_hz_per_s for itf in sc.interferers])
    print("estimated slopes (MHz/us):", np.round(est / 1e12, 4), "true:", true / 1e12)
    # every estimate is one of the simulated slopes within 0.02 MHz/us, one per interferer
    err = np.abs(est[:, None] - true[None, :])
    assert np.all(err.min(axis=1) < 0.02e12)
    assert len(set(err.argmin(axis=1).tolist())) == len(est)
    assert found.attrs["n_interferers"] == len(est) >= 2
    # alpha_m = alpha_v - alpha_i on the per-burst rows too
    assigned = found["interferer_of_burst"].values >= 0
    a_m = found["alpha_m_hz_per_s"].values[assigned]
    s = found["slope_hz_per_s"].values[assigned]
    np.testing.assert_allclose(a_m + s, host.waveform.slope_hz_per_s)


def test_clustering_known_answer():
    slopes = np.array([28.0, 28.001, 27.999, 30.0, 30.002, 30.001, 35.0]) * 1e12
    n = slopes.size
    table = xr.Dataset(
        {
            "slope_hz_per_s": ("burst", slopes),
            "power_db": ("burst", np.zeros(n)),
            "length": ("burst", np.full(n, 50)),
            "coherence": ("burst", np.ones(n)),
        },
        coords={"burst": np.arange(n)},
        attrs={"host_slope_hz_per_s": 26e12},
    )
    out = bursts.cluster_interferers(table, tolerance_hz_per_s=0.05e12, min_bursts=2)
    assert out.attrs["n_interferers"] == 2
    np.testing.assert_allclose(out["interferer_slope_hz_per_s"].values, [28e12, 30.001e12], atol=1.5e9)
    np.testing.assert_array_equal(out["interferer_of_burst"].values, [0, 0, 0, 1, 1, 1, -1])
    np.testing.assert_array_equal(out["interferer_n_bursts"].values, [3, 3])


def test_lost_chirps_are_not_bursts(session):
    _, _, ds, _ = session
    x = ds["adc"].values.copy()
    x[0, 10] = 0  # a lost packet, zero-filled, in the interference-free frame with a strong echo
    hit = bursts.detect_bursts(ds.assign(adc=(ds["adc"].dims, x, ds["adc"].attrs)))
    assert not hit.isel(frame=0, chirp=10).any()


@pytest.mark.realdata
def test_interference_free_real_cube_is_almost_unmarked(realdata):
    from ingest.npycube import open_npy_cube
    from radarlab.waveform import Waveform

    # OpenRadar's doppler example (IWR, 128 loops x 8 virtual channels x 128 samples; no
    # radar-to-radar interference) with its stated parameters
    wf = Waveform(
        carrier_hz=77.4201e9,
        slope_hz_per_s=60e12,
        sample_rate_hz=2.5e6,
        n_samples=128,
        chirp_duration_s=62e-6,
        pri_s=92e-6,
        n_chirps=256,
        frame_rate_hz=10.0,
        n_rx=4,
        n_tx=2,
    )
    ds = open_npy_cube([realdata / "OpenRadar" / "assets" / "doppler_example_1.npy"], waveform=wf)
    assert float(bursts.detect_bursts(ds, feature="magnitude").mean()) == 0.0
    # strong moving echoes beating in slow time: a small share, well below any real burst load
    assert float(bursts.detect_bursts(ds).mean()) < 0.01


def test_detection_and_slopes_hold_at_10_db_inr():
    host = small_host(128)
    sc = scene(usrr_interferers(host, SLOPES, inr_db=10.0), clean_frames=1)
    ds, truth = simulate(host, sc, n_frames=10, seed=3)
    scores = detection_scores(bursts.detect_bursts(ds), truth)
    assert float(scores["precision"]) >= 0.9 and float(scores["recall"]) >= 0.9
    est = bursts.find_interferers(ds)["interferer_slope_hz_per_s"].values
    print("slopes at INR 10 dB (MHz/us):", np.round(est / 1e12, 4))
    assert est.size >= 2
    assert np.all(np.abs(est[:, None] - np.array(SLOPES)[None, :]).min(axis=1) < 0.02e12)
