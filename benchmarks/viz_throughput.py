"""Recording throughput: frames logged per second vs the dataset's own read speed.

    .venv/bin/python benchmarks/viz_throughput.py [--repeats 5]

1. A dataset of 500-frame episodes is generated (corridor worlds, the expert on a robot
   slowed to v_max = 0.03 m/s so that its episodes reach the 500-step limit).
2. read: ``NavDataset.episode(i)`` of one 500-frame episode (the reference), and
   `navdata.viz.frames.from_dataset` (the read plus the world regenerated);
3. record: `navdata.viz.record.write_episodes` of that episode to an .rrd (columnar
   ``send_columns``), against the same entities logged row by row (``rec.log`` per
   frame, the way without ``send_columns``), in the same run;
4. expert: one 500-step expert episode driven plain vs through `ExpertTap` (debug scores
   on) and with the recording of its candidates (`record_expert`).

Best of `--repeats` for each. Last line: JSON with frames per second of each and the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from navdata.dataset import generate, load  # noqa: E402
from navdata.dataset.presets import get_preset  # noqa: E402
from navdata.sim.config import RobotConfig, SimConfig  # noqa: E402
from navdata.viz.frames import EpisodeFrames, from_dataset  # noqa: E402
from navdata.viz.record import require_rerun, write_episodes  # noqa: E402

STEPS = 500


def best(fn, repeats: int) -> float:
    """Smallest wall time [s] of `repeats` calls."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def rowwise(ep: EpisodeFrames, path: Path) -> None:
    """The map, scan and plot entities of `write_episodes`, logged one frame at a time."""
    rr = require_rerun()
    rec = rr.RecordingStream("navdata-bench")
    rec.save(path)
    pos, scan_w = ep.pose[:, :2], ep.scan_world()
    hits = ep.scan < ep.sim.lidar.range_max - 1e-4
    for t in range(ep.steps + 1):
        rec.set_time("frame", sequence=t)
        rec.set_time("sim_time", duration=t * ep.sim.dt)
        rec.log("map/robot", rr.Points2D([pos[t]], radii=ep.sim.robot.radius))
        rec.log("map/robot/heading", rr.Arrows2D(
            origins=[pos[t]], vectors=[[np.cos(ep.pose[t, 2]), np.sin(ep.pose[t, 2])]]))
        rec.log("map/trajectory", rr.LineStrips2D([pos[: t + 1]]))
        rec.log("map/scan", rr.Points2D(scan_w[t][hits[t]]))
        rec.log("scan/points", rr.Points2D(scan_w[t] - pos[t]))
        rec.log("plots/min_range", rr.Scalars(float(ep.scan[t].min())))
        if t < ep.steps:
            for name, v in (("v", ep.velocity[t, 0]), ("w", ep.velocity[t, 1]),
                            ("total", ep.reward[t]), ("return", ep.ret[t]),
                            *((k, x[t]) for k, x in ep.reward_terms.items())):
                rec.log(f"plots/{name}", rr.Scalars(float(v)))
    rec.flush()
    rec.disconnect()


def expert_part(repeats: int, tmp: Path) -> dict:
    from navdata.experts.policy import ExpertPolicy
    from navdata.viz.expert import ExpertTap, record_expert
    from navdata.viz.rollout import drive
    from navdata.worlds import generate as gen_world
    from navdata.worlds import sample_tasks

    cfg = SimConfig(robot=RobotConfig(v_max=0.03), max_steps=STEPS)
    w = gen_world("corridor", 1)
    t = sample_tasks(w, 1, 1)
    s, g = t.starts[:1], t.goals[:1]
    n = drive(ExpertPolicy(1, cfg), [w], s, g, cfg)[0].steps
    plain = best(lambda: drive(ExpertPolicy(1, cfg), [w], s, g, cfg), repeats)
    tapped = best(lambda: drive(ExpertTap(ExpertPolicy(1, cfg)), [w], s, g, cfg), repeats)
    rec = best(lambda: record_expert(w, s[0], g[0], cfg, tmp / "expert.rrd"), max(1, repeats // 2))
    return {"expert_steps": n, "expert_plain_s": plain, "expert_tap_s": tapped,
            "expert_record_s": rec, "expert_tap_overhead": tapped / plain,
            "expert_record_vs_plain": rec / plain,
            "expert_rrd_mb": (tmp / "expert.rrd").stat().st_size / 2**20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    preset = dataclasses.replace(
        get_preset("corridor-expert-v1"), name="bench-viz-v1",
        sim=SimConfig(robot=RobotConfig(v_max=0.03), max_steps=STEPS), shard_size=4,
        batch_envs=4)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ds = load(generate(preset, 4, tmp / "ds", progress=False))
        k = int(np.argmax([ds.episode(i).length for i in range(len(ds))]))
        frames = ds.episode(k).length + 1
        read = best(lambda: ds.episode(k), args.repeats)
        build = best(lambda: from_dataset(ds, k), args.repeats)
        ep = from_dataset(ds, k)
        write_episodes([ep], tmp / "warm.rrd")  # rerun start-up, once
        col = best(lambda: write_episodes([ep], tmp / "col.rrd"), args.repeats)
        row = best(lambda: rowwise(ep, tmp / "row.rrd"), args.repeats)
        res = {
            "episode_frames": frames,
            "read_frames_per_s": frames / read,
            "from_dataset_frames_per_s": frames / build,
            "record_frames_per_s": frames / col,
            "record_s_per_episode": col,
            "rowwise_frames_per_s": frames / row,
            "record_vs_read": (frames / col) / (frames / read),
            "columnar_speedup": row / col,
            "rrd_mb": (tmp / "col.rrd").stat().st_size / 2**20,
            **expert_part(args.repeats, tmp),
        }
    for key, v in res.items():
        print(f"{key:28s} {v:12.3f}" if isinstance(v, float) else f"{key:28s} {v:12d}")
    print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()}))


if __name__ == "__main__":
    main()
