"""`navdata generate | validate | info`: thin verbs over `navdata.dataset`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from navdata.cli import CLIError


def register(subparsers: argparse._SubParsersAction) -> None:
    from navdata.dataset.presets import presets

    g = subparsers.add_parser(
        "generate", help="generate a dataset from a preset (resumable, local or Dask)",
        description="Generate a LeRobot v3 dataset from a versioned preset. Rerunning the same "
        "command after an interruption resumes it; the result is byte-identical whatever the "
        "executor and worker count.",
    )
    g.add_argument("--preset", required=True, help=f"one of: {', '.join(sorted(presets()))}")
    g.add_argument("--episodes", type=int, required=True, help="number of episodes")
    g.add_argument("--out", type=Path, required=True, help="output dataset directory")
    g.add_argument("--workers", type=int, default=1, help="parallel workers (default 1)")
    g.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local processes (default) or a Dask distributed cluster")
    g.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (default: start a LocalCluster on 127.0.0.1)")
    g.add_argument("--shard-size", type=int, default=None,
                   help="episodes per shard (default: the preset's)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    _dask_log_option(g)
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
    v.add_argument("--workers", type=int, default=1, help="parallel replay workers (default 1)")
    v.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="where replay runs: local processes (default) or a Dask cluster")
    v.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (default: start a LocalCluster on 127.0.0.1)")
    v.add_argument("--no-progress", action="store_true", help="no replay progress bar")
    _dask_log_option(v)
    v.set_defaults(func=_validate)

    i = subparsers.add_parser("info", help="summarise a dataset")
    i.add_argument("dir", type=Path, help="dataset directory")
    i.set_defaults(func=_info)


def _dask_log_option(p: argparse.ArgumentParser) -> None:
    from navdata.dataset.parallel import DASK_LOG_LEVELS

    p.add_argument("--dask-log-level", choices=DASK_LOG_LEVELS, default=None,
                   help="level of Dask's own log lines with --executor dask (default: warning, "
                   "or info with -v)")


def _dask_level(args: argparse.Namespace) -> str:
    return args.dask_log_level or ("info" if args.verbose else "warning")


def _generate(args: argparse.Namespace) -> int:
    from navdata.dataset.generate import generate

    out = generate(
        args.preset, args.episodes, args.out, workers=args.workers, executor=args.executor,
        scheduler=args.scheduler, shard_size=args.shard_size, progress=not args.no_progress,
        dask_log_level=_dask_level(args),
    )
    print(out)
    return 0


def _validate(args: argparse.Namespace) -> int:
    from navdata.dataset.validate import validate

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

    try:
        ds = load(args.dir)
    except DatasetFormatError as e:
        raise CLIError(f"{args.dir}: {e}") from None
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
    print("\n".join(lines))
    return 0
