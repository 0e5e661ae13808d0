"""Env-steps per second of `BatchSim` against ir-sim, in the same run.

BatchSim: 360-beam lidar, house worlds (16 different ones shared round-robin by the N
envs), uniformly random actions, every env that ends is reset at once from a pool of
pre-sampled tasks (the reset cost is included in the timing), driven by
`navdata.sim.runner.EpisodeRunner` (the loop every caller uses). One env-step is one 0.5 s
control period: 10 sub-steps of arc integration with a collision check each, then the
scan, state and reward.

Reference: ir-sim (`pip install ir-sim`, the `bench` extra) with one diff-drive disc
robot (radius 0.105 m) carrying a 360-beam, 360° lidar (range 0.1-6.5 m) in the same
house world (every wall segment a linestring obstacle, every circle a circle obstacle),
headless, random actions, one `env.step()` (step_time 0.5 s, a single integration and
collision check — less work than a BatchSim step) plus `get_lidar_scan()` per env-step.

Usage: python benchmarks/sim_throughput.py [--seconds 3] [--sizes 1,64,1024]
The last printed line is JSON.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import tempfile
import time

import numpy as np

from navdata.sim.config import SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.runner import EpisodeBatch, EpisodeEnds, EpisodeRunner
from navdata.worlds import generate, sample_tasks
from navdata.worlds.world import World

N_WORLDS = 16
TASKS_PER_WORLD = 64


def _task_pool(worlds: list[World]) -> list:
    return [sample_tasks(w, TASKS_PER_WORLD, seed) for seed, w in enumerate(worlds)]


class _PoolSource:
    """Endless episode source: random (world, task) pairs from the pre-sampled pool."""

    def __init__(self, worlds: list[World], pool: list, rng: np.random.Generator) -> None:
        self.worlds, self.pool, self.rng, self.next = worlds, pool, rng, 0

    def take(self, k: int) -> EpisodeBatch:
        wi = self.rng.integers(len(self.worlds), size=k)
        ti = self.rng.integers(TASKS_PER_WORLD, size=k)
        starts = np.array([self.pool[w].starts[t] for w, t in zip(wi, ti, strict=True)])
        goals = np.array([self.pool[w].goals[t] for w, t in zip(wi, ti, strict=True)])
        keys = np.arange(self.next, self.next + k, dtype=np.int64)
        self.next += k
        return EpisodeBatch(keys, [self.worlds[w] for w in wi], starts, goals)


class _Replay:
    """Pre-drawn uniform random actions, cycled (no per-step random draws in the timing)."""

    privileged = False

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.calls = actions, 0

    def reset(self, env_ids: np.ndarray, **_: object) -> None:
        return None

    def act(self, obs: object) -> np.ndarray:
        self.calls += 1
        return self.actions[(self.calls - 1) % len(self.actions)]


def bench_batchsim(n: int, worlds, pool, seconds: float) -> dict:
    """Run N envs through the episode runner for about `seconds`; return steps/s and
    episode counts."""
    rng = np.random.default_rng(n)
    ends = EpisodeEnds()
    policy = _Replay(rng.uniform(-1, 1, (64, n, 2)).astype(np.float32))
    runner = EpisodeRunner(BatchSim(n, SimConfig()), policy, _PoolSource(worlds, pool, rng),
                           [ends])
    runner.run(max_steps=1)  # warm-up (numba cache load)
    runner.stop(np.arange(n), "warm-up")
    before = ends.arrays()["key"].size
    steps = 0
    c0, t0 = time.process_time(), time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        steps += runner.run(max_steps=8)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"steps_per_s": n * steps / dt, "steps_per_cpu_s": n * steps / cpu, "calls": steps,
            "episodes_ended": int(ends.arrays()["key"].size - before)}


def _irsim_yaml(world: World, start, goal) -> str:
    x0, y0, x1, y1 = world.bounds
    cfg = SimConfig()
    r, lid = cfg.robot, cfg.lidar
    lines = [
        "world:",
        f"  height: {y1 - y0 + 2}",
        f"  width: {x1 - x0 + 2}",
        f"  step_time: {cfg.dt}",
        f"  sample_time: {cfg.dt}",
        f"  offset: [{x0 - 1}, {y0 - 1}]",
        "  collision_mode: 'stop'",
        "robot:",
        "  - kinematics: {name: 'diff'}",
        f"    shape: {{name: 'circle', radius: {r.radius}}}",
        f"    state: [{start[0]}, {start[1]}, {start[2]}]",
        f"    goal: [{goal[0]}, {goal[1]}, 0]",
        f"    vel_min: [0, {-r.w_max}]",
        f"    vel_max: [{r.v_max}, {r.w_max}]",
        "    sensors:",
        "      - type: 'lidar2d'",
        f"        range_min: {lid.range_min}",
        f"        range_max: {lid.range_max}",
        "        angle_range: 6.283185307179586",
        f"        number: {lid.beams}",
        "obstacle:",
    ]
    for s in world.segments:
        lines += ["  - shape: {name: 'linestring', vertices: "
                  f"[[{s[0]}, {s[1]}], [{s[2]}, {s[3]}]]}}", "    state: [0, 0, 0]"]
    for c in world.circles:
        lines += [f"  - shape: {{name: 'circle', radius: {c[2]}}}",
                  f"    state: [{c[0]}, {c[1]}, 0]"]
    return "\n".join(lines) + "\n"


def bench_irsim(world: World, task, seconds: float) -> dict:
    """ir-sim steps/s (one robot) in `world`; restarts the robot when it stops."""
    import irsim

    logging.getLogger("matplotlib").setLevel(logging.WARNING)
    rng = np.random.default_rng(0)
    rob = SimConfig().robot
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "house.yaml")
        with open(path, "w") as f:
            f.write(_irsim_yaml(world, task.starts[0], task.goals[0]))
        env = irsim.make(path, headless=True, display=False, log_level="ERROR")
        steps, resets = 0, 0
        c0, t0 = time.process_time(), time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            a = np.array([[rng.uniform(0, rob.v_max)], [rng.uniform(-rob.w_max, rob.w_max)]])
            env.step(a)
            env.get_lidar_scan()
            steps += 1
            if env.done():
                env.reset()
                resets += 1
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"steps_per_s": steps / dt, "steps_per_cpu_s": steps / cpu, "calls": steps,
            "resets": resets}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0, help="timed seconds per size [s]")
    p.add_argument("--sizes", default="1,64,1024", help="comma-separated env counts")
    p.add_argument("--no-reference", action="store_true", help="skip ir-sim")
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    worlds = [generate("house", s) for s in range(N_WORLDS)]
    pool = _task_pool(worlds)
    sizes = [int(s) for s in args.sizes.split(",")]
    result: dict = {"beams": 360, "family": "house", "steps_per_s": {}, "detail": {}}
    for n in sizes:
        r = bench_batchsim(n, worlds, pool, args.seconds)
        result["steps_per_s"][str(n)] = round(r["steps_per_s"], 1)
        result["detail"][str(n)] = r
        print(f"BatchSim N={n:5d}: {r['steps_per_s']:12,.0f} env-steps/s "
              f"({r['steps_per_cpu_s']:,.0f} per CPU-second; {r['calls']} calls, "
              f"{r['episodes_ended']} episodes ended)")
    if not args.no_reference:
        ref = bench_irsim(worlds[0], pool[0], args.seconds)
        result["reference"] = "ir-sim"
        result["reference_steps_per_s"] = round(ref["steps_per_s"], 1)
        import irsim

        result["reference_version"] = getattr(irsim, "__version__", "unknown")
        print(f"ir-sim (1 robot):  {ref['steps_per_s']:12,.1f} env-steps/s "
              f"({ref['steps_per_cpu_s']:,.1f} per CPU-second; {ref['calls']} calls)")
        result["reference_detail"] = ref
        if "1024" in result["steps_per_s"]:
            result["ratio_1024_vs_reference"] = round(
                result["steps_per_s"]["1024"] / ref["steps_per_s"], 1)
    result["machine"] = {"cpus": os.cpu_count(), "python": platform.python_version(),
                         "load_avg_1m": round(os.getloadavg()[0], 2)}
    print(json.dumps(result))


if __name__ == "__main__":
    main()
