"""Read the navigation topics of one ROS 1 or ROS 2 bag into arrays (through `rosbags`).

`read_bag` returns `Streams`: the scans (raw, with their geometry), the odometry
poses and velocities, the commands, the goals and the TF transforms (planar: x, y,
yaw), each with its time [ns] — the message's ``header.stamp`` when it has a non-zero
one, else the time it was recorded (``--clock bag`` uses the recording time for all).
Every problem is a `BagError`: one line naming the bag, the topic, the time and the
reason.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navdata.dataset._optional import require
from navdata.ros.scan import ScanGeometry, ScanGeometryError

SCAN_TYPES = ("sensor_msgs/msg/LaserScan",)
ODOM_TYPES = ("nav_msgs/msg/Odometry",)
CMD_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
GOAL_TYPES = ("geometry_msgs/msg/PoseStamped", "move_base_msgs/msg/MoveBaseActionGoal")
TF_TYPES = ("tf2_msgs/msg/TFMessage",)
GOAL_TOPICS = ("/goal_pose", "/move_base_simple/goal", "/move_base/goal")
"""Candidates of the goal topic, in order: the first the bag has is used."""
TF_TOPICS = ("/tf", "/tf_static")
CLOCK_SKEW = 1.0
"""Largest median difference between the scans' header stamps and their recording
times [s] when the commands (Twist) have no header: beyond it the two clocks differ (sim
time against wall time, a robot without time sync) and the actions could not be aligned."""


class BagError(ValueError):
    """A bag that cannot be imported (one line: bag, topic, time, reason)."""


@dataclass(frozen=True)
class Topics:
    """Topic names of the import (`navdata import-bag --scan/--odom/--cmd-vel/--goal`)."""

    scan: str = "/scan"
    odom: str = "/odom"
    cmd_vel: str = "/cmd_vel"
    goal: str | None = None
    """None: the first of `GOAL_TOPICS` the bag has (or none at all)."""


@dataclass
class ScanStream:
    t: np.ndarray
    """(S,) int64 times [ns]."""
    geometry: list[ScanGeometry]
    ranges: list[np.ndarray]
    limits: np.ndarray
    """(S, 2) the message's range_min, range_max [m]."""


@dataclass
class Streams:
    """The arrays of one bag (times int64 ns, sorted)."""

    path: Path
    scan: ScanStream
    odom_t: np.ndarray
    odom_pose: np.ndarray
    """(O, 3) x [m], y [m], yaw [rad] in the odometry frame."""
    odom_vel: np.ndarray
    """(O, 2) v [m/s], ω [rad/s] (the twist, in the robot frame)."""
    odom_frame: str
    cmd_t: np.ndarray
    cmd: np.ndarray
    """(C, 2) commanded v [m/s], ω [rad/s]."""
    goal_t: np.ndarray
    goal_xy: np.ndarray
    """(G, 2) goal x, y [m] in the goal's frame."""
    goal_frame: list[str]
    tf: list[tuple[int, str, str, float, float, float]] = field(default_factory=list)
    """(time ns, parent, child, x, y, yaw); static transforms have time -1."""
    topics: dict[str, str] = field(default_factory=dict)
    """Every topic of the bag -> its message type."""
    used: dict[str, str | None] = field(default_factory=dict)
    """Role (scan, odom, cmd_vel, goal) -> the topic read (None: absent)."""
    start_ns: int = 0
    end_ns: int = 0
    storage: str = ""

    def rel(self, t_ns: int | float) -> float:
        """A time [ns] as seconds since the bag's start (for messages)."""
        return (float(t_ns) - self.start_ns) * 1e-9

    def sort(self) -> Streams:
        """Odometry, commands and goals in time order (header stamps may be out of order)."""
        o = np.argsort(self.odom_t, kind="stable")
        self.odom_t, self.odom_pose, self.odom_vel = (self.odom_t[o], self.odom_pose[o],
                                                      self.odom_vel[o])
        o = np.argsort(self.cmd_t, kind="stable")
        self.cmd_t, self.cmd = self.cmd_t[o], self.cmd[o]
        o = np.argsort(self.goal_t, kind="stable")
        self.goal_t, self.goal_xy = self.goal_t[o], self.goal_xy[o]
        self.goal_frame = [self.goal_frame[i] for i in o]
        return self


def yaw_of(q: Any) -> float:
    """Yaw [rad] of a quaternion message (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def bag_storage(path: Path) -> str:
    """"ros1", "ros2-sqlite3" or "ros2-mcap" (from the path; a directory by its files)."""
    if path.suffix == ".bag":
        return "ros1"
    if path.is_dir():
        suffixes = {p.suffix for p in path.iterdir()}
        return "ros2-mcap" if ".mcap" in suffixes else "ros2-sqlite3"
    return "ros2-mcap" if path.suffix == ".mcap" else "ros2-sqlite3"


def bag_sha256(path: Path) -> str:
    """sha256 of a bag file; of a bag directory, the sha256 of its sorted
    ``<sha256>  <relative path>`` lines (one per file, like sha256sum)."""
    from navdata.dataset.format import sha256_file

    if path.is_file():
        return sha256_file(path)
    lines = [f"{sha256_file(p)}  {p.relative_to(path).as_posix()}\n"
             for p in sorted(path.rglob("*")) if p.is_file()]
    return hashlib.sha256("".join(lines).encode()).hexdigest()


def _stamp(msg: Any, t_rec: int, clock: str) -> int:
    header = getattr(msg, "header", None)
    if clock == "bag" or header is None:
        return t_rec
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns > 0 else t_rec


def _resolve(topics: Topics, available: dict[str, str], name: str) -> dict[str, str | None]:
    used: dict[str, str | None] = {"scan": topics.scan, "odom": topics.odom,
                                   "cmd_vel": topics.cmd_vel}
    for role in ("scan", "odom"):
        if used[role] not in available:
            raise BagError(f"{name}: topic {used[role]} ({role}) at t=0.000 s: not in the bag "
                           f"(topics: {', '.join(sorted(available)) or 'none'})")
    if used["cmd_vel"] not in available:
        raise BagError(f"{name}: topic {used['cmd_vel']} (cmd_vel) at t=0.000 s: not in the "
                       "bag (the actions come from it)")
    if topics.goal is not None:
        if topics.goal not in available:
            raise BagError(f"{name}: topic {topics.goal} (goal) at t=0.000 s: not in the bag")
        used["goal"] = topics.goal
    else:
        used["goal"] = next((t for t in GOAL_TOPICS if t in available), None)
    allowed = {"scan": SCAN_TYPES, "odom": ODOM_TYPES, "cmd_vel": CMD_TYPES, "goal": GOAL_TYPES}
    for role, topic in used.items():
        if topic is not None and available[topic] not in allowed[role]:
            raise BagError(f"{name}: topic {topic} ({role}) at t=0.000 s: message type "
                           f"{available[topic]}, expected {' or '.join(allowed[role])}")
    return used


def read_bag(path: str | Path, topics: Topics = Topics(), *, clock: str = "header",
             scan_offset: float = 0.0, scan_flipped: bool = False) -> Streams:
    """Read one bag (a ROS 1 ``.bag``, a ROS 2 directory, ``.db3`` or ``.mcap``)."""
    require("rosbags", "import-bag / export-bag", "ros")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    name = path.name
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if clock not in ("header", "bag"):
        raise ValueError(f"clock must be 'header' or 'bag', got {clock!r}")
    storage = bag_storage(path)
    store = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_HUMBLE)
    last = [0, "(none readable)"]
    try:
        with AnyReader([path], default_typestore=store) as reader:
            available = {c.topic: c.msgtype for c in reader.connections}
            used = _resolve(topics, available, name)
            s = _collect(reader, used, available, name, clock, scan_offset, scan_flipped, last)
            s.start_ns, s.end_ns = int(reader.start_time), int(reader.end_time)
    except (BagError, ScanGeometryError):
        raise
    except Exception as e:  # rosbags raises many types for a damaged bag (struct, sqlite, ...)
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise BagError(f"{name}: topic {last[1]} after t={last[0] * 1e-9:.3f} s (bag time): "
                       f"unreadable bag, truncated or corrupt ({msg})") from None
    s.path, s.topics, s.used, s.storage = path, available, used, storage
    return s


class _Collector:
    """Messages of one bag, role by role, into lists (then `streams`)."""

    def __init__(self, name: str, clock: str, scan_offset: float, scan_flipped: bool,
                 t0: int) -> None:
        self.name, self.clock, self.t0 = name, clock, t0
        self.offset, self.flipped = scan_offset, scan_flipped
        self.scan_t, self.geoms, self.ranges, self.limits = [], [], [], []
        self.scan_lag: list[int] = []  # header stamp - recording time [ns]
        self.odom_t, self.odom_pose, self.odom_vel, self.odom_frame = [], [], [], ""
        self.cmd_t, self.cmd, self.goal_t, self.goal_xy, self.goal_frame = [], [], [], [], []
        self.tf: list[tuple[int, str, str, float, float, float]] = []
        self._geom: dict[tuple, ScanGeometry] = {}

    def scan(self, msg: Any, t_rec: int, topic: str) -> None:
        key = (len(msg.ranges), msg.angle_min, msg.angle_max, msg.angle_increment)
        g = self._geom.get(key)
        if g is None:
            try:
                g = self._geom[key] = ScanGeometry.from_message(msg, self.offset, self.flipped)
            except ScanGeometryError as e:
                raise BagError(f"{self.name}: topic {topic} at "
                               f"t={(t_rec - self.t0) * 1e-9:.3f} s: {e}") from None
        self.scan_t.append(_stamp(msg, t_rec, self.clock))
        self.scan_lag.append(self.scan_t[-1] - t_rec)
        self.geoms.append(g)
        self.ranges.append(np.asarray(msg.ranges, np.float32))
        self.limits.append((msg.range_min, msg.range_max))

    def odom(self, msg: Any, t_rec: int, topic: str) -> None:
        p, tw = msg.pose.pose, msg.twist.twist
        self.odom_t.append(_stamp(msg, t_rec, self.clock))
        self.odom_pose.append((p.position.x, p.position.y, yaw_of(p.orientation)))
        self.odom_vel.append((tw.linear.x, tw.angular.z))
        self.odom_frame = self.odom_frame or msg.header.frame_id

    def cmd_vel(self, msg: Any, t_rec: int, topic: str) -> None:
        tw = msg.twist if hasattr(msg, "twist") else msg  # TwistStamped or Twist
        self.cmd_t.append(_stamp(msg, t_rec, self.clock))
        self.cmd.append((tw.linear.x, tw.angular.z))

    def goal(self, msg: Any, t_rec: int, topic: str) -> None:
        ps = msg.goal.target_pose if hasattr(msg, "goal") else msg  # move_base action goal
        self.goal_t.append(_stamp(ps, t_rec, self.clock))
        self.goal_xy.append((ps.pose.position.x, ps.pose.position.y))
        self.goal_frame.append(ps.header.frame_id)

    def tf_msg(self, msg: Any, t_rec: int, topic: str) -> None:
        for tr in msg.transforms:
            tt = tr.transform.translation
            stamp = -1 if topic == "/tf_static" else _stamp(tr, t_rec, self.clock)
            self.tf.append((stamp, tr.header.frame_id, tr.child_frame_id, tt.x, tt.y,
                            yaw_of(tr.transform.rotation)))

    def streams(self) -> Streams:
        scan = ScanStream(*_sorted(np.array(self.scan_t, np.int64), self.geoms, self.ranges,
                                   np.array(self.limits, np.float64).reshape(-1, 2)))
        return Streams(
            path=Path(), scan=scan, odom_t=np.array(self.odom_t, np.int64),
            odom_pose=np.array(self.odom_pose).reshape(-1, 3),
            odom_vel=np.array(self.odom_vel).reshape(-1, 2), odom_frame=self.odom_frame,
            cmd_t=np.array(self.cmd_t, np.int64),
            cmd=np.array(self.cmd, np.float64).reshape(-1, 2),
            goal_t=np.array(self.goal_t, np.int64),
            goal_xy=np.array(self.goal_xy, np.float64).reshape(-1, 2),
            goal_frame=self.goal_frame, tf=self.tf,
        ).sort()


def _collect(reader: Any, used: dict[str, str | None], available: dict[str, str], name: str,
             clock: str, scan_offset: float, scan_flipped: bool, last: list) -> Streams:
    t0 = int(reader.start_time)
    col = _Collector(name, clock, scan_offset, scan_flipped, t0)
    handlers = {"scan": col.scan, "odom": col.odom, "cmd_vel": col.cmd_vel, "goal": col.goal}
    handle = {t: handlers[r] for r, t in used.items() if t is not None}
    for t in TF_TOPICS:
        if available.get(t) in TF_TYPES:
            handle[t] = col.tf_msg
    conns = [c for c in reader.connections if c.topic in handle]
    for conn, t_rec, raw in reader.messages(connections=conns):
        last[0], last[1] = t_rec - t0, conn.topic
        handle[conn.topic](reader.deserialize(raw, conn.msgtype), t_rec, conn.topic)
    if not col.scan_t:
        raise BagError(f"{name}: topic {used['scan']} at t=0.000 s: no LaserScan messages")
    if not col.odom_t:
        raise BagError(f"{name}: topic {used['odom']} at t=0.000 s: no Odometry messages")
    lag = float(np.median(col.scan_lag)) * 1e-9
    if clock == "header" and available[used["cmd_vel"]] in CMD_TYPES[:1] and abs(lag) > CLOCK_SKEW:
        raise BagError(f"{name}: topic {used['scan']} at t=0.000 s: "
                       f"header stamps are {lag:.1f} s from the recording time, but "
                       f"{used['cmd_vel']} (Twist) has none to align with them: use --clock bag")
    return col.streams()


def _sorted(t: np.ndarray, geoms: list, ranges: list, limits: np.ndarray) -> tuple:
    o = np.argsort(t, kind="stable")
    return t[o], [geoms[i] for i in o], [ranges[i] for i in o], limits[o]


def transform_goal(s: Streams, i: int, target: str) -> tuple[float, float]:
    """Goal i in frame `target` (the odometry frame) through the bag's /tf, /tf_static
    (planar; each transform's latest value at or before the goal's time, else its first
    after it); raises BagError if the frames are not connected."""
    x, y = (float(v) for v in s.goal_xy[i])
    src = s.goal_frame[i].lstrip("/")
    target = target.lstrip("/")
    if not src or src == target or not target:
        return x, y
    t = int(s.goal_t[i])
    latest: dict[tuple[str, str], tuple[float, float, float]] = {}
    later: dict[tuple[str, str], tuple[float, float, float]] = {}
    for ts, parent, child, tx, ty, yaw in sorted(s.tf, key=lambda r: r[0]):
        edge = (parent.lstrip("/"), child.lstrip("/"))
        if ts <= t:
            latest[edge] = (tx, ty, yaw)
        else:
            later.setdefault(edge, (tx, ty, yaw))
    latest = {**later, **latest}  # a transform first sent after the goal: its first value
    path = _tf_path(latest, src, target)
    if path is None:
        topic = s.used.get("goal")
        raise BagError(f"{s.path.name}: topic {topic} at t={s.rel(t):.3f} s: goal in frame "
                       f"{src!r} and no /tf path from it to the odometry frame {target!r}")
    for (tx, ty, yaw), inverse in path:
        if inverse:  # child -> parent of the edge, i.e. apply the inverse transform
            c, sn = math.cos(yaw), math.sin(yaw)
            x, y = c * (x - tx) + sn * (y - ty), -sn * (x - tx) + c * (y - ty)
        else:
            c, sn = math.cos(yaw), math.sin(yaw)
            x, y = tx + c * x - sn * y, ty + sn * x + c * y
    return x, y


def _tf_path(edges: dict[tuple[str, str], tuple[float, float, float]], src: str, dst: str
             ) -> list[tuple[tuple[float, float, float], bool]] | None:
    """Transforms taking a point from frame `src` to `dst` (breadth-first over the tree)."""
    nbrs: dict[str, list[tuple[str, tuple[float, float, float], bool]]] = {}
    for (parent, child), tr in edges.items():
        nbrs.setdefault(child, []).append((parent, tr, False))  # point in child -> parent
        nbrs.setdefault(parent, []).append((child, tr, True))
    prev: dict[str, tuple[str, tuple, bool] | None] = {src: None}
    queue = [src]
    while queue:
        f = queue.pop(0)
        if f == dst:
            out = []
            while prev[f] is not None:
                p, tr, inv = prev[f]  # type: ignore[misc]
                out.append((tr, inv))
                f = p
            return out[::-1]
        for g, tr, inv in nbrs.get(f, []):
            if g not in prev:
                prev[g] = (f, tr, inv)
                queue.append(g)
    return None

