"""The `navdata` command: thin verbs over the library.

Each verb lives in its own module under `navdata.cli` exposing
``register(subparsers)``; errors a user can cause are printed as one line
(`navdata: error: ...`) with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import TYPE_CHECKING

from navdata import __version__

if TYPE_CHECKING:
    from navdata.worlds.world import World

# Verb modules, in --help order. A module missing (optional part not built yet) is skipped.
_VERB_MODULES = (
    "navdata.cli.world",
    "navdata.cli.sim",
    "navdata.cli.expert",
    "navdata.cli.dataset",
    "navdata.cli.eval",
    "navdata.cli.demo",
)


class CLIError(Exception):
    """An error whose message is shown to the user as one line."""


def int_arg(text: object, what: str, minimum: int = 0) -> int:
    """Parse a base-10 integer option (no floats, no bools) >= `minimum`, or raise a
    one-line ValueError naming the option."""
    need = "a non-negative integer" if minimum == 0 else f"an integer >= {minimum}"
    try:
        value = int(str(text), 10)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {need}, got {text!r}") from None
    if value < minimum:
        raise ValueError(f"{what} must be {need}, got {text!r}")
    return value


def add_world_source(parser: argparse.ArgumentParser) -> None:
    """The `--family F | --world FILE` choice shared by verbs that drive in one world."""
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--family", help="generate the world: corridor, house, office or maze")
    src.add_argument("--world", "--world-file", dest="world", metavar="FILE",
                     help="a world file instead of --family: navdata world (.json), "
                     "hand-written world (.yaml/.json) or map_server map (.yaml)")


def load_world_source(args: argparse.Namespace, seed: int) -> World:
    """The World that `add_world_source`'s options name (generated with `seed`)."""
    from navdata.worlds import generate
    from navdata.worlds.worldfile import load_world_file

    return load_world_file(args.world) if args.world else generate(args.family, seed)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="navdata",
        description="Datasets, simulator and benchmark for mapless 2D-laser navigation.",
    )
    parser.add_argument("--version", action="version", version=f"navdata {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _VERB_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name == name:
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except KeyboardInterrupt:
        print("navdata: interrupted", file=sys.stderr)
        return 130
    except (CLIError, ValueError, OSError, KeyError, RuntimeError) as e:
        if args.verbose:
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"navdata: error: {msg}", file=sys.stderr)
        return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
