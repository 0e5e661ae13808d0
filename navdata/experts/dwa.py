"""DWA local planner, built like nav2's DWB: a trajectory generator plus independent critics.

Trajectory generator. The candidate commands form a fixed (v, ω) lattice: ω in
steps of ``2·acc_lim_w·control_period / (vth_samples − 1)`` over [−w_max, w_max],
v in steps of ``min(2·acc_lim_v·control_period, v_max − v_min) / (vx_samples − 1)``
over [v_min, v_max]. The dynamic window of an env (its current (v, ω) ± the
acceleration limits over one control period) selects the lattice points inside it,
so every window holds about vx_samples × vth_samples candidates. Each candidate is
rolled out as a constant-(v, ω) arc for ``sim_time`` in steps of ``sim_dt``. The
lattice being fixed, the rollouts are the same array for every env in the robot
frame (`rollouts`, (K, T, 3)); `rollouts_world` gives the (N, K, T, 2) world-frame
array for plotting and debugging.

Critics (each scores every candidate of every env; lower is better; weighted sum):

- ``obstacle``: clearance of the rolled-out centre line from the points of the live
  scan (beam k at k·2π/B in the robot frame, range r). A candidate whose clearance is
  below ``robot_radius + collision_margin`` is illegal (its footprint hits a scan
  point); otherwise it scores ``(1 − min(clearance − radius, obstacle_scale) /
  obstacle_scale)²``. Clearances come from a precomputed table over
  (beam, range bin, candidate) that stores a lower bound of the exact distance
  (conservative by at most range_bin + 4 mm), so one env's obstacle scores are a
  few hundred vectorised min operations. A candidate that gets no closer to the scan
  points than standing still is legal as long as it stays 2 mm clear, so a robot
  pressed against a wall can always turn away.
- ``path_align``: distance [m] from the trajectory's end to the local global path.
- ``progress``: distance [m] from the trajectory's end to the lookahead point, the
  point ``lookahead`` metres further along the global path than the robot (the goal
  when it is nearer).
- ``heading``: (1 − cos a)/2, a the angle between the end heading and the direction
  from the end to the path point ``heading_lookahead`` ahead of the robot.
- ``speed``: (v_max − v) / v_max.

When no candidate is legal the decision is a recovery: rotate in place toward the
lookahead point (ω limited by the window). `DWADecision` keeps, per env, the chosen
command, how many candidates were legal, whether it recovered, the distance from
the path (for the replanning logic in `navdata.experts.policy`), and with
``debug=True`` the per-critic (N, K) score arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numba
import numpy as np
from numba import njit

from navdata import exactmath
from navdata.sim.config import RobotConfig, SimConfig
from navdata.sim.threads import parallel_guard

CRITICS = ("obstacle", "path_align", "progress", "heading", "speed")
_Q = 0.004  # clearance table quantum [m] (uint8: 0 .. 1.02 m)


@dataclass(frozen=True)
class DWAConfig:
    """DWA parameters; kinematic defaults from the TurtleBot3 Burger DWA (nav2) params."""

    v_max: float = RobotConfig.v_max
    """max_vel_x [m/s]."""
    v_min: float = 0.0
    """min_vel_x [m/s] (0: forward only)."""
    w_max: float = RobotConfig.w_max
    """max_vel_theta [rad/s] (the robot's w_max)."""
    acc_lim_v: float = 2.5
    """acc_lim_x [m/s²]."""
    acc_lim_w: float = 3.2
    """acc_lim_theta [rad/s²]."""
    control_period: float = SimConfig.dt
    """Time over which the dynamic window is reachable [s] (the sim's dt)."""
    sim_time: float = 1.5
    """Rollout horizon [s]."""
    sim_dt: float = 0.1
    """Rollout time step [s]."""
    vx_samples: int = 20
    """Linear-velocity samples across the window [-]."""
    vth_samples: int = 40
    """Angular-velocity samples across the window [-]."""
    robot_radius: float = RobotConfig.radius
    """Footprint radius [m]."""
    collision_margin: float = 0.01
    """Extra clearance a legal trajectory keeps from every scan point [m] (on top of the
    table's conservatism of up to range_bin + 4 mm); a trajectory that gets no closer
    than standing still does (and stays 2 mm clear) is legal too."""
    obstacle_scale: float = 0.35
    """Clearance beyond the radius at which the obstacle critic reaches 0 [m]."""
    range_bin: float = 0.02
    """Range quantisation of the clearance table [m]."""
    lookahead: float = 0.8
    """Lookahead distance along the global path for the progress critic [m]."""
    heading_lookahead: float = 0.35
    """Distance along the path of the point the heading critic faces [m] (short, so the
    robot turns along the path before a corner rather than toward what lies past it)."""
    path_window: float = 1.6
    """Length of the global path searched for the robot's position [m] (path_align uses
    the first reach + 0.5 m of it)."""
    weights: tuple[float, float, float, float, float] = (1.0, 1.2, 3.0, 0.6, 0.4)
    """Critic weights in `CRITICS` order (obstacle [-], path_align [1/m], progress [1/m],
    heading [-], speed [-]); tuned on train-split tasks (docs/bench/experts.md)."""
    recovery_w: float = 1.5
    """Rotation speed of the recovery (rotate in place) [rad/s]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        for name in ("v_max", "w_max", "acc_lim_v", "acc_lim_w", "control_period",
                     "sim_time", "sim_dt", "robot_radius", "obstacle_scale", "range_bin",
                     "lookahead", "heading_lookahead", "path_window", "recovery_w"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"DWAConfig.{name} must be positive, got {val!r}")
        if not 0 <= self.v_min < self.v_max:
            raise ValueError("DWAConfig.v_min must be in [0, v_max)")
        if self.vx_samples < 2 or self.vth_samples < 3:
            raise ValueError("DWAConfig needs vx_samples >= 2 and vth_samples >= 3")
        if len(self.weights) != len(CRITICS) or min(self.weights) < 0:
            raise ValueError(f"DWAConfig.weights must be {len(CRITICS)} non-negative numbers")
        if self.collision_margin < 0:
            raise ValueError("DWAConfig.collision_margin must be >= 0")

    @property
    def reach(self) -> float:
        """Farthest a rollout gets from its start [m]."""
        return self.v_max * self.sim_time

    @property
    def range_cut(self) -> float:
        """Scan points farther than this [m] cannot change any obstacle score."""
        return self.reach + self.robot_radius + self.obstacle_scale + self.range_bin


@dataclass(frozen=True)
class Lattice:
    """The candidate commands: v (K,) [m/s] and ω (K,) [rad/s], index = iw·nv + iv."""

    v_levels: np.ndarray
    w_levels: np.ndarray
    v: np.ndarray = field(repr=False)
    w: np.ndarray = field(repr=False)

    @property
    def size(self) -> int:
        return int(self.v.size)


@lru_cache(maxsize=8)
def lattice(cfg: DWAConfig) -> Lattice:
    """The fixed (v, ω) candidate lattice of a config."""
    span_v = min(2 * cfg.acc_lim_v * cfg.control_period, cfg.v_max - cfg.v_min)
    dv = span_v / (cfg.vx_samples - 1)
    nv = int(math.floor((cfg.v_max - cfg.v_min) / dv + 1e-9)) + 1
    v_levels = np.minimum(cfg.v_min + dv * np.arange(nv), cfg.v_max)
    if v_levels[-1] < cfg.v_max - 1e-9:
        v_levels = np.append(v_levels, cfg.v_max)
    span_w = min(2 * cfg.acc_lim_w * cfg.control_period, 2 * cfg.w_max)
    dw = span_w / (cfg.vth_samples - 1)
    m = int(math.floor(cfg.w_max / dw + 1e-9))
    w_levels = dw * np.arange(-m, m + 1)
    ww, vv = np.meshgrid(w_levels, v_levels, indexing="ij")
    return Lattice(v_levels, w_levels, vv.ravel().copy(), ww.ravel().copy())


def rollouts(cfg: DWAConfig) -> np.ndarray:
    """(K, T, 3) robot-frame rollout poses (x, y, θ) at t = sim_dt, 2·sim_dt, ..., sim_time."""
    lat = lattice(cfg)
    steps = max(1, int(round(cfg.sim_time / cfg.sim_dt)))
    t = cfg.sim_dt * np.arange(1, steps + 1)[None, :]
    v, w = lat.v[:, None], lat.w[:, None]
    th = w * t
    small = np.abs(w) < 1e-9
    safe_w = np.where(small, 1.0, w)
    x = np.where(small, v * t, v / safe_w * exactmath.sin(th))
    y = np.where(small, 0.0, v / safe_w * (1.0 - exactmath.cos(th)))
    return np.stack([x, y, th], axis=-1)


def rollouts_world(cfg: DWAConfig, poses: np.ndarray) -> np.ndarray:
    """(N, K, T, 2) world-frame rollout positions [m] from (N, 3) poses."""
    r = rollouts(cfg)
    c, s = exactmath.cos(poses[:, 2])[:, None, None], exactmath.sin(poses[:, 2])[:, None, None]
    x = poses[:, 0, None, None] + c * r[None, ..., 0] - s * r[None, ..., 1]
    y = poses[:, 1, None, None] + s * r[None, ..., 0] + c * r[None, ..., 1]
    return np.stack([x, y], axis=-1)


@njit(cache=True, parallel=True)
def _table_kernel(traj, beams, nbins, dr, q):  # type: ignore[no-untyped-def]
    k, t = traj.shape[0], traj.shape[1]
    out = np.empty((beams, nbins, k), dtype=np.uint8)
    for b in numba.prange(beams):
        a = 2.0 * math.pi * b / beams
        ca, sa = math.cos(a), math.sin(a)
        for r in range(nbins):
            px = (r + 0.5) * dr * ca
            py = (r + 0.5) * dr * sa
            for j in range(k):
                best = 1e9
                for i in range(t):
                    dx = traj[j, i, 0] - px
                    dy = traj[j, i, 1] - py
                    d = dx * dx + dy * dy
                    if d < best:
                        best = d
                # lower bound over the bin: the distance is 1-Lipschitz in the range
                lb = math.sqrt(best) - 0.5 * dr
                out[b, r, j] = min(255, max(0, int(math.floor(lb / q))))
    return out


@lru_cache(maxsize=4)
def clearance_table(cfg: DWAConfig, beams: int) -> np.ndarray:
    """(B, R, K) uint8: lower bound of the distance [×4 mm] from a scan point of beam b
    at range bin r to the centre line of candidate k's rollout (origin included)."""
    traj = rollouts(cfg)[..., :2]
    traj = np.concatenate([np.zeros((traj.shape[0], 1, 2)), traj], axis=1)
    nbins = int(math.ceil(cfg.range_cut / cfg.range_bin))
    with parallel_guard():
        table = _table_kernel(np.ascontiguousarray(traj), int(beams), nbins, cfg.range_bin, _Q)
    table.setflags(write=False)
    return table


@lru_cache(maxsize=4)
def _row_min(cfg: DWAConfig, beams: int) -> np.ndarray:
    """(B, R) uint8: the smallest table entry of each (beam, range bin) over all candidates."""
    return np.ascontiguousarray(clearance_table(cfg, beams).min(axis=2))


# --- the critics: each scores one candidate end state (robot frame) --------------------


@njit(cache=True, inline="always")
def critic_obstacle(clear, radius, margin, scale):  # type: ignore[no-untyped-def]
    """(score, legal) from the rollout's clearance to the scan points [m]."""
    if clear <= radius + margin:
        return 1.0, False
    free = min(clear - radius, scale) / scale
    return (1.0 - free) * (1.0 - free), True


@njit(cache=True, inline="always")
def critic_path_align(ex, ey, local):  # type: ignore[no-untyped-def]
    """Distance [m] from the end point to the nearest local path point (robot frame)."""
    best = 1e18
    for i in range(local.shape[0]):
        dx = local[i, 0] - ex
        dy = local[i, 1] - ey
        d = dx * dx + dy * dy
        if d < best:
            best = d
    return math.sqrt(best)


@njit(cache=True, inline="always")
def critic_progress(ex, ey, lx, ly):  # type: ignore[no-untyped-def]
    """Distance [m] from the end point to the lookahead point."""
    return math.hypot(lx - ex, ly - ey)


@njit(cache=True, inline="always")
def critic_heading(ex, ey, ec, es, lx, ly):  # type: ignore[no-untyped-def]
    """(1 − cos a) / 2, a the angle between the end heading (cos ec, sin es) and the
    bearing from the end point to the lookahead point: 0 facing it, 1 facing away."""
    dx, dy = lx - ex, ly - ey
    d = math.sqrt(dx * dx + dy * dy)
    if d < 1e-6:
        return 0.0
    return 0.5 * (1.0 - (dx * ec + dy * es) / d)


@njit(cache=True, inline="always")
def critic_speed(v, v_max):  # type: ignore[no-untyped-def]
    """(v_max − v) / v_max."""
    return (v_max - v) / v_max


# --- per-env decision -------------------------------------------------------------------


@njit(cache=True)
def _window(levels, cur, lim):  # type: ignore[no-untyped-def]
    lo = 0
    while lo < levels.size - 1 and levels[lo] < cur - lim - 1e-9:
        lo += 1
    hi = levels.size - 1
    while hi > lo and levels[hi] > cur + lim + 1e-9:
        hi -= 1
    return lo, hi


@njit(cache=True)
def _track(path, s, prog, x, y, window, lookahead):  # type: ignore[no-untyped-def]
    """Nearest path index in [prog, prog + window], its distance, and the lookahead index."""
    n = path.shape[0]
    best, near = 1e18, prog
    j = prog
    while j < n and s[j] <= s[prog] + window:
        d = (path[j, 0] - x) ** 2 + (path[j, 1] - y) ** 2
        if d < best:
            best, near = d, j
        j += 1
    return near, math.sqrt(best), _ahead(s, near, lookahead)


@njit(cache=True)
def _ahead(s, i, dist):  # type: ignore[no-untyped-def]
    """First path index at least `dist` [m] of arc length past index i (or the last)."""
    j = i
    while j < s.size - 1 and s[j] < s[i] + dist:
        j += 1
    return j


@njit(cache=True)
def _window_clearance(table, row_min, sat, scan, dr, nv, iv0, iv1, iw0, iw1, k):  # type: ignore[no-untyped-def]  # noqa: E501
    """(K,) uint8 clearance [×4 mm] of the window's candidates from the scan points
    (255 outside the window). Points at least `sat` from every rollout are skipped:
    they cannot change a score or a legality."""
    clear = np.full(k, 255, dtype=np.uint8)
    nbins = table.shape[1]
    for b in range(scan.size):
        rb = int(scan[b] / dr)
        if rb >= nbins or row_min[b, rb] >= sat:
            continue
        row = table[b, rb]
        for iw in range(iw0, iw1 + 1):
            base = iw * nv
            for j in range(base + iv0, base + iv1 + 1):
                clear[j] = min(clear[j], row[j])
    return clear


@njit(cache=True)
def _local_path(path, s, j0, j1, x, y, c, sn):  # type: ignore[no-untyped-def]
    """Path points j0..j1 (every other one) in the robot frame at (x, y, cos θ, sin θ)."""
    stride = 2  # every other path point: path_align to within ~ one path spacing
    local = np.empty(((j1 - j0) // stride + 1, 2))
    for m in range(local.shape[0]):
        q = j0 + m * stride
        px, py = path[q, 0] - x, path[q, 1] - y
        local[m, 0] = c * px + sn * py
        local[m, 1] = -sn * px + c * py
    return local


@njit(cache=True)
def _decide_env(i, table, row_min, lv, lw, ends, pose, vel, scan, path, s, prog, prm, out, dbg, debug):  # type: ignore[no-untyped-def]  # noqa: E501
    (v_max, acc_v, acc_w, period, radius, margin, scale, dr, lookahead, window,
     w_ob, w_al, w_pr, w_he, w_sp, rec_w, head_la, reach) = prm[:18]
    nv = lv.size
    iv0, iv1 = _window(lv, vel[0], acc_v * period)
    iw0, iw1 = _window(lw, vel[1], acc_w * period)
    sat = min(255, int(math.ceil((radius + scale) / 0.004)) + 1)
    clear = _window_clearance(table, row_min, sat, scan, dr, nv, iv0, iv1, iw0, iw1,
                              ends.shape[0])
    # Standing still (v = 0) keeps the current clearance: a candidate that gets no closer
    # than that is legal too, so a robot squeezed against a wall can turn and move away.
    still = np.inf
    if lv[0] <= 0.0:
        still = clear[iw0 * nv] * 0.004
    x, y, th = pose[0], pose[1], pose[2]
    c, sn = math.cos(th), math.sin(th)
    near, stray, la = _track(path, s, prog, x, y, window, lookahead)
    dx, dy = path[la, 0] - x, path[la, 1] - y
    lx, ly = c * dx + sn * dy, -sn * dx + c * dy
    ha = _ahead(s, near, head_la)
    dx, dy = path[ha, 0] - x, path[ha, 1] - y
    hx, hy = c * dx + sn * dy, -sn * dx + c * dy
    # path_align only needs the path within reach of the rollout ends
    local = _local_path(path, s, near, _ahead(s, near, min(window, reach + 0.5)), x, y, c, sn)
    best, best_j, n_legal = 1e18, -1, 0
    for iw in range(iw0, iw1 + 1):
        for iv in range(iv0, iv1 + 1):
            j = iw * nv + iv
            ex, ey, ec, es = ends[j, 0], ends[j, 1], ends[j, 2], ends[j, 3]
            cj = clear[j] * 0.004
            ob, legal = critic_obstacle(cj, radius, margin, scale)
            if not legal and cj >= still and cj > radius + 0.002:
                legal = True
            al = critic_path_align(ex, ey, local)
            pr = critic_progress(ex, ey, lx, ly)
            he = critic_heading(ex, ey, ec, es, hx, hy)
            sp = critic_speed(lv[iv], v_max)
            total = w_ob * ob + w_al * al + w_pr * pr + w_he * he + w_sp * sp
            if debug:
                dbg[i, j, 0], dbg[i, j, 1], dbg[i, j, 2] = ob, al, pr
                dbg[i, j, 3], dbg[i, j, 4], dbg[i, j, 5] = he, sp, total if legal else np.inf
            if legal:
                n_legal += 1
                if total < best:
                    best, best_j = total, j
    if best_j >= 0:
        out[0], out[1] = lv[best_j % nv], lw[best_j // nv]
    else:  # recovery: rotate in place toward the lookahead point, within the window
        sign = 1.0 if math.atan2(ly, lx) >= 0 else -1.0
        out[0] = 0.0
        out[1] = min(max(sign * rec_w, lw[iw0]), lw[iw1])
    out[2], out[3], out[4], out[5] = best_j, n_legal, stray, near
    out[6] = best if n_legal > 0 else np.inf


@njit(cache=True, parallel=True)
def _decide_batch(table, row_min, lv, lw, ends, poses, vels, scans, paths, s, offs, progs,  # type: ignore[no-untyped-def]  # noqa: E501
                  prm, out, dbg, debug):
    for i in numba.prange(poses.shape[0]):
        a, b = offs[i], offs[i + 1]
        _decide_env(i, table, row_min, lv, lw, ends, poses[i], vels[i], scans[i], paths[a:b],
                    s[a:b], progs[i], prm, out[i], dbg, debug)


# --- the batched API --------------------------------------------------------------------


def path_arclength(path: np.ndarray) -> np.ndarray:
    """(M,) cumulative arc length [m] of a (M, 2) polyline."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


class PathBatch:
    """The global paths of N envs, concatenated for the kernel (rebuilt only on change)."""

    def __init__(self, n: int) -> None:
        self._paths: list[np.ndarray] = [np.zeros((1, 2)) for _ in range(n)]
        self._s: list[np.ndarray] = [np.zeros(1) for _ in range(n)]
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._paths)

    def __getitem__(self, i: int) -> np.ndarray:
        return self._paths[i]

    def set(self, i: int, path: np.ndarray) -> None:
        """Set env i's path, (M, 2) [m], M >= 1 (densely resampled by the caller)."""
        p = np.ascontiguousarray(np.asarray(path, dtype=np.float64).reshape(-1, 2))
        if len(p) == 0:
            raise ValueError("a DWA path needs at least one point")
        self._paths[i] = p
        self._s[i] = path_arclength(p)
        self._cache = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, 2) points, (P,) per-path arc length, (N + 1,) offsets."""
        if self._cache is None:
            lens = np.array([len(p) for p in self._paths], dtype=np.int64)
            offs = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
            pts = np.concatenate(self._paths)
            s = np.concatenate(self._s)
            self._cache = (pts, s, offs)
        return self._cache


@dataclass(frozen=True)
class DWADecision:
    """One DWA step over N envs.

    Attributes:
        command: (N, 2) chosen (v [m/s], ω [rad/s]).
        best: (N,) int64 chosen lattice index, -1 when recovering.
        n_legal: (N,) int64 legal candidates in the window.
        recovery: (N,) bool, no legal candidate: rotating in place.
        stray: (N,) distance from the robot to the tracked path [m].
        path_index: (N,) int64 nearest path point (monotone progress along the path).
        total: (N,) weighted score of the chosen candidate (inf when recovering).
        scores: with debug, critic name -> (N, K) float64 per-candidate scores, plus
            "total" (inf for illegal or out-of-window candidates); else empty.
    """

    command: np.ndarray
    best: np.ndarray
    n_legal: np.ndarray
    recovery: np.ndarray
    stray: np.ndarray
    path_index: np.ndarray
    total: np.ndarray
    scores: dict[str, np.ndarray]

    def __repr__(self) -> str:
        return (
            f"DWADecision(N={len(self.best)}, recovering={int(self.recovery.sum())}, "
            f"debug={bool(self.scores)})"
        )


@lru_cache(maxsize=8)
def _ends(cfg: DWAConfig) -> np.ndarray:
    e = rollouts(cfg)[:, -1, :]
    return np.ascontiguousarray(
        np.stack([e[:, 0], e[:, 1], exactmath.cos(e[:, 2]), exactmath.sin(e[:, 2])], 1))


def _params(cfg: DWAConfig) -> np.ndarray:
    return np.array(
        [cfg.v_max, cfg.acc_lim_v, cfg.acc_lim_w, cfg.control_period, cfg.robot_radius,
         cfg.collision_margin, cfg.obstacle_scale, cfg.range_bin, cfg.lookahead,
         cfg.path_window, *cfg.weights, cfg.recovery_w, cfg.heading_lookahead, cfg.reach],
        dtype=np.float64,
    )


def decide(
    cfg: DWAConfig,
    poses: np.ndarray,
    velocities: np.ndarray,
    scans: np.ndarray,
    paths: PathBatch,
    progress: np.ndarray,
    debug: bool = False,
) -> DWADecision:
    """Choose (v, ω) for N envs.

    Args:
        cfg: the DWA config.
        poses: (N, 3) world poses (x, y, θ) [m, rad].
        velocities: (N, 2) current (v [m/s], ω [rad/s]) (the state's previous action).
        scans: (N, B) full scans [m], beam k at k·2π/B in the robot frame.
        paths: the N global paths (dense polylines [m]).
        progress: (N,) int64 index into each path where the search for the robot's
            position starts (the previous decision's `path_index`; 0 after a new path).
        debug: also return the per-critic (N, K) scores.
    """
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    n = poses.shape[0]
    vel = np.ascontiguousarray(velocities, dtype=np.float64).reshape(n, 2)
    scans = np.ascontiguousarray(scans, dtype=np.float64)
    if scans.ndim != 2 or scans.shape[0] != n or len(paths) != n:
        raise ValueError(f"decide: need (N, B) scans and N paths for N = {n} poses")
    lat = lattice(cfg)
    table = clearance_table(cfg, scans.shape[1])
    pts, s, offs = paths.arrays()
    lens = np.diff(offs)
    prog = np.minimum(np.maximum(np.asarray(progress, dtype=np.int64), 0), lens - 1)
    out = np.zeros((n, 7))
    k = lat.size
    dbg = np.full((n, k, len(CRITICS) + 1), np.inf) if debug else np.zeros((1, 1, 6))
    with parallel_guard():
        _decide_batch(table, _row_min(cfg, scans.shape[1]), lat.v_levels, lat.w_levels,
                      _ends(cfg), poses, vel, scans, pts, s, offs, prog, _params(cfg), out, dbg,
                      debug)
    best = out[:, 2].astype(np.int64)
    scores: dict[str, np.ndarray] = {}
    if debug:
        scores = {name: dbg[:, :, c] for c, name in enumerate(CRITICS)}
        scores["total"] = dbg[:, :, len(CRITICS)]
    return DWADecision(
        command=out[:, :2].copy(),
        best=best,
        n_legal=out[:, 3].astype(np.int64),
        recovery=best < 0,
        stray=out[:, 4].copy(),
        path_index=out[:, 5].astype(np.int64),
        total=out[:, 6].copy(),
        scores=scores,
    )


def scan_points(scans: np.ndarray) -> np.ndarray:
    """(N, B, 2) robot-frame points [m] of (N, B) scans (beam k at k·2π/B)."""
    b = scans.shape[-1]
    a = 2.0 * np.pi * np.arange(b) / b
    return np.stack([scans * exactmath.cos(a), scans * exactmath.sin(a)], axis=-1)
