"""`navdata suite ...`, `navdata eval ...`, `navdata leaderboard`: thin verbs over navdata.eval."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from navdata.eval.sandbox import SandboxConfig
    from navdata.sim.config import SimConfig

log = logging.getLogger(__name__)

DEFAULT_SUITE = "navdata-v1-val"
MAX_SEED = 2**32 - 1


def add_backend_option(p: argparse.ArgumentParser) -> None:
    """The `--backend` option of every verb that drives episodes."""
    p.add_argument("--backend", default="kinematic",
                   help="simulator backend: kinematic (exact, the default) | pybullet (a "
                   "wheeled TurtleBot3's rigid-body dynamics, ~500x slower; needs "
                   "navdata[physics])")


def checked_backend(name: object) -> str:
    """The backend's canonical name, after checking it can run (one-line errors)."""
    from navdata.sim.backends import check_backend

    backend = check_backend(name)
    if backend == "pybullet":
        from navdata.sim.physics import require_pybullet

        require_pybullet()
    return backend


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("suite", help="build, check, show or seal benchmark suites")
    sub = p.add_subparsers(dest="suite_command", metavar="SUITE_COMMAND")
    b = sub.add_parser("build", help="regenerate the standard suites (navdata-v1-val/test)")
    b.add_argument("--check", action="store_true",
                   help="only verify the frozen suite files; write nothing")
    b.add_argument("--out", type=Path, default=None,
                   help="directory of the suite files (default: the top-level worlds/, or its "
                        "copy inside an installed wheel)")
    b.add_argument("--split", choices=("val", "test"), action="append",
                   help="only this split (repeatable)")
    b.add_argument("--private", action="store_true",
                   help="build a private suite from --secret into --out (a .json file); keep "
                   "both outside the repository (see docs/official-eval.md)")
    b.add_argument("--secret", type=Path, default=None,
                   help="secret seed file of --private (mode 0600, outside the repository)")
    b.add_argument("--new-secret", action="store_true",
                   help="create --secret first (refuses to overwrite)")
    b.add_argument("--name", default=None,
                   help="name of the --private suite (default: navdata-v1-private-<id>)")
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

    e = subparsers.add_parser(
        "eval", help="evaluate a policy on a suite (default: the val suite)")
    e.add_argument("--policy", required=True,
                   help="expert | random | goal-seeker | code submission (DIR with policy.py, "
                   "FILE.py[:factory], module:factory) | weights (FILE.safetensors, or DIR "
                   "with actor.safetensors + actor.json); code and weights run sandboxed")
    e.add_argument("--suite", default=DEFAULT_SUITE,
                   help=f"suite name or path (default: {DEFAULT_SUITE}, the validation suite: "
                   "tune on it, and score navdata-v1-test or a private suite only for the "
                   "final number)")
    e.add_argument("--out", type=Path, default=None,
                   help="result directory (no symlink in its path; files replaced "
                   "atomically); one holding another policy's result is refused")
    e.add_argument("--force", action="store_true",
                   help="let --out replace another policy's result (never a reference "
                   "policy's)")
    e.add_argument("--config", type=Path, default=None,
                   help="MLP config JSON of a .safetensors policy (default: NAME.json beside it)")
    e.add_argument("--name", default=None,
                   help="row name in results and the leaderboard (default: the --out "
                   "directory's name, else derived from --policy; a reference policy keeps "
                   "its name); 1-96 of [A-Za-z0-9._+-/@]; expert/random/goal-seeker are "
                   "reserved")
    e.add_argument("--sim-config", type=Path, default=None,
                   help="SimConfig JSON (e.g. lidar noise) instead of the defaults; "
                   "recorded in the result")
    add_backend_option(e)
    e.add_argument("--seed", default="0", help=f"base seed of the lidar noise streams "
                   f"[0, {MAX_SEED}]")
    e.add_argument("--json", action="store_true", help="print the summary JSON")
    e.add_argument("--workers", default="1", help="evaluation processes [count]")
    e.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the --workers chunks on this dask.distributed scheduler")
    e.add_argument("--batch-size", default=None,
                   help="envs stepped together [count] (default: 400 on the kinematic backend, "
                   "32 on pybullet, whose every env holds a ~35 MB client; episodes do not "
                   "depend on it)")
    e.add_argument("--limit", default=None,
                   help="only the first N tasks of each family (a different, smaller suite)")
    e.add_argument("--step-timeout", default="10", help="per-step limit of a sandboxed "
                   "policy [s], in (0, 3600]")
    e.add_argument("--total-timeout", default="3600", help="total limit of a sandboxed "
                   "policy [s], in (0, 604800]")
    e.add_argument("--memory-mb", default="4096", help="memory of a sandboxed policy, all its "
                   "processes together [MiB], in [256, 1048576]")
    e.add_argument("--max-processes", default="64", help="processes and threads of a "
                   "sandboxed policy together [count], in [1, 4096]")
    e.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    e.add_argument("--check-determinism", action=argparse.BooleanOptionalAction, default=None,
                   help="re-run 16 of the tasks in reverse order at batch size 3 and compare "
                   "them with the scored episodes; the result and its leaderboard row say "
                   "whether the policy is deterministic and batch-independent (default: on "
                   "with --out for code and weights submissions, off otherwise)")
    e.add_argument("--record", default=None, metavar="OUT.rrd",
                   help="also write a Rerun recording of some rollouts, failed ones first "
                   "(re-simulated; needs navdata[viz])")
    e.add_argument("--record-episodes", default="8",
                   help="episodes in the --record recording [count], in [1, 1000]")
    e.set_defaults(func=_eval)

    lb = subparsers.add_parser("leaderboard", help="regenerate LEADERBOARD.md from result files")
    lb.add_argument("--results", type=Path, default=Path("results"),
                    help="directory searched for */summary.json")
    lb.add_argument("--out", type=Path, default=Path("LEADERBOARD.md"),
                    help="Markdown file written (atomically; not through a symlink)")
    lb.add_argument("--rerun-reference", action="store_true",
                    help="first re-run expert, goal-seeker and random on navdata-v1-test "
                    "(into --results/NAME) and navdata-v1-val (--results/val/NAME), after a "
                    "simulator or expert change")
    lb.set_defaults(func=_leaderboard)


def _suite_build_private(args: argparse.Namespace) -> int:
    import os

    from navdata.eval.private import build_private_suite, check_outside, create_secret

    if args.secret is None or args.out is None or args.out.suffix != ".json":
        raise ValueError("--private needs --secret FILE and --out FILE.json")
    if args.check or args.split:
        raise ValueError("--private cannot be combined with --check or --split")
    check_outside(args.out)
    if args.out.exists():
        raise ValueError(f"{args.out} exists already (a private suite is never overwritten)")
    if args.new_secret:
        create_secret(args.secret)
    suite = build_private_suite(args.secret, name=args.name)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    umask = os.umask(0o077)  # never readable by others, not even for a moment
    try:
        suite.save(args.out)
    finally:
        os.umask(umask)
    print(f"{args.out}: private suite {suite.name}, {len(suite.tasks)} tasks, content_hash "
          f"{suite.content_hash[:12]} (keep it and {args.secret} private)")
    return 0


def _suite_build(args: argparse.Namespace) -> int:
    from navdata.eval.standard import STANDARD_SPLITS, build_standard_suites

    if args.private or args.secret or args.new_secret:
        return _suite_build_private(args)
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


def _number(text: object, what: str, lo: float, hi: float, *, integer: bool = False,
            lo_open: bool = False) -> float:
    """A finite number option in [lo, hi] ((lo, hi] with `lo_open`), or a one-line error."""
    import math

    fmt = (lambda v: str(int(v))) if integer else (lambda v: f"{v:g}")
    interval = f"{'(' if lo_open else '['}{fmt(lo)}, {fmt(hi)}]"
    try:
        value: float = int(str(text), 10) if integer else float(str(text))
    except (TypeError, ValueError):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{what} must be {kind} in {interval}, got {text!r}") from None
    if not math.isfinite(value) or value < lo or value > hi or (lo_open and value == lo):
        raise ValueError(f"{what} must be in {interval}, got {text!r}")
    return value


def _sandbox_config(args: argparse.Namespace) -> SandboxConfig:
    from navdata.eval.sandbox import SandboxConfig

    step = _number(args.step_timeout, "--step-timeout", 0, 3600, lo_open=True)
    total = _number(args.total_timeout, "--total-timeout", 0, 7 * 86400, lo_open=True)
    mem = int(_number(args.memory_mb, "--memory-mb", 256, 1 << 20, integer=True))
    procs = int(_number(args.max_processes, "--max-processes", 1, 4096, integer=True))
    return SandboxConfig(step_timeout=step, total_timeout=total, memory_limit=mem << 20,
                         max_processes=procs, cpu_limit=int(total) + 60)


def _eval(args: argparse.Namespace) -> int:
    from navdata.eval.harness import MAX_BATCH, EvalConfig, evaluate
    from navdata.eval.results import check_out_dir, summary_json, write_result
    from navdata.eval.suite import load_suite
    from navdata.sources import load_submission

    workers = int(_number(args.workers, "--workers", 1, 256, integer=True))
    batch = (None if args.batch_size is None
             else int(_number(args.batch_size, "--batch-size", 1, MAX_BATCH, integer=True)))
    seed = int(_number(args.seed, "--seed", 0, MAX_SEED, integer=True))
    backend = checked_backend(args.backend)
    sandbox = _sandbox_config(args)
    if args.out is not None:
        check_out_path(args.out)
        check_out_dir(args.out)
    from navdata.cli.view import check_record_option

    check_record_option(args.record, backend)
    if args.record is not None:
        args.record_episodes = int(_number(args.record_episodes, "--record-episodes", 1, 1000,
                                           integer=True))
    suite = load_suite(args.suite)
    if args.limit is not None:
        suite = suite.subset(int(_number(args.limit, "--limit", 1, 1 << 20, integer=True)))
    from navdata.eval.submission import BUILTINS

    name = args.name
    if name is None and args.out is not None and args.policy not in BUILTINS:
        name = args.out.resolve().name
    sub = load_submission(args.policy, config_path=args.config, sandbox=sandbox,
                          policy_id=name)
    if args.out is not None:
        check_out_owner(args.out, sub.policy_id, force=args.force)
    client = None
    if args.dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("--dask needs dask[distributed] (pip install navdata[dist])") from None
        client = Client(args.dask)
    try:
        result = evaluate(sub, suite, sim_config=_sim_config(args.sim_config),
                          config=EvalConfig(batch_size=batch, seed=seed, backend=backend),
                          workers=workers, executor=client, progress=not args.no_progress)
    finally:
        if client is not None:
            client.close()
    check = args.check_determinism
    if check is None:
        check = args.out is not None and sub.kind in ("code", "weights")
    if check:
        from navdata.eval.determinism import check_determinism, describe

        record = check_determinism(sub, suite, result, sim_config=_sim_config(args.sim_config),
                                   config=EvalConfig(batch_size=batch, seed=seed,
                                                     backend=backend))
        result.extra["determinism"] = record
        (log.info if record["identical"] else log.warning)("%s: %s", sub.policy_id,
                                                           describe(record))
    if args.out is not None:
        check_out_path(args.out)  # again: the run took a while
        write_result(result, args.out)
        log.info("wrote %s", args.out)
    if args.record is not None:
        from navdata.viz.evalrec import record_eval

        rec = record_eval(sub, suite, result, args.record, episodes=args.record_episodes,
                          sim_config=_sim_config(args.sim_config), seed=seed)
        log.info("wrote %s (%d episodes)", args.record, len(rec))
    o = result.summary["overall"]
    if args.json:
        sys.stdout.write(summary_json(result))
    else:
        on = "" if backend == "kinematic" else f" ({backend})"
        print(f"{sub.policy_id} on {suite.name}{on}: success {o['success']:.3f}, "
              f"spl {o['spl']:.3f}, collision {o['collision']:.3f}, "
              f"timeout {o['timeout']:.3f}, failed {o['failed']:.3f} "
              f"({o['episodes']} episodes, {result.seconds:.1f} s)")
    return 0


def check_out_path(out: Path) -> None:
    """Refuse an ``--out`` with a symlink anywhere in its path (every component of the
    absolute path as given, not only the last: a linked parent would redirect the write)."""
    import os

    path = Path(os.path.abspath(out))
    for p in (*reversed(path.parents), path):
        if p.is_symlink():
            raise ValueError(f"--out {str(out)!r}: {p} is a symlink: refusing to write "
                             "through it (give the real path)")


def check_out_owner(out: Path, policy_id: str, *, force: bool) -> None:
    """Refuse an ``--out`` that holds another policy's result (unless `force`), and a
    reference policy's result always: a rerun replaces only its own row."""
    from navdata.eval.results import SUMMARY_FILE, ResultFileError, read_summary
    from navdata.eval.submission import BUILTINS

    if not (out / SUMMARY_FILE).exists():
        return
    try:
        owner = read_summary(out).get("policy")
    except ResultFileError:
        owner = None
    if owner == policy_id:
        return
    shown = "an unreadable result" if owner is None else f"the result of {owner!r}"
    if owner in BUILTINS:
        raise ValueError(f"--out {str(out)!r} holds {shown}, a reference policy: it is never "
                         f"replaced by {policy_id!r} (give another --out)")
    if not force:
        raise ValueError(f"--out {str(out)!r} holds {shown}, not {policy_id!r}: give another "
                         "--out, or --force to replace it")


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
        rerun_reference(args.results, progress=True)
    path = write_leaderboard(args.results, args.out)
    print(f"wrote {path}")
    return 0
