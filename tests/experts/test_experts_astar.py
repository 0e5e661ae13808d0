"""A* against a plain Dijkstra, bad input, and collision-free post-processing."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from navdata.experts import astar
from navdata.experts.geometry import points_clearance
from navdata.worlds.world import World

MOVES = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]


def dijkstra(free: np.ndarray, cost: np.ndarray, s: tuple, g: tuple) -> float:
    """Exhaustive Dijkstra with the planner's move rules, written plainly."""
    h, w = free.shape
    dist = {s: 0.0}
    heap = [(0.0, s)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for dr, dc in MOVES:
            v = (u[0] + dr, u[1] + dc)
            if not (0 <= v[0] < h and 0 <= v[1] < w) or not free[v]:
                continue
            if dr and dc and not (free[u[0] + dr, u[1]] and free[u[0], u[1] + dc]):
                continue
            step = math.sqrt(2.0) if dr and dc else 1.0
            nd = d + step * 0.5 * (cost[u] + cost[v])
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist.get(g, math.inf)


def path_cost(cells: np.ndarray, free: np.ndarray, cost: np.ndarray) -> float:
    total = 0.0
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        dr, dc = int(b[0] - a[0]), int(b[1] - a[1])
        assert (dr, dc) in MOVES
        assert free[tuple(b)]
        if dr and dc:
            assert free[a[0] + dr, a[1]] and free[a[0], a[1] + dc], "corner cut"
        step = math.sqrt(2.0) if dr and dc else 1.0
        total += step * 0.5 * (cost[tuple(a)] + cost[tuple(b)])
    return total


def test_astar_matches_dijkstra_on_random_grids() -> None:
    rng = np.random.default_rng(1234)
    checked_found = checked_unreachable = 0
    for trial in range(150):
        h, w = rng.integers(3, 16, size=2)
        free = rng.random((h, w)) > rng.uniform(0.1, 0.45)
        cost = 1.0 + rng.uniform(0, 4) * rng.random((h, w)) ** 2
        cells = np.argwhere(free)
        if len(cells) < 2:
            continue
        s, g = (tuple(int(x) for x in cells[i]) for i in rng.choice(len(cells), 2, False))
        total, path, _, status = astar.astar_cells(free, cost, s, g)
        ref = dijkstra(free, cost, s, g)
        if math.isinf(ref):
            assert status == astar.STATUS_UNREACHABLE and math.isinf(total), trial
            checked_unreachable += 1
        else:
            assert status == astar.STATUS_FOUND, trial
            assert total == pytest.approx(ref, rel=1e-9, abs=1e-9), trial
            assert tuple(path[0]) == s and tuple(path[-1]) == g
            assert path_cost(path, free, cost) == pytest.approx(total, rel=1e-9)
            checked_found += 1
    assert checked_found > 80 and checked_unreachable > 5


def test_astar_budget_is_bounded() -> None:
    free = np.ones((50, 50), dtype=bool)
    _, path, expansions, status = astar.astar_cells(
        free, np.ones((50, 50)), (0, 0), (49, 49), max_expansions=10
    )
    assert status == astar.STATUS_BUDGET and expansions == 10 and len(path) == 0


def box_world(segments: list | None = None, circles: list | None = None, size: float = 4.0):
    walls = [[0, 0, size, 0], [size, 0, size, size], [size, size, 0, size], [0, size, 0, 0]]
    return World(
        family="custom",
        seed=-1,
        generator_version="test",
        bounds=(0.0, 0.0, size, size),
        segments=np.array(walls + (segments or []), dtype=float),
        circles=np.array(circles or [], dtype=float).reshape(-1, 3),
    )


def test_plan_around_wall_is_collision_free() -> None:
    world = box_world([[2.0, 0.0, 2.0, 3.2]], [[1.0, 2.0, 0.3]])
    res = astar.plan(world, [0.5, 0.5], [3.5, 0.5])
    assert res.success, res.reason
    assert res.path[:, 1].max() > 3.2  # it goes around the wall's end
    assert len(res.path) < len(res.cell_path)  # pruning removed vertices
    dense = astar.resample_path(res.path, 0.005)
    assert points_clearance(world, dense).min() >= 0.105
    # the cost includes the clearance term, so it is at least the geometric length
    assert res.cost >= astar.path_length(res.path) - 1e-9


def test_shortest_path_length_close_to_geodesic() -> None:
    world = box_world()
    assert astar.shortest_path_length(world, [0.5, 0.5], [3.5, 3.5]) == pytest.approx(
        math.sqrt(18), abs=1e-6
    )
    # around a wall: the true shortest path wraps the wall end at the robot's radius
    world = box_world([[2.0, 0.0, 2.0, 3.0]])
    length = astar.shortest_path_length(world, [1.0, 1.0], [3.0, 1.0])
    r, d = 0.105, math.hypot(1.0, 2.0)
    # two tangents to the disc of radius r around the wall end, plus the arc between them
    arc = math.pi - 2 * (math.acos(r / d) - math.atan2(2.0, 1.0))  # [rad]
    geodesic = 2 * math.sqrt(d * d - r * r) + r * arc
    assert geodesic == pytest.approx(4.7096, abs=1e-3)
    assert geodesic - 1e-6 <= length <= geodesic + 0.06


@pytest.mark.parametrize(
    ("start", "goal", "needle"),
    [
        ([-1.0, 1.0], [3.0, 3.0], "start"),
        ([1.0, 1.0], [3.0, 9.0], "out of the world bounds"),
        ([1.0, 2.0], [3.0, 3.0], "in collision"),  # inside the disc
        ([1.0, 1.0], [2.0, 1.05], "in collision"),  # goal against the wall
        ([1.0, 1.0], [3.0, float("nan")], "out of the world bounds"),
    ],
)
def test_plan_bad_endpoints(start: list, goal: list, needle: str) -> None:
    world = box_world([[2.0, 1.0, 2.0, 3.0]], [[1.0, 2.0, 0.3]])
    res = astar.plan(world, start, goal)
    assert not res.success and needle in res.reason
    assert "\n" not in res.reason and res.path.shape == (0, 2)


def test_plan_unreachable_goal() -> None:
    world = box_world([[2.0, 0.0, 2.0, 4.0]])  # wall splits the box in two
    res = astar.plan(world, [1.0, 1.0], [3.0, 3.0])
    assert not res.success and "not reachable" in res.reason and res.expansions > 0
    assert math.isinf(astar.shortest_path_length(world, [1.0, 1.0], [3.0, 3.0]))


def test_plan_no_free_space() -> None:
    world = box_world(size=0.15)
    res = astar.plan(world, [0.075, 0.075], [0.08, 0.08])
    assert not res.success and "no free space" in res.reason


@pytest.mark.parametrize("family", ["corridor", "house", "office", "maze"])
def test_processed_paths_are_collision_free_in_generated_worlds(family: str) -> None:
    """Every point of the pruned path (sampled every 5 mm) keeps the robot's radius from
    the exact geometry, checked with the worlds package's own exact_clearance."""
    from navdata.worlds import exact_clearance, generate, sample_tasks

    for seed in (3, 4):
        world = generate(family, seed)
        tasks = sample_tasks(world, 4, seed)
        for cfg in (astar.PlannerConfig(), astar.PlannerConfig(resolution=0.1)):
            for s, g in zip(tasks.starts, tasks.goals, strict=True):
                res = astar.plan(world, s[:2], g, 0.105, cfg)
                assert res.success, res.reason
                np.testing.assert_allclose(res.path[0], s[:2])
                np.testing.assert_allclose(res.path[-1], g)
                dense = astar.resample_path(res.path, 0.005)
                assert exact_clearance(world, dense).min() >= 0.105
        length = astar.shortest_path_length(world, tasks.starts[0, :2], tasks.goals[0])
        assert np.linalg.norm(tasks.goals[0] - tasks.starts[0, :2]) <= length < math.inf


def test_smoothing_keeps_paths_collision_free() -> None:
    from navdata.worlds import exact_clearance, generate, sample_tasks

    world = generate("house", 21)
    tasks = sample_tasks(world, 6, 21)
    cfg = astar.PlannerConfig(smooth_iterations=3)
    smoothed_any = False
    for s, g in zip(tasks.starts, tasks.goals, strict=True):
        plain = astar.plan(world, s[:2], g)
        res = astar.plan(world, s[:2], g, 0.105, cfg)
        assert res.success and plain.success
        np.testing.assert_allclose(res.path[[0, -1]], plain.path[[0, -1]])
        assert exact_clearance(world, astar.resample_path(res.path, 0.005)).min() >= 0.105
        smoothed_any |= len(res.path) > len(plain.path)
        assert res.length <= plain.length + 1e-9  # corner cutting never lengthens a path
    assert smoothed_any
    with pytest.raises(ValueError, match="smooth_iterations"):
        astar.PlannerConfig(smooth_iterations=-1)


def test_start_inside_the_safety_margin_is_snapped_without_crossing_walls() -> None:
    world = box_world([[2.0, 0.0, 2.0, 3.0]])  # thin wall; start 0.13 m left of it
    res = astar.plan(world, [1.87, 1.0], [1.0, 2.0])
    assert res.success, res.reason
    dense = astar.resample_path(res.path, 0.005)
    assert points_clearance(world, dense).min() >= 0.105
    assert (res.path[:, 0] < 2.0).all()  # stays on its side of the wall
