"""Recordings of evaluation rollouts: failed episodes first, labelled with their cause.

`record_eval` takes an `EvalResult` and re-simulates the chosen tasks with a fresh
copy of the evaluated policy (same suite worlds, starts, goals, step limits and
lidar-noise seeds as the harness), recording every frame. Weights are evaluated
exactly and row by row (`navdata.eval.exact`: an action depends only on its own state),
so for them only the chosen tasks are re-run, together. Any other policy may depend on
its batch (code can do anything; `navdata.eval.determinism` checks it), so its whole
evaluated batch layout is re-run: every task of the recorded task's chunk, in the
evaluated order, with the evaluated batch size and worker split, keeping the frames of
the chosen tasks only. Either way a deterministic policy's replay is the scored episode;
when a replay still ends differently (a stochastic policy) the episode's info says so.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np

from navdata.viz.frames import EpisodeFrames

log = logging.getLogger(__name__)


def outcome(row: dict[str, Any]) -> str:
    """A result row's outcome name: success, collision, timeout or failed."""
    for name in ("success", "collision", "timeout", "failed"):
        if bool(row[name]):
            return name
    return "unknown"


def pick_tasks(episodes: dict[str, np.ndarray], n: int) -> list[int]:
    """Indices (into the result's rows) of up to n episodes: the unsuccessful ones
    first (policy failures, collisions, timeouts, in suite order), then successes."""
    rank = {"failed": 0, "collision": 1, "timeout": 2, "success": 3}
    rows = len(episodes["task_index"])
    keys = [(rank.get(outcome(_row(episodes, r)), 4), r) for r in range(rows)]
    return [r for _, r in sorted(keys)[:n]]


def _row(episodes: dict[str, np.ndarray], r: int) -> dict[str, Any]:
    return {k: v[r] for k, v in episodes.items()}


def _label(row: dict[str, Any], t: Any) -> str:
    reason = f" ({row['failure_reason']})" if row["failure_reason"] else ""
    return f"{t.id} ({t.family}): {outcome(row)}{reason}"


def _drive(submission: Any, suite: Any, tasks: list[int], keep: list[int] | None,
           labels: list[str], sim_config: Any, seed: int, batch_size: int | None
           ) -> list[EpisodeFrames]:
    """Run `tasks` (suite indices, in this order) as the harness does; frames of `keep`
    (positions in `tasks`; None: all)."""
    from navdata.viz.rollout import drive

    st = [suite.tasks[i] for i in tasks]
    cfg = dataclasses.replace(sim_config, max_steps=max(t.max_steps for t in st))
    n = len(tasks) if batch_size is None else max(1, min(batch_size, len(tasks)))
    policy = submission.build(n, cfg)
    try:
        return drive(policy, [suite.worlds[i] for i in tasks],
                     np.array([t.start for t in st]), np.array([t.goal for t in st]), cfg,
                     max_steps=[t.max_steps for t in st],
                     seeds=[seed * 1_000_003 + i for i in tasks],  # as EvalConfig.seed
                     labels=labels, progress=True, batch_size=n, keep=keep)
    finally:
        if hasattr(policy, "close"):
            policy.close()


def evaluated_layout(result: Any) -> list[list[int]]:
    """The chunks of task indices the harness ran, each in its order."""
    from navdata.eval.harness import split_tasks

    return split_tasks([int(i) for i in result.episodes["task_index"]],
                       max(1, int(result.extra.get("workers", 1))))


def replay_tasks(submission: Any, suite: Any, result: Any, rows: list[int],
                 sim_config: Any, seed: int) -> list[EpisodeFrames]:
    """Re-run the result rows `rows` with a fresh `submission.build(...)`; labelled frames
    (in the order of `rows`). Weights: the chosen tasks alone; anything else: in the
    evaluated batch layout (module docstring)."""
    eps = result.episodes
    tasks = [int(eps["task_index"][r]) for r in rows]
    row_of = {int(eps["task_index"][r]): r for r in range(len(eps["task_index"]))}
    if getattr(submission, "kind", None) == "weights":
        labels = [_label(_row(eps, r), suite.tasks[i]) for r, i in zip(rows, tasks, strict=True)]
        frames = _drive(submission, suite, tasks, None, labels, sim_config, seed, None)
    else:
        batch = int(result.eval_config.get("batch_size", 400))
        by_task: dict[int, EpisodeFrames] = {}
        wanted = set(tasks)
        for chunk in evaluated_layout(result):
            keep = [j for j, i in enumerate(chunk) if i in wanted]
            if not keep:
                continue
            log.info("re-running %d episodes in the evaluated batch layout to record %d",
                     len(chunk), len(keep))
            labels = [_label(_row(eps, row_of[i]), suite.tasks[i]) for i in chunk]
            got = _drive(submission, suite, chunk, keep, labels, sim_config, seed, batch)
            by_task.update({chunk[j]: f for j, f in zip(keep, got, strict=True)})
        frames = [by_task[i] for i in tasks]
    st = [suite.tasks[i] for i in tasks]
    out = []
    for r, t, ep in zip(rows, st, frames, strict=True):
        row = _row(eps, r)
        info = {"task": t.id, "family": t.family, "outcome": outcome(row),
                "steps (evaluation)": str(int(row["steps"])), "spl": f"{float(row['spl']):.3f}"}
        if row["failure_reason"]:
            info["failure cause"] = str(row["failure_reason"])
        if not _same_run(row, ep):
            info["replay"] = (f"differs from the evaluation: {ep.cause_name} after {ep.steps} "
                              "steps (stochastic or batch-dependent policy?)")
            log.warning("%s: the replay %s", t.id, info["replay"])
        info.update(ep.info)
        out.append(dataclasses.replace(ep, info=info))
    return out


def _same_run(row: dict[str, Any], ep: EpisodeFrames) -> bool:
    """Whether a replay ended like the evaluated episode: same outcome and step count,
    same driven path length and final goal distance (to 1e-6 m)."""
    if outcome(row) == "failed":
        return int(row["steps"]) == ep.steps
    if outcome(row) != ep.cause_name or int(row["steps"]) != ep.steps:
        return False
    path = float(np.hypot(*np.diff(ep.pose[:, :2], axis=0).T).sum())
    goal = float(np.hypot(*(ep.pose[-1, :2] - ep.goal)))
    return (abs(path - float(row["path_length"])) <= 1e-6
            and abs(goal - float(row["final_goal_distance"])) <= 1e-6)


def record_eval(submission: Any, suite: Any, result: Any, path: str | Path, *,
                episodes: int = 8, sim_config: Any = None, seed: int = 0,
                layout: str = "sequential") -> list[EpisodeFrames]:
    """Record up to `episodes` rollouts of an evaluated policy to `path` (.rrd), the
    failed ones first; returns what was recorded (in recording order)."""
    from navdata.sim.config import SimConfig
    from navdata.viz.record import write_episodes

    rows = pick_tasks(result.episodes, episodes)
    frames = replay_tasks(submission, suite, result, rows, sim_config or SimConfig(), seed)
    write_episodes(frames, path, layout=layout)
    return frames
