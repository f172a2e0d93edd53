"""3GPP TR 37.885 highway drop: lanes, walls, vehicles, the host, motion and line of sight.

Road (host-centred frame, x along the road, y across, m): 3 + 3 lanes of 4 m; lanes with
y > 0 drive towards +x, lanes with y < 0 towards -x; lane centres at +-2, +-6, +-10 m; concrete
walls at y = +-12 m (beside the outer lanes). The host is a car in the middle lane of the +x
carriageway (y = +6 m) at the centre of the road segment (x = 0).

Vehicles: cars 5 x 2 m, trucks 13 x 2.6 m (length x width), a share ``truck_fraction`` of
trucks. Per lane, the 3GPP drop places vehicles with centre-to-centre spacing
``L_prev/2 + gap + L_next/2``, the gap exponential with mean ``headway_s * speed - mean length``
(so the mean spacing is the 3GPP "2.5 s x absolute speed"), at least ``min_gap_m``; the
alternative ``placement="poisson"`` is a Poisson point process along the lane (uniform
centres, Poisson count of mean road_length / spacing) with overlapping vehicles removed.
A small uniform lateral jitter ``+-lateral_jitter_m`` moves vehicles off the lane centre.

Densities: all vehicles drive at the scenario speed (3GPP), which sets the spacing; the
speeds are chosen so that the 800-m road holds on average 49, 143 and 334 vehicles.

Units: m, m/s, s.

Line of sight: ``los_rule="any_radar"`` (default) counts a vehicle when any mount point of
the full topology on it has an unblocked straight segment to any mount point of the host;
``"centre"`` uses the body centres only. See :func:`count_los`. The calibrated defaults (road
length, truck share, jitter, LOS rule) and why: ``docs/highway.md`` ("The drop").

Motion: the host frame moves with the host. Vehicles of the host's carriageway drive at the
host's speed and keep their relative places; the opposite carriageway passes at twice the
speed and wraps around the segment (x kept in [-L/2, L/2)), so the scene stays stationary.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from radarlab.sim.highway.geometry import Walls, segments_blocked
from radarlab.sim.highway.topology import TOPOLOGIES, mount_positions

__all__ = [
    "CAR",
    "SCENARIOS",
    "TRUCK",
    "HighwayConfig",
    "Traffic",
    "count_los",
    "drop_traffic",
    "los_vehicles",
]

CAR = (5.0, 2.0)  # length, width, m
TRUCK = (13.0, 2.6)
KMH = 1.0 / 3.6


@dataclass(frozen=True)
class HighwayConfig:
    """Parameters of one highway scenario (defaults: the paper's set-up, see the module doc)."""

    name: str = "low"
    speed_mps: float = 141.1 * KMH
    road_length_m: float = 800.0
    lanes_per_direction: int = 3
    lane_width_m: float = 4.0
    wall_offset_m: float = 0.0  # wall face beyond the outer lane edge
    headway_s: float = 2.5
    truck_fraction: float = 0.7
    lateral_jitter_m: float = 0.8
    min_gap_m: float = 2.0
    placement: str = "3gpp"  # or "poisson"
    los_rule: str = "any_radar"  # or "centre"
    host_lane: int = 1  # index within the +x carriageway: 0 inner, 1 middle, 2 outer

    def __post_init__(self) -> None:
        if self.placement not in ("3gpp", "poisson"):
            raise ValueError(f"placement must be '3gpp' or 'poisson', got {self.placement!r}")
        if self.los_rule not in ("any_radar", "centre"):
            raise ValueError(f"los_rule must be 'any_radar' or 'centre', got {self.los_rule!r}")
        if not 0.0 <= self.truck_fraction <= 1.0:
            raise ValueError(f"truck_fraction must lie in [0, 1], got {self.truck_fraction}")
        if self.speed_mps <= 0 or self.road_length_m <= 0 or self.headway_s <= 0:
            raise ValueError("speed_mps, road_length_m and headway_s must be positive")
        if not 0 <= self.host_lane < self.lanes_per_direction:
            raise ValueError(f"host_lane must lie in [0, {self.lanes_per_direction}), got {self.host_lane}")

    @property
    def mean_spacing_m(self) -> float:
        """3GPP mean centre-to-centre spacing in a lane: headway x speed, m."""
        return self.headway_s * self.speed_mps

    @property
    def expected_vehicles(self) -> float:
        """Mean number of vehicles on the segment (host excluded)."""
        return 2 * self.lanes_per_direction * self.road_length_m / self.mean_spacing_m

    @property
    def lane_centres_m(self) -> np.ndarray:
        """y of every lane centre, +x carriageway first (inner to outer), m."""
        k = np.arange(self.lanes_per_direction)
        up = (k + 0.5) * self.lane_width_m
        return np.concatenate([up, -up])

    @property
    def lane_headings(self) -> np.ndarray:
        """+1 / -1 per lane (same order as :attr:`lane_centres_m`)."""
        n = self.lanes_per_direction
        return np.concatenate([np.ones(n), -np.ones(n)])

    @property
    def walls(self) -> Walls:
        """The two walls beside the outer lanes."""
        y = self.lanes_per_direction * self.lane_width_m + self.wall_offset_m
        return Walls(-y, y)

    @property
    def host_xy(self) -> tuple[float, float]:
        """Host body centre, m."""
        return 0.0, float(self.lane_centres_m[self.host_lane])


#: the paper's three densities (vehicle counts 49, 143, 334 on average)
SCENARIOS: dict[str, HighwayConfig] = {
    "low": HighwayConfig("low", speed_mps=2 * 3 * 800.0 / (49 * 2.5)),
    "medium": HighwayConfig("medium", speed_mps=2 * 3 * 800.0 / (143 * 2.5)),
    "high": HighwayConfig("high", speed_mps=2 * 3 * 800.0 / (334 * 2.5)),
}


@dataclass(frozen=True)
class Traffic:
    """Vehicles of one drop (host excluded), arrays (N,): centre ``x_m``/``y_m``, ``length_m``,
    ``width_m``, ``heading`` (+1/-1), ``lane``, ``is_truck``; plus the host's body."""

    config: HighwayConfig
    x_m: np.ndarray
    y_m: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    heading: np.ndarray
    lane: np.ndarray
    is_truck: np.ndarray
    host: tuple[float, float, float, float] = field(default=(0.0, 6.0) + CAR)  # x, y, length, width

    def __len__(self) -> int:
        return len(self.x_m)

    def rectangles(self, include_host: bool = True) -> np.ndarray:
        """Bodies as (x_min, y_min, x_max, y_max), (N [+1], 4), m; the host last."""
        x = np.append(self.x_m, self.host[0]) if include_host else self.x_m
        y = np.append(self.y_m, self.host[1]) if include_host else self.y_m
        hl = 0.5 * (np.append(self.length_m, self.host[2]) if include_host else self.length_m)
        hw = 0.5 * (np.append(self.width_m, self.host[3]) if include_host else self.width_m)
        return np.stack([x - hl, y - hw, x + hl, y + hw], axis=1)

    def at_time(self, t_s: float) -> Traffic:
        """The scene ``t_s`` seconds later in the host frame (opposite carriageway passes at
        twice the speed, wrapping around the segment)."""
        half = 0.5 * self.config.road_length_m
        shift = np.where(self.heading < 0, -2.0 * self.config.speed_mps * t_s, 0.0)
        x = (self.x_m + shift + half) % self.config.road_length_m - half
        return replace(self, x_m=x)


def _lane_positions(cfg: HighwayConfig, rng: np.random.Generator, lengths_pool: np.ndarray) -> np.ndarray:
    """Indices into the pool of the vehicles placed on one lane and their centres in [0, L)
    (a (2, n) array: index, centre); the pool's lengths are used in order."""
    length = cfg.road_length_m
    mean_len = lengths_pool.mean()
    if cfg.placement == "3gpp":
        mean_gap = max(cfg.mean_spacing_m - mean_len, cfg.min_gap_m)
        gaps = (
            np.maximum(
                rng.exponential(mean_gap - cfg.min_gap_m, len(lengths_pool)) + cfg.min_gap_m, cfg.min_gap_m
            )
            if mean_gap > cfg.min_gap_m
            else np.full(len(lengths_pool), cfg.min_gap_m)
        )
        steps = 0.5 * lengths_pool[:-1] + gaps[1:] + 0.5 * lengths_pool[1:]
        start = rng.uniform(0.0, cfg.mean_spacing_m)
        centres = start + np.concatenate([[0.0], np.cumsum(steps)])
        n = int(np.searchsorted(centres, length))
        centres = centres[:n]
        # the segment wraps around: drop a last vehicle that would touch the first one
        while (
            n > 1
            and centres[-1] + 0.5 * lengths_pool[n - 1] + cfg.min_gap_m
            > centres[0] - 0.5 * lengths_pool[0] + length
        ):
            n -= 1
            centres = centres[:n]
        return np.stack([np.arange(n), centres])
    n = int(min(rng.poisson(length / cfg.mean_spacing_m), len(lengths_pool)))
    centres = np.sort(rng.uniform(0.0, length, n))
    keep = np.ones(n, dtype=bool)
    last_end = -np.inf
    for i in range(n):  # remove vehicles that overlap the one kept before them
        if centres[i] - 0.5 * lengths_pool[i] < last_end + cfg.min_gap_m:
            keep[i] = False
        else:
            last_end = centres[i] + 0.5 * lengths_pool[i]
    return np.stack([np.flatnonzero(keep), centres[keep]])


def drop_traffic(cfg: HighwayConfig, rng: np.random.Generator) -> Traffic:
    """One random drop of the scenario ``cfg``. Vehicle lengths are drawn before positions, in
    lane order, so the drop is a fixed function of the generator's state."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    host_x, host_y = cfg.host_xy
    xs, ys, ls, ws, hs, lanes, trucks = [], [], [], [], [], [], []
    pool = int(cfg.road_length_m / (CAR[0] + cfg.min_gap_m)) + 2
    for lane, (y_c, heading) in enumerate(zip(cfg.lane_centres_m, cfg.lane_headings)):
        is_truck = rng.random(pool) < cfg.truck_fraction
        lengths = np.where(is_truck, TRUCK[0], CAR[0])
        placed, centres = _lane_positions(cfg, rng, lengths)
        placed = placed.astype(int)
        n = len(centres)
        x = centres - 0.5 * cfg.road_length_m
        y = y_c + rng.uniform(-cfg.lateral_jitter_m, cfg.lateral_jitter_m, n)
        truck = is_truck[placed]
        length = lengths[placed]
        width = np.where(truck, TRUCK[1], CAR[1])
        if lane == cfg.host_lane:  # make room for the host
            clear = np.abs(x - host_x) > 0.5 * (length + CAR[0]) + cfg.min_gap_m
            x, y, truck, length, width = x[clear], y[clear], truck[clear], length[clear], width[clear]
            n = len(x)
        xs.append(x)
        ys.append(y)
        ls.append(length)
        ws.append(width)
        hs.append(np.full(n, heading))
        lanes.append(np.full(n, lane))
        trucks.append(truck)
    return Traffic(
        cfg,
        np.concatenate(xs),
        np.concatenate(ys),
        np.concatenate(ls),
        np.concatenate(ws),
        np.concatenate(hs),
        np.concatenate(lanes).astype(int),
        np.concatenate(trucks),
        host=(host_x, host_y) + CAR,
    )


def los_vehicles(traffic: Traffic, rule: str | None = None) -> np.ndarray:
    """bool (N,): which vehicles have line of sight to the host under ``rule`` (default the
    scenario's ``los_rule``). Only straight segments count (wall reflections do not)."""
    rule = rule or traffic.config.los_rule
    rects = traffic.rectangles()
    n = len(traffic)
    host_index = n
    if rule == "centre":
        p0 = np.stack([traffic.x_m, traffic.y_m], axis=1)
        p1 = np.tile(traffic.host[:2], (n, 1))
        exclude = np.stack([np.arange(n), np.full(n, host_index)], axis=1)
        return ~segments_blocked(p0, p1, rects, exclude=exclude)
    mounts = np.array(TOPOLOGIES["full"])
    m = len(mounts)
    veh = np.repeat(np.arange(n), m)
    pos, _ = mount_positions(
        traffic.x_m[veh],
        traffic.y_m[veh],
        traffic.length_m[veh],
        traffic.width_m[veh],
        traffic.heading[veh],
        np.tile(mounts, n),
    )
    hx, hy, hl, hw = traffic.host
    host_pos, _ = mount_positions(
        np.full(m, hx), np.full(m, hy), np.full(m, hl), np.full(m, hw), np.ones(m), mounts
    )
    # the corners of the host's face are shared by two mounts: test each distinct point once
    host_pos = np.unique(host_pos, axis=0)
    src = np.repeat(pos, len(host_pos), axis=0)
    dst = np.tile(host_pos, (len(pos), 1))
    clear = ~segments_blocked(src, dst, rects)
    return clear.reshape(n, -1).any(axis=1)


def count_los(traffic: Traffic, rule: str | None = None) -> int:
    """How many vehicles of the drop have line of sight to the host (see :func:`los_vehicles`)."""
    return int(los_vehicles(traffic, rule).sum())
