"""`navdata demo`: the main job on its embedded defaults (see navdata.demo)."""

from __future__ import annotations

import argparse
from pathlib import Path

from navdata.cli import CLIError
from navdata.cli.dataset import MAX_EPISODES, MAX_WORKERS

MAX_TASKS_PER_FAMILY = 10_000
"""Largest `--tasks-per-family` (the v1 suites have 100 tasks per family)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from navdata.demo import DemoConfig

    full, small = DemoConfig(), DemoConfig.small()

    def default(field: str) -> str:
        return f"default: {getattr(full, field)}; {getattr(small, field)} with --small"

    p = subparsers.add_parser(
        "demo", help="the navdata part of the demo: worlds, expert, dataset, benchmark "
        "(make demo adds the learner)"
    )
    p.add_argument("--out", type=Path, default=None, help=f"output directory ({default('out')})")
    p.add_argument("--small", action="store_true", help="smallest setting")
    p.add_argument("--episodes", type=int, default=None,
                   help=f"dataset episodes [count], 1 to {MAX_EPISODES:,} ({default('episodes')})")
    p.add_argument("--tasks-per-family", type=int, default=None,
                   help=f"suite tasks per family ({default('tasks_per_family')})")
    p.add_argument("--workers", type=int, default=None,
                   help=f"generation processes, 1 to {MAX_WORKERS} ({default('workers')})")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    import dataclasses

    from navdata.demo import DemoConfig, format_report, run_demo

    for option, value, top in (("--episodes", args.episodes, MAX_EPISODES),
                               ("--workers", args.workers, MAX_WORKERS),
                               ("--tasks-per-family", args.tasks_per_family,
                                MAX_TASKS_PER_FAMILY)):
        if value is not None and not 1 <= value <= top:
            raise CLIError(f"{option} must be an integer from 1 to {top:,}, got {value}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise CLIError(f"--out {str(args.out)!r} exists and is not a directory")
    cfg = DemoConfig.small() if args.small else DemoConfig()
    over = {k: v for k, v in (("out", args.out), ("episodes", args.episodes),
                              ("tasks_per_family", args.tasks_per_family),
                              ("workers", args.workers)) if v is not None}
    cfg = dataclasses.replace(cfg, **over)
    print(format_report(run_demo(cfg)))
    return 0
