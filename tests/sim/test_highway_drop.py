"""The 3GPP highway drop, motion, LOS counting, topologies and the mitigation transformations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from radarlab.sim.highway.drop import (
    CAR,
    SCENARIOS,
    TRUCK,
    HighwayConfig,
    count_los,
    drop_traffic,
    los_vehicles,
)
from radarlab.sim.highway.mosarim import (
    MitigationPlan,
    dither_offsets_s,
    polarization_factor,
    radar_polarization,
    subband_hz,
    tf_resource,
    transform_radars,
)
from radarlab.sim.highway.topology import (
    MOUNTS,
    TOPOLOGIES,
    antenna_gain_db,
    draw_mount_waveforms,
    mount_positions,
)
from radarlab.waveform import RADAR_A


def _overlaps_in_lane(t) -> bool:
    for lane in np.unique(t.lane):
        sel = t.lane == lane
        order = np.argsort(t.x_m[sel])
        x, ln = t.x_m[sel][order], t.length_m[sel][order]
        if np.any(x[1:] - ln[1:] / 2 < x[:-1] + ln[:-1] / 2):
            return True
    return False


def test_road_layout_and_host():
    cfg = SCENARIOS["medium"]
    assert cfg.lane_centres_m.tolist() == [2.0, 6.0, 10.0, -2.0, -6.0, -10.0]
    assert (cfg.walls.y_low_m, cfg.walls.y_high_m) == (-12.0, 12.0)
    assert cfg.host_xy == (0.0, 6.0)  # middle lane of the +x carriageway, segment centre
    # speeds that give the paper's counts on 800 m: 6 lanes * 800 m / (2.5 s * v)
    for name, n in (("low", 49), ("medium", 143), ("high", 334)):
        assert SCENARIOS[name].expected_vehicles == pytest.approx(n)
    assert SCENARIOS["low"].speed_mps * 3.6 == pytest.approx(141.1, abs=0.1)


@pytest.mark.parametrize("name,expected", [("low", 49), ("medium", 143), ("high", 334)])
def test_drop_counts_sizes_and_no_overlap(name, expected):
    cfg = SCENARIOS[name]
    counts = []
    for seed in range(4):
        t = drop_traffic(cfg, np.random.default_rng(seed))
        counts.append(len(t))
        assert not _overlaps_in_lane(t)
        assert set(zip(t.length_m.tolist(), t.width_m.tolist())) <= {CAR, TRUCK}
        assert np.all(np.abs(t.x_m) <= cfg.road_length_m / 2)
        assert np.all(np.abs(t.y_m) < 12.0)
        # nobody overlaps the host
        host_lane = np.abs(t.y_m - 6.0) < 2.0
        assert np.all(np.abs(t.x_m[host_lane]) > (t.length_m[host_lane] + CAR[0]) / 2)
        trucks = t.is_truck.mean()
        assert 0.4 < trucks < 0.95  # truck_fraction 0.7
    assert np.mean(counts) == pytest.approx(expected, rel=0.12)


def test_poisson_placement_and_same_seed_same_drop():
    cfg = replace(SCENARIOS["medium"], placement="poisson")
    t = drop_traffic(cfg, np.random.default_rng(3))
    assert not _overlaps_in_lane(t)
    assert 90 < len(t) < 160  # Poisson mean 143 less overlaps removed
    a = drop_traffic(SCENARIOS["low"], np.random.default_rng(7))
    b = drop_traffic(SCENARIOS["low"], np.random.default_rng(7))
    assert np.array_equal(a.x_m, b.x_m) and np.array_equal(a.y_m, b.y_m)
    with pytest.raises(ValueError, match="placement"):
        HighwayConfig(placement="grid")


def test_motion_in_the_host_frame():
    cfg = SCENARIOS["low"]
    t = drop_traffic(cfg, np.random.default_rng(1))
    later = t.at_time(2.0)
    same = t.heading > 0
    assert np.array_equal(later.x_m[same], t.x_m[same])
    moved = (t.x_m[~same] - 2.0 * 2 * cfg.speed_mps + 400.0) % 800.0 - 400.0
    assert later.x_m[~same] == pytest.approx(moved)


def test_los_counts_near_the_paper():
    """The paper's 31 / 33 / 23 of 49 / 143 / 334: our drop's mean over drops is reported and
    must land near them (drop-to-drop spread is about +-5)."""
    means = {}
    for name in ("low", "medium", "high"):
        means[name] = np.mean(
            [count_los(drop_traffic(SCENARIOS[name], np.random.default_rng(s))) for s in range(4)]
        )
    assert means["low"] == pytest.approx(31, abs=7)
    assert means["medium"] == pytest.approx(33, abs=9)
    assert means["high"] == pytest.approx(23, abs=7)
    # the strict centre-to-centre rule saturates lower (physics notes)
    t = drop_traffic(SCENARIOS["medium"], np.random.default_rng(0))
    assert count_los(t, "centre") < count_los(t, "any_radar")


def test_los_by_hand():
    cfg = replace(SCENARIOS["low"], lateral_jitter_m=0.0)
    t = drop_traffic(cfg, np.random.default_rng(0))
    # hand-built: one car ahead in the host lane, a truck between it and a second car
    t = replace(
        t,
        x_m=np.array([40.0, 20.0, 60.0]),
        y_m=np.array([6.0, 6.0, 10.0]),
        length_m=np.array([5.0, 13.0, 5.0]),
        width_m=np.array([2.0, 2.6, 2.0]),
        heading=np.ones(3),
        lane=np.array([1, 1, 2]),
        is_truck=np.array([False, True, False]),
    )
    assert los_vehicles(t).tolist() == [False, True, True]


def test_topologies_mounts_and_patterns():
    assert [len(TOPOLOGIES[k]) for k in ("front", "partial", "full")] == [1, 3, 7]
    assert [MOUNTS[i].radar_type for i in TOPOLOGIES["partial"]] == ["LRR", "SBZA", "SBZA"]
    assert sorted(MOUNTS[i].boresight_deg for i in TOPOLOGIES["partial"][1:]) == [-135.0, 135.0]
    full_types = sorted(MOUNTS[i].radar_type for i in TOPOLOGIES["full"])
    assert full_types == ["LRR", "SBZA", "SBZA", "SBZA", "SBZA", "SRR", "SRR"]
    pos, az = mount_positions(
        np.array([10.0, 10.0]),
        np.array([-6.0, -6.0]),
        np.array([5.0, 5.0]),
        np.array([2.0, 2.0]),
        np.array([-1.0, -1.0]),
        np.array([0, 1]),
    )
    # heading -x: the LRR sits at x - 2.5 looking at 180 deg; rear-left SBZA at (12.5, -7) at -45 deg
    assert pos[0] == pytest.approx([7.5, -6.0]) and abs(az[0]) == pytest.approx(np.pi)
    assert pos[1] == pytest.approx([12.5, -7.0]) and az[1] == pytest.approx(np.radians(-45.0))
    # patterns: -3 dB at half the beamwidth, floor 25 dB
    assert antenna_gain_db(np.array([0]), np.radians([10.0]))[0] == pytest.approx(-3.0)
    assert antenna_gain_db(np.array([2]), np.radians([45.0]))[0] == pytest.approx(-3.0)
    assert antenna_gain_db(np.array([0]), np.radians([180.0]))[0] == -25.0


def test_waveforms_inside_the_paper_ranges():
    r = draw_mount_waveforms(20, np.random.default_rng(0))
    assert len(r) == 20 * 7
    lrr = r.kind == 0
    assert np.all((r.slope_hz_per_s[lrr] >= 9e12) & (r.slope_hz_per_s[lrr] <= 11e12))
    assert np.all((r.n_chirps[~lrr] >= 128) & (r.n_chirps[~lrr] <= 256))
    # the ramp start is drawn on 77-81 GHz as the paper's table states (docs/physics.md)
    assert np.all((r.carrier_hz >= 77e9) & (r.carrier_hz <= 81e9))
    assert set(np.round(r.eirp_dbm, 1)) == {34.8, 31.8, 28.8}


def test_predefined_frequency_and_tf_coding_transformations():
    plan = MitigationPlan()
    r = draw_mount_waveforms(6, np.random.default_rng(1))
    mounts = np.tile(np.arange(7), 6)
    lanes = np.repeat(np.arange(6), 7)
    # default plan: one 4/7 GHz band per mounting position, in mount order, 50 MHz apart
    f, _ = transform_radars("predefined_frequency", r, mounts, lanes, plan)
    width = 4e9 / 7 - 50e6
    assert f.carrier_lo_hz[:7] == pytest.approx(77e9 + 25e6 + 4e9 / 7 * np.arange(7))
    assert f.carrier_lo_hz[1] - f.carrier_hi_hz[0] == pytest.approx(50e6)
    assert np.all(f.sweep_hz <= f.carrier_hi_hz - f.carrier_lo_hz)
    # the bandwidth cost: every SBZA (sweeps 700-975 MHz) is shortened to the 521 MHz band
    sbza = r.kind == 2
    assert np.all(r.sweep_hz[sbza] > width) and np.all(f.sweep_hz[sbza] <= width)
    assert np.array_equal(f.slope_hz_per_s, r.slope_hz_per_s)  # same slope, shorter ramp
    # the class plan: front LRR and front SRR share 77-78 GHz; the rear SRR sits in 79-80 GHz
    c, _ = transform_radars("predefined_frequency", r, mounts, lanes, replace(plan, frequency_plan="class"))
    lo, hi = subband_hz(np.arange(4), 4)
    assert (hi - lo).tolist() == [1e9] * 4
    assert c.carrier_lo_hz[0] == 77.025e9 and c.carrier_lo_hz[3] == 77.025e9
    assert c.carrier_lo_hz[4] == 79.025e9
    tf, timing = transform_radars("time_frequency_coding", r, mounts, lanes, plan)
    slot, band = tf_resource(lanes, mounts, plan)
    pairs = set(zip(slot.tolist(), band.tolist(), strict=True))
    assert len(pairs) == 6 * 4  # every lane x class gets its own resource (corners share a class)
    assert timing["synchronized"].all()
    assert np.all(tf.n_chirps * tf.pri_s <= plan.tf_slot_s - plan.tf_guard_s + 1e-12)
    assert np.all(tf.sweep_hz <= 4e9 / 6 + 1)
    n, _ = transform_radars("none", r, mounts, lanes, plan)
    assert n is r


def test_polarization_and_dither():
    plan = MitigationPlan()
    pol = radar_polarization("predefined_polarization", np.arange(7))
    assert pol.tolist() == [0, 1, 1, 0, 1, 0, 0]  # backward-facing mounts horizontal
    assert radar_polarization("none", np.arange(7)).tolist() == [0] * 7
    f = polarization_factor(np.array([0, 1, 1]), 0, np.array([False, False, True]), plan)
    assert f[0] == 1.0
    assert 10 * np.log10(f[1]) == pytest.approx(-15.0)
    assert 10 * np.log10(f[2]) == pytest.approx(-5.0)
    # off boresight the isolation falls linearly: 45 deg -> 15 - 10 / 2 = 10 dB, 90 deg -> 5 dB
    g = polarization_factor(np.array([1, 1, 0]), 0, np.zeros(3, bool), plan, np.radians([45.0, 90.0, 45.0]))
    assert 10 * np.log10(g[:2]) == pytest.approx([-10.0, -5.0])
    assert g[2] == 1.0
    d = dither_offsets_s(RADAR_A, 8e-6, np.random.default_rng(0), plan)
    assert d.shape == (RADAR_A.n_chirps,) and d.min() >= 0 and d.max() < 8e-6
    assert d.std() == pytest.approx(8e-6 / np.sqrt(12), rel=0.1)
