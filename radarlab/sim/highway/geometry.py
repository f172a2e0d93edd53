"""Plane (2-D, top view) propagation geometry of the highway study: blockage of a path by vehicle
bodies, and single reflections from the two road walls by the image method.

Coordinates: ``x`` along the road, ``y`` across it, metres; azimuths in radians, measured from
+x towards +y. Vehicle bodies are axis-aligned rectangles ``(x_min, y_min, x_max, y_max)``.

* Blockage: a segment is blocked when it passes through the *interior* of any rectangle. The
  rectangles are shrunk by :data:`BODY_MARGIN_M` before the test, so a radar mounted on the
  outline of its own vehicle is not blocked by that vehicle when it looks outwards, but is when
  the segment runs back through the body. That is the whole treatment of "own body": no index
  bookkeeping.
* Walls: vertical planes ``y = y_wall``. The image of the transmitter in the wall is
  ``(x_t, 2 y_wall - y_t)``; the specular point is where the segment image -> receiver crosses
  the wall; both legs (transmitter -> specular point, specular point -> receiver) are tested
  for blockage. The path length is |image - receiver| and the power factor is |R|^2 with R the
  Fresnel amplitude coefficient of concrete at the incidence angle from the wall normal.
  **Default: the paper's parallel (TM) coefficient** :func:`radarlab.physics.fresnel_tm`
  (|R| = 0.432 at normal incidence, Brewster minimum near 68.4 deg, 1 at grazing); pass
  ``polarization="te"`` for :func:`radarlab.physics.fresnel_te`, which is physically the case of
  a vertically polarised radar in front of a vertical wall (physics notes, "Walls").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from radarlab.physics import CONCRETE_INDEX_77GHZ, fresnel_te, fresnel_tm

__all__ = [
    "BODY_MARGIN_M",
    "PATH_DIRECT",
    "PATH_LEFT_WALL",
    "PATH_RIGHT_WALL",
    "Paths",
    "Walls",
    "segments_blocked",
    "test_blockage",
    "trace_paths",
    "wall_image_path",
]

#: Rectangles are shrunk by this much on every side before the blockage test, m.
BODY_MARGIN_M = 0.01

PATH_DIRECT = 0
PATH_LEFT_WALL = 1  # the wall at the larger y
PATH_RIGHT_WALL = 2  # the wall at the smaller y


@dataclass(frozen=True)
class Walls:
    """The two road walls: faces at ``y_low_m`` and ``y_high_m``, concrete of index ``index``,
    reflection coefficient ``polarization`` "tm" (the paper's, default) or "te"."""

    y_low_m: float
    y_high_m: float
    index: complex = CONCRETE_INDEX_77GHZ
    polarization: str = "tm"

    def __post_init__(self) -> None:
        if not self.y_low_m < self.y_high_m:
            raise ValueError(f"walls: y_low_m ({self.y_low_m}) must be below y_high_m ({self.y_high_m})")
        if self.polarization not in ("tm", "te"):
            raise ValueError(f"walls: polarization must be 'tm' or 'te', got {self.polarization!r}")

    def reflection_power(self, incidence_rad: np.ndarray) -> np.ndarray:
        """|R|^2 of the wall at incidence angles from its normal (radians in [0, pi/2])."""
        theta = np.clip(np.asarray(incidence_rad, dtype=float), 0.0, np.pi / 2)
        coeff = fresnel_tm(self.index, theta) if self.polarization == "tm" else fresnel_te(self.index, theta)
        return np.abs(np.asarray(coeff)) ** 2


def segments_blocked(
    p0: np.ndarray,
    p1: np.ndarray,
    rects: np.ndarray,
    *,
    exclude: np.ndarray | None = None,
    margin_m: float = BODY_MARGIN_M,
    chunk: int = 2048,
) -> np.ndarray:
    """Which segments ``p0[i] -> p1[i]`` (arrays (N, 2), m) pass through the interior of any
    rectangle of ``rects`` ((M, 4): x_min, y_min, x_max, y_max, m). Returns bool (N,).

    ``exclude`` (N, k) int: rectangle indices each segment ignores (-1 for none), e.g. the
    bodies of the two vehicles a centre-to-centre segment joins. Liang-Barsky slab clipping,
    vectorised over segments x rectangles (in chunks of ``chunk`` segments to bound memory).
    """
    p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    if p0.shape != p1.shape:
        raise ValueError(f"segments_blocked: p0 {p0.shape} and p1 {p1.shape} differ in shape")
    rects = np.asarray(rects, dtype=float).reshape(-1, 4)
    out = np.zeros(len(p0), dtype=bool)
    if len(p0) == 0 or len(rects) == 0:
        return out
    lo = rects[:, :2] + margin_m  # (M, 2)
    hi = rects[:, 2:] - margin_m
    for start in range(0, len(p0), chunk):
        a = p0[start : start + chunk]
        d = p1[start : start + chunk] - a
        enter = np.zeros((len(a), len(rects)))
        leave = np.ones((len(a), len(rects)))
        for axis in (0, 1):
            ax = a[:, axis : axis + 1]
            dx = d[:, axis : axis + 1]
            flat = dx[:, 0] == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, dx[:, 0]))[:, None]
                ta = (lo[None, :, axis] - ax) * inv
                tb = (hi[None, :, axis] - ax) * inv
            near = np.minimum(ta, tb)
            far = np.maximum(ta, tb)
            if flat.any():  # parallel to this slab: inside it for all t, or never
                inside = (ax > lo[None, :, axis]) & (ax < hi[None, :, axis])
                near[flat] = np.where(inside[flat], -np.inf, np.inf)
                far[flat] = np.where(inside[flat], np.inf, -np.inf)
            np.maximum(enter, near, out=enter)
            np.minimum(leave, far, out=leave)
        hit = enter < leave
        if exclude is not None:
            ex = np.asarray(exclude, dtype=int).reshape(len(p0), -1)[start : start + chunk]
            rows = np.repeat(np.arange(len(ex)), ex.shape[1])
            cols = ex.ravel()
            keep = cols >= 0
            hit[rows[keep], cols[keep]] = False
        out[start : start + chunk] = hit.any(axis=1)
    return out


def wall_image_path(tx_xy: np.ndarray, rx_xy: np.ndarray, y_wall_m: float) -> dict[str, np.ndarray]:
    """Single specular reflection from the wall ``y = y_wall_m`` by the image method.

    ``tx_xy``, ``rx_xy``: (N, 2), m, both on the same side of the wall. Returns ``length_m``
    (N,), ``point_xy`` (N, 2) specular point, ``incidence_rad`` (N,) from the wall normal,
    ``aod_rad`` (N,) azimuth of departure at the transmitter, ``aoa_rad`` (N,) azimuth at the
    receiver of the direction the wave comes from.
    """
    tx = np.asarray(tx_xy, dtype=float).reshape(-1, 2)
    rx = np.asarray(rx_xy, dtype=float).reshape(-1, 2)
    image = tx.copy()
    image[:, 1] = 2.0 * y_wall_m - tx[:, 1]
    d = image - rx
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(d[:, 1] != 0, (y_wall_m - rx[:, 1]) / d[:, 1], 0.0)
    point = rx + frac[:, None] * d
    length = np.hypot(d[:, 0], d[:, 1])
    incidence = np.arctan2(np.abs(d[:, 0]), np.abs(d[:, 1]))
    leg1 = point - tx
    return {
        "length_m": length,
        "point_xy": point,
        "incidence_rad": incidence,
        "aod_rad": np.arctan2(leg1[:, 1], leg1[:, 0]),
        "aoa_rad": np.arctan2(d[:, 1], d[:, 0]),
    }


@dataclass(frozen=True)
class Paths:
    """Propagation paths between transmitters and receivers (one row per path).

    ``tx``/``rx``: indices into the caller's transmitter / receiver arrays; ``kind``:
    :data:`PATH_DIRECT`, :data:`PATH_LEFT_WALL` or :data:`PATH_RIGHT_WALL`; ``length_m``;
    ``aod_rad`` (global azimuth of departure), ``aoa_rad`` (global azimuth, seen from the
    receiver, of the direction the wave arrives from); ``reflection_power`` (|R|^2, 1 for the
    direct path); ``bounce_xy`` (N, 2) the specular point (NaN for direct paths); ``blocked``
    (True when any leg crosses a vehicle body; all False until tested).
    """

    tx: np.ndarray
    rx: np.ndarray
    kind: np.ndarray
    length_m: np.ndarray
    aod_rad: np.ndarray
    aoa_rad: np.ndarray
    reflection_power: np.ndarray
    bounce_xy: np.ndarray
    blocked: np.ndarray

    def select(self, mask: np.ndarray) -> Paths:
        """The rows where ``mask`` is True (a boolean mask or an index array)."""
        return Paths(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))

    def __len__(self) -> int:
        return len(self.tx)


def trace_paths(
    tx_xy: np.ndarray,
    rx_xy: np.ndarray,
    rects: np.ndarray | None,
    walls: Walls | None,
    *,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
) -> Paths:
    """Direct and single-wall-reflection paths for transmitter/receiver pairs.

    ``tx_xy`` (T, 2), ``rx_xy`` (R, 2), m; ``pairs`` = (tx indices, rx indices) to trace
    (default: every transmitter to every receiver); ``walls`` None for direct paths only;
    ``rects`` the vehicle bodies (M, 4) to test every leg against, or None to skip the
    blockage test (then :func:`test_blockage` can run it on a selection). Returns every path,
    blocked ones included (``blocked`` True), so callers can count LOS.
    """
    tx_xy = np.asarray(tx_xy, dtype=float).reshape(-1, 2)
    rx_xy = np.asarray(rx_xy, dtype=float).reshape(-1, 2)
    if pairs is None:
        ti, ri = np.meshgrid(np.arange(len(tx_xy)), np.arange(len(rx_xy)), indexing="ij")
        ti, ri = ti.ravel(), ri.ravel()
    else:
        ti, ri = (np.asarray(p, dtype=int).ravel() for p in pairs)
    t, r = tx_xy[ti], rx_xy[ri]
    d = r - t
    n = len(ti)
    parts = [
        dict(
            kind=np.full(n, PATH_DIRECT),
            length_m=np.hypot(d[:, 0], d[:, 1]),
            aod_rad=np.arctan2(d[:, 1], d[:, 0]),
            aoa_rad=np.arctan2(-d[:, 1], -d[:, 0]),
            reflection_power=np.ones(n),
            bounce_xy=np.full((n, 2), np.nan),
            tx=ti,
            rx=ri,
        )
    ]
    if walls is not None:
        for kind, y_wall in ((PATH_LEFT_WALL, walls.y_high_m), (PATH_RIGHT_WALL, walls.y_low_m)):
            img = wall_image_path(t, r, y_wall)
            parts.append(
                dict(
                    kind=np.full(n, kind),
                    length_m=img["length_m"],
                    aod_rad=img["aod_rad"],
                    aoa_rad=img["aoa_rad"],
                    reflection_power=walls.reflection_power(img["incidence_rad"]),
                    bounce_xy=img["point_xy"],
                    tx=ti,
                    rx=ri,
                )
            )
    fields = [f for f in Paths.__dataclass_fields__ if f != "blocked"]
    paths = Paths(
        **{f: np.concatenate([p[f] for p in parts]) for f in fields},
        blocked=np.zeros(n * len(parts), dtype=bool),
    )
    return paths if rects is None else test_blockage(paths, tx_xy, rx_xy, rects)


def test_blockage(paths: Paths, tx_xy: np.ndarray, rx_xy: np.ndarray, rects: np.ndarray) -> Paths:
    """``paths`` with ``blocked`` set: a direct path is tested as one segment, a reflected one
    as its two legs (transmitter -> specular point, specular point -> receiver)."""
    t = np.asarray(tx_xy, dtype=float).reshape(-1, 2)[paths.tx]
    r = np.asarray(rx_xy, dtype=float).reshape(-1, 2)[paths.rx]
    direct = paths.kind == PATH_DIRECT
    blocked = np.zeros(len(paths), dtype=bool)
    if direct.any():
        blocked[direct] = segments_blocked(t[direct], r[direct], rects)
    refl = ~direct
    if refl.any():
        b = paths.bounce_xy[refl]
        blocked[refl] = segments_blocked(t[refl], b, rects) | segments_blocked(b, r[refl], rects)
    return replace(paths, blocked=blocked)
