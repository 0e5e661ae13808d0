"""Expert throughput: frames/s of sim step + DWA decision + (re)planning, N = 256 vs N = 1.

Also A* planning time per query on house worlds (planning grid cached per world, its
one-off build time reported separately). Worlds come from the train split; episodes
are recycled from a fixed pool so every env is always busy.

    .venv/bin/python benchmarks/expert_throughput.py [--steps 200] [--n 256]

Last line: JSON {"frames_per_s": {"1": ..., "256": ...}, "astar_ms": {"median": ..., "p95": ...}}.
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import time

import numpy as np

from navdata.experts.astar import PlannerConfig, astar_cells, plan, planning_grid
from navdata.experts.policy import ExpertConfig, ExpertPolicy
from navdata.sim.config import RobotConfig
from navdata.sim.core import BatchSim
from navdata.sim.runner import EpisodeEnds, EpisodeList, EpisodeRunner
from navdata.worlds import FAMILIES, SEED_SPLITS, generate, sample_tasks


def episode_pool(worlds_per_family: int, tasks_per_world: int) -> list[tuple]:
    lo = SEED_SPLITS["train"][0]
    pool = []
    for fam in FAMILIES:
        for k in range(worlds_per_family):
            w = generate(fam, lo + k)
            t = sample_tasks(w, tasks_per_world, lo + k)
            pool += [(w, t.starts[j], t.goals[j]) for j in range(tasks_per_world)]
    return pool


def pool_source(pool: list[tuple]) -> EpisodeList:
    """Endless episode source: the pool's episodes in turn, recycled."""
    return EpisodeList(range(len(pool)), [e[0] for e in pool], np.stack([e[1] for e in pool]),
                       np.stack([e[2] for e in pool]), cycle=True)


def frames_per_s(n: int, steps: int, pool: list[tuple], warmup: int = 10) -> tuple[float, int]:
    """Frames/s over `steps` batched steps with N envs; also returns episodes finished."""
    ends = EpisodeEnds()
    runner = EpisodeRunner(BatchSim(n), ExpertPolicy(n), pool_source(pool), [ends])
    runner.run(max_steps=warmup)
    before = ends.arrays()["key"].size
    t0 = time.perf_counter()
    runner.run(max_steps=steps)
    dt = time.perf_counter() - t0
    return n * steps / dt, ends.arrays()["key"].size - before


RADIUS = RobotConfig().radius


def astar_times(
    n_worlds: int, tasks: int, cfg: PlannerConfig
) -> tuple[np.ndarray, np.ndarray, tuple]:
    lo = SEED_SPLITS["train"][0]
    q_ms, grid_ms = [], []
    shape = (0, 0)
    for k in range(n_worlds):
        w = generate("house", lo + 500 + k)
        t0 = time.perf_counter()
        g = planning_grid(w, RADIUS, cfg)
        grid_ms.append(1e3 * (time.perf_counter() - t0))
        shape = g.shape
        t = sample_tasks(w, tasks, k)
        for j in range(tasks):
            t0 = time.perf_counter()
            res = plan(w, t.starts[j, :2], t.goals[j], RADIUS, cfg)
            q_ms.append(1e3 * (time.perf_counter() - t0))
            assert res.success, res.reason
    return np.array(q_ms), np.array(grid_ms), shape


def python_astar(free: np.ndarray, cost: np.ndarray, s: tuple, g: tuple) -> float:
    """Reference: the same A* (moves, cost, heuristic) as a plain-Python heapq loop."""
    h, w = free.shape
    cmin = float(cost[free].min())

    def heur(r: int, c: int) -> float:
        dr, dc = abs(r - g[0]), abs(c - g[1])
        return (max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc)) * cmin

    dist = {s: 0.0}
    heap = [(heur(*s), s)]
    closed = set()
    while heap:
        _, u = heapq.heappop(heap)
        if u in closed:
            continue
        if u == g:
            return dist[u]
        closed.add(u)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                v = (u[0] + dr, u[1] + dc)
                if (dr == dc == 0) or not (0 <= v[0] < h and 0 <= v[1] < w) or not free[v]:
                    continue
                if dr and dc and not (free[u[0] + dr, u[1]] and free[u[0], u[1] + dc]):
                    continue
                nd = dist[u] + (math.sqrt(2) if dr and dc else 1.0) * 0.5 * (cost[u] + cost[v])
                if nd < dist.get(v, math.inf):
                    dist[v] = nd
                    heapq.heappush(heap, (nd + heur(*v), v))
    return math.inf


def astar_vs_python(n_queries: int) -> tuple[float, float]:
    """Median ms of the numba A* kernel and of the plain-Python reference, same queries."""
    lo = SEED_SPLITS["train"][0]
    cfg = PlannerConfig()
    fast, slow = [], []
    for k in range(n_queries):
        w = generate("house", lo + 500 + k)
        g = planning_grid(w, RADIUS, cfg)
        t = sample_tasks(w, 1, k)
        cells = [g.cell_of(t.starts[0, :2]), g.cell_of(t.goals[0])]
        if not all(g.free[c] for c in cells):
            continue
        t0 = time.perf_counter()
        c_fast = astar_cells(g.free, g.cost, *cells)[0]
        fast.append(1e3 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        c_slow = python_astar(g.free, g.cost, *cells)
        slow.append(1e3 * (time.perf_counter() - t0))
        assert abs(c_fast - c_slow) < 1e-6 * max(1.0, c_slow), (c_fast, c_slow)
    return float(np.median(fast)), float(np.median(slow))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="timed batched steps")
    ap.add_argument("--n", type=int, default=256, help="batch size")
    ap.add_argument("--astar-worlds", type=int, default=10)
    args = ap.parse_args()
    pool = episode_pool(worlds_per_family=8, tasks_per_world=16)
    expert_planner = ExpertConfig().planner
    for w, _, _ in pool[:: 16]:  # warm the planning-grid cache (its build time is reported)
        planning_grid(w, RADIUS, expert_planner)
    frames_per_s(4, 5, pool, warmup=2)  # compile
    fps_n, fin_n = frames_per_s(args.n, args.steps, pool)
    fps_1, fin_1 = frames_per_s(1, max(500, args.steps), pool)  # several episodes
    q, grid, shape = astar_times(args.astar_worlds, 10, PlannerConfig(resolution=0.05))
    qe, grid_e, shape_e = astar_times(args.astar_worlds, 10, expert_planner)
    k_fast, k_py = astar_vs_python(5)
    print(f"{'N':>6} {'frames/s':>10} {'episodes':>9}")
    print(f"{args.n:>6} {fps_n:>10.0f} {fin_n:>9}")
    print(f"{1:>6} {fps_1:>10.0f} {fin_1:>9}")
    print(f"speed-up N={args.n} over N=1: {fps_n / fps_1:.1f}x; reference (Gazebo, 0.5 s/frame): "
          "2 frames/s")
    print(f"A* on house worlds ({shape[0]}x{shape[1]} cells at 0.05 m, {q.size} queries): "
          f"median {np.median(q):.2f} ms, p95 {np.percentile(q, 95):.2f} ms; "
          f"planning grid build median {np.median(grid):.1f} ms per world (cached)")
    print(f"A* as the expert plans ({shape_e[0]}x{shape_e[1]} cells at "
          f"{expert_planner.resolution} m): median {np.median(qe):.2f} ms, "
          f"p95 {np.percentile(qe, 95):.2f} ms; grid build median {np.median(grid_e):.1f} ms")
    print(f"A* search alone (0.05 m): numba {k_fast:.2f} ms vs the same A* in plain Python "
          f"{k_py:.1f} ms (median of 5 queries, equal costs): {k_py / k_fast:.0f}x")
    print(json.dumps({
        "frames_per_s": {"1": round(fps_1, 1), str(args.n): round(fps_n, 1)},
        "astar_ms": {"median": round(float(np.median(q)), 3),
                     "p95": round(float(np.percentile(q, 95)), 3)},
        "astar_ms_expert": {"resolution": expert_planner.resolution,
                            "median": round(float(np.median(qe)), 3),
                            "p95": round(float(np.percentile(qe, 95)), 3)},
        "grid_build_ms": {"median": round(float(np.median(grid)), 1)},
        "astar_search_ms": {"numba": round(k_fast, 3), "python": round(k_py, 2)},
    }))


if __name__ == "__main__":
    main()
