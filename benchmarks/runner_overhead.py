"""Overhead of `EpisodeRunner` against a hand-written batched loop, in the same run.

Both drive the same policy through the same endless stream of episodes (4 worlds per
family, 16 tasks each, recycled; `expert_throughput.episode_pool`) in
one `BatchSim` of N envs: the reference is the minimal loop the runner replaced
(observe, act, step, reset the envs that ended); the runner adds action checks, the
per-episode step limit, hooks and the stop/error machinery. Each variant runs
`--repeats` times, interleaved (so machine load hits all alike); the median time per
batched step is reported, and the ratio runner / reference (1.00 = no overhead).
Two policies: the goal-seeker (cheap: the loop overhead shows most) and the A*+DWA
expert (what dataset generation runs). The runner is checked to do the same work (the
same episodes end).

    .venv/bin/python benchmarks/runner_overhead.py [--n 256] [--steps 100] [--repeats 5]

Last line: JSON {"<policy>": {"reference_ms": ..., "runner_ms": ..., "runner_stats_ms": ...,
"ratio": ..., "ratio_stats": ...}}.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from expert_throughput import episode_pool, pool_source  # the sibling script

from navdata.experts.policy import ExpertPolicy
from navdata.policies import GoalSeekerConfig, GoalSeekerPolicy
from navdata.policy import policy_observation
from navdata.sim.config import SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.runner import EpisodeEnds, EpisodeRunner, EpisodeStats


def make_policy(name: str, n: int):
    if name == "expert":
        return ExpertPolicy(n)
    return GoalSeekerPolicy(GoalSeekerConfig(w_max=SimConfig().robot.w_max, avoid_range=0.4))


def reference(name: str, n: int, steps: int, pool: list[tuple]) -> tuple[float, int]:
    """The hand-written loop; returns (seconds per batched step, episodes ended)."""
    sim, pol, src = BatchSim(n), make_policy(name, n), pool_source(pool)

    def start(ids: np.ndarray) -> None:
        b = src.take(ids.size)
        sim.reset(ids, b.worlds, b.starts, b.goals)
        pol.reset(ids, worlds=b.worlds if pol.privileged else None,
                  goals=b.goals if pol.privileged else None)

    start(np.arange(n))
    ended_total = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        obs = policy_observation(sim.observe(), sim.pose, sim.goal, pol.privileged)
        out = sim.step(pol.act(obs))
        ended = np.flatnonzero(out.terminated | out.truncated)
        ended_total += ended.size
        if ended.size:
            start(ended)
    return (time.perf_counter() - t0) / steps, ended_total


def runner(name: str, n: int, steps: int, pool: list[tuple], stats: bool) -> tuple[float, int]:
    """The same with `EpisodeRunner` (plus `EpisodeStats` when `stats`)."""
    ends = EpisodeEnds()
    hooks = [EpisodeStats(n), ends] if stats else [ends]
    r = EpisodeRunner(BatchSim(n), make_policy(name, n), pool_source(pool), hooks)
    t0 = time.perf_counter()
    r.run(max_steps=steps)
    return (time.perf_counter() - t0) / steps, int(ends.arrays()["key"].size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=256, help="batch size N [envs]")
    ap.add_argument("--steps", type=int, default=100, help="batched steps per run")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved runs per variant")
    args = ap.parse_args()
    pool = episode_pool(worlds_per_family=4, tasks_per_world=16)
    result = {}
    for name in ("goal-seeker", "expert"):
        reference(name, 4, 3, pool)  # warm-up: numba compile / cache load
        runner(name, 4, 3, pool, True)
        t_ref, t_run, t_stats = [], [], []
        for _ in range(args.repeats):
            dt, e_ref = reference(name, args.n, args.steps, pool)
            t_ref.append(dt)
            dt, e_run = runner(name, args.n, args.steps, pool, False)
            t_run.append(dt)
            dt, e_stats = runner(name, args.n, args.steps, pool, True)
            t_stats.append(dt)
            assert e_ref == e_run == e_stats, (e_ref, e_run, e_stats)
        ref, run, st = (float(np.median(t)) * 1e3 for t in (t_ref, t_run, t_stats))
        result[name] = {"reference_ms": round(ref, 3), "runner_ms": round(run, 3),
                        "runner_stats_ms": round(st, 3), "ratio": round(run / ref, 3),
                        "ratio_stats": round(st / ref, 3), "episodes_ended": e_ref}
        print(f"{name:>12}: N={args.n}, median ms/step: reference {ref:.2f}, runner {run:.2f} "
              f"({run / ref:.3f}x), runner + EpisodeStats {st:.2f} ({st / ref:.3f}x); "
              f"{e_ref} episodes ended per run")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
