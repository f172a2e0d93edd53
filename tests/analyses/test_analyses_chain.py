"""Known answers through the real chain: ADC datasets built with radarlab.datasets, processed
by radarlab.chain, analysed by analyses.curves."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from analyses.curves import AnalysisConfig, adc_curves, curves_to_json
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import adc_dataset
from radarlab.errors import InputError
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import Waveform

WF = Waveform(
    carrier_hz=76.889e9,
    slope_hz_per_s=26e12,
    sample_rate_hz=25e6,
    n_samples=128,
    chirp_duration_s=18.88e-6,
    pri_s=27.4e-6,
    n_chirps=64,
    frame_rate_hz=15.0,
    n_rx=2,
)


def _session(rise_db: float, rng, active=None, target_m=20.0, amplitude=0.4):
    n_frame = 20
    act = np.r_[[0] * 10, [5] * 10] if active is None else np.asarray(active)
    scale = np.sqrt(np.where(act > 0, 10 ** (rise_db / 10), 1.0))[:, None, None, None]
    shape = (n_frame, WF.n_chirps, 2, WF.n_samples)
    noise = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2) * scale
    beat_hz = 2 * target_m * WF.slope_hz_per_s / SPEED_OF_LIGHT_M_PER_S
    tone = amplitude * np.exp(2j * np.pi * beat_hz * np.arange(WF.n_samples) / WF.sample_rate_hz)
    ds = adc_dataset((noise + tone).astype(np.complex64), WF, active_interferers=act)
    proc = process(ds, ChainConfig(), target_ranges_m=[target_m])["maps"].to_dataset()
    session = SimpleNamespace(targets=[SimpleNamespace(name="cr")], waveform=WF, interferers=())
    return proc, session


def test_noise_raised_by_3_db_in_half_the_frames_reads_3_db(rng):
    proc, session = _session(10 * np.log10(2.0), rng)
    curves, warnings = adc_curves(proc, session)
    assert warnings == []
    assert curves["n_active"].values.tolist() == [0, 5]
    assert curves["noise_rise_db"].values[1] == pytest.approx(3.01, abs=0.1)
    # the target's power is unchanged, so its SNR drops by the same 3 dB
    assert curves["snr_loss_db"].sel(target="cr").values[1] == pytest.approx(3.01, abs=0.3)
    assert curves["detection_rate"].sel(target="cr").values.tolist() == [1.0, 1.0]
    js = curves_to_json(curves)
    assert js["noise_rise_db"][0] == 0.0 and js["targets"] == {"cr": 20.0}


def test_a_6_5_db_rise_shortens_the_predicted_range_by_31_percent(rng):
    proc, session = _session(6.5, rng)
    curves, _ = adc_curves(proc, session, AnalysisConfig(clean_max_range_m=100.0))
    rise = float(curves["noise_rise_db"].values[1])
    assert rise == pytest.approx(6.5, abs=0.1)
    assert float(curves["max_range_predicted_m"].values[1]) == pytest.approx(100.0 * 10 ** (-rise / 40))
    loss = 1 - float(curves["max_range_predicted_m"].values[1]) / 100.0
    assert loss == pytest.approx(0.312, abs=0.005)
    # fixed threshold calibrated on the clean frames floods once the floor is 6.5 dB up; CFAR does not
    fa = curves["det_false_per_frame"]
    assert fa.sel(detector="fixed").values[1] > 20 * max(fa.sel(detector="ca_cfar").values[1], 0.5)


def test_no_clean_step_warns_and_uses_the_lowest(rng):
    proc, session = _session(3.0, rng, active=np.r_[[2] * 10, [5] * 10])
    curves, warnings = adc_curves(proc, session)
    assert any("no interference-free step" in w for w in warnings)
    assert curves.attrs["baseline_n_active"] == 2


def test_a_missing_reference_target_is_a_warning(rng):
    proc, session = _session(3.0, rng, amplitude=0.0)
    _, warnings = adc_curves(proc, session)
    assert any("reference target cr" in w and "check its position" in w for w in warnings)


def test_unknown_analysis_keys_are_rejected():
    with pytest.raises(InputError, match="unknown \\[analysis\\] key"):
        AnalysisConfig.from_mapping({"pfa": 1e-3, "threshold": 3})
    assert AnalysisConfig.from_mapping({"guard": [1, 1]}).guard == (1, 1)


def test_every_per_step_figure_carries_its_error_and_unit_count(rng):
    """ADC curves through the chain: every per-step estimate has its standard error, the
    detection rate its binomial error over the frames, the radar-equation range its basis."""
    from analyses.curves import missing_errors

    proc, session = _session(6.5, rng)
    curves, _ = adc_curves(proc, session, AnalysisConfig(n_boot=200))
    assert missing_errors(curves) == []
    assert curves["n_units"].values.tolist() == curves["n_frames"].values.tolist() == [10, 10]
    rate = curves["detection_rate"].sel(target="cr").values
    se = curves["detection_rate_se"].sel(target="cr").values
    assert se == pytest.approx(np.sqrt(rate * (1 - rate) / 10))
    pred = curves["max_range_predicted_m"]
    assert pred.attrs["basis"] == "power-averaged noise-floor rise" and pred.attrs["averaging"] == "power"
    # delta method: dR/R = ln(10)/40 * d(rise)
    assert curves["max_range_predicted_se_m"].values[1] == pytest.approx(
        pred.values[1] * np.log(10) / 40 * curves["noise_rise_se_db"].values[1]
    )
    assert curves["noise_rise_db"].attrs["reference"] == "the floor of the step with 0 active"
    js = curves_to_json(curves)
    assert js["n_units"] == [10, 10] and "frame_detected" not in js
