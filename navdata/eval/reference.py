"""Reference policies for the leaderboard's fixed rows: random and goal-seeker.

(The third reference row, the A*+DWA expert, is `navdata.experts.ExpertPolicy`.)
Both read only the 40-dim state, like any unprivileged submission.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

GOAL_DISTANCE, GOAL_BEARING = 36, 37
"""Indices of goal distance [m] and bearing [rad] in the state (see navdata.sim.core)."""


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


@dataclass(frozen=True)
class GoalSeekerConfig:
    """The naive "turn toward the goal and drive" controller."""

    turn_gain: float = 1.5
    """ω = clip(turn_gain · bearing, ±w_max) [1/s]."""
    w_max: float = 2.84
    """Angular speed that action 1.0 means [rad/s] (RobotConfig.w_max)."""
    drive_bearing: float = 0.5
    """Drive at full speed only when |bearing| is below this [rad]; else turn in place."""


class GoalSeekerPolicy:
    """Turns toward the goal bearing and drives straight at it; ignores the laser."""

    privileged = False

    def __init__(self, config: GoalSeekerConfig | None = None) -> None:
        self.config = config or GoalSeekerConfig()

    def reset(self, env_ids: np.ndarray, *, worlds: Any = None, goals: Any = None) -> None:
        return None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        c = self.config
        bearing = np.asarray(obs["state"], np.float64)[:, GOAL_BEARING]
        w = np.clip(c.turn_gain * bearing / c.w_max, -1.0, 1.0)
        v = np.where(np.abs(bearing) < c.drive_bearing, 1.0, -1.0)
        return np.stack([v, w], axis=1).astype(np.float32)
