"""`navdata sim run`: drive robots in a world with a simple policy and report what happened."""

from __future__ import annotations

import argparse
import json
import logging
from typing import Any

import numpy as np

from navdata.cli import add_world_source, int_arg, load_world_source

log = logging.getLogger(__name__)

POLICIES = ("random", "forward", "goal-seeker")
"""`--policy` choices; `goal-seeker` is the leaderboard's reference row of that name."""
DEPRECATED_POLICIES = {"goal": "goal-seeker"}
"""Old `--policy` names still accepted (with a warning)."""
MAX_ENVS = 4096
"""Largest `--envs` (each env is one printed line and ~5 kB of simulator state)."""
MAX_STEPS = 100_000
"""Largest `--max-steps`."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("sim", help="run the batched simulator")
    sub = p.add_subparsers(dest="sim_command", metavar="ACTION")
    r = sub.add_parser("run", help="run episodes with a simple policy and summarise them")
    add_world_source(r)
    r.add_argument("--seed", default="0", help="world seed with --family; task seed")
    r.add_argument("--envs", default="4", help=f"episodes run side by side, 1 to {MAX_ENVS}")
    r.add_argument("--policy", default="goal-seeker", help=f"one of {', '.join(POLICIES)}")
    r.add_argument("--max-steps", default="500",
                   help=f"step limit per episode, 1 to {MAX_STEPS}")
    from navdata.cli.eval import add_backend_option

    add_backend_option(r)
    r.set_defaults(func=_run)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _run(args: argparse.Namespace) -> int:
    from navdata.cli.eval import checked_backend
    from navdata.sim.backends import make_sim
    from navdata.sim.config import SimConfig
    from navdata.sim.core import CAUSE_NAMES
    from navdata.worlds import sample_tasks

    seed = int_arg(args.seed, "--seed", 0)
    n = int_arg(args.envs, "--envs", 1, MAX_ENVS)
    max_steps = int_arg(args.max_steps, "--max-steps", 1, MAX_STEPS)
    args.policy = _policy_name(args.policy)
    backend = checked_backend(args.backend)
    world = load_world_source(args, seed)
    cfg = SimConfig(max_steps=max_steps)
    tasks = sample_tasks(world, n, seed, robot_radius=cfg.robot.radius)
    from navdata.policies import ForwardPolicy, GoalSeekerConfig, GoalSeekerPolicy, RandomPolicy
    from navdata.sim.runner import EpisodeEnds, EpisodeList, EpisodeRunner, EpisodeStats

    policy = {
        "random": lambda: RandomPolicy(seed),
        "forward": ForwardPolicy,
        "goal-seeker": lambda: GoalSeekerPolicy(GoalSeekerConfig(w_max=cfg.robot.w_max)),
    }[args.policy]()
    stats, ends = EpisodeStats(n), EpisodeEnds()
    source = EpisodeList(range(n), [world] * n, tasks.starts, tasks.goals)
    sim = make_sim(n, cfg, seed, backend)
    try:
        EpisodeRunner(sim, policy, source, [stats, ends]).run()
    finally:
        if hasattr(sim, "close"):
            sim.close()
    end = ends.arrays()
    cause, steps = np.zeros(n, np.int8), np.zeros(n, np.int64)
    cause[end["key"]], steps[end["key"]] = end["cause"], end["steps"]
    ret = stats.ret
    for i in range(n):
        print(f"env {i}: {CAUSE_NAMES[cause[i]]} after {steps[i]} steps, return {ret[i]:.1f}")
    summary = {
        "world": world.content_hash, "family": world.family, "policy": args.policy,
        **({} if backend == "kinematic" else {"backend": backend}),
        "episodes": n, "causes": {c: int((cause == k).sum()) for k, c in enumerate(CAUSE_NAMES)},
        "mean_return": float(ret.mean()), "mean_steps": float(steps.mean()),
    }
    print(json.dumps(summary))
    return 0


def _policy_name(name: str) -> str:
    """`--policy` checked, with a deprecated alias mapped to its name."""
    if name in DEPRECATED_POLICIES:
        new = DEPRECATED_POLICIES[name]
        log.warning("--policy %s is deprecated: use --policy %s", name, new)
        return new
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r} (expected one of {', '.join(POLICIES)})")
    return name
