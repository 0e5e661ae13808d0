"""`PybulletSim`: the `BatchSim` contract over pybullet rigid-body dynamics.

The same `World` extruded to 3D (wall segments as thin static boxes, circles as
cylinders, `PhysicsConfig.wall_height` tall, on a ground plane) and a wheeled TurtleBot3
Burger (`navdata/sim/robots/turtlebot3_burger.urdf`, written from the published ROBOTIS
dimensions): the action a ∈ [-1, 1]² becomes the command (v, ω) exactly as in the
kinematic backend, the differential-drive inverse kinematics turns it into wheel speeds
ω_l,r = (v ∓ ω·L/2) / r_w, applied by velocity control with a motor torque limit, and
physics runs at `rate_hz` inside each control period `SimConfig.dt`.

Per physics step the episode ends on contact between the robot and anything but the
floor (cause collision) or when the axle centre comes within `goal_tolerance` of the
goal (cause success); a non-finite pose ends it as a collision and the reason is kept in
`PybulletSim.errors[i]`. The lidar is `rayTestBatch` from the scan link at its height,
`LidarConfig.beams` rays in the robot's heading frame (beam k at k·2π/B, the same
convention as the kinematic lidar), hit distances clipped to [range_min, range_max].
The state, the reward terms (`navdata.sim.core.reward_terms`, with the commanded
velocity for r_velocity), termination, truncation and the `StepResult` fields are those
of `BatchSim`; `velocity` and the state's last two entries are the robot's measured
(v, ω) at the end of the step.

Every episode runs on a fresh pybullet client (DIRECT mode; the previous one of its env
slot is disconnected first), so an episode does not depend on the batch size or on which
episodes its slot ran before, and memory is bounded by the number of envs (~35 MB each).
pybullet is the `physics` extra (`pip install 'navdata[physics]'`).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navdata import exactmath
from navdata.policy import check_actions
from navdata.sim.config import SimConfig
from navdata.sim.core import (
    CAUSE_COLLISION,
    CAUSE_RUNNING,
    CAUSE_SUCCESS,
    SimBase,
    StepResult,
    build_state,
    reward_terms,
)
from navdata.spec import action_to_command
from navdata.worlds.tasks import exact_clearance
from navdata.worlds.world import World

_COMPOUND_CHILDREN = 16
"""Shapes per static compound body. pybullet 3.2.7's rayTestBatch misses children of
compounds with more than 16 (seen from 32 on: many beams returned no hit)."""

URDF_PATH = Path(__file__).resolve().parent / "robots" / "turtlebot3_burger.urdf"
"""The TurtleBot3 Burger URDF (package data)."""


@dataclass(frozen=True)
class PhysicsConfig:
    """Parameters of the pybullet backend (the robot's dimensions are in the URDF)."""

    rate_hz: float = 240.0
    """Physics steps per second [Hz]; each control period runs dt·rate_hz of them."""
    wheel_radius: float = 0.033
    """Wheel radius used by the inverse kinematics [m] (the URDF's)."""
    wheel_separation: float = 0.160
    """Distance between the wheel contact points [m] (the URDF's)."""
    motor_torque: float = 1.5
    """Torque limit of each wheel motor [N·m] (Dynamixel XL430 stall torque)."""
    wheel_friction: float = 1.2
    """Lateral friction coefficient of the wheels [-]."""
    wall_height: float = 0.5
    """Height of the extruded walls and cylinders [m]; above the lidar plane."""
    wall_thickness: float = 0.004
    """Thickness of the wall boxes [m] (the kinematic walls have none)."""
    lidar_height: float = 0.18
    """Height of the lidar plane above the ground [m] (the URDF's scan link)."""
    ray_threads: int = 1
    """Threads of each `rayTestBatch` call [count] (0: all cores); 1 suits one process per
    core, as in parallel evaluation."""

    def __post_init__(self) -> None:
        for name in ("rate_hz", "wheel_radius", "wheel_separation", "motor_torque",
                     "wall_height", "wall_thickness", "lidar_height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PhysicsConfig.{name} must be a positive number, got {v!r}")
        if self.lidar_height >= self.wall_height:
            raise ValueError("PhysicsConfig.lidar_height must be below wall_height")


def require_pybullet() -> None:
    """Check that the pybullet backend can run, else a one-line ImportError naming the extra
    (for command lines: fail before any work is done)."""
    _pybullet()


def _pybullet() -> Any:
    try:
        with _banner_silenced():
            import pybullet
    except ImportError:
        raise ImportError("the pybullet backend needs pybullet: "
                          "pip install 'navdata[physics]'") from None
    return pybullet


@contextlib.contextmanager
def _banner_silenced() -> Iterator[None]:
    """Send what C code writes to stderr meanwhile to /dev/null: importing pybullet writes
    its "pybullet build time" banner there, which would clutter every command's output."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class _Env:
    """One pybullet client: ground, the world's bodies, the robot."""

    def __init__(self, pb: Any, cfg: PhysicsConfig) -> None:
        self.pb, self.cfg = pb, cfg
        self.cid = pb.connect(pb.DIRECT)
        self.used = False
        """An episode was started on this client (the next one gets a fresh client)."""
        self.world_hash: str | None = None
        self.robot = self.floor = -1
        self.wheels = (-1, -1)
        self.scan_link = -1

    def build(self, world: World, physics_dt: float) -> None:
        pb, c, cfg = self.pb, self.cid, self.cfg
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=physics_dt, numSubSteps=1,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.floor = pb.createMultiBody(0, plane, physicsClientId=c)
        self._add_static(world)
        self.robot = pb.loadURDF(str(URDF_PATH), [0, 0, cfg.wheel_radius],
                                 flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        names = {pb.getJointInfo(self.robot, j, physicsClientId=c)[1].decode(): j
                 for j in range(pb.getNumJoints(self.robot, physicsClientId=c))}
        self.wheels = (names["wheel_left_joint"], names["wheel_right_joint"])
        # pybullet's base pose is that of the base's inertial frame (its centre of mass):
        # keep the offset to convert to and from the link frame on the wheel axle.
        info = pb.getDynamicsInfo(self.robot, -1, physicsClientId=c)
        self.com_offset = np.array(info[3], float)
        self.scan_link = names["scan_joint"]
        caster = names["caster_back_joint"]
        for w in self.wheels:
            pb.changeDynamics(self.robot, w, lateralFriction=cfg.wheel_friction,
                              physicsClientId=c)
        pb.changeDynamics(self.robot, caster, lateralFriction=0.0, rollingFriction=0.0,
                          spinningFriction=0.0, physicsClientId=c)
        self.world_hash = world.content_hash

    def _add_static(self, world: World) -> None:
        """The world as a few static bodies, each a compound of up to `_COMPOUND_CHILDREN`
        boxes (walls) and cylinders (circles): far fewer bodies than one per wall keeps the
        broadphase and the ray tests cheap."""
        pb, c, cfg = self.pb, self.cid, self.cfg
        h, t = cfg.wall_height, cfg.wall_thickness
        types, extents, radii, lengths, positions, orns = [], [], [], [], [], []
        for x0, y0, x1, y1 in world.segments:
            length = math.hypot(x1 - x0, y1 - y0)
            if length < 1e-9:
                continue
            types.append(pb.GEOM_BOX)
            extents.append([length / 2 + t / 2, t / 2, h / 2])
            radii.append(0.0)
            lengths.append(0.0)
            positions.append([(x0 + x1) / 2, (y0 + y1) / 2, h / 2])
            orns.append(pb.getQuaternionFromEuler([0, 0, math.atan2(y1 - y0, x1 - x0)]))
        for cx, cy, r in world.circles:
            types.append(pb.GEOM_CYLINDER)
            extents.append([0.0, 0.0, 0.0])
            radii.append(float(r))
            lengths.append(h)
            positions.append([cx, cy, h / 2])
            orns.append([0.0, 0.0, 0.0, 1.0])
        for a in range(0, len(types), _COMPOUND_CHILDREN):
            b = a + _COMPOUND_CHILDREN
            shape = pb.createCollisionShapeArray(
                types[a:b], radii=radii[a:b], halfExtents=extents[a:b], lengths=lengths[a:b],
                collisionFramePositions=positions[a:b], collisionFrameOrientations=orns[a:b],
                physicsClientId=c)
            if shape < 0:
                raise ValueError("createCollisionShapeArray failed")
            pb.createMultiBody(0, shape, physicsClientId=c)

    def place(self, x: float, y: float, th: float) -> None:
        pb, c = self.pb, self.cid
        ox, oy, oz = self.com_offset
        cs, sn = math.cos(th), math.sin(th)
        pb.resetBasePositionAndOrientation(
            self.robot, [x + cs * ox - sn * oy, y + sn * ox + cs * oy, self.cfg.wheel_radius + oz],
            pb.getQuaternionFromEuler([0, 0, th]), physicsClientId=c)
        pb.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for w in self.wheels:
            pb.resetJointState(self.robot, w, 0.0, 0.0, physicsClientId=c)
        self.drive(0.0, 0.0)

    def drive(self, v: float, w: float) -> None:
        cfg = self.cfg
        half = w * cfg.wheel_separation / 2
        speeds = [(v - half) / cfg.wheel_radius, (v + half) / cfg.wheel_radius]
        self.pb.setJointMotorControlArray(
            self.robot, list(self.wheels), self.pb.VELOCITY_CONTROL, targetVelocities=speeds,
            forces=[cfg.motor_torque] * 2, physicsClientId=self.cid)

    def pose(self) -> tuple[float, float, float]:
        pos, orn = self.pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
        rot = np.array(self.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        link = np.asarray(pos) - rot @ self.com_offset
        return float(link[0]), float(link[1]), math.atan2(rot[1, 0], rot[0, 0])

    def velocity(self, th: float) -> tuple[float, float]:
        lin, ang = self.pb.getBaseVelocity(self.robot, physicsClientId=self.cid)
        # velocity of the link origin: v_com − ω × (R·offset), projected on the heading
        ox, oy = self.com_offset[0] * math.cos(th) - self.com_offset[1] * math.sin(th), \
            self.com_offset[0] * math.sin(th) + self.com_offset[1] * math.cos(th)
        vx, vy = lin[0] + ang[2] * oy, lin[1] - ang[2] * ox
        return vx * math.cos(th) + vy * math.sin(th), ang[2]

    def touching(self) -> bool:
        for cp in self.pb.getContactPoints(bodyA=self.robot, physicsClientId=self.cid):
            if cp[2] != self.floor and cp[8] < 1e-4:
                return True
        return False

    def scan(self, x: float, y: float, th: float, beams: int, rmin: float, rmax: float
             ) -> np.ndarray:
        ang = th + np.arange(beams) * (2.0 * np.pi / beams)
        z = self.cfg.lidar_height
        start = np.stack([np.full(beams, x), np.full(beams, y), np.full(beams, z)], 1)
        end = start + np.stack([exactmath.cos(ang) * rmax, exactmath.sin(ang) * rmax,
                                np.zeros(beams)], 1)
        hits = self.pb.rayTestBatch(start, end, numThreads=self.cfg.ray_threads,
                                    physicsClientId=self.cid)
        frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits])
        return np.clip(frac * rmax, rmin, rmax)

    def close(self) -> None:
        """Disconnect once (a client id can be reused by a later client: never twice)."""
        cid, self.cid = self.cid, -1
        if cid < 0:
            return
        try:
            self.pb.disconnect(physicsClientId=cid)
        except Exception:  # noqa: BLE001  (already gone at interpreter exit)
            pass


class PybulletSim(SimBase):
    """N envs, each a pybullet world with a wheeled TurtleBot3 (see module docstring).

    Same constructor, `reset`, `step`, `observe` and read-only views as `BatchSim`;
    `velocity` is the measured one.

    Args:
        n_envs: number of environments N.
        config: the simulation config (default `SimConfig()`).
        seed: base seed of the per-env lidar-noise streams (as `BatchSim`).
        physics: the pybullet backend's own parameters.
    """

    def __init__(self, n_envs: int, config: SimConfig | None = None, seed: int = 0,
                 physics: PhysicsConfig | None = None) -> None:
        self._init_state(n_envs, config, seed)
        self._pb = _pybullet()
        n, cfg = self.n_envs, self.config
        self.physics = physics if physics is not None else PhysicsConfig()
        self._substeps = max(1, round(cfg.dt * self.physics.rate_hz))
        self._envs = [_Env(self._pb, self.physics) for _ in range(n)]
        self.errors: list[str] = [""] * n
        """Per env: why the last episode ended abnormally (a physics blow-up), else ''."""

    def close(self) -> None:
        """Disconnect every pybullet client."""
        for env in self._envs:
            env.close()

    def __del__(self) -> None:
        envs = getattr(self, "_envs", ())
        for env in envs:
            env.close()

    # --- episodes -------------------------------------------------------------------------

    def reset(self, env_ids: Sequence[int] | np.ndarray, worlds: Sequence[World] | World,
              starts: np.ndarray, goals: np.ndarray,
              seeds: Sequence[int] | np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Start new episodes (see `BatchSim.reset`); returns `observe()`."""
        ids, worlds, starts, goals = self._check_reset(env_ids, worlds, starts, goals)
        radius = self.config.robot.radius
        for k, w in enumerate(worlds):
            c = float(exact_clearance(w, starts[k : k + 1, :2])[0])
            if c < radius:
                raise ValueError(f"start pose {starts[k].tolist()} of env {int(ids[k])} overlaps "
                                 f"the world's geometry (clearance {c - radius:.3f} m)")
        phys_dt = self.config.dt / self._substeps
        for k, i in enumerate(ids):
            env, w = self._envs[i], worlds[k]
            if env.used:  # every episode on a fresh client: the same physics whatever ran
                env.close()  # in this slot before (batch size, task order), and memory
                env = self._envs[i] = _Env(self._pb, self.physics)  # bounded by n_envs
            env.used = True
            if env.world_hash != w.content_hash:
                try:
                    env.build(w, phys_dt)
                except Exception as exc:  # noqa: BLE001  (pybullet raises plain errors)
                    raise ValueError(f"pybullet cannot build world {w.content_hash[:12]} "
                                     f"of env {int(i)}: {exc}") from None
            th = math.pi - ((math.pi - starts[k, 2]) % (2 * math.pi))
            env.place(starts[k, 0], starts[k, 1], th)
            self._worlds[i] = w
            self._pose[i] = (starts[k, 0], starts[k, 1], th)
        self._goal[ids] = goals
        self._vel[ids] = 0.0
        self._steps[ids] = 0
        self._ended[ids] = False
        for i in ids:
            self.errors[i] = ""
        self._seed_noise(ids, seeds)
        self._episodes[ids] += 1
        self._sense(ids)
        self._dist[ids] = np.hypot(*(self._goal[ids] - self._pose[ids, :2]).T)
        return self.observe()

    def _sense(self, ids: np.ndarray) -> None:
        """Scan, clearance and state rows of envs `ids` at their current poses."""
        lid = self.config.lidar
        for i in ids:
            x, y, th = self._pose[i]
            w = self._worlds[i]
            assert w is not None
            row = self._envs[i].scan(x, y, th, lid.beams, lid.range_min, lid.range_max)
            rng = self._rngs[i]
            if lid.noise_std > 0 and rng is not None:
                row = row + rng.normal(0.0, lid.noise_std, row.shape[0])
            if lid.dropout > 0 and rng is not None:
                row[rng.random(row.shape[0]) < lid.dropout] = lid.range_max
            self._scan[i] = np.clip(row, lid.range_min, lid.range_max)
            self._clear[i] = float(exact_clearance(w, self._pose[i : i + 1, :2])[0])
        self._state[ids] = build_state(self._scan[ids].astype(np.float32), self._pose[ids],
                                       self._goal[ids], self._vel[ids], lid.state_beams)

    def _drive(self, i: int, v: float, w: float) -> int:
        """One control period of env i; returns its cause code."""
        env, tol2 = self._envs[i], self.config.goal_tolerance ** 2
        env.drive(v, w)
        cause = CAUSE_RUNNING
        x, y, th = self._pose[i]
        for _ in range(self._substeps):
            self._pb.stepSimulation(physicsClientId=env.cid)
            x, y, th = env.pose()
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
                self.errors[i] = "physics blow-up: non-finite robot pose"
                x, y, th = self._pose[i]
                return CAUSE_COLLISION
            if env.touching():
                cause = CAUSE_COLLISION
                break
            if (x - self._goal[i, 0]) ** 2 + (y - self._goal[i, 1]) ** 2 <= tol2:
                cause = CAUSE_SUCCESS
                break
        self._pose[i] = (x, y, th)
        self._vel[i] = env.velocity(th)
        return cause

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepResult:
        """Advance every env (or those with `active` True) by one control period."""
        n, cfg = self.n_envs, self.config
        act = check_actions(actions, n).astype(np.float64)
        active = np.ones(n, bool) if active is None else np.asarray(active)
        if active.shape != (n,) or active.dtype != bool:
            raise ValueError(f"active must be a bool array of shape ({n},)")
        stale = active & (np.array([w is None for w in self._worlds]) | self._ended)
        if stale.any():
            i = int(np.flatnonzero(stale)[0])
            what = "was never reset" if self._worlds[i] is None else "has ended"
            raise ValueError(f"env {i} {what}: reset it before stepping (or mark it inactive)")
        cmd = action_to_command(act, cfg.robot)
        cause = np.zeros(n, np.int8)
        ids = np.flatnonzero(active)
        for i in ids:
            cause[i] = self._drive(int(i), cmd[i, 0], cmd[i, 1])
        self._sense(ids)
        self._steps[ids] += 1
        dist = np.hypot(*(self._goal - self._pose[:, :2]).T)
        terms = reward_terms(dist, self._dist, self._scan.min(axis=1), cmd, cause, cfg)
        for k in terms:
            terms[k] = np.where(active, terms[k], 0.0)
        self._dist[ids] = dist[ids]
        reward = terms["r_distance"] + terms["r_collision"] + terms["r_velocity"] \
            + terms["r_arrive"]
        return self._step_result(cause, active, reward, terms)

