"""The whole pipeline in miniature, one command (what `make demo` runs):

    python -m baselines.demo --out out/demo            # defaults: PipelineConfig()
    python -m baselines.demo --out out/demo-small --small   # the CI setting

Stages (one log line each, with its wall time; `demo.json` records them all):

1. ``navdata``: `navdata.demo.run_demo` — a world of every family with an expert episode
   in each (``worlds/``), a validated LeRobot v3 expert dataset of `preset`
   (``dataset/``), the reference policies scored on the first `tasks_per_family` tasks
   of each family of `suite` (``results/<policy>/``);
2. ``pretrain``: offline pre-training (Algorithm 1) with TD3+BC, alpha `bc_alpha`: the
   objective BASELINES.md's regimes use, ``runs/pretrain/``;
3. ``finetune``: TD3+BC `pretrain-per` from the pre-trained networks: online fine-tuning in
   the batched simulator with the dataset's transitions in a prioritized replay
   buffer, ``runs/finetune/`` (its final ``checkpoint/`` is the learned policy);
4. ``evaluate``: the learned actor, loaded from its checkpoint like any weights
   submission, on the same val subset as the reference rows (``results/<name>/``);
5. ``leaderboard``: ``LEADERBOARD.md`` from every row in ``results/``;
6. ``record``: Rerun recordings of the learned policy's evaluation rollouts, failed ones
   first (``learned.rrd``), and of the first dataset episodes (``dataset.rrd``).

The score table (policy, success, collision, timeout, SPL, overall and per family) is
printed on stdout at the end, with the paths of every artefact. The periodic evaluations
of the learner during training use the first `train_eval_tasks` corridor tasks of the
val suite; the reported row is the final checkpoint, not the best of those evaluations.

This module lives in `baselines/` because `navdata` never imports the learner.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger("baselines.demo")

STAGES = ("navdata", "pretrain", "finetune", "evaluate", "leaderboard", "record")
"""Stage names, in order (keys of demo.json's "stages")."""


@dataclass(frozen=True)
class PipelineConfig:
    """What the pipeline runs (defaults: about 4-5 minutes on a shared 2-core machine)."""

    out: Path = Path("out/demo")
    """Output directory (created)."""
    preset: str = "corridor-noisy-v1"
    """Dataset preset: the expert with D4RL-style action noise (imitating clean expert
    data collides, docs/baselines.md); the online envs are corridor worlds, like its."""
    episodes: int = 1000
    """Dataset episodes [count]."""
    workers: int = 2
    """Dataset generation processes [count]."""
    suite: str = "navdata-v1-val"
    """Suite every policy is scored on (never the test suite in a demo)."""
    tasks_per_family: int = 100
    """First N tasks of each family of `suite` scored [count] (100: the whole v1 suite)."""
    policies: tuple[str, ...] = ("expert", "goal-seeker", "random")
    """Reference policies scored beside the learned one."""
    bc_updates: int = 12_000
    """Offline pre-training updates (TD3+BC) [gradient updates]."""
    bc_alpha: float = 0.3
    """TD3+BC's alpha in both phases (lambda = alpha / mean|Q| weighs Q against BC)."""
    reward_scale: float = 0.1
    """Multiplies every reward before learning (as in BASELINES.md's regimes)."""
    online_env_steps: int = 9_600
    """Online fine-tuning budget (pretrain-per) [env steps]."""
    num_envs: int = 16
    """Training envs stepped together [envs]."""
    batch_size: int = 256
    """Transitions per gradient update."""
    train_eval_tasks: int = 25
    """Corridor tasks of `suite` in each periodic evaluation during training [count]."""
    eval_every: int = 100
    """Online iterations (vector steps) between periodic evaluations."""
    record_episodes: int = 8
    """Learned-policy evaluation rollouts recorded, failed first [episodes]."""
    view_episodes: int = 2
    """Dataset episodes recorded in dataset.rrd [episodes]."""
    name: str = "td3bc-pretrain-per-demo"
    """Leaderboard row name of the learned policy."""
    seed: int = 0
    """Seed of the learner (networks, sampling, exploration, training envs)."""

    @classmethod
    def small(cls, out: Path = Path("out/demo-small")) -> PipelineConfig:
        """The smallest setting that still runs every stage (CI: `make demo-small`)."""
        return cls(out=out, episodes=4, tasks_per_family=2, bc_updates=300,
                   online_env_steps=256, num_envs=8, batch_size=64, train_eval_tasks=2,
                   eval_every=1000, record_episodes=2, view_episodes=1)

    def check(self) -> None:
        """Raise ValueError (one line) for a setting no stage can run."""
        for f in ("episodes", "workers", "tasks_per_family", "bc_updates", "online_env_steps",
                  "num_envs", "batch_size", "train_eval_tasks", "eval_every",
                  "record_episodes", "view_episodes"):
            if getattr(self, f) < 1:
                raise ValueError(f"{f.replace('_', '-')} must be >= 1, got {getattr(self, f)}")
        if self.name in self.policies:
            raise ValueError(f"the learned row cannot be named {self.name!r}: reserved")


def run_pipeline(cfg: PipelineConfig) -> dict[str, Any]:
    """Run every stage; return the report (also written to ``cfg.out / "demo.json"``)."""
    cfg.check()
    _require_extras()
    out = Path(cfg.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report: dict[str, Any] = {"config": {k: str(v) if isinstance(v, Path) else v
                                         for k, v in dataclasses.asdict(cfg).items()},
                              "stages": {}}
    steps: list[tuple[str, Callable[[], dict[str, Any]]]] = [
        ("navdata", lambda: _navdata_stage(cfg, out)),
        ("pretrain", lambda: _pretrain_stage(cfg, out, report)),
        ("finetune", lambda: _finetune_stage(cfg, out, report)),
        ("evaluate", lambda: _evaluate_stage(cfg, out, report)),
        ("leaderboard", lambda: _leaderboard_stage(out)),
        ("record", lambda: _record_stage(cfg, out, report)),
    ]
    for k, (name, fn) in enumerate(steps, 1):
        log.info("[%d/%d] %s ...", k, len(steps), name)
        ts = time.perf_counter()
        report[name] = fn()
        secs = round(time.perf_counter() - ts, 1)
        report["stages"][name] = secs
        log.info("[%d/%d] %s done in %.1f s", k, len(steps), name, secs)
    report["scores"] = _scores(out, cfg)
    report["paths"] = _paths(out, report)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    (out / "demo.json").write_text(json.dumps(report, indent=1, default=str) + "\n")
    return report


def _require_extras() -> None:
    """Fail in the first second, not after the training, when an extra is missing."""
    import importlib.util

    from navdata.viz.record import require_rerun

    require_rerun()
    for mod in ("torch", "safetensors"):
        if importlib.util.find_spec(mod) is None:
            raise ImportError(f"the learner needs {mod}: pip install 'navdata[train]'",
                              name=mod)


def _navdata_stage(cfg: PipelineConfig, out: Path) -> dict[str, Any]:
    """Worlds, the validated expert dataset and the reference rows (navdata's own demo)."""
    from navdata.demo import DemoConfig, run_demo

    rep = run_demo(DemoConfig(out=out, preset=cfg.preset, episodes=cfg.episodes,
                              workers=cfg.workers, suite=cfg.suite,
                              tasks_per_family=cfg.tasks_per_family, policies=cfg.policies))
    # the eval-suite subset of the periodic evaluations during training (a file the
    # learner reads like any suite)
    from navdata.eval.suite import load_suite

    load_suite(cfg.suite).subset(cfg.train_eval_tasks).save(out / "runs" / "train-eval.json")
    return {k: rep[k] for k in ("worlds", "dataset", "eval", "seconds")}


def _train_args(cfg: PipelineConfig, root: Path, report: dict[str, Any], **kw: Any) -> Any:
    """The learner's arguments shared by both training stages (`kw`: the stage's own)."""
    from baselines.train import TrainArgs

    return TrainArgs(dataset=report["navdata"]["dataset"]["path"], seed=cfg.seed,
                     batch_size=cfg.batch_size, num_envs=cfg.num_envs,
                     eval_suite=str(root / "runs" / "train-eval.json"), eval_family="corridor",
                     eval_every=cfg.eval_every, final_eval_all=False,
                     log_every=max(1, min(500, cfg.bc_updates // 4)),
                     reward_scale=cfg.reward_scale, **kw)


def _train(args: Any, agent_args: Any = None) -> dict[str, Any]:
    from baselines.train import Trainer

    if (Path(args.out) / "checkpoint").exists():  # a rerun of the demo starts afresh
        import shutil

        shutil.rmtree(args.out)
    res = Trainer(args, agent_args).run()
    keep = ("final_success", "best_success", "updates", "env_steps", "train_seconds",
            "offline_losses", "online_losses")
    return {"out": args.out, **{k: res[k] for k in keep if k in res}}


def _pretrain_stage(cfg: PipelineConfig, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    """Algorithm 1: TD3+BC (alpha `bc_alpha`) on the dataset, offline."""
    from baselines.td3 import Args

    args = _train_args(cfg, out, report, algo="td3bc", regime="offline",
                       out=str(out / "runs" / "pretrain"), offline_updates=cfg.bc_updates,
                       checkpoint_every=cfg.bc_updates)
    return _train(args, Args(bc_alpha=cfg.bc_alpha))


def _finetune_stage(cfg: PipelineConfig, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    """TD3+BC pretrain-per from the pre-trained networks: prioritized expert + online replay."""
    from baselines import io
    from baselines.td3 import Args

    init = io.checkpoint_dir(Path(report["pretrain"]["out"]) / "checkpoint")
    iters = -(-cfg.online_env_steps // cfg.num_envs)
    args = _train_args(cfg, out, report, algo="td3bc", regime="pretrain-per",
                       init_from=str(init), out=str(out / "runs" / "finetune"),
                       online_env_steps=cfg.online_env_steps, checkpoint_every=iters)
    return _train(args, Args(bc_alpha=cfg.bc_alpha))


def _learned_submission(cfg: PipelineConfig, report: dict[str, Any]) -> Any:
    from baselines import io
    from navdata.eval.submission import load_submission

    ckpt = io.checkpoint_dir(Path(report["finetune"]["out"]) / "checkpoint")
    return load_submission(str(ckpt / "actor.safetensors"), policy_id=cfg.name), ckpt


def _val_suite(cfg: PipelineConfig) -> Any:
    from navdata.eval.suite import load_suite

    return load_suite(cfg.suite).subset(cfg.tasks_per_family)


def _evaluate_stage(cfg: PipelineConfig, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    from navdata.eval.harness import evaluate
    from navdata.eval.results import write_result

    sub, ckpt = _learned_submission(cfg, report)
    suite = _val_suite(cfg)
    res = evaluate(sub, suite, progress=True)
    where = write_result(res, out / "results" / cfg.name)
    return {"checkpoint": str(ckpt), "results": str(where), "suite": suite.name,
            "tasks": len(suite.tasks), "overall": res.summary["overall"],
            "families": res.summary["families"], "seconds": round(res.seconds, 1)}


def _leaderboard_stage(out: Path) -> dict[str, Any]:
    from navdata.eval.leaderboard import write_leaderboard

    return {"path": str(write_leaderboard(out / "results", out / "LEADERBOARD.md"))}


def _record_stage(cfg: PipelineConfig, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    """learned.rrd: the learned policy's val rollouts, failed first; dataset.rrd: episodes."""
    from navdata.dataset import load
    from navdata.eval.results import read_episodes, read_summary
    from navdata.viz.evalrec import record_eval
    from navdata.viz.frames import from_dataset
    from navdata.viz.record import require_rerun, write_episodes

    require_rerun()
    sub, _ = _learned_submission(cfg, report)
    result = _ReadResult(read_episodes(report["evaluate"]["results"]),
                         read_summary(report["evaluate"]["results"]))
    rec = record_eval(sub, _val_suite(cfg), result, out / "learned.rrd",
                      episodes=cfg.record_episodes)
    ds = load(report["navdata"]["dataset"]["path"])
    eps = [from_dataset(ds, k) for k in range(min(cfg.view_episodes, len(ds)))]
    frames = write_episodes(eps, out / "dataset.rrd")
    return {"learned": str(out / "learned.rrd"), "learned_episodes": len(rec),
            "learned_outcomes": [e.info.get("outcome") for e in rec],
            "dataset": str(out / "dataset.rrd"), "dataset_episodes": len(eps),
            "dataset_frames": frames}


@dataclass(frozen=True)
class _ReadResult:
    """The parts of an `EvalResult` that `record_eval` reads, from the written result."""

    episodes: dict[str, Any]
    summary: dict[str, Any]


def _scores(out: Path, cfg: PipelineConfig) -> dict[str, Any]:
    """{policy: {"overall": ..., "families": ...}} of every row written, learned first."""
    from navdata.eval.results import read_summary

    rows = {}
    for name in (cfg.name, *cfg.policies):
        s = read_summary(out / "results" / name)
        rows[name] = {"overall": s["overall"],
                      "families": {f: v for f, v in s["families"].items() if v["episodes"]}}
    return rows


def _paths(out: Path, report: dict[str, Any]) -> dict[str, str]:
    return {"worlds": report["navdata"]["worlds"]["picture"],
            "dataset": report["navdata"]["dataset"]["path"],
            "pretrained": report["pretrain"]["out"], "finetuned": report["finetune"]["out"],
            "checkpoint": report["evaluate"]["checkpoint"],
            "results": str(out / "results"), "leaderboard": report["leaderboard"]["path"],
            "learned_rrd": report["record"]["learned"],
            "dataset_rrd": report["record"]["dataset"], "report": str(out / "demo.json")}


def format_scores(scores: dict[str, Any]) -> str:
    """The score table: one row per policy and family (overall first)."""
    head = (f"{'policy':24s} {'family':9s} {'episodes':>8s} {'success':>8s} {'collision':>9s} "
            f"{'timeout':>8s} {'spl':>6s}")
    lines = [head, "-" * len(head)]
    for name, r in scores.items():
        for k, (fam, m) in enumerate([("overall", r["overall"]), *r["families"].items()]):
            lines.append(f"{name if k == 0 else '':24s} {fam:9s} {m['episodes']:8d} "
                         f"{m['success']:8.3f} {m['collision']:9.3f} {m['timeout']:8.3f} "
                         f"{m['spl']:6.3f}")
    return "\n".join(lines)


def format_report(report: dict[str, Any]) -> str:
    """The final summary: stage times, training figures, the score table, the paths."""
    d, ft, pt = report["navdata"]["dataset"], report["finetune"], report["pretrain"]
    lines = ["stages: " + ", ".join(f"{k} {v} s" for k, v in report["stages"].items()),
             f"dataset: {d['episodes']} episodes, {d['frames']} frames, validated",
             f"pretrain: {pt['updates']} offline updates, corridor success {pt['final_success']}",
             f"finetune: {ft['env_steps']} env steps, {ft['updates']} updates, "
             f"corridor success {ft['final_success']} (periodic eval subset)",
             f"scores on {report['evaluate']['suite']} ({report['evaluate']['tasks']} tasks):",
             format_scores(report["scores"]), "paths:"]
    lines += [f"  {k:12s} {v}" for k, v in report["paths"].items()]
    lines.append(f"done in {report['seconds']} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m baselines.demo",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: out/demo; out/demo-small with --small)")
    p.add_argument("--small", action="store_true",
                   help="the smallest setting that runs every stage (what CI runs)")
    for f in ("episodes", "tasks_per_family", "bc_updates", "online_env_steps", "seed"):
        p.add_argument("--" + f.replace("_", "-"), type=int, default=None,
                       help=f"override {f} (default {getattr(PipelineConfig(), f)})")
    ns = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    cfg = PipelineConfig.small() if ns.small else PipelineConfig()
    over = {f: getattr(ns, f) for f in ("out", "episodes", "tasks_per_family", "bc_updates",
                                        "online_env_steps", "seed")
            if getattr(ns, f) is not None}
    try:
        if over.get("seed", 0) < 0:
            raise ValueError(f"seed must be >= 0, got {over['seed']}")
        report = run_pipeline(dataclasses.replace(cfg, **over))
    except (ValueError, ImportError) as e:  # TrainError, bad settings, a missing extra
        print(f"baselines.demo: error: {e}", file=sys.stderr)
        return 2
    print(format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
