"""Peak resident memory of an eval on both backends, per 100 envs and at the default batch.

Each measurement is one fresh child process (`python -c`, so nothing is shared with this
one or with another measurement) that loads the suite, runs `evaluate` on its first
`--tasks` tasks with the given policy, backend and batch size, and reports its peak RSS
(`VmHWM` of /proc/self/status; this process also reads `ru_maxrss` of its children,
`getrusage(RUSAGE_CHILDREN)`, which must agree; null when it is not above an earlier
child's, since it is the maximum over all of them). `--max-steps S` cuts every task to S
control steps so the default run is short: memory peaks when the envs are built (a
pybullet client per env, ~35 MB) and the planner's grids are cached, not later in an
episode (`--max-steps 0` runs the suite's full episodes).

For each backend two runs: `--tasks` envs at once (batch = tasks: what one env costs,
`per_100_envs_mib` = (peak − the child's RSS before the eval) · 100 / envs) and the
default batch size (`navdata.eval.harness.DEFAULT_BATCH`: what `navdata eval` uses).

Usage: python benchmarks/eval_memory.py [--tasks 100] [--max-steps 20] [--policy expert]
           [--backends kinematic,pybullet] [--batches tasks,default] [--suite navdata-v1-val]
The last printed line is JSON: per backend and batch, peak_rss_mib, before_eval_mib,
per_100_envs_mib, seconds; plus the CPU model and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

_CHILD = r"""
import dataclasses, json, sys, time
from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.suite import load_suite

def rss(key):
    for ln in open("/proc/self/status"):
        if ln.startswith(key + ":"):
            return int(ln.split()[1]) / 1024.0

suite_name, tasks, max_steps, policy, backend, batch = sys.argv[1:7]
suite = load_suite(suite_name)
n = min(int(tasks), len(suite.tasks))
if int(max_steps) > 0:
    suite = dataclasses.replace(suite, tasks=tuple(
        dataclasses.replace(t, max_steps=min(t.max_steps, int(max_steps))) for t in suite.tasks))
cfg = EvalConfig(backend=backend, batch_size=None if batch == "default" else int(batch))
before = rss("VmRSS")
t0 = time.perf_counter()
res = evaluate(policy, suite, config=cfg, tasks=list(range(n)))
print(json.dumps({"tasks": n, "batch_size": cfg.batch_size, "envs": min(n, cfg.batch_size),
                  "before_eval_mib": round(before, 1), "peak_rss_mib": round(rss("VmHWM"), 1),
                  "seconds": round(time.perf_counter() - t0, 1), "env_steps": res.env_steps}))
"""


def _measure(args: argparse.Namespace, backend: str, batch: str) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, args.suite, str(args.tasks), str(args.max_steps),
         args.policy, backend, batch],
        capture_output=True, text=True, check=True)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    maxrss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    row["ru_maxrss_children_mib"] = round(maxrss / 1024.0, 1) if maxrss > before else None
    row["per_100_envs_mib"] = round(
        (row["peak_rss_mib"] - row["before_eval_mib"]) * 100 / row["envs"], 1)
    return row


def _cpu() -> str:
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", type=int, default=100)
    p.add_argument("--max-steps", type=int, default=20)
    p.add_argument("--policy", default="expert")
    p.add_argument("--suite", default="navdata-v1-val")
    p.add_argument("--backends", default="kinematic,pybullet")
    p.add_argument("--batches", default="tasks,default",
                   help="batch sizes to run: 'tasks' (all envs at once), 'default', or numbers")
    args = p.parse_args()
    out: dict = {"tasks": args.tasks, "max_steps": args.max_steps, "policy": args.policy,
                 "suite": args.suite, "cpu": _cpu(), "cores": os.cpu_count(),
                 "load_average": [round(x, 2) for x in os.getloadavg()]}
    for backend in args.backends.split(","):
        for batch in args.batches.split(","):
            batch = str(args.tasks) if batch == "tasks" else batch
            t = time.perf_counter()
            row = _measure(args, backend, batch)
            key = f"{backend}_batch_{row['batch_size']}"
            out[key] = row
            print(f"{key}: peak {row['peak_rss_mib']:.0f} MiB "
                  f"({row['per_100_envs_mib']:.0f} MiB per 100 envs over the "
                  f"{row['before_eval_mib']:.0f} MiB before the eval), "
                  f"{time.perf_counter() - t:.0f} s", flush=True)
    out["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
