"""The `navdata` command: thin verbs over the library.

Each verb lives in its own module under `navdata.cli` exposing
``register(subparsers)``; errors a user can cause are printed as one line
(`navdata: error: ...`) with exit status 2, never a traceback. That covers argparse's
own errors (`Parser.error` raises `CLIError`; every sub-parser is a `Parser`), the
library's ValueError/OSError/... and a missing optional dependency (`ImportError`,
reported with the extra that installs it). `navdata validate` alone exits 1 with its
own report for a dataset that is readable but invalid.

Every option's `--help` shows its default (`DefaultsFormatter`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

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
    "navdata.cli.view",
    "navdata.cli.hub",
    "navdata.cli.ros",
    "navdata.cli.demo",
)


class CLIError(Exception):
    """An error whose message is shown to the user as one line."""


OPTIONAL_EXTRAS = {
    "torch": "train",
    "safetensors": "train",
    "rerun": "viz",
    "pybullet": "physics",
    "dask": "dist",
    "distributed": "dist",
    "huggingface_hub": "hub",
    "threadpoolctl": "eval",
    "rosbags": "ros",
}
"""Top-level module of an optional dependency -> the navdata extra that installs it."""


class DefaultsFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to every option's help that does not state its default.

    Required options get nothing, nor do the members of a required either-or group (marked
    ``action.either_or = True``; their help says so); ``store_true`` flags read
    "(default: off)"; an option whose default is None should say in its help what leaving
    it out means ("default: ..."), else it reads "(default: none)"."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text.lower() or action.default is argparse.SUPPRESS:
            return text
        if getattr(action, "either_or", False):  # one of a required either-or group
            return text
        if not action.option_strings or action.required:
            return text
        if action.nargs == 0:  # store_true / store_false / count
            if isinstance(action.default, bool):
                return f"{text} (default: {'on' if action.default else 'off'})"
            return text
        default = action.default
        shown = "none" if default is None or default == [] else "%(default)s"
        return f"{text} (default: {shown})"


class Parser(argparse.ArgumentParser):
    """`argparse.ArgumentParser` whose errors are one-line `CLIError`s (not usage + exit 2)
    and whose help shows defaults. Sub-parsers made by `add_subparsers` are of this class
    too (argparse uses the parent's class)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        verb = self.prog.removeprefix("navdata").strip()
        raise CLIError(f"{verb}: {message}" if verb else message)


def int_arg(text: object, what: str, minimum: int = 0, maximum: int | None = None) -> int:
    """Parse a base-10 integer option (no floats, no bools) in [`minimum`, `maximum`], or
    raise a one-line ValueError naming the option (and its bound)."""
    need = "a non-negative integer" if minimum == 0 else f"an integer >= {minimum}"
    if maximum is not None:
        need = f"an integer from {minimum} to {maximum}"
    try:
        value = int(str(text), 10)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {need}, got {_short(text)}") from None
    if value < minimum or (maximum is not None and value > maximum):
        raise ValueError(f"{what} must be {need}, got {_short(text)}")
    return value


def _short(text: object, limit: int = 40) -> str:
    r = repr(text) if isinstance(text, str) else repr(str(text))
    return r if len(r) <= limit else r[: limit - 4] + "...'"


def output_file(text: str | Path, option: str = "--out", *,
                suffixes: tuple[str, ...] | None = None, force: bool | None = None) -> Path:
    """Check an output *file* path before any work is done, or raise a one-line CLIError.

    The rule for every verb: an output file's parent directory must exist (nothing is
    created above it; output *directories* such as datasets are created with their
    parents); the path must not be a directory, nor an existing non-regular file (a
    device such as /dev/null, a FIFO); with `suffixes`, its suffix must be one
    of them; with `force` not None, an existing file is refused unless `force` is True
    (`--force`)."""
    path = Path(text)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise CLIError(f"{option} must end in {', '.join(suffixes)}, got {str(text)!r}")
    if path.is_dir():
        raise CLIError(f"{option} {str(text)!r} is a directory (give a file name)")
    if path.exists() and not path.is_file():  # a device or FIFO: never replaced, even --force
        raise CLIError(f"{option} {str(text)!r} is not a regular file")
    parent = path.parent
    if not parent.is_dir():
        raise CLIError(f"{option}: directory {str(parent)!r} does not exist (create it first)")
    if force is False and (path.exists() or path.is_symlink()):
        raise CLIError(f"{option} {str(text)!r} exists (use --force to overwrite it)")
    return path


def image_file(text: str | Path, option: str = "--out") -> Path:
    """An output image path in a format `navdata.worlds.plot` writes (png, svg, pdf, jpg),
    checked as `output_file` (images are overwritten)."""
    from navdata.worlds.plot import IMAGE_SUFFIXES

    return output_file(text, option, suffixes=IMAGE_SUFFIXES)


def add_world_source(parser: argparse.ArgumentParser) -> None:
    """The `--family F | --world FILE` choice shared by verbs that drive in one world."""
    src = parser.add_mutually_exclusive_group(required=True)
    for action in (
        src.add_argument("--family", help="generate the world: corridor, house, office or maze "
                         "(--family or --world-file is required)"),
        src.add_argument("--world", "--world-file", dest="world", metavar="FILE",
                         help="a world file instead of --family: navdata world (.json), "
                         "hand-written world (.yaml/.json) or map_server map (.yaml)"),
    ):
        action.either_or = True  # type: ignore[attr-defined]  (DefaultsFormatter: no default)


def load_world_source(args: argparse.Namespace, seed: int) -> World:
    """The World that `add_world_source`'s options name (generated with `seed`)."""
    from navdata.worlds import generate
    from navdata.worlds.worldfile import load_world_file

    return load_world_file(args.world) if args.world else generate(args.family, seed)


def world_summary(world: World) -> str:
    """One line: family, seed, hash, segment and circle counts, size."""
    w, h = world.size
    return (
        f"{world.family} seed={world.seed} version={world.generator_version} "
        f"hash={world.content_hash[:12]} segments={len(world.segments)} "
        f"circles={len(world.circles)} size={w:.2f}x{h:.2f} m"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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
    """Run the `navdata` command; returns the exit status (0 ok, 2 bad input, see verbs)."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except (CLIError, ImportError) as e:
        return _report(e)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        from navdata.sim.threads import set_threading

        set_threading()  # the command is the entry point that chooses numba's layer
        rc = args.func(args)
    except KeyboardInterrupt:
        print("navdata: interrupted", file=sys.stderr)
        return 130
    except (CLIError, ValueError, OSError, KeyError, RuntimeError, ImportError,
            MemoryError, OverflowError) as e:
        if args.verbose:
            raise
        return _report(e)
    return int(rc or 0)


def _report(e: BaseException) -> int:
    """Print `e` as one `navdata: error: ...` line; returns 2."""
    print(f"navdata: error: {error_line(e)}", file=sys.stderr)
    return 2


def error_line(e: BaseException) -> str:
    """The one line shown for `e`: its first message line; a missing optional module is
    named with the extra that installs it; MemoryError says so."""
    if isinstance(e, ImportError) and "pip install" not in str(e):
        top = (e.name or "").split(".")[0]
        if top in OPTIONAL_EXTRAS:
            return (f"this needs the optional package {top!r}: "
                    f"pip install 'navdata[{OPTIONAL_EXTRAS[top]}]'")
    if isinstance(e, MemoryError):
        return "out of memory (ask for less: fewer episodes, envs or tasks)"
    text = str(e).strip()
    if isinstance(e, KeyError) and len(e.args) == 1:
        text = str(e.args[0])  # str(KeyError) quotes its message
    return text.splitlines()[0] if text else type(e).__name__


if __name__ == "__main__":
    sys.exit(main())
