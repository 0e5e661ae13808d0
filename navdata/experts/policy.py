"""`ExpertPolicy`: A* global paths + DWA tracking, batched over N envs, as a `Policy`.

Privileged inputs (``privileged = True``), and nothing else beyond `state`/`scan`:

- the `World` of each (re)started episode, given to `reset`: the A* planner plans on
  its exact geometry (at the first `act` after a reset and on every replan);
- ``obs["pose"]`` (N, 3), the robot's world pose, every step: to plan from and to
  locate the robot on its path;
- ``obs["goal"]`` (N, 2), the goal in the world frame, every step (falls back to the
  goals given to `reset`).

From the ordinary observation it uses the full ``scan`` (the DWA obstacle critic) and
the state's previous action (v, ω) (the last two entries) as the current velocity.

Replanning (per env, A* from the current pose) happens when the robot strays more
than ``replan_stray`` from its path, when its remaining path length has not shrunk
by ``stall_progress`` within ``stall_steps`` steps, or when the DWA has found no legal
candidate (the path ahead is blocked) for ``recovery_steps`` steps in a row; at most
``max_replans`` times per episode. If A* fails (e.g. a goal that cannot be reached)
the env tracks the straight line to the goal and the failure is logged and counted in
`plan_failures`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navdata.experts.astar import PlannerConfig, plan, resample_path
from navdata.experts.dwa import DWAConfig, DWADecision, PathBatch, decide
from navdata.sim.config import SimConfig
from navdata.spec import command_to_action
from navdata.worlds.world import World

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExpertConfig:
    """The expert: planner, local planner and the replanning rules."""

    planner: PlannerConfig = field(default_factory=lambda: PlannerConfig(resolution=0.1))
    """A* parameters (0.1 m cells: 4x fewer than 0.05 m; a failed query is retried on a
    grid of half the resolution, so narrow passages are still found)."""
    dwa: DWAConfig = field(default_factory=DWAConfig)
    """DWA parameters (v_max, w_max, robot_radius, control_period, and the acceleration
    limits when the robot has them, are overridden from the SimConfig the policy drives)."""
    path_spacing: float = 0.05
    """Spacing of the resampled global path the DWA tracks [m]."""
    replan_stray: float = 0.5
    """Replan when the robot is farther than this from its path [m]."""
    stall_steps: int = 16
    """Replan when the remaining path has not shrunk for this many steps [-]."""
    stall_progress: float = 0.05
    """Shrinkage of the remaining path that counts as progress [m]."""
    recovery_steps: int = 4
    """Replan when the DWA has had no legal candidate for this many steps in a row [-]."""
    max_replans: int = 20
    """Bound on replans per episode [-]."""

    def __post_init__(self) -> None:
        # Accept the nested dicts of `to_dict()` / JSON metadata: ExpertConfig(**d) round-trips.
        if isinstance(self.planner, dict):
            object.__setattr__(self, "planner", _from_dict(PlannerConfig, self.planner))
        if isinstance(self.dwa, dict):
            object.__setattr__(self, "dwa", _from_dict(DWAConfig, self.dwa))
        if not isinstance(self.planner, PlannerConfig) or not isinstance(self.dwa, DWAConfig):
            raise ValueError("ExpertConfig.planner / .dwa must be PlannerConfig / DWAConfig")
        if not (self.path_spacing > 0 and self.replan_stray > 0 and self.stall_progress > 0):
            raise ValueError("ExpertConfig path_spacing, replan_stray, stall_progress must be > 0")
        if self.stall_steps < 1 or self.recovery_steps < 1 or self.max_replans < 0:
            raise ValueError(
                "ExpertConfig needs stall_steps >= 1, recovery_steps >= 1, max_replans >= 0"
            )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ExpertConfig:
        """Inverse of `to_dict` (unknown keys are an error)."""
        return _from_dict(cls, d)


def _from_dict(cls: type, d: dict) -> Any:
    if not isinstance(d, dict):
        raise ValueError(f"{cls.__name__}: expected a dict, got {type(d).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown config keys {sorted(unknown)}")
    return cls(**d)


class ExpertPolicy:
    """The A* + DWA expert for N envs (see module docstring for its privileged inputs).

    Args:
        n_envs: number of environments N.
        sim_config: the simulator config it drives (robot radius, speed limits, dt).
        config: the expert config.
    """

    privileged = True

    def __init__(
        self,
        n_envs: int,
        sim_config: SimConfig | None = None,
        config: ExpertConfig | None = None,
    ) -> None:
        if not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
        self.n_envs = n = int(n_envs)
        self.sim_config = sim = sim_config or SimConfig()
        cfg = config or ExpertConfig()
        r = sim.robot
        dwa = dataclasses.replace(
            cfg.dwa, v_max=r.v_max, w_max=r.w_max, robot_radius=r.radius,
            control_period=sim.dt,
            acc_lim_v=cfg.dwa.acc_lim_v if r.acc_lim_v is None else r.acc_lim_v,
            acc_lim_w=cfg.dwa.acc_lim_w if r.acc_lim_w is None else r.acc_lim_w,
        )
        self.config = dataclasses.replace(cfg, dwa=dwa)
        self._worlds: list[World | None] = [None] * n
        self._goals = np.full((n, 2), np.nan)
        self._paths = PathBatch(n)
        self._progress = np.zeros(n, np.int64)
        self._need_plan = np.zeros(n, bool)
        self._remaining = np.full(n, np.inf)
        self._stall = np.zeros(n, np.int64)
        self._recovering = np.zeros(n, np.int64)
        self.replans = np.zeros(n, np.int64)
        """(N,) replans in the current episodes."""
        self.plan_failures = np.zeros(n, np.int64)
        """(N,) A* failures in the current episodes."""
        self.last_decision: DWADecision | None = None
        """The DWA decision of the last `act` (for debugging and plotting)."""
        self.debug = False
        """When True, `last_decision.scores` holds the per-critic (N, K) candidate scores
        (recordings set it; off by default, so the planner does no extra work)."""

    # --- Policy protocol --------------------------------------------------------------

    def reset(
        self,
        env_ids: np.ndarray,
        *,
        worlds: Sequence[World] | None = None,
        goals: np.ndarray | None = None,
    ) -> None:
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if worlds is None or len(worlds) != ids.size:
            raise ValueError("ExpertPolicy.reset needs one World per env id (privileged policy)")
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_envs):
            raise ValueError(f"env_ids must be in [0, {self.n_envs}), got {ids.tolist()}")
        for i, w in zip(ids, worlds, strict=True):
            if not isinstance(w, World):
                raise ValueError(f"ExpertPolicy.reset: env {int(i)} got {type(w).__name__}, "
                                 "not a World")
            self._worlds[int(i)] = w
        if goals is not None:
            self._goals[ids] = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        self._need_plan[ids] = True
        self.replans[ids] = 0
        self.plan_failures[ids] = 0

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """(N, 2) float32 actions in [-1, 1]² for all N envs."""
        n = self.n_envs
        for key in ("state", "scan", "pose"):
            if key not in obs:
                raise ValueError(f"ExpertPolicy needs obs[{key!r}] (it is a privileged policy)")
        pose = np.asarray(obs["pose"], dtype=np.float64)
        if pose.shape != (n, 3):
            raise ValueError(f"obs['pose'] has shape {pose.shape}, expected ({n}, 3)")
        if any(w is None for w in self._worlds):
            raise ValueError("ExpertPolicy.act before every env was reset with its World")
        goal = np.asarray(obs["goal"], dtype=np.float64) if "goal" in obs else self._goals
        if goal.shape != (n, 2) or not np.isfinite(goal).all():
            raise ValueError("ExpertPolicy needs finite (N, 2) goals (obs['goal'] or "
                             "reset(goals=...))")
        for i in np.flatnonzero(self._need_plan):
            self._plan(int(i), pose[i], goal[i])
        state = np.asarray(obs["state"])
        prev = state[:, self.sim_config.state_layout.prev_command]
        d = decide(self.config.dwa, pose, prev, obs["scan"], self._paths,
                   self._progress, debug=self.debug)
        self.last_decision = d
        self._progress = d.path_index.copy()
        self._update_replans(d)
        return self.to_action(d.command)

    # --- helpers ------------------------------------------------------------------------

    def to_action(self, command: np.ndarray) -> np.ndarray:
        """(N, 2) (v [m/s], ω [rad/s]) -> float32 actions in [-1, 1]²."""
        a = command_to_action(command, self.sim_config.robot).astype(np.float32)
        return np.clip(a, -1.0, 1.0)

    def path(self, i: int) -> np.ndarray:
        """Env i's current global path (M, 2) [m]."""
        return self._paths[i].copy()

    def _plan(self, i: int, pose: np.ndarray, goal: np.ndarray) -> None:
        world = self._worlds[i]
        assert world is not None
        radius = self.sim_config.robot.radius
        pcfg = self.config.planner
        res = plan(world, pose[:2], goal, radius, pcfg)
        if not res.success and "collision" not in res.reason and "bounds" not in res.reason:
            fine = dataclasses.replace(pcfg, resolution=pcfg.resolution / 2)
            res = plan(world, pose[:2], goal, radius, fine)
        if res.success:
            path = res.path
        else:
            self.plan_failures[i] += 1
            log.warning("expert env %d: A* failed (%s); tracking the straight line", i, res.reason)
            path = np.stack([pose[:2], goal])
        dense = resample_path(path, self.config.path_spacing)
        self._paths.set(i, dense)
        self._progress[i] = 0
        self._need_plan[i] = False
        self._remaining[i] = math.inf
        self._stall[i] = 0

    def _update_replans(self, d: DWADecision) -> None:
        cfg = self.config
        pts, s, offs = self._paths.arrays()
        total = s[offs[1:] - 1]
        remaining = total - s[offs[:-1] + d.path_index] + d.stray
        improved = remaining < self._remaining - cfg.stall_progress
        self._remaining = np.where(improved, remaining, self._remaining)
        self._stall = np.where(improved, 0, self._stall + 1)
        self._recovering = np.where(d.recovery, self._recovering + 1, 0)
        want = (d.stray > cfg.replan_stray) | (self._stall >= cfg.stall_steps)
        want |= self._recovering >= cfg.recovery_steps
        want &= self.replans < cfg.max_replans
        self._need_plan |= want
        self.replans += want
        self._stall[want] = 0
        self._recovering[want] = 0
