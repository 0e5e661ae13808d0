"""A* global planner on the robot-radius-inflated grid, with a costmap-style clearance cost.

The planning grid is derived from the `World`'s exact geometry: cell (r, c)
(row = y, col = x, origin at the lower-left corner of the bounds, like
`navdata.worlds.grid.OccupancyGrid`) is free when the exact clearance of its
centre exceeds ``robot_radius + safety_margin``. The search is 8-connected
without corner cutting (a diagonal move needs both side cells free); a move
between cells a and b costs ``step × (c(a) + c(b)) / 2`` with step 1 or √2
cells and the cell cost ``c = 1 + clearance_weight · exp(-inflation_decay ·
(d − inscribed))`` (zero beyond ``inflation_radius``), d being the cell's
clearance: the shape of nav2's inflation layer. The heuristic is the octile
distance times the smallest cell cost, which is consistent, so the returned
path is optimal for this cost (checked against a plain Dijkstra in the tests).

Post-processing prunes the cell path by line of sight against the *exact*
geometry and keeps every processed segment at least as far from obstacles as
the cell path it replaces (capped at ``prune_clearance`` above the radius), then
optionally smooths it by Chaikin corner cutting (``smooth_iterations``), each cut
checked against the exact geometry too, so processed paths stay collision-free for the
robot's disc.

Failures (start/goal out of bounds or in collision, no free space, no path,
expansion budget spent) come back as ``PlanResult(success=False, reason=...)``.
"""

from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from navdata import exactmath
from navdata.experts.spatial import lattice_clearance, segments_clearance_capped
from navdata.experts.spatial import points_clearance_fast as points_clearance
from navdata.sim.config import RobotConfig
from navdata.worlds.world import World

log = logging.getLogger(__name__)

_SQRT2 = math.sqrt(2.0)
_DR = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
_DC = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)

STATUS_FOUND, STATUS_BUDGET, STATUS_UNREACHABLE = 0, 1, 2


@dataclass(frozen=True)
class PlannerConfig:
    """Global planner parameters."""

    resolution: float = 0.05
    """Planning grid cell size [m]."""
    safety_margin: float = 0.08
    """Added to the robot radius for the grid's free mask [m]: cells closer are occupied
    (0.08: paths keep >= 0.185 m from walls, the narrowest generated passage, 0.8 m,
    still has a 0.43 m wide free band)."""
    clearance_weight: float = 3.0
    """Peak extra cost factor next to the inflated obstacle edge [-]; 0 = shortest path."""
    inflation_decay: float = 6.0
    """Exponential decay of the clearance cost with distance [1/m] (nav2 cost_scaling_factor)."""
    inflation_radius: float = 0.6
    """Clearance beyond which the clearance cost is zero [m]."""
    prune_clearance: float = 0.15
    """Pruned segments keep at least min(radius + this, clearance of the cell path) [m]."""
    snap_radius: float = 0.25
    """A start/goal that is collision-free but inside the safety margin is moved to the
    nearest free cell within this distance [m]."""
    max_expansions: int = 0
    """Bound on node expansions; 0 = number of grid cells (every cell at most once)."""
    smooth_iterations: int = 0
    """Chaikin corner-cutting passes after pruning (0 = none); a cut is kept only if its
    segment keeps the pruning clearance against the exact geometry [-]."""

    def __post_init__(self) -> None:
        for name in ("resolution", "inflation_decay", "inflation_radius", "snap_radius"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"PlannerConfig.{name} must be positive, got {val!r}")
        for name in ("safety_margin", "clearance_weight", "prune_clearance"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"PlannerConfig.{name} must be >= 0, got {val!r}")
        if self.max_expansions < 0 or self.smooth_iterations < 0:
            raise ValueError("PlannerConfig.max_expansions and smooth_iterations must be >= 0")


SHORTEST_PATH_CONFIG = PlannerConfig(
    resolution=0.05, safety_margin=0.0, clearance_weight=0.0, prune_clearance=0.0
)
"""Pure-distance planning (no clearance term) used by `shortest_path_length`."""


@dataclass(frozen=True, eq=False)
class PlanningGrid:
    """The grid a world is planned on.

    Attributes:
        free: (H, W) bool, plannable cells.
        clearance: (H, W) float64, exact clearance of each cell centre [m] (-1 outside);
            in worlds searched through the acceleration grid (>= 512 items) values of at
            least inflation_radius + 0.5 m may read as that cap (free mask and cost alike).
        cost: (H, W) float64, cell cost factor >= 1 [-].
        origin: (x, y) of the lower-left corner of cell (0, 0) [m].
        resolution: cell size [m].
        robot_radius: radius the grid is inflated for [m].
    """

    free: np.ndarray
    clearance: np.ndarray
    cost: np.ndarray
    origin: tuple[float, float]
    resolution: float
    robot_radius: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    def cell_of(self, xy: np.ndarray) -> tuple[int, int]:
        """(row, col) of the cell containing world point (x, y) (may be out of range)."""
        c = int(math.floor((xy[0] - self.origin[0]) / self.resolution))
        r = int(math.floor((xy[1] - self.origin[1]) / self.resolution))
        return r, c

    def centers(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(M, 2) world coordinates [m] of cell centres."""
        x = self.origin[0] + (np.asarray(cols) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(rows) + 0.5) * self.resolution
        return np.stack([x, y], axis=-1).astype(np.float64)


@dataclass(frozen=True)
class PlanResult:
    """Outcome of one query.

    Attributes:
        success: a path was found.
        path: (M, 2) float64 waypoints [m] from start to goal (post-processed); (0, 2) on failure.
        cost: path cost under the planner's cost [m-equivalent]; inf on failure.
        length: Euclidean length of `path` [m]; inf on failure.
        expansions: nodes expanded by the search.
        reason: "" on success, else a one-line explanation.
        cell_path: (K, 2) int64 (row, col) cells of the raw A* path.
    """

    success: bool
    path: np.ndarray
    cost: float
    length: float
    expansions: int
    reason: str
    cell_path: np.ndarray

    def __repr__(self) -> str:
        return (
            f"PlanResult(success={self.success}, path={self.path.shape}, cost={self.cost:.3f}, "
            f"length={self.length:.3f}, expansions={self.expansions}, reason={self.reason!r})"
        )


def cell_costs(clearance: np.ndarray, robot_radius: float, config: PlannerConfig) -> np.ndarray:
    """Costmap-inflation cell cost factor (>= 1) from clearance [m]."""
    d = np.maximum(np.asarray(clearance, dtype=np.float64) - robot_radius, 0.0)
    f = exactmath.exp(-config.inflation_decay * d)  # the C library's: CPU-independent
    f[np.asarray(clearance) > config.inflation_radius] = 0.0
    return 1.0 + config.clearance_weight * f


@lru_cache(maxsize=64)
def planning_grid(world: World, robot_radius: float, config: PlannerConfig) -> PlanningGrid:
    """The (cached) planning grid of a world for a robot radius [m]."""
    if not (math.isfinite(robot_radius) and robot_radius > 0):
        raise ValueError(f"robot_radius must be positive, got {robot_radius!r}")
    xmin, ymin, xmax, ymax = world.bounds
    res = config.resolution
    w = max(1, int(math.ceil((xmax - xmin) / res - 1e-9)))
    h = max(1, int(math.ceil((ymax - ymin) / res - 1e-9)))
    origin = (float(xmin), float(ymin))
    # beyond `cap` neither the free mask nor the cost changes, so large worlds stop there
    cap = max(config.inflation_radius, robot_radius + config.safety_margin) + 0.5
    clear = lattice_clearance(world, origin, res, h, w, cap)
    free = clear > robot_radius + config.safety_margin
    cost = cell_costs(clear, robot_radius, config)
    for a in (free, clear, cost):
        a.setflags(write=False)
    return PlanningGrid(free, clear, cost, origin, res, float(robot_radius))


@njit(cache=True)
def _astar_kernel(free, cost, start, goal, cmin, max_exp):  # type: ignore[no-untyped-def]
    h, w = free.shape
    n = h * w
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    gr, gc = goal // w, goal % w
    sqrt2 = math.sqrt(2.0)
    g[start] = 0.0
    dr0, dc0 = abs(start // w - gr), abs(start % w - gc)
    h0 = (max(dr0, dc0) + (sqrt2 - 1.0) * min(dr0, dc0)) * cmin
    heap = [(h0, h0, start)]
    expansions = 0
    while len(heap) > 0:
        _, _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        expansions += 1
        if u == goal:
            return g[goal], parent, expansions, 0
        if expansions >= max_exp:
            return np.inf, parent, expansions, 1
        ur, uc = u // w, u % w
        for k in range(8):
            dr, dc = _DR[k], _DC[k]
            vr, vc = ur + dr, uc + dc
            if vr < 0 or vr >= h or vc < 0 or vc >= w or not free[vr, vc]:
                continue
            step = 1.0
            if dr != 0 and dc != 0:
                if not (free[ur + dr, uc] and free[ur, uc + dc]):
                    continue
                step = sqrt2
            v = vr * w + vc
            if closed[v]:
                continue
            ng = g[u] + step * 0.5 * (cost[ur, uc] + cost[vr, vc])
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                ar, ac = abs(vr - gr), abs(vc - gc)
                hv = (max(ar, ac) + (sqrt2 - 1.0) * min(ar, ac)) * cmin
                heapq.heappush(heap, (ng + hv, hv, v))
    return np.inf, parent, expansions, 2


def astar_cells(
    free: np.ndarray,
    cost: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    max_expansions: int = 0,
) -> tuple[float, np.ndarray, int, int]:
    """A* on a boolean grid with a per-cell cost factor (units: cells).

    Args:
        free: (H, W) bool, traversable cells.
        cost: (H, W) float, cost factor of each cell (> 0).
        start, goal: (row, col), both free.
        max_expansions: bound on expansions (0 = H·W).

    Returns:
        (cost in cell units or inf, (K, 2) int64 cell path start→goal (empty on failure),
        expansions, status) with status STATUS_FOUND / STATUS_BUDGET / STATUS_UNREACHABLE.
    """
    free = np.ascontiguousarray(free, dtype=np.bool_)
    cost = np.ascontiguousarray(cost, dtype=np.float64)
    h, w = free.shape
    s = start[0] * w + start[1]
    gidx = goal[0] * w + goal[1]
    cmin = float(cost[free].min()) if free.any() else 1.0
    budget = int(max_expansions) if max_expansions > 0 else h * w
    total, parent, expansions, status = _astar_kernel(free, cost, s, gidx, cmin, budget)
    if status != STATUS_FOUND:
        return math.inf, np.zeros((0, 2), dtype=np.int64), int(expansions), int(status)
    cells = [gidx]
    while cells[-1] != s:
        cells.append(int(parent[cells[-1]]))
    idx = np.array(cells[::-1], dtype=np.int64)
    return float(total), np.stack([idx // w, idx % w], axis=1), int(expansions), STATUS_FOUND


def _snap(
    world: World, grid: PlanningGrid, xy: np.ndarray, snap_radius: float
) -> tuple[int, int] | None:
    """Nearest free cell to xy within snap_radius [m] reachable in a straight line, or None."""
    r0, c0 = grid.cell_of(xy)
    k = int(math.ceil(snap_radius / grid.resolution)) + 1
    h, w = grid.shape
    r_lo, r_hi = max(0, r0 - k), min(h, r0 + k + 1)
    c_lo, c_hi = max(0, c0 - k), min(w, c0 + k + 1)
    if r_lo >= r_hi or c_lo >= c_hi:
        return None
    rows, cols = np.nonzero(grid.free[r_lo:r_hi, c_lo:c_hi])
    if rows.size == 0:
        return None
    rows, cols = rows + r_lo, cols + c_lo
    centers = grid.centers(rows, cols)
    d = np.linalg.norm(centers - xy, axis=1)
    near = d <= snap_radius
    if not near.any():
        return None
    rows, cols, centers, d = rows[near], cols[near], centers[near], d[near]
    # the straight move from xy to the cell must itself be collision-free (not through a wall)
    segs = np.concatenate([np.repeat(xy[None], len(d), 0), centers], axis=1)
    ok = segments_clearance_capped(world, segs, grid.robot_radius + 1.0) > grid.robot_radius
    if not ok.any():
        return None
    order = np.lexsort((np.arange(len(d)), d))  # nearest first, ties by index: deterministic
    i = int(order[ok[order]][0])
    return int(rows[i]), int(cols[i])


def _fail(reason: str, expansions: int = 0) -> PlanResult:
    empty = np.zeros((0, 2))
    return PlanResult(
        False, empty, math.inf, math.inf, expansions, reason, np.zeros((0, 2), np.int64)
    )


def _fmt(xy: np.ndarray) -> str:
    return f"({xy[0]:.3f}, {xy[1]:.3f})"


def _endpoint(
    world: World, grid: PlanningGrid, xy: np.ndarray, what: str, snap_radius: float
) -> tuple[tuple[int, int] | None, str]:
    xmin, ymin, xmax, ymax = world.bounds
    if not (np.isfinite(xy).all() and xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
        return None, f"{what} {_fmt(xy)} is out of the world bounds {world.bounds}"
    clear = float(points_clearance(world, xy[None])[0])
    if clear <= grid.robot_radius:
        return None, (
            f"{what} {_fmt(xy)} is in collision "
            f"(clearance {clear:.3f} m <= robot radius {grid.robot_radius} m)"
        )
    cell = _snap(world, grid, xy, snap_radius)
    if cell is None:
        return None, f"{what} {_fmt(xy)} has no free planning cell within {snap_radius} m"
    return cell, ""


def plan(
    world: World,
    start: np.ndarray,
    goal: np.ndarray,
    robot_radius: float = RobotConfig.radius,
    config: PlannerConfig | None = None,
    prune: bool = True,
) -> PlanResult:
    """Plan a collision-free path from start (x, y) to goal (x, y) [m] for a disc robot."""
    config = config or PlannerConfig()
    start = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
    goal = np.asarray(goal, dtype=np.float64).reshape(-1)[:2]
    grid = planning_grid(world, float(robot_radius), config)
    if not grid.free.any():
        return _fail("the world has no free space for the robot's radius")
    s_cell, why = _endpoint(world, grid, start, "start", config.snap_radius)
    if s_cell is None:
        return _fail(why)
    g_cell, why = _endpoint(world, grid, goal, "goal", config.snap_radius)
    if g_cell is None:
        return _fail(why)
    total, cells, expansions, status = astar_cells(
        grid.free, grid.cost, s_cell, g_cell, config.max_expansions
    )
    if status == STATUS_UNREACHABLE:
        return _fail("the goal is not reachable from the start", expansions)
    if status == STATUS_BUDGET:
        return _fail(f"search stopped after {expansions} expansions (budget)", expansions)
    centers = grid.centers(cells[:, 0], cells[:, 1])
    raw = np.concatenate([start[None], centers, goal[None]])
    raw = _dedupe(raw)
    path = prune_path(world, raw, grid.robot_radius, config.prune_clearance) if prune else raw
    if config.smooth_iterations:
        need = grid.robot_radius + min(config.prune_clearance, config.safety_margin)
        path = smooth_path(world, path, max(need, grid.robot_radius + 1e-6),
                           config.smooth_iterations)
    return PlanResult(
        True, path, total * grid.resolution, path_length(path), expansions, "", cells
    )


def _dedupe(path: np.ndarray) -> np.ndarray:
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9
    return path[keep]


def path_length(path: np.ndarray) -> float:
    """Euclidean length of a (M, 2) polyline [m]."""
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def prune_path(
    world: World, path: np.ndarray, robot_radius: float, prune_clearance: float
) -> np.ndarray:
    """Line-of-sight pruning (string pulling) checked against the exact geometry.

    From each kept vertex i the farthest vertex j is kept whose straight segment i→j
    has exact clearance >= min(robot_radius + prune_clearance, the smallest clearance of
    the original segments between i and j), and always > robot_radius.
    """
    path = np.asarray(path, dtype=np.float64)
    m = len(path)
    if m <= 2:
        return path.copy()
    cap = robot_radius + prune_clearance
    qcap = max(cap, robot_radius + 1e-6)  # the largest `need` below: capped queries suffice
    seg_clear = segments_clearance_capped(world, np.concatenate([path[:-1], path[1:]], axis=1),
                                          qcap)
    out = [0]
    i = 0
    while i < m - 1:
        js = np.arange(i + 2, m)
        if js.size:
            need = np.minimum(cap, np.minimum.accumulate(seg_clear[i : m - 1])[1:])
            need = np.maximum(need, robot_radius + 1e-6)
            q = np.concatenate([np.repeat(path[i][None], js.size, 0), path[js]], axis=1)
            ok = segments_clearance_capped(world, q, qcap) >= need
            # Farthest vertex that is visible; the next vertex (i+1) is always acceptable.
            j = int(js[np.nonzero(ok)[0][-1]]) if ok.any() else i + 1
        else:
            j = i + 1
        out.append(j)
        i = j
    return path[out]


def relax_path(
    world: World, path: np.ndarray, min_clearance: float, iterations: int = 6
) -> np.ndarray:
    """Pull interior vertices toward the chord of their neighbours (taut string).

    Each vertex moves the largest fraction t in {1, 1/2, ..., 1/64} of the way to its
    projection on the neighbours' chord for which both adjacent segments keep exact
    clearance >= min_clearance [m]; repeated `iterations` times, then pruned again.
    Used for shortest-path lengths, where it removes the grid's quantisation.
    """
    path = np.asarray(path, dtype=np.float64).copy()
    ts = 0.5 ** np.arange(7)
    for _ in range(iterations):
        for i in range(1, len(path) - 1):
            a, v, b = path[i - 1], path[i], path[i + 1]
            ab = b - a
            den = float(ab @ ab)
            t = 0.0 if den == 0 else float(np.clip((v - a) @ ab / den, 0.0, 1.0))
            target = a + t * ab
            cand = v[None] + ts[:, None] * (target - v)[None]
            segs = np.concatenate(
                [
                    np.concatenate([np.repeat(a[None], len(ts), 0), cand], axis=1),
                    np.concatenate([cand, np.repeat(b[None], len(ts), 0)], axis=1),
                ]
            )
            clear = segments_clearance_capped(world, segs, min_clearance).reshape(2, len(ts))
            clear = clear.min(axis=0)
            ok = np.nonzero(clear >= min_clearance)[0]
            if ok.size:
                path[i] = cand[ok[0]]
    return prune_path(world, path, min_clearance, 0.0)


def smooth_path(
    world: World, path: np.ndarray, min_clearance: float, iterations: int = 2
) -> np.ndarray:
    """Chaikin corner cutting: each interior vertex P_i becomes the two points 1/4 of the
    way along its adjacent segments, when the cut segment between them keeps exact
    clearance >= min_clearance [m] (else P_i stays). Endpoints never move."""
    path = np.asarray(path, dtype=np.float64)
    for _ in range(iterations):
        if len(path) < 3:
            break
        a, v, b = path[:-2], path[1:-1], path[2:]
        q0 = 0.75 * v + 0.25 * a
        q1 = 0.75 * v + 0.25 * b
        cut = np.concatenate([q0, q1], axis=1)
        ok = segments_clearance_capped(world, cut, min_clearance) >= min_clearance
        pts = [path[0]]
        for i in range(len(v)):
            pts += [q0[i], q1[i]] if ok[i] else [v[i]]
        pts.append(path[-1])
        path = np.stack(pts)
    return path


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every `spacing` [m] along a (M, 2) polyline, endpoints included."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return path.copy()
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(math.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])], axis=1)


def shortest_path_length(
    world: World, start: np.ndarray, goal: np.ndarray,
    robot_radius: float = RobotConfig.radius,
) -> float:
    """Length [m] of the shortest collision-free path for a disc of `robot_radius`.

    Pure distance cost (no clearance term) on a 0.05 m grid, then line-of-sight
    pruning and vertex relaxation against the exact geometry (clearance >=
    robot_radius), which remove the grid's 8-direction bias and quantisation: the
    result is within a few cm of the true geodesic and never below the length of a
    collision-free path. Returns inf when the goal cannot be reached.
    """
    res = plan(world, start, goal, robot_radius, SHORTEST_PATH_CONFIG, prune=True)
    if not res.success:
        return math.inf
    return path_length(relax_path(world, res.path, robot_radius + 1e-6))
