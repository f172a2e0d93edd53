"""Known answers of radarlab.physics (paper and physics notes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarlab import physics as ph


def test_noise_rise_shortens_rmax_by_the_fourth_root():
    assert ph.range_loss_fraction(6.5) == pytest.approx(0.312, abs=5e-4)
    assert ph.max_range_scale(6.5) == pytest.approx(10 ** (-6.5 / 40))
    assert ph.noise_rise_from_range_loss_db(ph.max_range_scale(6.5)) == pytest.approx(6.5)
    # the radar equation itself: the same set-up with N raised by 6.5 dB
    args = dict(
        tx_power_w=0.01, tx_gain=25.0, rx_gain=25.0, wavelength_m=3.9e-3, rcs_m2=10.0, snr_min_db=13.0
    )
    n = ph.thermal_noise_power_w(14.0, 25e6)
    r0 = ph.max_range_m(noise_power_w=n, **args)
    r1 = ph.max_range_m(noise_power_w=n * 10**0.65, **args)
    loss = 1 - r1 / r0
    assert loss == pytest.approx(0.3121, abs=1e-4)


def test_field_emulation_55m_at_35dbm_is_5m_at_about_14_2dbm():
    p_field = ph.field_power_dbm(55.0, 35.0, 5.0)
    assert p_field == pytest.approx(35.0 + 20 * math.log10(5 / 55), abs=1e-12)
    assert p_field == pytest.approx(14.17, abs=0.01)
    assert ph.field_range_m(55.0, p_field, 35.0) == pytest.approx(5.0)
    assert ph.sim_range_m(5.0, p_field, 35.0) == pytest.approx(55.0)
    for r_sim, r_field in ((110.0, 10.0), (165.0, 15.0)):  # the same ratio for all three arrays
        assert ph.field_range_m(r_sim, p_field, 35.0) == pytest.approx(r_field)


def test_fresnel_tm_of_concrete():
    n = ph.CONCRETE_INDEX_77GHZ
    assert n == complex(2.52, -0.076)
    assert abs(ph.fresnel_tm(n, 0.0)) == pytest.approx(0.432, abs=5e-4)
    theta = np.radians(np.linspace(0.0, 89.9, 8991))
    mag = np.abs(ph.fresnel_tm(n, theta))
    t_min = math.degrees(theta[mag.argmin()])
    assert t_min == pytest.approx(math.degrees(math.atan(2.52)), abs=0.3)
    assert t_min == pytest.approx(68.4, abs=0.3)
    assert mag.min() < 0.03
    assert abs(ph.fresnel_tm(n, math.pi / 2)) == pytest.approx(1.0, abs=1e-9)
    # TE: the same magnitude at normal incidence (opposite sign), no Brewster minimum
    te = np.abs(ph.fresnel_te(n, theta))
    assert te[0] == pytest.approx(mag[0], rel=1e-12)
    assert np.all(np.diff(te) > 0)


def test_friis_radar_equation_and_thermal_noise():
    lam = 3.9e-3
    assert ph.friis_received_power_w(1.0, 1.0, lam, 10.0) == pytest.approx(lam**2 / (4 * math.pi * 10.0) ** 2)
    # monostatic: 1 / R^4; doubling the range costs 12.04 dB
    p1 = ph.radar_received_power_w(0.01, 100.0, 100.0, lam, 1.0, 20.0)
    p2 = ph.radar_received_power_w(0.01, 100.0, 100.0, lam, 1.0, 40.0)
    assert 10 * math.log10(p1 / p2) == pytest.approx(40 * math.log10(2))
    assert p1 == pytest.approx(0.01 * 1e4 * lam**2 / ((4 * math.pi) ** 3 * 20.0**4))
    assert ph.w_to_dbm(ph.thermal_noise_power_w(0.0, 1.0)) == pytest.approx(-173.98, abs=0.01)
    assert ph.thermal_noise_power_w(12.0, 25e6) == pytest.approx(1.380649e-23 * 290 * 10**1.2 * 25e6)
    assert ph.dbm_to_w(30.0) == pytest.approx(1.0) and ph.db(100.0) == pytest.approx(20.0)


def test_physics_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="range_m"):
        ph.friis_received_power_w(1.0, 1.0, 3.9e-3, -1.0)
    with pytest.raises(ValueError, match="noise_figure_db"):
        ph.thermal_noise_power_w(float("nan"), 1e6)
    with pytest.raises(ValueError, match="theta_rad"):
        ph.fresnel_tm(ph.CONCRETE_INDEX_77GHZ, 2.0)
    with pytest.raises(ValueError, match="sim_range_m"):
        ph.field_range_m(0.0, 14.0, 35.0)
