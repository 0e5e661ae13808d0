"""Scripted reference policies: random and goal-seeker (the leaderboard's fixed rows,
the dataset's smoke driver, `navdata sim run`).

(The third reference row, the A*+DWA expert, is `navdata.experts.ExpertPolicy`.)
Both read only the state (40 entries by default), like any unprivileged submission.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from navdata.sim.config import RobotConfig
from navdata.spec import StateLayout

FRONT_DEG = 20.0
"""The goal-seeker's "in front" cone: sectors centred within ±FRONT_DEG of the heading."""


def front_sectors(k: int) -> list[int]:
    """State range sectors centred within ±FRONT_DEG (k = 36: -20°, -10°, 0°, +10°, +20°)."""
    m = int(FRONT_DEG * k / 360.0 + 1e-9)
    return [j % k for j in range(-m, m + 1)]


def side_sectors(k: int) -> tuple[int, int]:
    """State range sectors at +90° (left) and -90° (right) (k = 36: 9 and 27)."""
    return k // 4, (3 * k) // 4


class RandomPolicy:
    """Uniform random actions in [-1, 1]², from one seeded generator (deterministic for a
    fixed seed and batch layout)."""

    privileged = False

    def __init__(self, seed: int = 0) -> None:
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        return None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        n = np.asarray(obs["state"]).shape[0]
        return self._rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)


class ForwardPolicy:
    """Full speed straight ahead, never turning (action (1, 0)): a sanity check of the
    simulator (`navdata sim run --policy forward`)."""

    privileged = False

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        return None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        n = np.asarray(obs["state"]).shape[0]
        return np.tile(np.array([[1.0, 0.0]], np.float32), (n, 1))


@dataclass(frozen=True)
class GoalSeekerConfig:
    """The naive "turn toward the goal and drive" controller."""

    turn_gain: float = 1.5
    """ω = clip(turn_gain · bearing, ±w_max) [1/s]."""
    w_max: float = RobotConfig.w_max
    """Angular speed that action 1.0 means [rad/s] (RobotConfig.w_max)."""
    drive_bearing: float = 0.5
    """Drive at full speed only when |bearing| is below this [rad]; else turn in place."""
    avoid_range: float | None = None
    """If set [m]: when the nearest range in the front sectors (-20°..+20°) is below it,
    stop and turn toward the more open side (sector at +90° vs -90°). None: ignore the
    laser entirely (the leaderboard's naive row)."""


class GoalSeekerPolicy:
    """Turns toward the goal bearing and drives straight at it; with `avoid_range`, it
    also turns away from what is right in front of it."""

    privileged = False

    def __init__(self, config: GoalSeekerConfig | None = None) -> None:
        self.config = config or GoalSeekerConfig()

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        return None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        c = self.config
        state = np.asarray(obs["state"])
        lay = StateLayout.for_width(state.shape[1])
        bearing = np.asarray(state[:, lay.goal_bearing], np.float64)
        w = np.clip(c.turn_gain * bearing / c.w_max, -1.0, 1.0)
        v = np.where(np.abs(bearing) < c.drive_bearing, 1.0, -1.0)
        if c.avoid_range is not None:
            k = lay.beams
            front = state[:, front_sectors(k)].min(axis=1)
            blocked = front < c.avoid_range
            left, right = side_sectors(k)
            open_side = np.where(state[:, left] >= state[:, right], 1.0, -1.0)
            w = np.where(blocked, open_side, w)
            v = np.where(blocked, -1.0, v)
        return np.stack([v, w], axis=1).astype(np.float32)
