"""Synthetic bags written with rosbags itself (`navdata.ros.messages.BagWriter`): a robot
driving an arc at constant command in a scene whose scan is a known function of the
beam angle, so resampling, alignment and outcomes can be checked exactly."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from navdata.ros.messages import BagWriter, quaternion

SEC = 1_000_000_000
T0 = 1_000 * SEC
"""Start of every synthetic bag [ns] (header stamps are absolute)."""


def ranges_of(angle: np.ndarray) -> np.ndarray:
    """The scene: range [m] as a function of the beam angle in the robot frame."""
    return (2.0 + 1.5 * np.cos(angle) + 0.3 * np.sin(3 * angle)).astype(np.float32)


def arc_pose(t: float, v: float, w: float) -> tuple[float, float, float]:
    if abs(w) < 1e-12:
        return v * t, 0.0, 0.0
    th = w * t
    return v / w * math.sin(th), v / w * (1 - math.cos(th)), th


def scan_msg(bw: BagWriter, t_ns: int, ranges: np.ndarray, angle_min: float, inc: float,
             range_min: float = 0.12, range_max: float = 3.5, angle_max: float | None = None):
    n = len(ranges)
    angle_max = angle_min + (n - 1) * inc if angle_max is None else angle_max
    return bw.msg("sensor_msgs/msg/LaserScan", header=bw.header(t_ns, "base_scan"),
                  angle_min=angle_min, angle_max=angle_max,
                  angle_increment=inc, range_min=range_min, range_max=range_max,
                  ranges=np.asarray(ranges, np.float32), scan_time=0.2)


def odom_msg(bw: BagWriter, t_ns: int, pose, vel, frame: str = "odom"):
    x, y, th = pose
    return bw.msg("nav_msgs/msg/Odometry", header=bw.header(t_ns, frame),
                  child_frame_id="base_footprint",
                  pose={"pose": {"position": {"x": x, "y": y}, "orientation": quaternion(th)}},
                  twist={"twist": {"linear": {"x": vel[0]}, "angular": {"z": vel[1]}}})


def twist_msg(bw: BagWriter, v: float, w: float):
    return bw.msg("geometry_msgs/msg/Twist", linear={"x": v}, angular={"z": w})


def goal_msg(bw: BagWriter, t_ns: int, x: float, y: float, frame: str = "odom"):
    return bw.msg("geometry_msgs/msg/PoseStamped", header=bw.header(t_ns, frame),
                  pose={"position": {"x": x, "y": y}, "orientation": quaternion(0.0)})


def write_synthetic(
    path: Path, storage: str = "mcap", *, seconds: float = 4.0, scan_hz: float = 5.0,
    odom_hz: float = 20.0, cmd_hz: float = 10.0, v: float = 0.15, w: float = 0.2,
    beams: int = 360, angle_min: float = 0.0, increment: float | None = None,
    ranges: Callable[[np.ndarray], np.ndarray] = ranges_of,
    goals: list[tuple[float, float, float]] | None = None, goal_frame: str = "odom",
    goal_topic: str = "/goal_pose", tf: list[tuple[float, str, str, float, float, float]]
    | None = None, skip: tuple[float, float] | None = None,
    odom_jump: float | None = None, scan_type: str = "sensor_msgs/msg/LaserScan",
    scan_angle_max: float | None = None, cmd_stamped: bool = False, stamp_shift: float = 0.0,
) -> Path:
    """Write a bag: scans at scan_hz, odometry at odom_hz, commands at cmd_hz, goals
    (t [s], x, y) and tf (t [s] or -1 static, parent, child, x, y, yaw); no messages in
    the `skip` window (t0, t1) [s]; `odom_jump`: time [s] after which odometry is 5 m
    off."""
    inc = increment if increment is not None else 2 * math.pi / max(beams, 1)
    goals = [(0.0, 0.4, 0.3)] if goals is None else goals
    events: list[tuple[int, str, str, object]] = []
    with BagWriter(path, storage) as bw:
        def at(t: float) -> int:
            return T0 + round(t * SEC)

        def live(t: float) -> bool:
            return skip is None or not skip[0] < t < skip[1]

        for k in range(int(seconds * scan_hz) + 1):
            t = k / scan_hz
            if live(t):
                ang = angle_min + np.arange(beams) * inc
                if scan_type.endswith("LaserScan"):
                    m = scan_msg(bw, at(t + stamp_shift), ranges(ang), angle_min, inc,
                                 angle_max=scan_angle_max)
                else:
                    m = twist_msg(bw, 0.0, 0.0)
                events.append((at(t), "/scan", scan_type, m))
        for k in range(int(seconds * odom_hz) + 1):
            t = k / odom_hz
            if live(t):
                x, y, th = arc_pose(t, v, w)
                if odom_jump is not None and t > odom_jump:
                    x += 5.0
                events.append((at(t), "/odom", "nav_msgs/msg/Odometry",
                               odom_msg(bw, at(t + stamp_shift), (x, y, th), (v, w))))
        for k in range(int(seconds * cmd_hz) + 1):
            t = k / cmd_hz
            if live(t) and cmd_stamped:
                m = bw.msg("geometry_msgs/msg/TwistStamped", header=bw.header(at(t), ""),
                           twist={"linear": {"x": v}, "angular": {"z": w}})
                events.append((at(t), "/cmd_vel", "geometry_msgs/msg/TwistStamped", m))
            elif live(t):
                events.append((at(t), "/cmd_vel", "geometry_msgs/msg/Twist",
                               twist_msg(bw, v, w)))
        for t, gx, gy in goals:
            events.append((at(t), goal_topic, "geometry_msgs/msg/PoseStamped",
                           goal_msg(bw, at(t), gx, gy, goal_frame)))
        for t, parent, child, x, y, yaw in tf or []:
            topic = "/tf_static" if t < 0 else "/tf"
            stamp = T0 if t < 0 else at(t)
            tr = bw.msg("geometry_msgs/msg/TransformStamped",
                        header=bw.header(stamp, parent), child_frame_id=child,
                        transform={"translation": {"x": x, "y": y},
                                   "rotation": quaternion(yaw)})
            events.append((stamp, topic, "tf2_msgs/msg/TFMessage",
                           bw.msg("tf2_msgs/msg/TFMessage", transforms=[tr])))
        for t_ns, topic, typ, m in sorted(events, key=lambda e: e[0]):
            bw.write(topic, typ, t_ns, m)
    return path
