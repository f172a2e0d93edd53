"""Mitigation evaluation (analyses.mitigation_eval): detection scores by hand, and on the
anechoic layout at 30 interferers the measured reduction of the noise-floor rise with the
target's range and velocity bins unchanged."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from analyses.mitigation_eval import EVAL_METHODS, detection_scores, evaluate_mitigation, simulated_truth_mask
from radarlab.chain.bursts import detect_bursts, find_interferers
from radarlab.errors import InputError
from radarlab.sim.ifsim import simulate_adc
from radarlab.sim.presets import preset_session
from radarlab.sim.scenes import (
    build_scene,
    host_of,
    simulation_frames,
    with_activation,
    with_chirps,
    with_frames,
)


def test_detection_scores_known_answer():
    truth = np.zeros((1, 2, 20), bool)
    truth[0, 0, 2:12] = True  # 10 samples
    truth[0, 1, 5:9] = True  # 4 samples
    mask = np.zeros_like(truth)
    mask[0, 0, 4:14] = True  # 8 hits, 2 false
    mask[0, 1, 15:17] = True  # 2 false, the second burst missed
    s = detection_scores(mask, truth)
    assert float(s["precision"]) == pytest.approx(8 / 12)
    assert float(s["recall"]) == pytest.approx(8 / 14)
    assert float(s["burst_recall"]) == pytest.approx(0.5)
    assert int(s["n_true_bursts"]) == 2
    with pytest.raises(InputError, match="boolean"):
        detection_scores(mask.astype(int), truth)


@pytest.fixture(scope="module")
def anechoic():
    """The anechoic preset's geometry (30 radars at 7 m, corner reflector at 3.5 m) with 128 chirps
    per frame: 1 frame with every interferer off, then 6 with all 30 on. Every radar is a USRR
    that hops (``carrier_policy = "hopping"``, a carrier drawn every frame), so that every frame
    carries bursts whose slopes the estimator can resolve, whatever one hardware draw would
    overlap."""
    layout = with_chirps(preset_session("anechoic"), 128)
    layout = dataclasses.replace(
        layout,
        interferers=tuple(dataclasses.replace(i, waveform="USRR") for i in layout.interferers),
        simulation={**dict(layout.simulation), "carrier_policy": "hopping"},
    )
    ids = frozenset(p.id for p in layout.interferers)
    layout = with_frames(with_activation(layout, ((0, frozenset()), (1, ids))), 7)
    scene = build_scene(layout, np.random.default_rng(4))
    ds = simulate_adc(
        host_of(layout), scene, n_frames=simulation_frames(layout), rng=np.random.default_rng(9)
    )
    return layout, scene, ds


def test_mitigation_lowers_the_rise_at_30_interferers(anechoic):
    layout, _, ds = anechoic
    targets = [t.range_m for t in layout.targets]
    out = evaluate_mitigation(ds, target_ranges_m=targets)
    assert out["noise_rise_db"].dims == ("mitigation", "step")
    assert list(out["mitigation"].values) == list(EVAL_METHODS)
    assert out["n_active"].values.tolist() == [0, 30]
    rise = out["noise_rise_db"].sel(step=1)
    print("rise at 30 interferers (dB):", {m: round(float(rise.sel(mitigation=m)), 2) for m in EVAL_METHODS})
    print(
        "rise reduction (dB):",
        {m: round(float(out["rise_reduction_db"].sel(mitigation=m, step=1)), 2) for m in EVAL_METHODS},
    )
    assert float(rise.sel(mitigation="none")) > 3.0
    for m in ("zero", "taper", "ar"):
        assert float(out["rise_reduction_db"].sel(mitigation=m, step=1)) > 3.0
        assert float(rise.sel(mitigation=m)) < 1.2
    assert float(rise.sel(mitigation="ar")) < float(rise.sel(mitigation="zero"))
    # the clean step is left (nearly) alone by every method
    assert np.all(np.abs(out["noise_rise_db"].sel(step=0).values) < 0.05)
    # the target's range and velocity bins do not move
    for name in ("peak_range_m", "peak_velocity_mps"):
        v = out[name].isel(target=0)
        assert np.all(v == v.sel(mitigation="none", step=0))
    assert float(out["snr_gain_db"].sel(mitigation="ar", step=1).isel(target=0)) > 1.0


def test_anechoic_detection_and_slopes_against_the_simulator(anechoic):
    layout, scene, ds = anechoic
    truth = simulated_truth_mask(
        host_of(layout), scene, n_frames=simulation_frames(layout), rng=np.random.default_rng(9)
    )
    hit = detect_bursts(ds)
    s = detection_scores(hit, truth)
    print("anechoic burst detection:", {k: round(float(s[k]), 4) for k in s.data_vars})
    assert int(s["n_true_bursts"]) >= 10
    assert float(s["precision"]) >= 0.9 and float(s["recall"]) >= 0.9
    found = find_interferers(ds, hit)
    true = np.array([i.waveform.slope_hz_per_s for i in scene.interferers])
    est = found["interferer_slope_hz_per_s"].values
    print("slopes found (MHz/us):", np.round(est / 1e12, 3))
    assert est.size >= 1
    assert np.all(np.abs(est[:, None] - true[None, :]).min(axis=1) < 0.02e12)
