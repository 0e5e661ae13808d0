"""`navdata generate | validate | info`: thin verbs over `navdata.dataset`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from navdata.cli import CLIError

MAX_EPISODES = 10_000_000
"""Largest `generate --episodes` (about 10^9 frames, ~100 GB: beyond it, split the job)."""
MAX_WORKERS = 256
"""Largest `generate --workers` (processes or Dask tasks in flight)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from navdata.dataset.presets import presets

    g = subparsers.add_parser(
        "generate", help="generate a dataset from a preset (resumable, local or Dask)",
        description="Generate a LeRobot v3 dataset from a versioned preset. Rerunning the same "
        "command after an interruption resumes it; the result is byte-identical whatever the "
        "executor and worker count.",
    )
    g.add_argument("--preset", required=True, help=f"one of: {', '.join(sorted(presets()))}")
    g.add_argument("--episodes", type=int, required=True,
                   help=f"number of episodes, 1 to {MAX_EPISODES:,}")
    g.add_argument("--out", type=Path, required=True,
                   help="output dataset directory (created, with its parents)")
    g.add_argument("--shard-size", type=int, default=None,
                   help="episodes per shard (default: the preset's)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--world-file", default=None, metavar="FILE",
                   help="drive every episode in this world file (navdata world, hand-written "
                   "world or map_server YAML) instead of the preset's generated worlds")
    from navdata.cli.eval import add_backend_option

    add_backend_option(g)
    _executor_options(g, "workers")
    g.set_defaults(func=_generate)

    v = subparsers.add_parser(
        "validate", help="check a dataset's integrity and meaning (exit 1 on problems)",
        description="Check a dataset: manifest and checksums of every file, the format, and "
        "that the data agrees with itself (rewards, causes, scans, states, poses, stats). "
        "With --replay, also re-simulate every episode from its world, start, goal and "
        "actions and compare every frame bit for bit. Prints one line per problem and exits "
        "1 if there is any.",
    )
    v.add_argument("dir", type=Path, help="dataset directory")
    v.add_argument("--replay", action="store_true",
                   help="verify by replay: re-simulate every episode (default: off)")
    v.add_argument("--no-progress", action="store_true", help="no replay progress bar")
    _executor_options(v, "replay workers")
    v.set_defaults(func=_validate)

    i = subparsers.add_parser("info", help="summarise a dataset")
    i.add_argument("dir", type=Path, help="dataset directory")
    i.set_defaults(func=_info)


def _executor_options(p: argparse.ArgumentParser, what: str) -> None:
    """--workers, --executor, --scheduler, --dask-log-level (generation and replay)."""
    from navdata.dataset.parallel import DASK_LOG_LEVELS

    p.add_argument("--workers", type=int, default=1,
                   help=f"parallel {what}, 1 to {MAX_WORKERS} (default: 1)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local processes (default) or a Dask distributed cluster")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (default: start a LocalCluster on 127.0.0.1)")
    p.add_argument("--dask-log-level", choices=DASK_LOG_LEVELS, default=None,
                   help="level of Dask's own log lines with --executor dask (default: warning, "
                   "or info with -v)")


def _dask_level(args: argparse.Namespace) -> str:
    return args.dask_log_level or ("info" if args.verbose else "warning")


def _generate(args: argparse.Namespace) -> int:
    from navdata.cli.eval import checked_backend
    from navdata.dataset.generate import generate
    from navdata.dataset.presets import get_preset, with_backend, with_world_file

    if args.episodes > MAX_EPISODES:
        raise CLIError(f"--episodes must be at most {MAX_EPISODES:,}, got {args.episodes}")
    if args.workers > MAX_WORKERS:
        raise CLIError(f"--workers must be at most {MAX_WORKERS}, got {args.workers}")
    preset = get_preset(args.preset)
    if args.world_file is not None:
        preset = with_world_file(preset, args.world_file)
    backend = checked_backend(args.backend)
    if backend != preset.backend:
        preset = with_backend(preset, backend)
    out = generate(
        preset, args.episodes, args.out, workers=args.workers, executor=args.executor,
        scheduler=args.scheduler, shard_size=args.shard_size, progress=not args.no_progress,
        dask_log_level=_dask_level(args),
    )
    print(out)
    return 0


def _validate(args: argparse.Namespace) -> int:
    from navdata.dataset.validate import validate

    if args.workers > MAX_WORKERS:
        raise CLIError(f"--workers must be at most {MAX_WORKERS}, got {args.workers}")
    problems = validate(args.dir, replay=args.replay, workers=args.workers,
                        executor=args.executor, scheduler=args.scheduler,
                        progress=not args.no_progress, dask_log_level=_dask_level(args))
    for p in problems:
        print(f"navdata: invalid: {p}", file=sys.stderr)
    if problems:
        return 1
    print(f"{args.dir}: valid" + (" (every episode verified by replay)" if args.replay else ""))
    return 0


def _info(args: argparse.Namespace) -> int:
    from navdata.dataset.format import DatasetFormatError
    from navdata.dataset.reader import load

    if not args.dir.exists():
        raise CLIError(f"{args.dir}: no such directory")
    try:
        ds = load(args.dir)
    except DatasetFormatError as e:
        # Some messages name the directory already ("DIR: not a dataset directory").
        msg = str(e)
        raise CLIError(msg if msg.startswith(str(args.dir)) else f"{args.dir}: {msg}") from None
    s = ds.meta.get("summary", {})
    size = sum(p.stat().st_size for p in Path(args.dir).rglob("*") if p.is_file())
    ret = s.get("return", {})
    lines = [
        f"dataset      {args.dir}",
        f"preset       {ds.meta['preset']['name']} (version {ds.meta['dataset_version']})",
        f"episodes     {len(ds)}",
        f"frames       {ds.total_frames}",
        f"families     {', '.join(f'{k} {v}' for k, v in s.get('families', {}).items())}",
        f"success rate {100 * s.get('success_rate', 0.0):.1f} %",
        f"ends         {', '.join(f'{k} {v}' for k, v in s.get('causes', {}).items())}",
        f"return       mean {ret.get('mean', 0):.2f}, std {ret.get('std', 0):.2f}, "
        f"min {ret.get('min', 0):.2f}, max {ret.get('max', 0):.2f}",
        f"size         {size / 1e6:.2f} MB on disk",
    ]
    from navdata.dataset.format import dataset_backend

    backend = dataset_backend(ds.meta)
    if backend != "kinematic":  # the lines of a kinematic dataset are those of before
        lines.insert(2, f"backend      {backend} (not replayable bit for bit)")
    print("\n".join(lines))
    return 0
