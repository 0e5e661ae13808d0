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
from navdata.policy import Policy, check_actions


def make_driver(preset: Preset, n_envs: int) -> Policy:
    if preset.driver == "goal-seeker":
        from navdata.policies import GoalSeekerConfig, GoalSeekerPolicy

        return GoalSeekerPolicy(GoalSeekerConfig(w_max=preset.sim.robot.w_max, avoid_range=0.4))
    from navdata.experts.policy import ExpertConfig, ExpertPolicy

    return ExpertPolicy(n_envs, sim_config=preset.sim, config=ExpertConfig(**preset.expert))


class _Log:
    """Per-step batched records, concatenated and sorted at the end."""

    def __init__(self) -> None:
        self.cols: dict[str, list[np.ndarray]] = {}

    def add(self, **arrays: np.ndarray) -> None:
        for k, v in arrays.items():
            self.cols.setdefault(k, []).append(np.asarray(v))

    def stacked(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) for k, v in self.cols.items()}


def run_episodes(preset: Preset, episodes: Sequence[int]) -> tuple[pa.Table, pa.Table]:
    """Simulate `episodes` (global indices) and return (frames, episodes) tables.

    The frames table has every `fmt.frame_features` column (`index` is the row number
    within this result; the writer renumbers it); the episodes table has one row per
    episode, in the order of `episodes` sorted.
    """
    from navdata.sim.core import BatchSim

    order = np.sort(np.asarray(episodes, dtype=np.int64))
    cache = WorldCache(preset)
    specs = {int(i): cache.spec(int(i)) for i in order}
    n = int(min(len(order), preset.batch_envs))
    sim = BatchSim(n, config=preset.sim)
    policy = make_driver(preset, n)
    slot_ep = np.full(n, -1, np.int64)
    active = np.zeros(n, bool)
    log, final = _Log(), _Log()
    queue = list(order[::-1])  # pop() from the end yields ascending episodes

    def start(slots: np.ndarray) -> None:
        eps = [int(queue.pop()) for _ in slots]
        sp = [specs[e] for e in eps]
        worlds = [cache.world(s.world_index) for s in sp]
        starts = np.array([s.start for s in sp], dtype=np.float64)
        goals = np.array([s.goal for s in sp], dtype=np.float64)
        seeds = (episode_key(preset, np.array(eps)) >> np.uint64(1)).astype(np.int64)
        sim.reset(slots, worlds, starts, goals, seeds=seeds)
        policy.reset(slots, worlds=worlds if policy.privileged else None,
                     goals=goals if policy.privileged else None)
        slot_ep[slots] = eps
        active[slots] = True

    start(np.arange(n))
    obs = sim.observe()
    keys = episode_key(preset, slot_ep)
    while active.any():
        pose_before = sim.pose.copy()
        frame = sim.steps.copy()
        full_obs = dict(obs)
        if policy.privileged:
            full_obs.update(pose=pose_before, goal=sim.goal.copy())
        raw = check_actions(policy.act(full_obs), n)
        act = perturb_actions(preset, raw, keys, frame.astype(np.uint64))
        out = sim.step(act, active=active)
        ids = np.flatnonzero(active)
        done = out.terminated | out.truncated
        log.add(
            ep=slot_ep[ids], frame=frame[ids], state=obs["state"][ids], scan=obs["scan"][ids],
            pose=pose_before[ids], action=act[ids], reward=out.reward[ids],
            **{t: out.reward_terms[f"r_{t}"][ids] for t in fmt.REWARD_TERMS},
            terminated=out.terminated[ids], truncated=out.truncated[ids], cause=out.cause[ids],
        )
        ended = np.flatnonzero(active & done)
        if ended.size:
            final.add(ep=slot_ep[ended], state=out.obs["state"][ended],
                      scan=out.obs["scan"][ended], pose=out.pose[ended], cause=out.cause[ended])
            active[ended] = False
            refill = ended[: len(queue)]
            if refill.size:
                start(refill)
                keys = episode_key(preset, slot_ep)
        obs = sim.observe()
    hashes = {s.index: cache.world(s.world_index).content_hash for s in specs.values()}
    versions = {s.index: cache.world(s.world_index).generator_version for s in specs.values()}
    steps = log.stacked()
    return _frames_table(steps, preset), _episodes_table(final.stacked(), specs, steps, hashes,
                                                         versions)


def _frames_table(cols: dict[str, np.ndarray], preset: Preset) -> pa.Table:
    srt = np.lexsort((cols["frame"], cols["ep"]))
    c = {k: v[srt] for k, v in cols.items()}
    state = c["state"]
    features = fmt.frame_features(preset.sim.lidar.beams)
    task = family_index(preset, c["ep"])
    out = {
        "observation.state": state,
        "observation.scan": c["scan"],
        "observation.goal_polar": state[:, 36:38],
        "observation.pose": c["pose"],
        "action": c["action"],
        "next.reward": c["reward"],
        **{f"next.reward.{t}": c[t] for t in fmt.REWARD_TERMS},
        "next.done": c["terminated"] | c["truncated"],
        "next.success": c["cause"] == 1,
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
        "navdata/success": f["cause"] == 1,
        "navdata/cause": f["cause"],
        "final/observation.state": state,
        "final/observation.scan": f["scan"],
        "final/observation.goal_polar": state[:, 36:38],
        "final/observation.pose": f["pose"],
    }
    types = {"episode_index": pa.int64(), "length": pa.int64(), "task_index": pa.int64()}
    types.update(fmt.EPISODE_NAVDATA_COLUMNS)
    feats = fmt.frame_features(f["scan"].shape[1])
    for key in fmt.OBSERVATION_KEYS:
        types[f"final/{key}"] = feats[key].arrow_type
    return fmt.table_from_arrays(cols, types)

