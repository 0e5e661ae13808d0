"""`navdata world generate|show`: make a world file, draw one."""

from __future__ import annotations

import argparse
import json
import logging
from typing import Any

from navdata.cli import image_file, int_arg, output_file, world_summary

log = logging.getLogger(__name__)

MAX_SHOW_TASKS = 1000
"""Most start/goal pairs `world show --tasks` draws (sampling is ~ms per task)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("world", help="generate and draw procedural worlds")
    sub = p.add_subparsers(dest="world_command", metavar="ACTION")

    g = sub.add_parser("generate", help="generate a world and write it as JSON")
    g.add_argument("--family", required=True, help="corridor, house, office or maze")
    g.add_argument("--seed", required=True, help="world seed (non-negative integer)")
    g.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE",
        help="override a generator parameter (repeatable), e.g. --param cell_size=2.0",
    )
    g.add_argument("--out", required=True,
                   help="output world file (.json); its directory must exist")
    g.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    g.set_defaults(func=_generate)

    s = sub.add_parser("show", help="draw a world file (and sampled starts/goals) as an image")
    s.add_argument("world", help="world file: navdata world, hand-written world or map YAML")
    s.add_argument("--out", required=True,
                   help="output image (.png, .svg, .pdf or .jpg; overwritten); its directory "
                   "must exist")
    s.add_argument("--seed", default="0", help="task sampling seed")
    s.add_argument("--tasks", default="1",
                   help=f"number of start/goal pairs to draw, 0 to {MAX_SHOW_TASKS}")
    s.set_defaults(func=_show)
    from navdata.cli.maps import add_world_import

    add_world_import(sub)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def parse_params(items: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` → dict; values are parsed as JSON (numbers, true/false)
    where possible, else kept as strings."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--param expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


def _generate(args: argparse.Namespace) -> int:
    from navdata.worlds import generate

    seed = int_arg(args.seed, "--seed")
    out = output_file(args.out, force=args.force)
    world = generate(args.family, seed, parse_params(args.param) or None)
    path = world.save(out)
    print(f"{world_summary(world)} -> {path}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from navdata.worlds import sample_tasks
    from navdata.worlds.plot import save_world_png
    from navdata.worlds.worldfile import load_world_file

    seed = int_arg(args.seed, "--seed")
    n = int_arg(args.tasks, "--tasks", 0, MAX_SHOW_TASKS)
    out = image_file(args.out)
    world = load_world_file(args.world)
    tasks = sample_tasks(world, n, seed) if n > 0 else None
    path = save_world_png(world, out, tasks=tasks)
    print(f"{world_summary(world)} -> {path}")
    return 0
