"""`navdata world import` and `navdata suite sample`: bring-your-own-map verbs.

Registered from `navdata.cli.world` and `navdata.cli.eval` (one line each), so the
map code stays in one module.
"""

from __future__ import annotations

import argparse
from typing import Any

from navdata.cli import int_arg, output_file, world_summary


def add_world_import(sub: Any) -> None:
    """`navdata world import MAP.yaml --out WORLD.json` (ROS map_server maps)."""
    p = sub.add_parser("import", help="import a ROS map_server map (YAML + PGM/PNG) as a world",
                       description="Trace the free/occupied boundary of a map_server map into "
                       "wall segments (see docs/maps.md) and write a navdata world file.")
    p.add_argument("map", help="map_server YAML file (its `image` is read relative to it)")
    p.add_argument("--out", required=True,
                   help="output world file (.json); its directory must exist")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.add_argument("--unknown", choices=("obstacle", "free"), default="obstacle",
                   help="what unknown cells are (default obstacle)")
    p.add_argument("--tolerance", type=float, default=0.5,
                   help="largest wall displacement [cells], in (0, 0.5] (default 0.5)")
    p.add_argument("--keep-cells", action="store_true",
                   help="keep every cell centre on its side (more segments on noisy maps)")
    p.add_argument("--keep-pockets", action="store_true",
                   help="keep free pockets too small for the robot (default: filled)")
    p.add_argument("--max-cells", default="50000000",
                   help="largest image accepted [pixels] (default 50000000)")
    p.set_defaults(func=_import)


def _import(args: argparse.Namespace) -> int:
    from navdata.worlds.rosmap import ImportConfig, import_map

    out = output_file(args.out, suffixes=(".json",), force=args.force)
    cfg = ImportConfig(unknown=args.unknown, tolerance=args.tolerance,
                       keep_cells=args.keep_cells, fill_pockets=not args.keep_pockets,
                       max_cells=int_arg(args.max_cells, "--max-cells", 1))
    world = import_map(args.map, cfg)
    path = world.save(out)
    print(f"{world_summary(world)} -> {path}")
    return 0


def add_suite_sample(sub: Any) -> None:
    """`navdata suite sample WORLD --tasks N --seed S --out SUITE.json`."""
    p = sub.add_parser("sample", help="sample reachable start/goal tasks on any world file",
                       description="Draw tasks with the standard suites' rules (clearance, "
                       "separation, reachability for the robot's disc) on a world file, a "
                       "hand-written world or a map_server YAML; `navdata eval --suite` "
                       "scores a policy on the result.")
    p.add_argument("world", help="world file (.json), hand-written world (.yaml/.json) or map")
    p.add_argument("--tasks", default="50", help="number of tasks (default 50)")
    p.add_argument("--seed", default="0", help="task sampling seed (default 0)")
    p.add_argument("--name", default=None, help="suite name (default: WORLD-sSEED-TASKS)")
    p.add_argument("--out", required=True,
                   help="output suite file (.json); its directory must exist")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.set_defaults(func=_sample)


def _sample(args: argparse.Namespace) -> int:
    from navdata.eval.sample import sample_suite

    n, seed = int_arg(args.tasks, "--tasks", 1), int_arg(args.seed, "--seed")
    out = output_file(args.out, suffixes=(".json",), force=args.force)
    suite = sample_suite(args.world, n, seed, out=out, name=args.name)
    sp = [t.shortest_path for t in suite.tasks]
    print(f"{suite.name}: {len(suite.tasks)} tasks, shortest paths {min(sp):.2f}-{max(sp):.2f} m "
          f"({suite.content_hash[:12]}) -> {out}")
    return 0
