"""`navdata suite ...`, `navdata eval ...`, `navdata leaderboard`: thin verbs over navdata.eval."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from navdata.sim.config import SimConfig

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("suite", help="build, check, show or seal benchmark suites")
    sub = p.add_subparsers(dest="suite_command", metavar="SUITE_COMMAND")
    b = sub.add_parser("build", help="regenerate the standard suites (navdata-v1-val/test)")
    b.add_argument("--check", action="store_true",
                   help="only verify the frozen suite files; write nothing")
    b.add_argument("--out", type=Path, default=None,
                   help="directory of the suite files (default: navdata/suites/ in the package)")
    b.add_argument("--split", choices=("val", "test"), action="append",
                   help="only this split (repeatable)")
    b.set_defaults(func=_suite_build)
    s = sub.add_parser("show", help="print a suite's summary as JSON")
    s.add_argument("suite", help="suite name or path")
    s.set_defaults(func=_suite_show)
    z = sub.add_parser("seal", help="fill in shortest paths and the content hash of a "
                       "hand-written suite file")
    z.add_argument("path", type=Path)
    z.set_defaults(func=_suite_seal)
    from navdata.cli.maps import add_suite_sample

    add_suite_sample(sub)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])

    e = subparsers.add_parser("eval", help="evaluate a policy on a suite")
    e.add_argument("--policy", required=True,
                   help="expert | random | goal-seeker | code submission (DIR, FILE.py[:factory],"
                   " module:factory) | weights FILE.safetensors")
    e.add_argument("--suite", default="navdata-v1-test", help="suite name or path")
    e.add_argument("--out", type=Path, default=None, help="result directory (default: none)")
    e.add_argument("--config", type=Path, default=None,
                   help="MLP config JSON of a .safetensors policy (default: NAME.json beside it)")
    e.add_argument("--name", default=None, help="policy id in results and the leaderboard")
    e.add_argument("--sim-config", type=Path, default=None,
                   help="SimConfig JSON (e.g. lidar noise) instead of the defaults; "
                   "recorded in the result")
    e.add_argument("--seed", type=int, default=0, help="base seed of the lidar noise streams")
    e.add_argument("--json", action="store_true", help="print the summary JSON")
    e.add_argument("--workers", type=int, default=1, help="evaluation processes [count]")
    e.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the --workers chunks on this dask.distributed scheduler")
    e.add_argument("--batch-size", type=int, default=400, help="envs stepped together")
    e.add_argument("--limit", type=int, default=None,
                   help="only the first N tasks of each family (a different, smaller suite)")
    e.add_argument("--step-timeout", type=float, default=10.0, help="per-step limit [s]")
    e.add_argument("--total-timeout", type=float, default=3600.0, help="total limit [s]")
    e.add_argument("--memory-mb", type=int, default=4096, help="worker memory limit [MiB]")
    e.add_argument("--record", default=None, metavar="OUT.rrd",
                   help="also write a Rerun recording of some rollouts, failed ones first "
                   "(re-simulated; needs navdata[viz]; default: none)")
    e.add_argument("--record-episodes", type=int, default=8,
                   help="episodes in the --record recording, 1 to 1000")
    e.set_defaults(func=_eval)

    lb = subparsers.add_parser("leaderboard", help="regenerate LEADERBOARD.md from result files")
    lb.add_argument("--results", type=Path, default=Path("results"))
    lb.add_argument("--out", type=Path, default=Path("LEADERBOARD.md"))
    lb.add_argument("--rerun-reference", action="store_true",
                    help="first re-run expert, goal-seeker and random on navdata-v1-test "
                    "into --results (after a simulator or expert change)")
    lb.set_defaults(func=_leaderboard)


def _suite_build(args: argparse.Namespace) -> int:
    from navdata.eval.standard import STANDARD_SPLITS, build_standard_suites

    splits = tuple(args.split) if args.split else STANDARD_SPLITS
    for path in build_standard_suites(args.out, check=args.check, splits=splits):
        print(f"{path}: {'ok' if args.check else 'up to date'}")
    return 0


def _suite_show(args: argparse.Namespace) -> int:
    from navdata.eval.suite import load_suite

    s = load_suite(args.suite)
    counts: dict[str, int] = {}
    for t in s.tasks:
        counts[t.family] = counts.get(t.family, 0) + 1
    print(json.dumps({"name": s.name, "version": s.version, "content_hash": s.content_hash,
                      "path": str(s.path), "tasks": len(s.tasks), "families": counts}, indent=1))
    return 0


def _suite_seal(args: argparse.Namespace) -> int:
    from navdata.eval.suite import seal_suite_file

    s = seal_suite_file(args.path)
    print(f"{args.path}: {len(s.tasks)} tasks, content_hash {s.content_hash}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from navdata.eval.harness import EvalConfig, evaluate
    from navdata.eval.results import summary_json, write_result
    from navdata.eval.sandbox import SandboxConfig
    from navdata.eval.submission import load_submission
    from navdata.eval.suite import load_suite

    for name in ("workers", "batch_size", "memory_mb"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
    if args.step_timeout <= 0 or args.total_timeout <= 0:
        raise ValueError("--step-timeout and --total-timeout must be positive")
    sandbox = SandboxConfig(step_timeout=args.step_timeout, total_timeout=args.total_timeout,
                            memory_limit=args.memory_mb << 20,
                            cpu_limit=int(args.total_timeout) + 60)
    if args.record is not None:
        from navdata.cli import int_arg
        from navdata.cli.view import recording_file
        from navdata.viz.record import require_rerun

        require_rerun()
        recording_file(args.record, "--record")
        int_arg(args.record_episodes, "--record-episodes", 1, 1000)
    suite = load_suite(args.suite)
    if args.limit is not None:
        if args.limit < 1:
            raise ValueError("--limit must be >= 1")
        suite = suite.subset(args.limit)
    sub = load_submission(args.policy, config_path=args.config, sandbox=sandbox,
                          policy_id=args.name)
    client = None
    if args.dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("--dask needs dask[distributed] (pip install navdata[dist])") from None
        client = Client(args.dask)
    try:
        result = evaluate(sub, suite, sim_config=_sim_config(args.sim_config),
                          config=EvalConfig(batch_size=args.batch_size, seed=args.seed),
                          workers=args.workers, executor=client)
    finally:
        if client is not None:
            client.close()
    if args.out is not None:
        write_result(result, args.out)
        log.info("wrote %s", args.out)
    if args.record is not None:
        from navdata.viz.evalrec import record_eval

        rec = record_eval(sub, suite, result, args.record, episodes=args.record_episodes,
                          sim_config=_sim_config(args.sim_config), seed=args.seed)
        log.info("wrote %s (%d episodes)", args.record, len(rec))
    o = result.summary["overall"]
    if args.json:
        sys.stdout.write(summary_json(result))
    else:
        print(f"{sub.policy_id} on {suite.name}: success {o['success']:.3f}, spl {o['spl']:.3f}, "
              f"collision {o['collision']:.3f}, timeout {o['timeout']:.3f}, failed "
              f"{o['failed']:.3f} ({o['episodes']} episodes, {result.seconds:.1f} s)")
    return 0


def _sim_config(path: Path | None) -> SimConfig:
    from navdata.sim.config import SimConfig

    if path is None:
        return SimConfig()
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"sim config not found: {path}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"sim config {path} is not valid JSON: {e}") from None
    try:
        return SimConfig.from_dict(doc)
    except TypeError as e:
        raise ValueError(f"sim config {path}: {e}") from None


def _leaderboard(args: argparse.Namespace) -> int:
    from navdata.eval.leaderboard import rerun_reference, write_leaderboard

    if args.rerun_reference:
        rerun_reference(args.results)
    path = write_leaderboard(args.results, args.out)
    print(f"wrote {path}")
    return 0
