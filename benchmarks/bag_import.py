"""`navdata import-bag` speed on a TurtleBot3-rate bag, against reading the bag alone.

A synthetic recording at TurtleBot3 rates is written with rosbags in each storage
(ROS 1 .bag, ROS 2 mcap, ROS 2 sqlite3): 360-beam LaserScans at 5 Hz, Odometry at
20 Hz, Twist commands at 10 Hz, a /tf message per odometry message and a new goal every
30 s, the robot driving a slow arc. For each storage it times, on one core (the process
pinned to CPU 0, numba kept to one thread):

* read: rosbags opening the bag and deserialising every message of the used topics
  (the floor of any importer built on rosbags);
* import: `navdata.ros.import_bags` end to end (read, resample, align, build the
  episodes, write and seal the dataset), best of --rounds.

`bag_seconds_per_s` is seconds of recording imported per second of wall time (the
issue's target: >= 20, i.e. 20x real time).

Usage: python benchmarks/bag_import.py [--seconds 120] [--rounds 3]
The last printed line is JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

SEC = 1_000_000_000
T0 = 1_000 * SEC


def write_bag(path: Path, storage: str, seconds: float) -> Path:
    from navdata.ros.messages import BagWriter, quaternion

    rng = np.random.default_rng(0)
    v, w = 0.15, 0.05
    inc = 2 * math.pi / 360
    base = (2.0 + 1.5 * np.cos(np.arange(360) * inc)).astype(np.float32)
    events = []
    with BagWriter(path, storage) as bw:
        for k in range(int(seconds * 20) + 1):
            t = k / 20
            th = w * t
            x, y = v / w * math.sin(th), v / w * (1 - math.cos(th))
            stamp = T0 + round(t * SEC)
            pose = {"position": {"x": x, "y": y}, "orientation": quaternion(th)}
            events.append((stamp, "/odom", "nav_msgs/msg/Odometry", bw.msg(
                "nav_msgs/msg/Odometry", header=bw.header(stamp, "odom"),
                child_frame_id="base_footprint", pose={"pose": pose},
                twist={"twist": {"linear": {"x": v}, "angular": {"z": w}}})))
            tr = bw.msg("geometry_msgs/msg/TransformStamped", header=bw.header(stamp, "odom"),
                        child_frame_id="base_footprint",
                        transform={"translation": {"x": x, "y": y}, "rotation": quaternion(th)})
            events.append((stamp, "/tf", "tf2_msgs/msg/TFMessage",
                           bw.msg("tf2_msgs/msg/TFMessage", transforms=[tr])))
            if k % 2 == 0:
                events.append((stamp, "/cmd_vel", "geometry_msgs/msg/Twist", bw.msg(
                    "geometry_msgs/msg/Twist", linear={"x": v}, angular={"z": w})))
            if k % 4 == 0:
                r = base + rng.normal(0, 0.01, 360).astype(np.float32)
                events.append((stamp, "/scan", "sensor_msgs/msg/LaserScan", bw.msg(
                    "sensor_msgs/msg/LaserScan", header=bw.header(stamp, "base_scan"),
                    angle_min=0.0, angle_max=359 * inc, angle_increment=inc, scan_time=0.2,
                    range_min=0.12, range_max=3.5, ranges=r)))
            if k % 600 == 0:
                events.append((stamp, "/goal_pose", "geometry_msgs/msg/PoseStamped", bw.msg(
                    "geometry_msgs/msg/PoseStamped", header=bw.header(stamp, "odom"),
                    pose={"position": {"x": 50.0 + k, "y": 50.0}})))
        for stamp, topic, typ, m in events:
            bw.write(topic, typ, stamp, m)
    return path


def time_read(bag: Path) -> tuple[float, int]:
    from rosbags.highlevel import AnyReader

    t = time.perf_counter()
    n = 0
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic in ("/scan", "/odom", "/cmd_vel",
                                                         "/goal_pose", "/tf")]
        for c, _, raw in r.messages(connections=conns):
            r.deserialize(raw, c.msgtype)
            n += 1
    return time.perf_counter() - t, n


def time_import(bag: Path, work: Path, rounds: int) -> tuple[float, int]:
    from navdata.dataset import load
    from navdata.ros import import_bags

    best, frames = math.inf, 0
    for i in range(rounds):
        out = work / f"ds{i}"
        t = time.perf_counter()
        import_bags([bag], out)
        best = min(best, time.perf_counter() - t)
        frames = load(out).total_frames
        shutil.rmtree(out)
    return best, frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="bag duration [s]")
    ap.add_argument("--rounds", type=int, default=3, help="import repetitions (best taken)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    results = {}
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        warm = write_bag(work / "warm", "mcap", 5.0)  # compile the writer's kernels first
        time_import(warm, work, 1)
        for storage, name in (("ros1", "tb3.bag"), ("mcap", "tb3_mcap"), ("sqlite3", "tb3_db3")):
            bag = write_bag(work / name, storage, args.seconds)
            read_s, n = time_read(bag)
            imp_s, frames = time_import(bag, work, args.rounds)
            results[storage] = {
                "messages": n, "frames": frames, "read_s": round(read_s, 4),
                "import_s": round(imp_s, 4),
                "bag_seconds_per_s": round(args.seconds / imp_s, 1),
                "read_bag_seconds_per_s": round(args.seconds / read_s, 1),
                "import_over_read": round(imp_s / read_s, 2),
            }
            print(f"{storage:8s} {n} messages, {frames} frames: read {read_s:.3f} s, import "
                  f"{imp_s:.3f} s -> {args.seconds / imp_s:.0f}x real time")
    worst = min(r["bag_seconds_per_s"] for r in results.values())
    print(json.dumps({
        "benchmark": "bag_import", "bag_seconds": args.seconds, "rounds": args.rounds,
        "rates": {"scan_hz": 5, "odom_hz": 20, "cmd_hz": 10, "tf_hz": 20, "beams": 360},
        "storages": results, "bag_seconds_per_s": worst, "target": 20,
        "machine": platform.processor() or platform.machine(), "cpus_used": 1,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
