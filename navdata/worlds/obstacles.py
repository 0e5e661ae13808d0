"""Obstacle placement shared by the generators: boxes and cylinders that keep passages open.

Every obstacle is placed by rejection sampling with an exact gap test
(`navdata.worlds.layout.obstacle_gap`): a *free-standing* obstacle keeps at least
`min_gap` [m] to all other geometry; a *wall-backed* one (furniture, boxes stacked
along a corridor wall) stands flush against an axis-aligned wall and keeps
`min_gap` to everything else. Positions inside `keep_out` discs (doorways) are
rejected. The generator then verifies connectivity on the inflated grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navdata.worlds.layout import (
    box_segments,
    connectivity_ok,
    nearest_segment,
    obstacle_gap,
    point_seg_dist,
)
from navdata.worlds.world import World

__all__ = ["ObstacleSpec", "Placed", "place_obstacles", "nearest_wall"]


@dataclass(frozen=True)
class ObstacleSpec:
    """What to scatter (sizes in metres)."""

    n_boxes: int = 0
    """Boxes to attempt."""
    n_cylinders: int = 0
    """Cylinders to attempt."""
    box_half: tuple[float, float] = (0.15, 0.35)
    """Range of box half-sizes [m] (each side drawn independently)."""
    cylinder_radius: tuple[float, float] = (0.08, 0.25)
    """Range of cylinder radii [m]."""
    wall_backed: float = 0.0
    """Probability [-] that a box stands flush against a wall instead of free-standing."""
    rotate: bool = False
    """Free-standing boxes get a random yaw (else axis-aligned)."""
    min_gap: float = 0.8
    """Smallest gap [m] an obstacle may leave to any other geometry."""
    tries: int = 20
    """Positions tried per obstacle before it is skipped."""


@dataclass
class Placed:
    """Accumulated geometry: segments (S, 4) and circles (C, 3) [m]. The first `n_walls`
    segments (those given at construction) are the walls furniture may stand against."""

    segments: np.ndarray
    circles: np.ndarray

    def __post_init__(self) -> None:
        self.n_walls = len(self.segments)

    @property
    def walls(self) -> np.ndarray:
        return self.segments[: self.n_walls]

    def add_box(self, box: np.ndarray) -> None:
        self.segments = np.concatenate([self.segments, box])

    def add_circle(self, c: np.ndarray) -> None:
        self.circles = np.concatenate([self.circles, c.reshape(1, 3)])


def nearest_wall(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance [m] from points (P, 2) to the nearest of `walls` (S, 4) → (P,)."""
    if len(walls) == 0 or len(points) == 0:
        return np.full(len(points), np.inf)
    out = np.empty(len(points))
    step = max(1, 200_000 // len(walls))
    for i in range(0, len(points), step):
        out[i : i + step] = point_seg_dist(points[i : i + step], walls).min(axis=1)
    return out


def keep_out_ok(xy: np.ndarray, reach: float, keep_out: np.ndarray) -> bool:
    """Whether `xy` [m] keeps `reach` [m] from every (K, 3) keep-out disc (x, y, r)."""
    if len(keep_out) == 0:
        return True
    d = np.hypot(keep_out[:, 0] - xy[0], keep_out[:, 1] - xy[1]) - keep_out[:, 2]
    return bool(d.min() >= reach)


def _snap_to_wall(
    xy: np.ndarray, hx: float, hy: float, walls: np.ndarray
) -> tuple[float, float] | None:
    """Move an axis-aligned box so its back side lies on the nearest axis-aligned wall,
    fully backed by it; None if that is impossible."""
    k, _ = nearest_segment(float(xy[0]), float(xy[1]), walls)
    if k < 0:
        return None
    x0, y0, x1, y1 = walls[k]
    if abs(y0 - y1) < 1e-9:  # horizontal wall
        lo, hi = min(x0, x1), max(x0, x1)
        if xy[0] - hx < lo or xy[0] + hx > hi:
            return None
        return float(xy[0]), float(y0 + (hy if xy[1] > y0 else -hy))
    if abs(x0 - x1) < 1e-9:
        lo, hi = min(y0, y1), max(y0, y1)
        if xy[1] - hy < lo or xy[1] + hy > hi:
            return None
        return float(x0 + (hx if xy[0] > x0 else -hx)), float(xy[1])
    return None


def place_obstacles(
    rng: np.random.Generator,
    placed: Placed,
    candidates: np.ndarray,
    spec: ObstacleSpec,
    *,
    jitter: float = 0.0,
    keep_out: np.ndarray | None = None,
    wall_dist: np.ndarray | None = None,
) -> list[tuple[str, int]]:
    """Scatter boxes then cylinders into `placed` (mutated in place).

    Args:
        rng: the generator's random stream.
        placed: geometry so far (walls, earlier obstacles); obstacles are appended.
        candidates: (P, 2) [m] allowed centre positions (e.g. free layout cell centres).
        spec: what to place.
        jitter: uniform ± jitter [m] added to candidate positions.
        keep_out: (K, 3) discs (x, y, r) [m] no obstacle may reach into (doorways).
        wall_dist: (P,) [m] precomputed distance of each candidate to the walls
            (`placed.segments` at the time of the call), to save recomputing it.

    Returns the list of ("box", first segment row) / ("circle", row) that were placed.
    """
    keep = np.zeros((0, 3)) if keep_out is None else np.asarray(keep_out).reshape(-1, 3)
    # Exact distance of every candidate to the walls: a cheap necessary condition that
    # discards hopeless positions before the exact gap test.
    if wall_dist is None:
        wall_dist = nearest_wall(candidates, placed.walls)
    out: list[tuple[str, int]] = []
    for _ in range(spec.n_boxes):
        row = len(placed.segments)
        if _try_box(rng, placed, candidates, wall_dist, spec, jitter, keep):
            out.append(("box", row))
    for _ in range(spec.n_cylinders):
        row = len(placed.circles)
        if _try_cylinder(rng, placed, candidates, wall_dist, spec, jitter, keep):
            out.append(("circle", row))
    return out


def _try_box(rng, placed: Placed, candidates, wall_dist, spec: ObstacleSpec, jitter, keep) -> bool:
    backed = bool(rng.random() < spec.wall_backed)
    hx, hy = rng.uniform(*spec.box_half, size=2)
    if backed:
        pool = np.flatnonzero(wall_dist <= max(hx, hy) + jitter + 0.5)
    else:
        pool = np.flatnonzero(wall_dist >= spec.min_gap + min(hx, hy) - jitter)
    if len(pool) == 0:
        return False
    for _t in range(spec.tries):
        xy = candidates[pool[rng.integers(len(pool))]] + rng.uniform(-jitter, jitter, 2)
        yaw = float(rng.uniform(0, np.pi)) if (spec.rotate and not backed) else 0.0
        if backed:
            snapped = _snap_to_wall(xy, hx, hy, placed.walls)
            if snapped is None:
                continue
            xy = np.array(snapped)
        if not keep_out_ok(xy, float(np.hypot(hx, hy)), keep):
            continue
        box = box_segments(xy[0], xy[1], hx, hy, yaw)
        gap = obstacle_gap(box, None, placed.segments, placed.circles, ignore_touching=backed)
        if gap >= spec.min_gap:
            placed.add_box(box)
            return True
    return False


def _try_cylinder(
    rng, placed: Placed, candidates, wall_dist, spec: ObstacleSpec, jitter, keep
) -> bool:
    r = float(rng.uniform(*spec.cylinder_radius))
    pool = np.flatnonzero(wall_dist >= spec.min_gap + r - jitter)
    if len(pool) == 0:
        return False
    for _t in range(spec.tries):
        xy = candidates[pool[rng.integers(len(pool))]] + rng.uniform(-jitter, jitter, 2)
        if not keep_out_ok(xy, r, keep):
            continue
        c = np.array([xy[0], xy[1], r])
        if obstacle_gap(np.zeros((0, 4)), c, placed.segments, placed.circles) >= spec.min_gap:
            placed.add_circle(c)
            return True
    return False


def finish_world(
    family: str,
    version: str,
    seed: int,
    params: dict,
    placed: Placed,
    size: tuple[float, float],
    probes: np.ndarray,
    n_fixed: int,
) -> World:
    """The World of `placed` (bounds (0, 0, *size) [m]), repaired for connectivity.

    Gap rules keep passages open; this is the safety net: while the robot's free space
    around `probes` (P, 2) is disconnected, drop the most recent obstacle (circles first,
    then 4-segment boxes) but never the first `n_fixed` segments (the walls).
    """

    def build() -> World:
        return World(family=family, seed=seed, generator_version=version, params=params,
                     bounds=(0.0, 0.0, float(size[0]), float(size[1])),
                     segments=placed.segments, circles=placed.circles,
                     name=f"{family}-{seed}")

    world = build()
    while not connectivity_ok(world, probes) and (
        len(placed.segments) > n_fixed or len(placed.circles)
    ):
        if len(placed.circles):
            placed.circles = placed.circles[:-1]
        else:
            placed.segments = placed.segments[:-4]
        world = build()
    return world
