"""Recordings of evaluation rollouts: failed episodes first, labelled with their cause.

`record_eval` takes an `EvalResult` and re-simulates the chosen tasks with a fresh
copy of the evaluated policy (same suite worlds, starts, goals, step limits and
lidar-noise seeds as the harness), recording every frame. For deterministic policies
whose actions do not depend on the batch (the harness's own assumption), the replay
is the evaluated episode; when the replay ends differently from the result (a
stochastic or batch-dependent policy) the episode's info says so.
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


def replay_tasks(submission: Any, suite: Any, result: Any, rows: list[int],
                 sim_config: Any, seed: int) -> list[EpisodeFrames]:
    """Re-run the result rows `rows` with a fresh `submission.build(...)`; labelled frames."""
    from navdata.viz.rollout import drive

    eps = result.episodes
    tasks = [int(eps["task_index"][r]) for r in rows]
    st = [suite.tasks[i] for i in tasks]
    cfg = dataclasses.replace(sim_config, max_steps=max(t.max_steps for t in st))
    labels = []
    for r, t in zip(rows, st, strict=True):
        row = _row(eps, r)
        reason = f" ({row['failure_reason']})" if row["failure_reason"] else ""
        labels.append(f"{t.id} ({t.family}): {outcome(row)}{reason}")
    policy = submission.build(len(tasks), cfg)
    try:
        frames = drive(policy, [suite.worlds[i] for i in tasks],
                       np.array([t.start for t in st]), np.array([t.goal for t in st]), cfg,
                       max_steps=[t.max_steps for t in st],
                       seeds=[seed * 1_000_003 + i for i in tasks],  # as EvalConfig.seed
                       labels=labels, progress=True)
    finally:
        if hasattr(policy, "close"):
            policy.close()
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
