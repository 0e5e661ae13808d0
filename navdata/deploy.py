"""A trained navdata policy on a robot: ROS messages in, (v, ω) out.

`PolicyAdapter` keeps the latest LaserScan, odometry and goal, builds the state
exactly as the dataset import does (`navdata.ros.scan` resampling, the simulator's
`build_state` pooling; previous velocity = the odometry twist), runs the policy and
returns the command in physical units: v = (a0 + 1)/2 · v_max [m/s], ω = a1 · w_max
[rad/s]. It is a pure object (no ROS import): messages are read by field name, so
rclpy's messages and rosbags' work alike. `scripts/ros2_policy_node.py` wraps it in
an rclpy node.

    >>> adapter = PolicyAdapter.from_weights("actor.safetensors")   # + actor.json
    >>> adapter.on_scan(scan); adapter.on_odom(odom); adapter.on_goal(goal)
    >>> v, w = adapter.command()

Weights-only policies run through `navdata.eval.mlp` (the benchmark's evaluator:
numpy, no submitted code); any object with ``act({"state": (1, K+4)}) -> (1, 2)``
(`navdata.policy.Policy`) works too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navdata.sim.config import SimConfig


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


@dataclass(frozen=True)
class Observation:
    """What the policy sees at one instant (all in the odometry frame)."""

    scan: np.ndarray
    """(B,) float32 resampled scan [m]."""
    pose: np.ndarray
    """(3,) x [m], y [m], yaw [rad]."""
    velocity: np.ndarray
    """(2,) odometry twist v [m/s], ω [rad/s]."""
    goal: np.ndarray
    """(2,) goal x, y [m]."""


def observation_state(obs: Observation, sim: SimConfig) -> np.ndarray:
    """The (K + 4,) float32 state of one observation (`navdata.sim.core.build_state`)."""
    from navdata.sim.core import build_state

    return build_state(obs.scan[None], obs.pose[None], obs.goal[None], obs.velocity[None],
                       sim.lidar.state_beams)[0]


def scan_of(msg: Any, sim: SimConfig, offset: float = 0.0, flipped: bool = False) -> np.ndarray:
    """A LaserScan message -> the (B,) float32 scan of the dataset's convention."""
    from navdata.ros.scan import ScanGeometry, resample

    g = ScanGeometry.from_message(msg, offset, flipped)
    return resample(g, np.asarray(msg.ranges, np.float32), float(msg.range_min),
                    float(msg.range_max), sim.lidar)


class PolicyAdapter:
    """Latest scan + odometry + goal -> state -> policy -> (v [m/s], ω [rad/s])."""

    def __init__(self, policy: Any, sim: SimConfig | None = None, *, scan_offset: float = 0.0,
                 scan_flipped: bool = False) -> None:
        self.policy = policy
        self.sim = sim or SimConfig()
        self.scan_offset, self.scan_flipped = float(scan_offset), bool(scan_flipped)
        self._scan: np.ndarray | None = None
        self._pose: np.ndarray | None = None
        self._vel = np.zeros(2)
        self._goal: np.ndarray | None = None
        self._goal_frame = ""
        self.odom_frame = ""

    @classmethod
    def from_weights(cls, weights: str | Path, config: str | Path | None = None,
                     **kwargs: Any) -> PolicyAdapter:
        """An adapter over a weights-only submission (safetensors + JSON config)."""
        from navdata.eval.mlp import load_weights_policy

        policy, _ = load_weights_policy(weights, config)
        return cls(policy, **kwargs)

    # --- messages -----------------------------------------------------------------------

    def on_scan(self, msg: Any) -> None:
        """A sensor_msgs/LaserScan."""
        self._scan = scan_of(msg, self.sim, self.scan_offset, self.scan_flipped)

    def on_odom(self, msg: Any) -> None:
        """A nav_msgs/Odometry: pose in its frame, twist (v, ω)."""
        p, tw = msg.pose.pose, msg.twist.twist
        self._pose = np.array([p.position.x, p.position.y, _yaw(p.orientation)])
        self._vel = np.array([tw.linear.x, tw.angular.z], np.float64)
        self.odom_frame = self.odom_frame or str(msg.header.frame_id)

    def on_goal(self, msg: Any) -> None:
        """A geometry_msgs/PoseStamped in the odometry frame (transform it first if not)."""
        frame = str(msg.header.frame_id).lstrip("/")
        if frame and self.odom_frame and frame != self.odom_frame.lstrip("/"):
            raise ValueError(f"goal in frame {frame!r}, the odometry is in "
                             f"{self.odom_frame!r}: transform it first")
        self._goal = np.array([msg.pose.position.x, msg.pose.position.y], np.float64)
        self._goal_frame = frame

    def set_goal(self, x: float, y: float) -> None:
        """A goal (x, y) [m] in the odometry frame."""
        self._goal = np.array([x, y], np.float64)
        self._goal_frame = ""

    # --- the policy ------------------------------------------------------------------------

    def observation(self) -> Observation | None:
        """The latest observation, or None until a scan, odometry and a goal arrived."""
        if self._scan is None or self._pose is None or self._goal is None:
            return None
        odom = self.odom_frame.lstrip("/")
        if self._goal_frame and odom and self._goal_frame != odom:
            raise ValueError(f"goal in frame {self._goal_frame!r}, the odometry is in "
                             f"{odom!r}: transform it first")
        return Observation(self._scan, self._pose, self._vel, self._goal)

    def state(self) -> np.ndarray | None:
        obs = self.observation()
        return None if obs is None else observation_state(obs, self.sim)

    def goal_reached(self) -> bool:
        obs = self.observation()
        if obs is None:
            return False
        d2 = (obs.pose[0] - obs.goal[0]) ** 2 + (obs.pose[1] - obs.goal[1]) ** 2
        return bool(d2 <= self.sim.goal_tolerance ** 2)

    def command(self) -> tuple[float, float] | None:
        """(v, ω) for the latest observation; (0, 0) at the goal; None until ready."""
        state = self.state()
        if state is None:
            return None
        if self.goal_reached():
            return 0.0, 0.0
        return action_to_command(self.policy.act({"state": state[None]})[0], self.sim)


def action_to_command(action: np.ndarray, sim: SimConfig) -> tuple[float, float]:
    """A normalised action in [-1, 1]² -> (v [m/s], ω [rad/s]) as the simulator maps it."""
    a = np.clip(np.asarray(action, np.float64).reshape(2), -1.0, 1.0)
    return float((a[0] + 1.0) * 0.5 * sim.robot.v_max), float(a[1] * sim.robot.w_max)
