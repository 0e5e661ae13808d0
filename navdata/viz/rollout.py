"""Drive a policy through a few episodes and keep every frame, for recordings.

`drive` starts K episodes at once in one `BatchSim` (no refill: recordings are a
handful of episodes) and steps them until each has ended, calling the policy as the
harness does (``reset`` with worlds and goals for privileged policies, ``act`` on
the batched observation, plus ``pose``/``goal`` when privileged). It returns one
`EpisodeFrames` per episode. A policy error ends the episodes that were running with
cause "failed" in their `info` (the frames so far are kept).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from navdata.dataset.format import REWARD_TERMS
from navdata.policy import check_actions
from navdata.sim.config import SimConfig
from navdata.sim.core import CAUSE_TIMEOUT, BatchSim
from navdata.viz.frames import EpisodeFrames
from navdata.worlds.world import World

log = logging.getLogger(__name__)


class _Frames:
    """Per-step lists for K envs."""

    def __init__(self, sim: BatchSim) -> None:
        k = sim.n_envs
        self.pose: list[list[np.ndarray]] = [[np.array(sim.pose[i])] for i in range(k)]
        scan = sim.observe()["scan"]
        self.scan: list[list[np.ndarray]] = [[scan[i].copy()] for i in range(k)]
        self.vel: list[list[np.ndarray]] = [[] for _ in range(k)]
        self.terms: list[dict[str, list[float]]] = [{t: [] for t in REWARD_TERMS}
                                                    for _ in range(k)]

    def add(self, i: int, out: Any) -> None:
        self.pose[i].append(out.pose[i].copy())
        self.scan[i].append(out.obs["scan"][i].copy())
        self.vel[i].append(out.velocity[i].copy())
        for t in REWARD_TERMS:
            self.terms[i][t].append(float(out.reward_terms[f"r_{t}"][i]))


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
) -> list[EpisodeFrames]:
    """Run K episodes with `policy` (built for K envs) and record every frame.

    Args:
        policy: a `navdata.policy.Policy` over K envs.
        worlds: K worlds; starts (K, 3) [m, m, rad]; goals (K, 2) [m].
        sim_config: the simulator config (default `SimConfig()`).
        max_steps: per-episode step limits (default: the config's max_steps); an episode
            that reaches its limit ends with cause timeout, as in the eval harness.
        seeds: per-episode lidar-noise seeds (as `BatchSim.reset`).
        labels: per-episode titles.
        progress: show a tqdm bar on stderr (steps of the longest episode; TTY only).
    """
    from tqdm import tqdm

    cfg = sim_config or SimConfig()
    k = len(worlds)
    limit = np.full(k, cfg.max_steps, np.int64) if max_steps is None else np.asarray(
        max_steps, np.int64)
    sim = BatchSim(k, cfg)
    goals = np.asarray(goals, np.float64).reshape(k, 2)
    sim.reset(np.arange(k), list(worlds), np.asarray(starts, np.float64).reshape(k, 3), goals,
              seeds=None if seeds is None else np.asarray(seeds, np.int64))
    priv = bool(getattr(policy, "privileged", False))
    policy.reset(np.arange(k, dtype=np.int64), worlds=list(worlds) if priv else None,
                 goals=goals if priv else None)
    rec = _Frames(sim)
    cause = np.zeros(k, np.int64)
    failed = [""] * k
    active = np.ones(k, bool)
    obs = sim.observe()
    bar = tqdm(total=int(limit.max()), desc="recording", unit="step",
               disable=None if progress else True)
    while active.any():
        full = dict(obs)
        if priv:
            full.update(pose=np.array(sim.pose), goal=np.array(sim.goal))
        try:
            actions = check_actions(policy.act(full), k)
        except Exception as e:  # noqa: BLE001 - a policy error ends its episodes, not the run
            msg = f"{type(e).__name__}: {e}".strip().splitlines()[0][:200]
            log.warning("policy failed during the recording: %s", msg)
            for i in np.flatnonzero(active):
                failed[i] = msg
            break
        actions[~active] = 0.0
        out = sim.step(actions, active)
        for i in np.flatnonzero(active):
            rec.add(int(i), out)
        ended = active & (out.terminated | out.truncated | (out.steps >= limit))
        cause[ended] = np.where(out.cause[ended] == 0, CAUSE_TIMEOUT, out.cause[ended])
        active &= ~ended
        obs = out.obs
        bar.update(1)
    bar.close()
    return [_episode(rec, i, worlds[i], goals[i], cfg, int(cause[i]), failed[i],
                     labels[i] if labels else f"episode {i}") for i in range(k)]


def _episode(rec: _Frames, i: int, world: World, goal: np.ndarray, cfg: SimConfig, cause: int,
             failed: str, label: str) -> EpisodeFrames:
    info = {"failure": failed} if failed else {}
    vel = np.array(rec.vel[i]).reshape(-1, 2)
    return EpisodeFrames(
        world=world, start=rec.pose[i][0].copy(), goal=np.array(goal), pose=np.stack(rec.pose[i]),
        scan=np.stack(rec.scan[i]), velocity=vel,
        reward_terms={t: np.array(v, np.float64) for t, v in rec.terms[i].items()},
        cause=cause, sim=cfg, label=label, info=info,
    )
