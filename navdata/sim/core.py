"""`BatchSim`: N differential-drive robots, each in its own world, stepped as arrays.

One control step (`SimConfig.dt`, 0.5 s) of every env, in one numba kernel:

1. the action a ∈ [-1, 1]² becomes the command v = (a0 + 1)/2 · v_max [m/s],
   ω = a1 · w_max [rad/s];
2. `substeps` sub-steps of length h = dt/substeps: the applied velocity moves toward
   the command (at most acc_lim·h per sub-step when acceleration limits are set, else
   it jumps to it), the pose follows the exact unicycle arc for that velocity, and the
   robot disc is checked against the exact geometry (acceleration grid, exact
   point/segment and point/circle distances). On overlap (distance < radius) the robot
   stays at the last collision-free sub-step pose and the episode terminates with
   cause collision; if the centre is within `goal_tolerance` of the goal after a
   sub-step, it stops there and terminates with cause success;
3. the exact 360° scan at the final pose (see `navdata.sim.lidar`), optional noise and
   dropout from per-env numpy Generators, the 40-dim state and the reward terms.

Episodes truncate (never terminate) when `steps == max_steps`. There is no autoreset:
ended envs must be `reset` (or left out of `step` with `active`) before stepping again.

State layout (STATE_DIM = 40, float32; K = `LidarConfig.state_beams` = 36 sectors give
K + 4 entries, indices below for K = 36): [0:36] the scan min-pooled over 36 equal
sectors, sector j = beams k with k·360°/B in [j·10° − 5°, j·10° + 5°) (centred on
j·10°, CCW from heading); [36] goal distance [m]; [37] goal bearing [rad] in
(−π, π], CCW positive (goal to the robot's left is positive); [38:40] the velocity
applied at the end of the previous step (v [m/s], ω [rad/s]), (0, 0) after reset.

r_collision is computed from the min of the observed float32 full scan (noise included).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from navdata import exactmath
from navdata.policy import check_actions
from navdata.sim.config import (  # noqa: F401 - the cause codes are re-exported here
    CAUSE_COLLISION,
    CAUSE_NAMES,
    CAUSE_RUNNING,
    CAUSE_SUCCESS,
    CAUSE_TIMEOUT,
    REWARD_TERMS,
    SimConfig,
)
from navdata.sim.geometry import drop_stale_numba_cache, grid_min_distance
from navdata.sim.lidar import (
    beam_table,
    scan_batch_culled,
    scan_batch_culled_serial,
    scan_env_culled,
)
from navdata.sim.pack import WorldPack
from navdata.sim.threads import NO_GUARD, parallel_guard
from navdata.spec import action_to_command
from navdata.worlds.world import World

drop_stale_numba_cache(__file__, "lidar.py", "geometry.py", "../spec.py")  # CAUSE_* too


PARALLEL_MIN_ENVS = 64
"""Envs per step from which the kernels run on all numba threads (fewer run on one)."""



@dataclass(frozen=True)
class StepResult:
    """Outcome of one `BatchSim.step` over all N envs (see docs/architecture.md)."""

    obs: dict[str, np.ndarray]
    """`state` (N, 40) float32, `scan` (N, B) float32 [m]."""
    reward: np.ndarray
    """(N,) float64, the sum of the four terms."""
    reward_terms: dict[str, np.ndarray]
    """`r_distance`, `r_collision`, `r_velocity`, `r_arrive` -> (N,) float64."""
    terminated: np.ndarray
    """(N,) bool: goal reached or collision."""
    truncated: np.ndarray
    """(N,) bool: step limit reached and not terminated."""
    cause: np.ndarray
    """(N,) int8, CAUSE_*."""
    pose: np.ndarray
    """(N, 3) float64 (x [m], y [m], θ [rad] in (−π, π])."""
    velocity: np.ndarray
    """(N, 2) float64 applied (v [m/s], ω [rad/s])."""
    goal: np.ndarray
    """(N, 2) float64 goal (x, y) [m]."""
    steps: np.ndarray
    """(N,) int64 steps taken in this episode."""
    clearance: np.ndarray
    """(N,) float64 distance from the robot's disc to the nearest obstacle [m]."""

    def __repr__(self) -> str:
        shapes = {k: getattr(self, k).shape for k in ("reward", "pose", "velocity", "goal")}
        obs = {k: v.shape for k, v in self.obs.items()}
        done = int((self.terminated | self.truncated).sum())
        return f"StepResult(obs={obs}, {shapes}, done={done})"


@numba.njit(cache=True, inline="always")
def _wrap_angle(a):
    """Wrap to (−π, π]."""
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


@numba.njit(cache=True, inline="always")
def _toward(cur, target, max_delta):
    if max_delta < 0.0:
        return target
    return cur + min(max(target - cur, -max_delta), max_delta)


@numba.njit(cache=True, inline="always")
def arc_step(x, y, th, v, w, h):
    """Exact unicycle motion for time h at constant (v, ω): returns (x, y, θ)."""
    if abs(w) < 1e-9:
        return x + v * h * math.cos(th), y + v * h * math.sin(th), th
    th1 = th + w * h
    r = v / w
    return x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)), th1


@numba.njit(cache=True)
def _drive_env(seg, cir, cs, items, mrow, ox, oy, pose, vel, goal, cv, cw, prm):
    """Integrate one env's control step in place; return its cause code."""
    dt, substeps, radius, acc_v, acc_w, tol = prm[0], int(prm[1]), prm[2], prm[3], prm[4], prm[5]
    h = dt / substeps
    x, y, th = pose[0], pose[1], pose[2]
    v, w = vel[0], vel[1]
    cause = CAUSE_RUNNING
    for _ in range(substeps):
        v = _toward(v, cv, acc_v * h)
        w = _toward(w, cw, acc_w * h)
        nx, ny, nth = arc_step(x, y, th, v, w, h)
        if grid_min_distance(seg, cir, cs, items, mrow, ox, oy, nx, ny, radius) < radius:
            cause = CAUSE_COLLISION
            break
        x, y, th = nx, ny, nth
        if (x - goal[0]) ** 2 + (y - goal[1]) ** 2 <= tol * tol:
            cause = CAUSE_SUCCESS
            break
    pose[0], pose[1], pose[2] = x, y, _wrap_angle(th)
    vel[0], vel[1] = v, w
    return cause


@numba.njit(cache=True)
def _step_env(i, seg, cir, cs, items, meta, origin, vs, vc, vr, slot, pose, vel, goal, cmd, prm,
              dirs, scan64, clear, cause, finish, obs):
    """Env i: drive, scan and (when `finish`, i.e. no noise) its observation row; (vs, vc,
    vr) is `WorldPack.vis_arrays()`."""
    s = slot[i]
    cause[i] = _drive_env(seg, cir, cs, items, meta[s], origin[s, 0], origin[s, 1], pose[i],
                          vel[i], goal[i], cmd[i, 0], cmd[i, 1], prm)
    clear[i] = scan_env_culled(seg, cir, cs, items, vs, vc, meta[s], origin[s, 0],
                               origin[s, 1], vr, pose[i, 0], pose[i, 1], pose[i, 2], dirs,
                               prm[6], prm[7], scan64[i])
    if finish:
        _finish_row(i, scan64, pose, goal, vel, obs[0], obs[1], obs[2])


# The same loop twice: threads pay off only for many envs (a parallel region costs a
# thread wake-up, which on a loaded machine can be a scheduler quantum).
@numba.njit(cache=True, parallel=True)
def _step_parallel(ids, seg, cir, cs, items, meta, origin, vs, vc, vr, slot, pose, vel, goal, cmd,
                   prm, dirs, scan64, clear, cause, finish, obs):
    for j in numba.prange(ids.shape[0]):
        _step_env(ids[j], seg, cir, cs, items, meta, origin, vs, vc, vr, slot, pose, vel, goal, cmd,
                  prm, dirs, scan64, clear, cause, finish, obs)


@numba.njit(cache=True)
def _step_serial(ids, seg, cir, cs, items, meta, origin, vs, vc, vr, slot, pose, vel, goal, cmd,
                 prm, dirs, scan64, clear, cause, finish, obs):
    for j in range(ids.shape[0]):
        _step_env(ids[j], seg, cir, cs, items, meta, origin, vs, vc, vr, slot, pose, vel, goal, cmd,
                  prm, dirs, scan64, clear, cause, finish, obs)


class SimBase:
    """What every backend (`BatchSim`, `navdata.sim.physics.PybulletSim`) shares: the
    read-only views, the checks of `reset`'s arguments and the lidar-noise streams.
    Subclasses set `n_envs`, `config`, `seed` and the `_pose`, `_goal`, `_vel`, `_steps`,
    `_clear`, `_ended`, `_worlds`, `_state`, `_scan`, `_rngs`, `_episodes` arrays."""

    n_envs: int
    config: SimConfig
    seed: int

    def _init_state(self, n_envs: int, config: SimConfig | None, seed: int) -> None:
        """Check `n_envs` and allocate the per-env arrays every backend keeps."""
        if not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
        self.n_envs = n = int(n_envs)
        self.config = cfg = config if config is not None else SimConfig()
        self.seed = int(seed)
        self._pose = np.zeros((n, 3))
        self._goal = np.zeros((n, 2))
        self._vel = np.zeros((n, 2))
        self._steps = np.zeros(n, np.int64)
        self._dist = np.zeros(n)
        self._ended = np.zeros(n, bool)
        self._clear = np.zeros(n)
        self._scan = np.zeros((n, cfg.lidar.beams), np.float32)
        self._state = np.zeros((n, cfg.state_dim), np.float32)
        self._episodes = np.zeros(n, np.int64)
        self._worlds: list[World | None] = [None] * n
        self._rngs: list[np.random.Generator | None] = [None] * n

    # --- read-only views ----------------------------------------------------------------

    @property
    def pose(self) -> np.ndarray:
        """(N, 3) current poses (x [m], y [m], θ [rad]), read-only view."""
        return _ro(self._pose)

    @property
    def goal(self) -> np.ndarray:
        """(N, 2) goals [m], read-only view."""
        return _ro(self._goal)

    @property
    def steps(self) -> np.ndarray:
        """(N,) steps taken in the current episodes, read-only view."""
        return _ro(self._steps)

    @property
    def velocity(self) -> np.ndarray:
        """(N, 2) applied (v [m/s], ω [rad/s]), read-only view."""
        return _ro(self._vel)

    @property
    def clearance(self) -> np.ndarray:
        """(N,) distance from each robot's disc to the nearest obstacle [m], read-only."""
        return _ro(self._clear - self.config.robot.radius)

    @property
    def ended(self) -> np.ndarray:
        """(N,) bool: the env's episode ended (terminated or truncated) and it awaits a reset."""
        return _ro(self._ended)

    @property
    def worlds(self) -> list[World | None]:
        """The world of each env (None before its first reset)."""
        return list(self._worlds)

    def _goal_distance(self) -> np.ndarray:
        return np.hypot(self._goal[:, 0] - self._pose[:, 0], self._goal[:, 1] - self._pose[:, 1])

    def observe(self) -> dict[str, np.ndarray]:
        """The current observation: `state` (N, 40) float32, `scan` (N, B) float32 (copies)."""
        return {"state": self._state.copy(), "scan": self._scan.copy()}

    def _step_result(self, cause: np.ndarray, active: np.ndarray, reward: np.ndarray,
                     terms: dict[str, np.ndarray]) -> StepResult:
        """Truncate the active envs at their step limit, mark the ended ones, and return
        the step's `StepResult` (`cause` (N,) int8 is updated in place with timeouts)."""
        terminated = cause != CAUSE_RUNNING
        truncated = active & ~terminated & (self._steps >= self.config.max_steps)
        cause[truncated] = CAUSE_TIMEOUT
        self._ended |= terminated | truncated
        return StepResult(
            obs=self.observe(), reward=reward, reward_terms=terms, terminated=terminated,
            truncated=truncated, cause=cause, pose=self._pose.copy(),
            velocity=self._vel.copy(), goal=self._goal.copy(), steps=self._steps.copy(),
            clearance=self._clear - self.config.robot.radius,
        )

    def _check_reset(self, env_ids, worlds, starts, goals):
        ids = np.asarray(env_ids)
        if ids.ndim != 1 or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
            raise ValueError(f"env_ids must be a 1-D integer array, got shape {ids.shape}")
        ids = ids.astype(np.int64)
        k = ids.size
        if k and (ids.min() < 0 or ids.max() >= self.n_envs):
            raise ValueError(f"env_ids must be in [0, {self.n_envs}), got {ids.min()}..{ids.max()}")
        if np.unique(ids).size != k:
            raise ValueError("env_ids contains duplicates")
        if isinstance(worlds, World):
            worlds = [worlds] * k
        worlds = list(worlds)
        if len(worlds) != k or not all(isinstance(w, World) for w in worlds):
            raise ValueError(f"worlds must be {k} World objects, got {len(worlds)}")
        starts = np.asarray(starts, dtype=np.float64)
        goals = np.asarray(goals, dtype=np.float64)
        if starts.shape != (k, 3):
            raise ValueError(f"starts must have shape ({k}, 3), got {starts.shape}")
        if goals.shape != (k, 2):
            raise ValueError(f"goals must have shape ({k}, 2), got {goals.shape}")
        if not (np.isfinite(starts).all() and np.isfinite(goals).all()):
            raise ValueError("starts and goals must be finite (got NaN or Inf)")
        return ids, worlds, np.ascontiguousarray(starts), goals

    def _seed_noise(self, ids: np.ndarray, seeds) -> None:
        lid = self.config.lidar
        if lid.noise_std == 0 and lid.dropout == 0:
            return
        if seeds is not None:
            seeds = np.asarray(seeds).reshape(-1)
            if seeds.shape != ids.shape:
                raise ValueError(f"seeds must have shape {ids.shape}, got {seeds.shape}")
        for j, i in enumerate(ids):
            if seeds is not None:
                ss = np.random.SeedSequence(int(seeds[j]))
            else:
                ss = np.random.SeedSequence(self.seed, spawn_key=(int(i), int(self._episodes[i])))
            self._rngs[i] = np.random.default_rng(ss)


class BatchSim(SimBase):
    """N envs stepped together (see module docstring and docs/architecture.md).

    Args:
        n_envs: number of environments N.
        config: the simulation config (default `SimConfig()`).
        seed: base seed of the per-env noise streams, used by `reset` when it is given
            no `seeds` (episode e of env i draws from SeedSequence(seed, (i, e))).
    """

    def __init__(self, n_envs: int, config: SimConfig | None = None, seed: int = 0) -> None:
        self._init_state(n_envs, config, seed)
        n, cfg = self.n_envs, self.config
        b = cfg.lidar.beams
        self._dirs = beam_table(b)
        self._pack = WorldPack(cfg.lidar.range_max)
        self._slot = np.full(n, -1, np.int64)
        self._scan64 = np.zeros((n, b))
        self._scan_min = np.zeros(n, np.float32)
        r = cfg.robot
        self._prm = np.array([
            cfg.dt, cfg.substeps, r.radius,
            -1.0 if r.acc_lim_v is None else r.acc_lim_v,
            -1.0 if r.acc_lim_w is None else r.acc_lim_w,
            cfg.goal_tolerance, cfg.lidar.range_min, cfg.lidar.range_max,
        ])
        rc = cfg.reward
        self._rprm = np.array([rc.w_distance, rc.d_threshold, rc.r_c, rc.v_slow,
                               rc.linear_penalty, rc.w_fast, rc.angular_penalty, rc.r_success,
                               rc.r_fail])

    # --- episodes -------------------------------------------------------------------------

    def reset(
        self,
        env_ids: Sequence[int] | np.ndarray,
        worlds: Sequence[World] | World,
        starts: np.ndarray,
        goals: np.ndarray,
        seeds: Sequence[int] | np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Start new episodes in envs `env_ids` (K,) from `starts` (K, 3) toward `goals` (K, 2).

        `worlds` is K worlds (or one shared by all K). `seeds` (K,) seeds the envs' noise
        streams (only used when the lidar has noise or dropout). Returns `observe()`.
        """
        ids, worlds, starts, goals = self._check_reset(env_ids, worlds, starts, goals)
        slots = np.array([self._pack.acquire(w) for w in worlds], np.int64)
        seg, cir, cs, items, meta, origin = self._pack.arrays()
        scan = np.empty((len(ids), self.config.lidar.beams))
        clear = np.empty(len(ids))
        lid = self.config.lidar
        parallel = len(ids) >= PARALLEL_MIN_ENVS
        with parallel_guard() if parallel else NO_GUARD:
            (scan_batch_culled if parallel else scan_batch_culled_serial)(
                seg, cir, cs, items, meta, origin, *self._pack.vis_arrays(), slots, starts,
                self._dirs, lid.range_min, lid.range_max, scan, clear)
        bad = np.flatnonzero(clear < self.config.robot.radius)
        if bad.size:
            for s in slots:
                self._pack.release(int(s))
            k = int(bad[0])
            raise ValueError(
                f"start pose {starts[k].tolist()} of env {int(ids[k])} overlaps the world's "
                f"geometry (clearance {clear[k] - self.config.robot.radius:.3f} m)"
            )
        for i, s, w in zip(ids, slots, worlds, strict=True):
            if self._slot[i] >= 0:
                self._pack.release(int(self._slot[i]))
            self._slot[i] = s
            self._worlds[i] = w
        self._maybe_compact()
        self._pose[ids] = starts
        self._pose[ids, 2] = np.pi - ((np.pi - starts[:, 2]) % (2 * np.pi))
        self._goal[ids] = goals
        self._vel[ids] = 0.0
        self._steps[ids] = 0
        self._ended[ids] = False
        self._clear[ids] = clear
        self._scan64[ids] = scan
        self._seed_noise(ids, seeds)
        self._episodes[ids] += 1
        self._observe_rows(ids)
        self._dist[ids] = self._goal_distance()[ids]
        return self.observe()

    def _maybe_compact(self) -> None:
        if self._pack.needs_compaction():
            mapping = self._pack.compact()
            live = self._slot >= 0
            self._slot[live] = mapping[self._slot[live]]

    @property
    def _noisy(self) -> bool:
        return self.config.lidar.noise_std > 0 or self.config.lidar.dropout > 0

    def _observe_rows(self, ids: np.ndarray) -> None:
        """Apply noise to the exact scans of rows `ids` and rebuild their obs."""
        lid = self.config.lidar
        if self._noisy:
            for i in ids:
                rng, row = self._rngs[i], self._scan64[i]
                assert rng is not None
                if lid.noise_std > 0:
                    row += rng.normal(0.0, lid.noise_std, row.shape[0])
                if lid.dropout > 0:
                    row[rng.random(row.shape[0]) < lid.dropout] = lid.range_max
                np.clip(row, lid.range_min, lid.range_max, out=row)
        _finish_rows(ids, self._scan64, self._pose, self._goal, self._vel, self._scan,
                     self._state, self._scan_min)

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepResult:
        """Advance every env (or only those with `active` (N,) bool True) by one control step.

        Inactive envs do not move; their rows report their current observation, reward 0
        and cause running. Every stepped env must have been reset and not have ended.
        """
        n, cfg = self.n_envs, self.config
        act = check_actions(actions, n).astype(np.float64)
        if active is None:
            active = np.ones(n, bool)
        else:
            active = np.asarray(active)
            if active.shape != (n,) or active.dtype != bool:
                raise ValueError(f"active must be a bool array of shape ({n},)")
        stale = active & ((self._slot < 0) | self._ended)
        if stale.any():
            i = int(np.flatnonzero(stale)[0])
            what = "was never reset" if self._slot[i] < 0 else "has ended"
            raise ValueError(f"env {i} {what}: reset it before stepping (or mark it inactive)")
        cmd = action_to_command(act, cfg.robot)
        cause = np.zeros(n, np.int8)
        seg, cir, cs, items, meta, origin = self._pack.arrays()
        ids = np.flatnonzero(active)
        parallel = ids.size >= PARALLEL_MIN_ENVS
        with parallel_guard() if parallel else NO_GUARD:
            (_step_parallel if parallel else _step_serial)(
                ids, seg, cir, cs, items, meta, origin, *self._pack.vis_arrays(), self._slot,
                self._pose, self._vel, self._goal, cmd, self._prm, self._dirs, self._scan64,
                self._clear, cause, not self._noisy, (self._scan, self._state, self._scan_min))
        if self._noisy:
            self._observe_rows(ids)
        self._steps[ids] += 1
        terms = np.zeros((4, n))
        _reward_rows(ids, self._pose, self._goal, self._dist, self._scan_min, cmd, cause,
                     self._rprm, terms)
        return self._step_result(cause, active, terms[0] + terms[1] + terms[2] + terms[3],
                                 dict(zip(REWARD_TERMS, terms, strict=True)))


@numba.njit(cache=True)
def _finish_row(i, scan64, pose, goal, vel, scan, state, scan_min):
    """Row i: float32 scan, its min, and the 40-dim state (the same as `build_state`)."""
    b = scan64.shape[1]
    sectors = state.shape[1] - 4
    m = b // sectors
    lo = np.inf
    for k in range(b):
        scan[i, k] = np.float32(scan64[i, k])
        lo = min(lo, scan[i, k])
    scan_min[i] = lo
    for q in range(sectors):
        best = np.inf
        for k in range(q * m - m // 2, q * m - m // 2 + m):
            best = min(best, scan[i, k + b if k < 0 else k])
        state[i, q] = best
    dx, dy = goal[i, 0] - pose[i, 0], goal[i, 1] - pose[i, 1]
    state[i, sectors] = math.sqrt(dx * dx + dy * dy)
    state[i, sectors + 1] = _wrap_angle(math.atan2(dy, dx) - pose[i, 2])
    state[i, sectors + 2] = vel[i, 0]
    state[i, sectors + 3] = vel[i, 1]


@numba.njit(cache=True)
def _finish_rows(ids, scan64, pose, goal, vel, scan, state, scan_min):
    for j in range(ids.shape[0]):
        _finish_row(ids[j], scan64, pose, goal, vel, scan, state, scan_min)


def build_state(
    scan: np.ndarray, pose: np.ndarray, goal: np.ndarray, vel: np.ndarray, sectors: int
) -> np.ndarray:
    """The (K, 40) float32 state from scans (K, B), poses (K, 3), goals (K, 2), velocities (K, 2).

    See the module docstring for the layout and the min-pooling sectors. (Plain numpy; the
    simulator computes the same in numba, and a test checks they agree.)
    """
    k, b = scan.shape
    m = b // sectors
    # Sector j holds beams [j·m − m//2, j·m − m//2 + m): roll so it starts at column j·m.
    pooled = np.roll(scan, m // 2, axis=1).reshape(k, sectors, m).min(axis=2)
    dx, dy = goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1]
    bearing = exactmath.arctan2(dy, dx) - pose[:, 2]  # the C library's, as the numba path
    bearing = np.pi - ((np.pi - bearing) % (2 * np.pi))
    out = np.empty((k, sectors + 4), np.float32)
    out[:, :sectors] = pooled
    out[:, sectors] = np.hypot(dx, dy)
    out[:, sectors + 1] = bearing
    out[:, sectors + 2 :] = vel
    return out


@numba.njit(cache=True)
def _reward_rows(ids, pose, goal, prev_dist, scan_min, cmd, cause, rp, terms):
    """The four terms (rows of terms (4, N)) for envs `ids`; updates prev_dist. Same
    arithmetic as `reward_terms` (a test checks they agree)."""
    for j in range(ids.shape[0]):
        i = ids[j]
        d = math.hypot(goal[i, 0] - pose[i, 0], goal[i, 1] - pose[i, 1])
        terms[0, i] = rp[0] * (prev_dist[i] - d)
        prev_dist[i] = d
        m = np.float64(scan_min[i])
        terms[1, i] = 2.0 * rp[2] if m <= rp[1] else (rp[2] if m <= 2.0 * rp[1] else 0.0)
        terms[2, i] = (rp[4] if cmd[i, 0] < rp[3] else 0.0) + (
            rp[6] if abs(cmd[i, 1]) > rp[5] else 0.0)
        terms[3, i] = rp[7] if cause[i] == CAUSE_SUCCESS else (
            rp[8] if cause[i] == CAUSE_COLLISION else 0.0)


def reward_terms(
    dist: np.ndarray,
    prev_dist: np.ndarray,
    scan_min: np.ndarray,
    cmd: np.ndarray,
    cause: np.ndarray,
    cfg: SimConfig,
) -> dict[str, np.ndarray]:
    """The four reward terms (N,) float64 (DESIGN.md, `RewardConfig`); the plain numpy
    statement of what the simulator computes (in numba) every step.

    Args:
        dist, prev_dist: goal distance after and before the step [m].
        scan_min: (N,) min of the observed float32 scan [m] (r_collision), so the term
            can be recomputed exactly from a stored observation.
        cmd: (N, 2) commanded (v [m/s], ω [rad/s]) of this step (r_velocity).
        cause: (N,) CAUSE_* of this step (r_arrive).
    """
    rc = cfg.reward
    m = np.asarray(scan_min, dtype=np.float64)
    r_col = np.where(m <= rc.d_threshold, 2.0 * rc.r_c,
                     np.where(m <= 2.0 * rc.d_threshold, rc.r_c, 0.0))
    r_vel = (np.where(cmd[:, 0] < rc.v_slow, rc.linear_penalty, 0.0)
             + np.where(np.abs(cmd[:, 1]) > rc.w_fast, rc.angular_penalty, 0.0))
    r_arr = np.where(cause == CAUSE_SUCCESS, rc.r_success,
                     np.where(cause == CAUSE_COLLISION, rc.r_fail, 0.0))
    return {
        "r_distance": rc.w_distance * (prev_dist - dist),
        "r_collision": r_col,
        "r_velocity": r_vel,
        "r_arrive": r_arr,
    }


def _ro(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v
