"""Start/goal tasks in a world, and exact clearance to its geometry.

`sample_tasks` draws pairs that are (1) in free space at least `clearance` [m] from
any segment or circle (checked on the exact geometry), (2) at least
`min_separation` [m] apart, and (3) mutually reachable for a disc robot: both lie
in the same 4-connected component of the grid inflated by the robot radius plus
half a cell diagonal (that margin makes the grid test conservative, see
`navdata.worlds.grid`). Sampling is restricted to the **largest** such component,
so closed-off pockets (the inside of a solid block, the space behind furniture)
are never used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navdata.worlds.grid import free_components, inflate, occupancy_grid
from navdata.worlds.params import ROBOT_RADIUS
from navdata.worlds.world import World

__all__ = ["Tasks", "sample_tasks", "exact_clearance", "check_seed"]

_CHUNK = 1 << 20  # max point×primitive pairs per vectorised block


@dataclass(frozen=True, eq=False)
class Tasks:
    """n start/goal pairs.

    Attributes:
        starts: float64 (n, 3): x [m], y [m], heading θ [rad] in (-π, π].
        goals: float64 (n, 2): x [m], y [m].
    """

    starts: np.ndarray
    goals: np.ndarray

    def __post_init__(self) -> None:
        s = np.ascontiguousarray(np.asarray(self.starts, dtype=np.float64))
        g = np.ascontiguousarray(np.asarray(self.goals, dtype=np.float64))
        if s.ndim != 2 or s.shape[1] != 3 or g.shape != (s.shape[0], 2):
            raise ValueError(f"Tasks need starts (n, 3) and goals (n, 2), got {s.shape}, {g.shape}")
        s.setflags(write=False)
        g.setflags(write=False)
        object.__setattr__(self, "starts", s)
        object.__setattr__(self, "goals", g)

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def __repr__(self) -> str:
        return f"Tasks(starts={self.starts.shape}, goals={self.goals.shape})"


def check_seed(seed: object, what: str = "seed") -> int:
    """Return `seed` as int if it is a non-negative integer (not bool), else ValueError."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what} must be a non-negative integer, got {seed!r}")
    if seed < 0:
        raise ValueError(f"{what} must be a non-negative integer, got {seed!r}")
    return int(seed)


def exact_clearance(world: World, xy: np.ndarray) -> np.ndarray:
    """Distance [m] from each point (M, 2) to the nearest segment or circle → (M,) float64.

    Points inside a circle get 0. A world without geometry gives +inf.
    """
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(pts), np.inf)
    seg, cir = world.segments, world.circles
    n_prim = max(len(seg) + len(cir), 1)
    block = max(1, _CHUNK // n_prim)
    for i in range(0, len(pts), block):
        p = pts[i : i + block]
        best = np.full(len(p), np.inf)
        if len(seg):
            a = seg[None, :, :2]
            d = seg[None, :, 2:] - a
            dd = (d**2).sum(-1)
            ap = p[:, None, :] - a
            t = np.clip((ap * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
            diff = ap - t[..., None] * d
            best = np.minimum(best, np.sqrt((diff**2).sum(-1)).min(axis=1))
        if len(cir):
            dc = np.hypot(p[:, None, 0] - cir[None, :, 0], p[:, None, 1] - cir[None, :, 1])
            best = np.minimum(best, np.maximum(dc - cir[None, :, 2], 0.0).min(axis=1))
        out[i : i + block] = best
    return out


def _check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"sample_tasks: {name} must be finite and {bound}, got {value!r}")
    return v


def sample_tasks(
    world: World,
    n: int,
    seed: int,
    *,
    robot_radius: float = ROBOT_RADIUS,
    clearance: float = 0.3,
    min_separation: float = 2.0,
    resolution: float = 0.05,
    max_rounds: int = 50,
) -> Tasks:
    """Sample `n` start/goal tasks (see module docstring), deterministic in `seed`.

    Args:
        world: the world.
        n: number of tasks (>= 1).
        seed: non-negative int.
        robot_radius: robot disc radius [m] for the reachability test.
        clearance: minimum exact distance [m] of starts and goals to any geometry.
        min_separation: minimum straight-line start–goal distance [m].
        resolution: grid cell size [m] for the reachability test.
        max_rounds: bound on sampling rounds; then ValueError (never hangs).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"sample_tasks: n must be a positive integer, got {n!r}")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)) or (
        max_rounds < 1
    ):
        raise ValueError(f"sample_tasks: max_rounds must be a positive integer, got {max_rounds!r}")
    seed = check_seed(seed)
    robot_radius = _check_positive("robot_radius", robot_radius)
    clearance = _check_positive("clearance", clearance, allow_zero=True)
    min_separation = _check_positive("min_separation", min_separation, allow_zero=True)
    resolution = _check_positive("resolution", resolution)

    grid = occupancy_grid(world, resolution)
    margin = 0.5 * math.sqrt(2.0) * resolution
    labels, sizes = free_components(inflate(grid, robot_radius + margin))
    if len(sizes) == 0:
        raise ValueError(
            f"world {world.family}/{world.seed} has no free space for a robot of radius "
            f"{robot_radius} m"
        )
    main = int(np.argmax(sizes))
    cells = np.flatnonzero(labels.ravel() == main)
    w = grid.shape[1]
    rng = np.random.default_rng(seed)
    batch = max(64, 4 * int(n))
    starts: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    got = 0
    for _ in range(max_rounds):
        pts = _draw_points(rng, cells, w, grid.origin, resolution, 2 * batch)
        ok = exact_clearance(world, pts) >= clearance
        s, g, oks, okg = pts[:batch], pts[batch:], ok[:batch], ok[batch:]
        sep = np.hypot(*(s - g).T) >= min_separation
        good = oks & okg & sep
        theta = np.pi - rng.uniform(0.0, 2.0 * np.pi, size=batch)
        take = np.flatnonzero(good)[: n - got]
        starts.append(np.column_stack([s[take], theta[take]]))
        goals.append(g[take])
        got += len(take)
        if got >= n:
            return Tasks(np.concatenate(starts), np.concatenate(goals))
    raise ValueError(
        f"sample_tasks: found only {got} of {n} tasks in world {world.family}/{world.seed} "
        f"with clearance {clearance} m and separation {min_separation} m after "
        f"{max_rounds} rounds (free space too small or constraints too tight)"
    )


def _draw_points(rng, cells: np.ndarray, w: int, origin, res: float, m: int) -> np.ndarray:
    pick = cells[rng.integers(0, len(cells), size=m)]
    jitter = rng.uniform(0.0, 1.0, size=(m, 2))
    x = origin[0] + (pick % w + jitter[:, 0]) * res
    y = origin[1] + (pick // w + jitter[:, 1]) * res
    return np.column_stack([x, y])
