"""Throughput of the batched eval harness vs a one-episode-at-a-time loop, same run.

    .venv/bin/python benchmarks/eval_throughput.py [--suite navdata-v1-test] [--loop-tasks 10]

Policy: an MLP of the reference actor's shape (40-256-256-256-2, seeded random weights,
evaluated in-process with numpy as a weights-only submission would be). The batched
harness runs the whole suite (all tasks in one BatchSim, `EvalConfig.batch_size`); the
reference loop runs `--loop-tasks` tasks per family one at a time (batch_size=1, the
same harness code), and its rates are per-episode/per-step so they compare directly.
Then the same MLP as a sandboxed code submission (bubblewrap worker: own namespaces and
identity, snapshot copy, whole-sandbox limits, seccomp; pipe protocol) on the whole suite
(target: under 2x the batched in-process run; the ratio is printed), and the batched run
again with the BLAS library's default thread count (instead of `EvalConfig.blas_threads=1`).
The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.mlp import MLPPolicy, random_mlp_weights
from navdata.eval.submission import load_submission
from navdata.eval.suite import load_suite

LAYERS = [40, 256, 256, 256, 2]


def _policy(seed: int) -> MLPPolicy:
    cfg = {"architecture": "mlp", "layers": LAYERS, "activation": "relu", "output": "tanh"}
    return MLPPolicy(random_mlp_weights(LAYERS, seed), cfg)


def _run(suite, batch_size: int, seed: int, blas_threads: int | None = 1) -> dict[str, float]:
    t0 = time.perf_counter()
    cfg = EvalConfig(batch_size=batch_size, blas_threads=blas_threads)
    res = evaluate(_policy(seed), suite, config=cfg)
    dt = time.perf_counter() - t0
    n = len(suite.tasks)
    return {"tasks": n, "seconds": dt, "episodes_per_s": n / dt,
            "env_steps": res.env_steps, "env_steps_per_s": res.env_steps / dt,
            "success": res.summary["overall"]["success"]}


SANDBOXED_POLICY = """
from navdata.eval.mlp import MLPPolicy, random_mlp_weights

LAYERS = {layers}


def make_policy():
    cfg = {{"architecture": "mlp", "layers": LAYERS, "activation": "relu", "output": "tanh"}}
    return MLPPolicy(random_mlp_weights(LAYERS, {seed}), cfg)
"""


def _run_sandboxed(suite, batch_size: int, seed: int) -> dict[str, float]:
    """The same MLP as a code submission: one sandboxed worker process, pipe protocol."""
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "policy.py").write_text(SANDBOXED_POLICY.format(layers=LAYERS, seed=seed))
        t0 = time.perf_counter()
        res = evaluate(load_submission(tmp), suite, config=EvalConfig(batch_size=batch_size))
        dt = time.perf_counter() - t0
    assert not res.episodes["failed"].any(), res.episodes["failure_reason"][:3]
    n = len(suite.tasks)
    return {"tasks": n, "seconds": dt, "episodes_per_s": n / dt,
            "env_steps": res.env_steps, "env_steps_per_s": res.env_steps / dt,
            "success": res.summary["overall"]["success"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="navdata-v1-test")
    ap.add_argument("--loop-tasks", type=int, default=10, help="tasks per family in the loop")
    ap.add_argument("--batch-size", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    suite = load_suite(args.suite)
    load_s = time.perf_counter() - t0
    _run(suite.subset(1), args.batch_size, args.seed)  # warm-up: numba compile, caches
    batched = _run(suite, args.batch_size, args.seed)
    loop = _run(suite.subset(args.loop_tasks), 1, args.seed)
    sandboxed = _run_sandboxed(suite, args.batch_size, args.seed)
    default_blas = _run(suite, args.batch_size, args.seed, blas_threads=None)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(f"suite {suite.name}: {len(suite.tasks)} tasks, loaded in {load_s:.1f} s")
    runs = (("batched", batched), ("one-at-a-time", loop), ("sandboxed", sandboxed),
            ("default BLAS", default_blas))
    for name, r in runs:
        print(f"{name:>14}: {r['tasks']} episodes in {r['seconds']:.2f} s = "
              f"{r['episodes_per_s']:.1f} episodes/s, {r['env_steps']} env steps = "
              f"{r['env_steps_per_s']:.0f} env-steps/s (success {r['success']:.3f})")
    print(f"speed-up (env-steps/s): {batched['env_steps_per_s'] / loop['env_steps_per_s']:.1f}x")
    ratio = sandboxed["seconds"] / batched["seconds"]
    print(f"sandboxed / in-process (suite seconds): {ratio:.2f}x (target < 2x)")
    print(json.dumps({
        "suite": suite.name, "suite_tasks": len(suite.tasks),
        "suite_seconds": round(batched["seconds"], 3),
        "suite_load_seconds": round(load_s, 3),
        "episodes_per_s": round(batched["episodes_per_s"], 2),
        "env_steps_per_s": round(batched["env_steps_per_s"], 1),
        "loop_tasks": loop["tasks"],
        "loop_episodes_per_s": round(loop["episodes_per_s"], 2),
        "loop_env_steps_per_s": round(loop["env_steps_per_s"], 1),
        "speedup_env_steps": round(batched["env_steps_per_s"] / loop["env_steps_per_s"], 2),
        "sandboxed_suite_seconds": round(sandboxed["seconds"], 3),
        "sandboxed_episodes_per_s": round(sandboxed["episodes_per_s"], 2),
        "sandboxed_over_in_process": round(ratio, 2),
        "default_blas_suite_seconds": round(default_blas["seconds"], 3),
    }))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
