"""Hand-built geometries: blockage by vehicle bodies, the wall image path and its Fresnel power."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.highway.geometry import (
    PATH_DIRECT,
    PATH_LEFT_WALL,
    PATH_RIGHT_WALL,
    Walls,
    segments_blocked,
    trace_paths,
    wall_image_path,
)

N_CONCRETE = complex(2.52, -0.076)


def rect(cx: float, cy: float, length: float, width: float) -> list[float]:
    return [cx - length / 2, cy - width / 2, cx + length / 2, cy + width / 2]


def tm_by_hand(theta: float) -> complex:
    """The paper's R'_p written out: (n^2 cos - sqrt(n^2 - sin^2)) / (n^2 cos + sqrt(n^2 - sin^2))."""
    n2 = N_CONCRETE**2
    root = np.sqrt(n2 - np.sin(theta) ** 2)
    return (n2 * np.cos(theta) - root) / (n2 * np.cos(theta) + root)


def test_truck_between_host_and_interferer_blocks_the_direct_path():
    host, interferer = np.array([[0.0, 6.0]]), np.array([[60.0, 6.0]])
    truck = np.array([rect(30.0, 6.0, 13.0, 2.6)])
    assert segments_blocked(interferer, host, truck).tolist() == [True]
    # moved one lane over, the truck no longer blocks
    assert segments_blocked(interferer, host, np.array([rect(30.0, 10.0, 13.0, 2.6)])).tolist() == [False]
    # a segment that passes just beside the truck's edge (1.3 m half width, path 1.5 m off) is clear
    assert segments_blocked(np.array([[0.0, 7.5]]), np.array([[60.0, 7.5]]), truck).tolist() == [False]


def test_blockage_cases_parallel_and_diagonal():
    box = np.array([[0.0, 0.0, 2.0, 1.0]])
    p0 = np.array([[-1, 0.5], [-1, 2.0], [1.0, -1.0], [5.0, 0.5], [1.0, -1.0], [-1.0, -1.0], [-1.0, 3.0]])
    p1 = np.array([[3, 0.5], [3, 2.0], [1.0, 3.0], [6.0, 0.5], [1.0, -0.5], [3.0, 2.0], [3.0, 2.0]])
    # through, above, vertical through, beyond the end, stops short, diagonal through, diagonal above
    assert segments_blocked(p0, p1, box).tolist() == [True, False, True, False, False, True, False]


def test_radar_on_its_own_outline_is_blocked_only_through_its_own_body():
    car = np.array(rect(0.0, 0.0, 5.0, 2.0))[None]
    front = np.array([[2.5, 0.0]])
    assert segments_blocked(front, np.array([[50.0, 0.0]]), car).tolist() == [False]  # looking out
    assert segments_blocked(front, np.array([[-50.0, 0.0]]), car).tolist() == [True]  # back through the car


def test_wall_image_path_geometry_by_hand():
    # tx (0, 2), rx (20, 6), wall y = 12: image (0, 22); |image - rx| = hypot(20, 16)
    out = wall_image_path(np.array([[0.0, 2.0]]), np.array([[20.0, 6.0]]), 12.0)
    assert out["length_m"][0] == pytest.approx(np.hypot(20.0, 16.0))
    # the line rx -> image crosses y = 12 at 6/16 of the way: x = 20 - 0.375 * 20 = 12.5
    assert out["point_xy"][0] == pytest.approx([12.5, 12.0])
    assert out["incidence_rad"][0] == pytest.approx(np.arctan2(20.0, 16.0))
    # equal angles: the tx leg (12.5, 10) and the rx leg (7.5, 6) have the same slope ratio
    assert 12.5 / 10.0 == pytest.approx(7.5 / 6.0)
    assert out["aod_rad"][0] == pytest.approx(np.arctan2(10.0, 12.5))
    assert out["aoa_rad"][0] == pytest.approx(np.arctan2(6.0, -7.5))


def test_wall_path_appears_with_the_fresnel_power():
    walls = Walls(-12.0, 12.0)
    paths = trace_paths(np.array([[0.0, 2.0]]), np.array([[20.0, 6.0]]), np.empty((0, 4)), walls)
    assert sorted(paths.kind.tolist()) == [PATH_DIRECT, PATH_LEFT_WALL, PATH_RIGHT_WALL]
    assert not paths.blocked.any()
    left = paths.select(paths.kind == PATH_LEFT_WALL)
    theta = np.arctan2(20.0, 16.0)
    assert left.reflection_power[0] == pytest.approx(abs(tm_by_hand(theta)) ** 2, rel=1e-12)
    right = paths.select(paths.kind == PATH_RIGHT_WALL)
    # the right wall: image (0, -26), rx (20, 6): vertical distance 32
    assert right.length_m[0] == pytest.approx(np.hypot(20.0, 32.0))
    assert right.reflection_power[0] == pytest.approx(abs(tm_by_hand(np.arctan2(20.0, 32.0))) ** 2)
    direct = paths.select(paths.kind == PATH_DIRECT)
    assert direct.reflection_power[0] == 1.0


def test_fresnel_known_values_and_te_option():
    walls = Walls(-12.0, 12.0)
    assert np.sqrt(walls.reflection_power(np.array([0.0])))[0] == pytest.approx(0.432, abs=1e-3)
    grazing = walls.reflection_power(np.array([np.pi / 2 - 1e-9]))[0]
    assert grazing == pytest.approx(1.0, abs=1e-6)
    angles = np.radians(np.linspace(0, 89, 891))
    assert np.degrees(angles[np.argmin(walls.reflection_power(angles))]) == pytest.approx(68.4, abs=0.3)
    te = Walls(-12.0, 12.0, polarization="te").reflection_power(np.radians([30.0, 68.4]))
    tm = walls.reflection_power(np.radians([30.0, 68.4]))
    assert np.all(te > tm)  # no Brewster dip for TE
    with pytest.raises(ValueError, match="polarization"):
        Walls(-12.0, 12.0, polarization="circular")


def test_each_leg_of_a_wall_path_is_tested_for_blockage():
    walls = Walls(-12.0, 12.0)
    tx, rx = np.array([[0.0, 2.0]]), np.array([[20.0, 6.0]])
    # a car on the tx leg, near (6.25, 7): the leg runs (0,2) -> (12.5,12)
    car_on_leg = np.array([rect(6.25, 7.0, 5.0, 2.0)])
    paths = trace_paths(tx, rx, car_on_leg, walls)
    blocked = dict(zip(paths.kind.tolist(), paths.blocked.tolist()))
    assert blocked[PATH_LEFT_WALL] is True
    assert blocked[PATH_DIRECT] is False  # the direct path (0,2)->(20,6) passes below the car
    # a car on the rx leg (12.5,12) -> (20,6), near (16.25, 9)
    paths = trace_paths(tx, rx, np.array([rect(16.25, 9.0, 5.0, 2.0)]), walls)
    assert dict(zip(paths.kind.tolist(), paths.blocked.tolist()))[PATH_LEFT_WALL] is True


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="y_low_m"):
        Walls(5.0, -5.0)
    with pytest.raises(ValueError, match="p0"):
        segments_blocked(np.zeros((2, 2)), np.zeros((3, 2)), np.zeros((1, 4)))
