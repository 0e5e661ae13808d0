"""A dataset episode -> a ROS 2 bag (mcap) for RViz / Foxglove (`navdata export-bag`).

Frame k is published at t_k = `START_NS` + k·dt (header stamp = recording time), and
the final observation at t_F:

- ``/scan`` `sensor_msgs/LaserScan` (frame ``base_scan`` = the robot frame): the
  stored B-beam scan, angle_min 0, increment 2π/B, the dataset lidar's limits;
- ``/odom`` `nav_msgs/Odometry` (``odom`` -> ``base_footprint``): the pose and, as the
  twist, the state's velocity (v, ω) at that frame; ``/tf`` the same transform
  (``/tf_static``: ``base_footprint`` -> ``base_scan``, identity, at t_0);
- ``/cmd_vel`` `geometry_msgs/Twist` at t_k: the action as the commanded
  v = (a0 + 1)/2 · v_max, ω = a1 · w_max (none after the last frame);
- ``/goal_pose`` `geometry_msgs/PoseStamped` at t_0 (frame ``odom``);
- ``/navdata/walls`` `visualization_msgs/MarkerArray` at t_0: the world's segments as
  one LINE_LIST and its circles as CYLINDERs (simulated episodes; a real dataset has no
  world, and the array is empty).

`navdata import-bag` of such a bag gives back the episode's states, actions and
rewards (tests/ros check it).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from navdata.ros.messages import BagWriter, quaternion

START_NS = 1_000_000_000_000
"""Time of frame 0 [ns] (1000 s: a non-zero stamp, so readers use header stamps)."""
FRAMES = {"odom": "odom", "base": "base_footprint", "scan": "base_scan"}


def export_bag(root: str | Path, episode: int, out: str | Path, *,
               storage: str = "mcap") -> Path:
    """Write episode `episode` of dataset `root` as a ROS 2 bag directory `out` (new)."""
    from navdata.dataset.reader import load

    ds = load(root)
    if not 0 <= episode < len(ds):
        raise ValueError(f"--episode {episode} is not in 0..{len(ds) - 1} ({root})")
    out = Path(out)
    if out.exists():
        raise ValueError(f"--out {out} exists (give a new path)")
    ep = ds.episode(episode)
    sim = ds.sim_config()
    walls = _walls(ds, episode)
    work = out.with_name(f".{out.name}.exporting")  # the bag's files are named after it
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    try:
        with BagWriter(work / out.name, storage) as bw:
            _write_episode(bw, ep, sim, walls)
        (work / out.name).rename(out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def _walls(ds: Any, i: int) -> Any:
    if ds.meta.get("source") == "real":
        return None
    try:
        return ds.world(i)
    except Exception:  # a world that cannot be regenerated: export without walls
        return None


def _write_episode(bw: BagWriter, ep: Any, sim: Any, world: Any) -> None:
    dt_ns = round(sim.dt * 1e9)
    lid = sim.lidar
    n = len(ep.action)
    poses = np.vstack([ep.pose, ep.final_pose[None]])
    scans = np.vstack([ep.scan, ep.final_scan[None]])
    states = np.vstack([ep.state, ep.next_state[-1:]])
    sectors = states.shape[1] - 4
    inc = 2 * math.pi / scans.shape[1]
    t0 = START_NS
    bw.write("/goal_pose", "geometry_msgs/msg/PoseStamped", t0, bw.msg(
        "geometry_msgs/msg/PoseStamped", header=bw.header(t0, FRAMES["odom"]),
        pose={"position": {"x": float(ep.goal[0]), "y": float(ep.goal[1])},
              "orientation": quaternion(0.0)}))
    bw.write("/navdata/walls", "visualization_msgs/msg/MarkerArray", t0,
             _markers(bw, t0, world))
    mount = bw.msg("geometry_msgs/msg/TransformStamped", header=bw.header(t0, FRAMES["base"]),
                   child_frame_id=FRAMES["scan"], transform={"rotation": {"w": 1.0}})
    bw.write("/tf_static", "tf2_msgs/msg/TFMessage", t0,
             bw.msg("tf2_msgs/msg/TFMessage", transforms=[mount]))
    for k in range(n + 1):
        t = t0 + k * dt_ns
        x, y, th = (float(v) for v in poses[k])
        v, w = (float(u) for u in states[k, sectors + 2:sectors + 4])
        bw.write("/scan", "sensor_msgs/msg/LaserScan", t, bw.msg(
            "sensor_msgs/msg/LaserScan", header=bw.header(t, FRAMES["scan"]), angle_min=0.0,
            angle_max=inc * (scans.shape[1] - 1), angle_increment=inc, scan_time=sim.dt,
            range_min=lid.range_min, range_max=lid.range_max,
            ranges=np.ascontiguousarray(scans[k], np.float32)))
        pose = {"position": {"x": x, "y": y}, "orientation": quaternion(th)}
        bw.write("/odom", "nav_msgs/msg/Odometry", t, bw.msg(
            "nav_msgs/msg/Odometry", header=bw.header(t, FRAMES["odom"]),
            child_frame_id=FRAMES["base"], pose={"pose": pose},
            twist={"twist": {"linear": {"x": v}, "angular": {"z": w}}}))
        tr = bw.msg("geometry_msgs/msg/TransformStamped", header=bw.header(t, FRAMES["odom"]),
                    child_frame_id=FRAMES["base"],
                    transform={"translation": {"x": x, "y": y}, "rotation": quaternion(th)})
        bw.write("/tf", "tf2_msgs/msg/TFMessage", t,
                 bw.msg("tf2_msgs/msg/TFMessage", transforms=[tr]))
        if k < n:
            a = ep.action[k].astype(np.float64)
            bw.write("/cmd_vel", "geometry_msgs/msg/Twist", t, bw.msg(
                "geometry_msgs/msg/Twist",
                linear={"x": (a[0] + 1.0) * 0.5 * sim.robot.v_max},
                angular={"z": a[1] * sim.robot.w_max}))


def _markers(bw: BagWriter, t: int, world: Any) -> Any:
    markers = []
    if world is not None:
        head = bw.header(t, FRAMES["odom"])
        color = {"r": 0.2, "g": 0.2, "b": 0.2, "a": 1.0}
        seg = np.asarray(getattr(world, "segments", np.zeros((0, 4))), np.float64).reshape(-1, 4)
        pts = [bw.msg("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]))
               for s in seg for p in (s[:2], s[2:])]
        markers.append(bw.msg("visualization_msgs/msg/Marker", header=head, ns="walls", id=0,
                              type=5, action=0, pose={"orientation": {"w": 1.0}},
                              scale={"x": 0.05}, color=color, points=pts))
        cir = np.asarray(getattr(world, "circles", np.zeros((0, 3))), np.float64).reshape(-1, 3)
        for i, (cx, cy, r) in enumerate(cir):
            markers.append(bw.msg(
                "visualization_msgs/msg/Marker", header=head, ns="circles", id=i, type=3,
                action=0, pose={"position": {"x": float(cx), "y": float(cy)},
                                "orientation": {"w": 1.0}},
                scale={"x": 2 * float(r), "y": 2 * float(r), "z": 0.3}, color=color))
    return bw.msg("visualization_msgs/msg/MarkerArray", markers=markers)
