"""Run a set of episodes as one batch (BatchSim + driver) and return them as tables.

`run_episodes` keeps `preset.batch_envs` simulator slots busy, refilling a slot as
soon as its episode ends, and logs every step of the active slots as batched
arrays; the log is sorted into (episode, frame) order once at the end. Frame t holds
the observation before action t and the step's outcome under `next.*`; the
observation after an episode's last step goes to the episodes table (`final/*`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa

from navdata.dataset import format as fmt
from navdata.dataset.presets import (
    EpisodeSpec,
    Preset,
    WorldCache,
    episode_key,
    family_index,
    perturb_actions,
)
from navdata.policy import Policy
from navdata.sim.runner import EpisodeBatch, EpisodeList, EpisodeRunner, RunnerHooks, Step, StepLog
from navdata.spec import CAUSE_SUCCESS, StateLayout


def make_driver(preset: Preset, n_envs: int) -> Policy:
    if preset.driver == "goal-seeker":
        from navdata.policies import GoalSeekerConfig, GoalSeekerPolicy

        return GoalSeekerPolicy(GoalSeekerConfig(w_max=preset.sim.robot.w_max, avoid_range=0.4))
    from navdata.experts.policy import ExpertConfig, ExpertPolicy

    return ExpertPolicy(n_envs, sim_config=preset.sim, config=ExpertConfig(**preset.expert))


class _Recorder(RunnerHooks):
    """Dataset frames and final observations of every episode, as batched logs; also the
    per-episode action perturbation (keyed by episode and frame)."""

    def __init__(self, preset: Preset) -> None:
        self.preset = preset
        self.frames = StepLog(_frame_fields)
        self.final = StepLog(lambda step: {})
        self.ekeys = np.zeros(0, np.uint64)

    def on_start(self, runner: EpisodeRunner, envs: np.ndarray, batch: EpisodeBatch) -> None:
        self.ekeys = episode_key(self.preset, runner.keys)

    def perturb(self, runner: EpisodeRunner, actions: np.ndarray) -> np.ndarray:
        frame = np.asarray(runner.sim.steps).astype(np.uint64)
        return perturb_actions(self.preset, actions, self.ekeys, frame)

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        self.frames.on_step(runner, step)

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        assert step is not None, reason  # dataset episodes are never stopped
        out = step.result
        self.final.add(key=runner.keys[envs], state=out.obs["state"][envs],
                       scan=out.obs["scan"][envs], pose=out.pose[envs], cause=step.cause[envs])


def _frame_fields(step: Step) -> dict[str, np.ndarray]:
    out = step.result
    return {
        "state": step.obs["state"], "scan": step.obs["scan"], "pose": step.pose,
        "action": step.actions, "reward": out.reward,
        **{t: out.reward_terms[f"r_{t}"] for t in fmt.REWARD_TERMS},
        "terminated": step.terminated, "truncated": step.truncated, "cause": step.cause,
    }


def run_episodes(preset: Preset, episodes: Sequence[int]) -> tuple[pa.Table, pa.Table]:
    """Simulate `episodes` (global indices) and return (frames, episodes) tables.

    The frames table has every `fmt.frame_features` column (`index` is the row number
    within this result; the writer renumbers it); the episodes table has one row per
    episode, in the order of `episodes` sorted.
    """
    from navdata.sim.backends import make_sim

    order = np.sort(np.asarray(episodes, dtype=np.int64))
    cache = WorldCache(preset)
    specs = {int(i): cache.spec(int(i)) for i in order}
    n = int(min(len(order), preset.batch_envs))
    sp = [specs[int(e)] for e in order]
    source = EpisodeList(
        order, lambda e: cache.world(specs[e].world_index),
        np.array([s.start for s in sp], dtype=np.float64).reshape(-1, 3),
        np.array([s.goal for s in sp], dtype=np.float64).reshape(-1, 2),
        seeds=(episode_key(preset, order) >> np.uint64(1)).astype(np.int64),
    )
    rec = _Recorder(preset)
    sim = make_sim(n, preset.sim, 0, preset.backend)
    try:
        EpisodeRunner(sim, make_driver(preset, n), source, [rec],
                      action_filter=rec.perturb).run()
    finally:
        if hasattr(sim, "close"):
            sim.close()
    hashes = {s.index: cache.world(s.world_index).content_hash for s in specs.values()}
    versions = {s.index: cache.world(s.world_index).generator_version for s in specs.values()}
    steps = {("ep" if k == "key" else k): v for k, v in rec.frames.stacked().items()}
    final = {("ep" if k == "key" else k): v for k, v in rec.final.stacked().items()}
    return _frames_table(steps, preset), _episodes_table(final, specs, steps, hashes, versions,
                                                      preset.sim.state_layout)


def _frames_table(cols: dict[str, np.ndarray], preset: Preset) -> pa.Table:
    srt = np.lexsort((cols["frame"], cols["ep"]))
    c = {k: v[srt] for k, v in cols.items()}
    state = c["state"]
    features = fmt.frame_features(preset.sim.lidar.beams, preset.sim.lidar.state_beams)
    task = family_index(preset, c["ep"])
    out = {
        "observation.state": state,
        "observation.scan": c["scan"],
        "observation.goal_polar": state[:, preset.sim.state_layout.goal],
        "observation.pose": c["pose"],
        "action": c["action"],
        "next.reward": c["reward"],
        **{f"next.reward.{t}": c[t] for t in fmt.REWARD_TERMS},
        "next.done": c["terminated"] | c["truncated"],
        "next.success": c["cause"] == CAUSE_SUCCESS,
        "next.terminated": c["terminated"],
        "next.truncated": c["truncated"],
        "next.cause": c["cause"],
        "timestamp": c["frame"].astype(np.float32) / np.float32(fmt.FPS),
        "frame_index": c["frame"],
        "episode_index": c["ep"],
        "index": np.arange(len(srt), dtype=np.int64),
        "task_index": task,
    }
    return fmt.table_from_arrays(out, {k: f.arrow_type for k, f in features.items()})


def _episodes_table(
    fin: dict[str, np.ndarray],
    specs: dict[int, EpisodeSpec],
    steps: dict[str, np.ndarray],
    hashes: dict[int, str],
    versions: dict[int, str],
    layout: StateLayout,
) -> pa.Table:
    srt = np.argsort(fin["ep"], kind="stable")
    f = {k: v[srt] for k, v in fin.items()}
    eps = f["ep"]
    lengths = np.bincount(np.searchsorted(eps, steps["ep"]), minlength=len(eps)).astype(np.int64)
    returns = np.bincount(np.searchsorted(eps, steps["ep"]), weights=steps["reward"],
                          minlength=len(eps))
    sp = [specs[int(e)] for e in eps]
    state = f["state"]
    cols: dict[str, Any] = {
        "episode_index": eps,
        "length": lengths,
        "task_index": np.array([s.task_index for s in sp], np.int64),
        "navdata/family": np.array([s.family for s in sp], dtype=object),
        "navdata/world_seed": np.array([s.world_seed for s in sp], np.int64),
        "navdata/world_generator_version": np.array(
            [versions[s.index] for s in sp], dtype=object),
        "navdata/world_hash": np.array([hashes[s.index] for s in sp], dtype=object),
        "navdata/task_slot": np.array([s.task_slot for s in sp], np.int64),
        "navdata/start": np.array([s.start for s in sp], np.float64).reshape(-1, 3),
        "navdata/goal": np.array([s.goal for s in sp], np.float64).reshape(-1, 2),
        "navdata/return": returns,
        "navdata/success": f["cause"] == CAUSE_SUCCESS,
        "navdata/cause": f["cause"],
        "final/observation.state": state,
        "final/observation.scan": f["scan"],
        "final/observation.goal_polar": state[:, layout.goal],
        "final/observation.pose": f["pose"],
    }
    types = {"episode_index": pa.int64(), "length": pa.int64(), "task_index": pa.int64()}
    types.update(fmt.EPISODE_NAVDATA_COLUMNS)
    feats = fmt.frame_features(f["scan"].shape[1], state.shape[1] - 4)
    for key in fmt.OBSERVATION_KEYS:
        types[f"final/{key}"] = feats[key].arrow_type
    return fmt.table_from_arrays(cols, types)

