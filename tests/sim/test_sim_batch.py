"""Batch independence and determinism of BatchSim, on the threaded path (N >= 64)."""

from __future__ import annotations

import numpy as np

import navdata.sim.core as core
from navdata.sim.config import LidarConfig, SimConfig
from navdata.sim.core import BatchSim


def _episode_rows(worlds, starts, goals, acts, cfg, seeds):
    n = len(worlds)
    sim = BatchSim(n, cfg)
    obs = sim.reset(np.arange(n), worlds, starts, goals, seeds=seeds)
    rows = [obs["scan"].copy(), obs["state"].copy()]
    active = np.ones(n, bool)
    for a in acts:
        out = sim.step(a[:n], active=active)
        rows += [out.obs["scan"].copy(), out.obs["state"].copy(), out.reward.copy(),
                 out.pose.copy()]
        active &= ~(out.terminated | out.truncated)
    return rows


def test_env_i_of_threaded_batch_equals_env_alone(soup_world, free_poses):
    assert core.PARALLEL_MIN_ENVS <= 80
    worlds = [soup_world(s % 4) for s in range(80)]
    starts = np.concatenate([free_poses(worlds[k], 20, k) for k in range(4)])
    starts = starts.reshape(4, 20, 3).transpose(1, 0, 2).reshape(80, 3)
    goals = starts[::-1, :2].copy()
    cfg = SimConfig(lidar=LidarConfig(noise_std=0.01, dropout=0.05), max_steps=6)
    acts = np.random.default_rng(0).uniform(-1, 1, (6, 80, 2)).astype(np.float32)
    seeds = np.arange(80) * 7 + 1
    big = _episode_rows(worlds, starts, goals, acts, cfg, seeds)
    again = _episode_rows(worlds, starts, goals, acts, cfg, seeds)
    for x, y in zip(big, again, strict=True):
        assert x.tobytes() == y.tobytes()  # same seeds, same bytes
    for i in (0, 17, 79):
        one = _episode_rows([worlds[i]], starts[i : i + 1], goals[i : i + 1],
                            acts[:, i : i + 1], cfg, seeds[i : i + 1])
        for x, y in zip(big, one, strict=True):
            assert x[i].tobytes() == y[0].tobytes()
