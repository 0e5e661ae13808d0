"""Control steps per second of the pybullet backend against the kinematic one, same run.

Both backends drive the same house worlds (4 different ones shared round-robin by the N
envs) with the same smooth pseudo-random actions; an env whose episode ends is reset at
once from a pool of pre-sampled tasks (the reset cost is included; pybullet starts every
episode on a fresh client with its world built anew). One control step is one 0.5 s period: for
pybullet, 120 physics steps at 240 Hz with a contact and goal check after each, then a
360-ray `rayTestBatch` scan; for the kinematic backend, 10 exact sub-steps and the exact
scan. pybullet runs one client per env inside each process; `--procs K` splits the N
envs over K processes (what makes it usable for evaluation on several cores).

Usage: python benchmarks/physics_throughput.py [--seconds 5] [--envs 8] [--procs 1,2]
The last printed line is JSON with `pybullet_steps_per_s` (best over --procs) and
`default_steps_per_s`.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import time

import numpy as np

from navdata.sim.backends import make_sim
from navdata.worlds import generate, sample_tasks

N_WORLDS = 4
TASKS = 32


def _run(backend: str, n: int, seconds: float, seed: int) -> tuple[int, float]:
    """Step `n` envs of `backend` for about `seconds`: (control steps, wall seconds)."""
    worlds = [generate("house", s) for s in range(N_WORLDS)]
    pool = [sample_tasks(w, TASKS, s) for s, w in enumerate(worlds)]
    rng = np.random.default_rng(seed)
    sim = make_sim(n, backend=backend)

    def reset(ids: np.ndarray) -> None:
        wi = ids % N_WORLDS  # an env keeps its world: what an evaluation does per task
        ti = rng.integers(TASKS, size=len(ids))
        sim.reset(ids, [worlds[w] for w in wi],
                  np.array([pool[w].starts[t] for w, t in zip(wi, ti, strict=True)]),
                  np.array([pool[w].goals[t] for w, t in zip(wi, ti, strict=True)]))

    reset(np.arange(n))
    phase = rng.uniform(0, 2 * np.pi, (n, 2))
    steps, k, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        act = np.stack([np.sin(k / 5 + phase[:, 0]), 0.6 * np.sin(k / 7 + phase[:, 1])], 1)
        out = sim.step(act.astype(np.float32))
        steps += n
        k += 1
        done = np.flatnonzero(out.terminated | out.truncated)
        if done.size:
            reset(done)
    return steps, time.perf_counter() - t0


def _worker(args: tuple[str, int, float, int]) -> tuple[int, float]:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return _run(*args)


def pybullet_rate(n: int, procs: int, seconds: float) -> float:
    """Aggregate control steps/s of n envs split over `procs` processes."""
    if procs == 1:
        steps, wall = _run("pybullet", n, seconds, 0)
        return steps / wall
    share = [n // procs + (i < n % procs) for i in range(procs)]
    with mp.get_context("spawn").Pool(procs) as pool:
        res = pool.map(_worker, [("pybullet", s, seconds, i) for i, s in enumerate(share)])
    return sum(s for s, _ in res) / max(w for _, w in res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--procs", default="1,2", help="process counts to try for pybullet")
    a = ap.parse_args()
    _run("kinematic", a.envs, 0.5, 0)  # warm-up: numba cache load
    steps, wall = _run("kinematic", a.envs, a.seconds, 0)
    default = steps / wall
    print(f"kinematic: {default:,.0f} control steps/s ({a.envs} envs, 1 process)")
    rates = {}
    for p in (int(x) for x in a.procs.split(",")):
        rates[p] = pybullet_rate(a.envs, p, a.seconds)
        print(f"pybullet:  {rates[p]:,.0f} control steps/s ({a.envs} envs, {p} processes)")
    best = max(rates.values())
    print(f"kinematic / pybullet: {default / best:,.0f}x")
    print(json.dumps({"pybullet_steps_per_s": round(best, 1),
                      "pybullet_by_procs": {str(k): round(v, 1) for k, v in rates.items()},
                      "default_steps_per_s": round(default, 1), "envs": a.envs,
                      "ratio": round(default / best, 1), "machine": platform.machine(),
                      "cpus": os.cpu_count()}))


if __name__ == "__main__":
    main()
