"""Known answers of radarlab.waveform: Radar A, the radar-type ranges, seeded draws, EIRP."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import RADAR_A, RADAR_TYPES, Waveform, draw_radar, draw_waveform


def test_radar_a_derived_quantities():
    w = RADAR_A
    assert w.n_samples == 472 and w.n_chirps == 512
    assert w.bandwidth_hz == pytest.approx(490.88e6)  # 26 MHz/us over 472 / 25 MHz = 18.88 us
    assert w.range_resolution_m == pytest.approx(SPEED_OF_LIGHT_M_PER_S / (2 * 490.88e6))
    assert w.range_resolution_m == pytest.approx(0.3054, abs=1e-4)
    assert w.max_range_m == pytest.approx(25e6 * SPEED_OF_LIGHT_M_PER_S / (2 * 26e12))  # 144.1 m
    f_mid = 76.889e9 + 26e12 * 9.44e-6
    assert w.centre_frequency_hz == pytest.approx(f_mid)
    assert w.wavelength_m == pytest.approx(SPEED_OF_LIGHT_M_PER_S / f_mid)
    assert w.velocity_resolution_mps == pytest.approx(w.wavelength_m / (2 * 512 * 27.4e-6))
    assert w.max_velocity_mps == pytest.approx(w.wavelength_m / (4 * 27.4e-6))
    assert w.transmit_duty_cycle == pytest.approx(512 * 18.88e-6 * 15)
    assert w.chirp_duty_cycle == pytest.approx(18.88 / 27.4)
    assert w.frame_duty_cycle == pytest.approx(512 * 27.4e-6 * 15)
    real = w.replace(complex_if=False)
    assert real.max_range_m == pytest.approx(w.max_range_m / 2)
    tdm = w.replace(n_tx=2)
    assert tdm.n_loops == 256 and tdm.doppler_period_s == pytest.approx(54.8e-6)
    assert Waveform.from_attrs(w.to_attrs()) == w


def test_eirp_bookkeeping():
    assert RADAR_TYPES["LRR"].eirp_dbm == pytest.approx(34.8, abs=0.05)
    assert RADAR_TYPES["SRR"].eirp_dbm == pytest.approx(31.8, abs=0.05)
    assert RADAR_TYPES["SBZA"].eirp_dbm == pytest.approx(28.8, abs=0.05)
    # one 10 dBm element through a 6.5 dBi wide-FOV patch
    assert RADAR_TYPES["USRR"].eirp_dbm == pytest.approx(16.5, abs=1e-9)


@pytest.mark.parametrize("kind", ["LRR", "SRR", "SBZA", "USRR"])
def test_seeded_draws_are_reproducible_and_within_ranges(kind):
    spec = RADAR_TYPES[kind]
    a = [draw_waveform(kind, np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(99)
    draws = [draw_radar(kind, rng) for _ in range(200)]
    assert len({w.carrier_hz for w, _ in draws}) == 200  # a fresh draw each time
    # the start is uniform on the whole 77-81 GHz: some ramps end above 81 GHz
    assert any(w.carrier_hz + w.sweep_bandwidth_hz > 81e9 for w, _ in draws)
    for w, eirp in draws:
        assert eirp == spec.eirp_dbm
        assert spec.pri_range_s[0] <= w.pri_s <= spec.pri_range_s[1]
        assert spec.slope_range_hz_per_s[0] <= w.slope_hz_per_s <= spec.slope_range_hz_per_s[1]
        assert spec.chirp_duration_range_s[0] <= w.chirp_duration_s <= spec.chirp_duration_range_s[1]
        assert spec.n_chirps_range[0] <= w.n_chirps <= spec.n_chirps_range[1]
        assert 77e9 <= w.carrier_hz <= 81e9  # the ramp start on 77-81 GHz, as the table states
        assert w.frame_duration_s <= w.frame_period_s * (1 + 1e-9)
        assert w.n_samples == int(np.floor(w.chirp_duration_s * w.sample_rate_hz * (1 - 1e-9)))


def test_waveform_validation_names_the_field():
    base = RADAR_A.to_attrs()
    base.pop("complex_if")
    base.pop("waveform_name")
    with pytest.raises(ValueError, match="pri_s"):
        Waveform(**{**base, "pri_s": -1.0})
    with pytest.raises(ValueError, match="carrier_hz"):
        Waveform(**{**base, "carrier_hz": float("nan")})
    with pytest.raises(ValueError, match="n_samples"):
        Waveform(**{**base, "n_samples": 0})
    with pytest.raises(ValueError, match="slope_hz_per_s"):
        Waveform(**{**base, "slope_hz_per_s": 0.0})
    with pytest.raises(ValueError, match="does not fit its pri_s"):
        Waveform(**{**base, "chirp_duration_s": 30e-6})
    with pytest.raises(ValueError, match="does not fit chirp_duration_s"):
        Waveform(**{**base, "n_samples": 600})
    with pytest.raises(ValueError, match="frame period"):
        Waveform(**{**base, "frame_rate_hz": 100.0})
    with pytest.raises(ValueError, match="multiple of n_tx"):
        Waveform(**{**base, "n_tx": 3})
    with pytest.raises(ValueError, match="missing pri_s"):
        Waveform.from_attrs({k: v for k, v in base.items() if k != "pri_s"})
    # a bool is not a number (True would read as 1 Hz), a number is not a flag
    with pytest.raises(ValueError, match="frame_rate_hz must be a finite number, got True"):
        Waveform(**{**base, "frame_rate_hz": True})
    with pytest.raises(ValueError, match="adc_start_s"):
        Waveform(**{**base, "adc_start_s": False})
    with pytest.raises(ValueError, match="complex_if must be true or false, got 'no'"):
        Waveform(**{**base, "complex_if": "no"})
    # netCDF stores the flag as 0 / 1: read back as a bool
    assert Waveform.from_attrs({**base, "complex_if": 0}).complex_if is False
    with pytest.raises(ValueError, match="unknown radar type"):
        draw_waveform("XRR", np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        draw_waveform("LRR", 42)
