"""`navdata expert run`: drive one episode with the A* + DWA expert and plot it."""

from __future__ import annotations

import argparse
import logging
from typing import Any

from navdata.cli import add_world_source, image_file, int_arg, load_world_source
from navdata.spec import CAUSE_SUCCESS

log = logging.getLogger(__name__)

MAX_STEPS = 100_000
"""Largest `--max-steps` (one episode; the trajectory is kept in memory)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("expert", help="the A* + DWA expert")
    sub = p.add_subparsers(dest="expert_command", metavar="ACTION")
    r = sub.add_parser("run", help="drive one episode with the expert, plot and summarise it")
    add_world_source(r)
    r.add_argument("--seed", default="0", help="world seed with --family")
    r.add_argument("--task-seed", default=None,
                   help="seed of sample_tasks (default: the world seed)")
    r.add_argument("--out", default=None,
                   help="image of world, global path and trajectory (.png, .svg, .pdf or "
                   ".jpg; overwritten; default: no image)")
    r.add_argument("--max-steps", default="500", help=f"step limit, 1 to {MAX_STEPS}")
    r.add_argument("--record", default=None, metavar="OUT.rrd",
                   help="also write a Rerun recording with the A* path and the DWA candidates "
                   "coloured by score (needs navdata[viz]; default: none)")
    from navdata.cli.eval import add_backend_option

    add_backend_option(r)
    r.set_defaults(func=_run)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _run(args: argparse.Namespace) -> int:
    from navdata.experts.astar import shortest_path_length
    from navdata.experts.policy import ExpertPolicy
    from navdata.experts.rollout import Episode, run_episodes
    from navdata.sim.config import SimConfig
    from navdata.worlds import sample_tasks

    seed = int_arg(args.seed, "--seed", 0)
    task_seed = seed if args.task_seed is None else int_arg(args.task_seed, "--task-seed", 0)
    max_steps = int_arg(args.max_steps, "--max-steps", 1, MAX_STEPS)
    out_path = None if args.out is None else image_file(args.out)
    from navdata.cli.eval import checked_backend

    backend = checked_backend(args.backend)
    from navdata.cli.view import check_record_option

    check_record_option(args.record, backend)
    world = load_world_source(args, seed)
    tasks = sample_tasks(world, 1, task_seed)
    sim_config = SimConfig(max_steps=max_steps)
    policy = ExpertPolicy(1, sim_config)
    ep = Episode(world, tasks.starts[0], tasks.goals[0])
    out = run_episodes([ep], n_envs=1, record=True, policy=policy, backend=backend)[0]
    shortest = shortest_path_length(world, ep.start[:2], ep.goal)
    print(f"world {world.family} seed {world.seed} ({world.content_hash[:12]}), task seed "
          f"{task_seed}: start {ep.start.round(3).tolist()} goal {ep.goal.round(3).tolist()}"
          + ("" if backend == "kinematic" else f" ({backend} backend)"))
    print(f"outcome: {out.cause_name} after {out.steps} steps; path length "
          f"{out.path_length:.2f} m (shortest {shortest:.2f} m); return {out.ret:.1f}; "
          f"replans {out.replans}")
    if args.record is not None:
        from navdata.viz.expert import record_expert

        rec, _ = record_expert(world, ep.start, ep.goal, sim_config, args.record,
                               label=f"{world.family} seed {world.seed}: expert")
        print(f"wrote {args.record} ({rec.steps + 1} frames, {rec.cause_name})")
    if args.out is not None:
        import matplotlib.pyplot as plt

        from navdata.worlds.plot import plot_world

        ax = plot_world(
            world, tasks=tasks, path=policy.path(0), trajectory=out.trajectory,
            title=f"{world.family} seed {world.seed}: expert {out.cause_name} in {out.steps} "
                  f"steps",
        )
        fig = ax.figure
        fig.tight_layout()
        fig.savefig(out_path, dpi=100)
        plt.close(fig)
        print(f"wrote {out_path}")
    return 0 if out.cause == CAUSE_SUCCESS else 1
