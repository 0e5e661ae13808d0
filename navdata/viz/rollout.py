"""Drive a policy through a few episodes and keep every frame, for recordings.

`drive` starts K episodes at once in one `BatchSim` (no refill: recordings are a
handful of episodes) and steps them with the episode runner (`navdata.sim.runner`) until
each has ended, calling the policy as the harness does (``reset`` with worlds and goals
for privileged policies, ``act`` on the batched observation, plus ``pose``/``goal`` when
privileged). It returns one `EpisodeFrames` per episode. A policy error ends the
episodes that were running with cause "failed" in their `info` (the frames so far are
kept).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from navdata.dataset.format import REWARD_TERMS
from navdata.sim.config import SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.runner import EpisodeBatch, EpisodeList, EpisodeRunner, RunnerHooks, Step, StepLog
from navdata.viz.frames import EpisodeFrames
from navdata.worlds.world import World

log = logging.getLogger(__name__)


class _Frames(RunnerHooks):
    """Every frame of the K episodes (batched logs), the end causes and policy failures."""

    def __init__(self, k: int, bar: Any, keep: np.ndarray) -> None:
        self.keep = keep  # (k,) bool: the episodes whose frames are kept
        self.first = StepLog(lambda step: {})  # add()-only: the start pose and scan
        self.steps = StepLog(lambda step: {
            "pose": step.result.pose, "scan": step.result.obs["scan"],
            "vel": step.result.velocity,
            **{t: step.result.reward_terms[f"r_{t}"] for t in REWARD_TERMS}})
        self.cause = np.zeros(k, np.int64)
        self.failed = [""] * k
        self.bar = bar

    def on_start(self, runner: EpisodeRunner, envs: np.ndarray, batch: EpisodeBatch) -> None:
        sel = self.keep[batch.keys]
        if sel.any():
            self.first.add(key=batch.keys[sel], frame=np.full(int(sel.sum()), -1, np.int64),
                           pose=np.array(runner.sim.pose)[envs][sel],
                           scan=runner.sim.observe()["scan"][envs][sel])

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        ids = np.flatnonzero(step.active & self.keep[np.maximum(runner.keys, 0)])
        if ids.size:
            self.steps.add(key=runner.keys[ids], frame=step.frame[ids],
                           **{k: np.asarray(v)[ids] for k, v in self.steps.fields(step).items()})
        self.bar.update(1)

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        if step is not None:
            self.cause[runner.keys[envs]] = step.cause[envs]

    def on_error(self, runner: EpisodeRunner, e: Exception) -> None:
        """A policy error ends its episodes (cause stays running), not the recording."""
        msg = f"{type(e).__name__}: {e}".strip().splitlines()[0][:200]
        log.warning("policy failed during the recording: %s", msg)
        for i in np.flatnonzero(runner.active):
            self.failed[int(runner.keys[i])] = msg
        runner.stop(np.flatnonzero(runner.active), msg)

    def episodes(self, k: int) -> list[dict[str, np.ndarray]]:
        """Per kept episode (in key order): pose (T + 1, 3), scan (T + 1, B), vel (T, 2),
        each term (T,)."""
        first, log_ = self.first.sorted(), self.steps.sorted()
        keys = log_.get("key", np.zeros(0, np.int64))
        firsts = {int(key): j for j, key in enumerate(first["key"])}
        bounds = np.searchsorted(keys, np.arange(k + 1))
        out = []
        for i in np.flatnonzero(self.keep):
            sl = slice(bounds[i], bounds[i + 1])
            steps = {n: log_[n][sl] for n in ("pose", "scan", "vel", *REWARD_TERMS)} if log_ else {
                "pose": np.zeros((0, 3)), "scan": first["scan"][:0], "vel": np.zeros((0, 2)),
                **{t: np.zeros(0) for t in REWARD_TERMS}}
            j = firsts[i]
            steps["pose"] = np.concatenate([first["pose"][j:j + 1], steps["pose"]])
            steps["scan"] = np.concatenate([first["scan"][j:j + 1], steps["scan"]])
            out.append(steps)
        return out


def drive(
    policy: Any,
    worlds: Sequence[World],
    starts: np.ndarray,
    goals: np.ndarray,
    sim_config: SimConfig | None = None,
    *,
    max_steps: Sequence[int] | None = None,
    seeds: Sequence[int] | None = None,
    labels: Sequence[str] | None = None,
    progress: bool = False,
    batch_size: int | None = None,
    keep: Sequence[int] | None = None,
) -> list[EpisodeFrames]:
    """Run K episodes with `policy` (built for K envs, or `batch_size`) and record every frame.

    Args:
        policy: a `navdata.policy.Policy` over K envs.
        worlds: K worlds; starts (K, 3) [m, m, rad]; goals (K, 2) [m].
        sim_config: the simulator config (default `SimConfig()`).
        max_steps: per-episode step limits (default: the config's max_steps); an episode
            that reaches its limit ends with cause timeout, as in the eval harness.
        seeds: per-episode lidar-noise seeds (as `BatchSim.reset`).
        labels: per-episode titles.
        progress: show a tqdm bar on stderr (steps of the longest episode; TTY only).
        batch_size: step this many envs together, refilling slots in list order as
            episodes end, as the eval harness does (default: K, all at once); with the
            evaluated batch size and task order a batch-dependent policy sees what it saw
            when it was scored.
        keep: indices of the episodes to record (default all): the others run (they shape
            the batch) but keep no frames; only the kept ones are returned, in order.
    """
    from tqdm import tqdm

    cfg = sim_config or SimConfig()
    k = len(worlds)
    limit = np.full(k, cfg.max_steps, np.int64) if max_steps is None else np.asarray(
        max_steps, np.int64)
    goals = np.asarray(goals, np.float64).reshape(k, 2)
    source = EpisodeList(range(k), list(worlds), np.asarray(starts, np.float64).reshape(k, 3),
                         goals, seeds=None if seeds is None else np.asarray(seeds, np.int64),
                         max_steps=limit)
    bar = tqdm(total=int(limit.max()), desc="recording", unit="step",
               disable=None if progress else True)
    mask = np.zeros(k, bool)
    mask[np.arange(k) if keep is None else np.asarray(list(keep), np.int64)] = True
    rec = _Frames(k, bar, mask)
    n = k if batch_size is None else max(1, min(int(batch_size), k))
    EpisodeRunner(BatchSim(n, cfg), policy, source, [rec], on_error=rec.on_error).run()
    bar.close()
    eps = rec.episodes(k)
    kept = np.flatnonzero(mask)
    return [_episode(rec, ep, int(i), worlds[i], goals[i], cfg,
                     labels[i] if labels else f"episode {i}") for ep, i in zip(eps, kept,
                                                                               strict=True)]


def _episode(rec: _Frames, ep: dict[str, np.ndarray], i: int, world: World, goal: np.ndarray,
             cfg: SimConfig, label: str) -> EpisodeFrames:
    info = {"failure": rec.failed[i]} if rec.failed[i] else {}
    return EpisodeFrames(
        world=world, start=ep["pose"][0].copy(), goal=np.array(goal), pose=ep["pose"],
        scan=ep["scan"], velocity=ep["vel"].reshape(-1, 2),
        reward_terms={t: np.asarray(ep[t], np.float64) for t in REWARD_TERMS},
        cause=int(rec.cause[i]), sim=cfg, label=label, info=info,
    )
