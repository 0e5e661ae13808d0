"""The main job's navdata part: worlds → expert → dataset → benchmark → leaderboard.

`navdata demo` runs `run_demo(DemoConfig())` (`make demo` runs `baselines.demo`, which
calls this first, then pre-trains, fine-tunes and scores the learner); `--small` runs
`DemoConfig.small()`, the smallest setting. Everything is written
under `DemoConfig.out`:

    worlds/<family>.json, worlds/expert_runs.png   one world per family, an expert episode in each
    dataset/                                       a LeRobot v3 expert dataset (validated)
    results/<policy>/summary.json, episodes.parquet the reference policies on the val suite
    LEADERBOARD.md                                 generated from those results
    demo.json                                      the report below, machine-readable
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs (defaults: about a minute on a 2-core machine). This is the
    navdata-only part of `make demo`: `python -m baselines.demo` runs it, then trains,
    evaluates and records the learner (navdata never imports `baselines`)."""

    out: Path = Path("out/demo")
    """Output directory (created)."""
    preset: str = "universal-expert-v1"
    """Dataset preset to record."""
    episodes: int = 1000
    """Dataset episodes [count] (about 100 frames each)."""
    workers: int = 2
    """Generation processes [count]."""
    suite: str = "navdata-v1-val"
    """Benchmark suite scored (never the test suite's tasks in a demo)."""
    tasks_per_family: int = 100
    """First N tasks of each family of the suite [count] (100: the whole v1 suite)."""
    policies: tuple[str, ...] = ("expert", "goal-seeker", "random")
    """Reference policies scored."""
    world_seed: int = 0
    """Train-split world seed of the showcase worlds."""

    @classmethod
    def small(cls, out: Path = Path("out/demo-small")) -> DemoConfig:
        return cls(out=out, episodes=8, tasks_per_family=3)


def run_demo(cfg: DemoConfig) -> dict[str, Any]:
    """Run every stage; return the report (also written to `cfg.out / "demo.json"`)."""
    if cfg.episodes < 1 or cfg.tasks_per_family < 1 or cfg.workers < 1:
        raise ValueError("demo episodes, tasks_per_family and workers must be >= 1")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report: dict[str, Any] = {"config": {k: str(v) if isinstance(v, Path) else v
                                         for k, v in dataclasses.asdict(cfg).items()}}
    report["worlds"] = _worlds_stage(cfg, out / "worlds")
    report["dataset"] = _dataset_stage(cfg, out / "dataset")
    report["eval"] = _eval_stage(cfg, out)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    (out / "demo.json").write_text(json.dumps(report, indent=1, default=str))
    return report


def _worlds_stage(cfg: DemoConfig, out: Path) -> dict[str, Any]:
    """One world per family, one expert episode in each, one picture of all four."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navdata.experts.rollout import Episode, run_episodes
    from navdata.sim.core import CAUSE_NAMES
    from navdata.worlds import FAMILIES, Tasks, generate, sample_tasks
    from navdata.worlds.plot import plot_world

    out.mkdir(parents=True, exist_ok=True)
    worlds = [generate(f, cfg.world_seed) for f in FAMILIES]
    tasks = [sample_tasks(w, 1, cfg.world_seed) for w in worlds]
    for w in worlds:
        w.save(out / f"{w.family}.json")
    eps = [Episode(w, t.starts[0], t.goals[0]) for w, t in zip(worlds, tasks, strict=True)]
    outcomes = run_episodes(eps, n_envs=len(eps), record=True)
    fig, axes = plt.subplots(2, 2, figsize=(12, 12))
    rows = {}
    for ax, w, t, o in zip(axes.ravel(), worlds, tasks, outcomes, strict=True):
        cause = CAUSE_NAMES[o.cause]
        title = f"{w.family} seed {w.seed}: {cause} in {o.steps} steps, {o.path_length:.1f} m"
        plot_world(w, ax, tasks=Tasks(t.starts[:1], t.goals[:1]), trajectory=o.trajectory,
                   title=title)
        rows[w.family] = {"hash": w.content_hash[:12], "segments": len(w.segments),
                          "circles": len(w.circles), "size_m": [round(s, 1) for s in w.size],
                          "cause": cause, "steps": o.steps,
                          "path_length_m": round(o.path_length, 2), "return": round(o.ret, 1)}
    fig.tight_layout()
    fig.savefig(out / "expert_runs.png", dpi=90)
    plt.close(fig)
    return {"families": rows, "picture": str(out / "expert_runs.png")}


def _dataset_stage(cfg: DemoConfig, out: Path) -> dict[str, Any]:
    from navdata.dataset import generate, load, validate

    path = out / f"{cfg.preset}-{cfg.episodes}ep"
    generate(cfg.preset, cfg.episodes, path, workers=cfg.workers, progress=True)
    problems = validate(path)
    if problems:
        raise RuntimeError(f"demo dataset failed validation: {problems[0]}")
    ds = load(path)
    tr = ds.transitions()
    rewards = np.asarray(tr["r"])
    ends = np.asarray(tr["terminated"]) | np.asarray(tr["truncated"])
    return {"path": str(path), "episodes": len(ds), "frames": ds.total_frames,
            "transitions": int(rewards.shape[0]), "episode_ends": int(ends.sum()),
            "mean_reward_per_frame": round(float(rewards.mean()), 3),
            "mean_return_per_episode": round(float(rewards.sum()) / max(len(ds), 1), 2),
            "validated": True}


def _eval_stage(cfg: DemoConfig, out: Path) -> dict[str, Any]:
    from navdata.eval.harness import evaluate
    from navdata.eval.leaderboard import write_leaderboard
    from navdata.eval.results import write_result
    from navdata.eval.suite import load_suite

    suite = load_suite(cfg.suite).subset(cfg.tasks_per_family)
    rows = {}
    for name in cfg.policies:
        res = evaluate(name, suite, workers=1)
        write_result(res, out / "results" / name)
        rows[name] = {"overall": res.summary["overall"], "families": res.summary["families"],
                      "seconds": round(res.seconds, 1)}
    board = write_leaderboard(out / "results", out / "LEADERBOARD.md")
    return {"suite": suite.name, "tasks": len(suite.tasks), "policies": rows,
            "leaderboard": str(board)}


def format_report(report: dict[str, Any]) -> str:
    """A human-readable summary of `run_demo`'s report."""
    lines = ["worlds and one expert episode each:"]
    for fam, r in report["worlds"]["families"].items():
        lines.append(f"  {fam:9s} {r['size_m'][0]:5.1f} x {r['size_m'][1]:5.1f} m, "
                     f"{r['segments']:4d} segments, {r['circles']:3d} circles -> {r['cause']} "
                     f"in {r['steps']} steps, {r['path_length_m']} m, return {r['return']}")
    lines.append(f"  picture: {report['worlds']['picture']}")
    d = report["dataset"]
    lines.append(f"dataset: {d['episodes']} episodes, {d['frames']} frames, validated, "
                 f"reward per frame {d['mean_reward_per_frame']} (mean), return per episode "
                 f"{d['mean_return_per_episode']} (mean) -> {d['path']}")
    e = report["eval"]
    lines.append(f"benchmark: {e['suite']}, {e['tasks']} tasks")
    lines.append(f"  {'policy':12s} {'success':>8s} {'collision':>9s} {'timeout':>8s} "
                 f"{'spl':>6s}")
    for name, r in e["policies"].items():
        o = r["overall"]
        lines.append(f"  {name:12s} {o['success']:8.3f} {o['collision']:9.3f} "
                     f"{o['timeout']:8.3f} {o['spl']:6.3f}")
    lines.append(f"  leaderboard: {e['leaderboard']}")
    lines.append(f"done in {report['seconds']} s")
    return "\n".join(lines)
