"""`navdata demo`: the main job on its embedded defaults (see navdata.demo)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo", help="the whole pipeline in miniature: worlds, expert, dataset, benchmark"
    )
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("--small", action="store_true", help="smallest setting (what CI runs)")
    p.add_argument("--episodes", type=int, default=None, help="dataset episodes [count]")
    p.add_argument("--tasks-per-family", type=int, default=None, help="suite tasks per family")
    p.add_argument("--workers", type=int, default=None, help="generation processes")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    import dataclasses

    from navdata.demo import DemoConfig, format_report, run_demo

    cfg = DemoConfig.small() if args.small else DemoConfig()
    over = {k: v for k, v in (("out", args.out), ("episodes", args.episodes),
                              ("tasks_per_family", args.tasks_per_family),
                              ("workers", args.workers)) if v is not None}
    cfg = dataclasses.replace(cfg, **over)
    print(format_report(run_demo(cfg)))
    return 0
