"""Frames per second of the envs' `render_mode="rgb_array"` (numpy rasteriser) against
matplotlib drawing the same layers per frame, in the same run.

Workload: `navdata/<Family>-v0` with render_mode="rgb_array" (512 x 512 frames), random
actions, one `env.step()` + one `env.render()` per frame, episodes reset as they end (the
reset cost, including drawing each new world's background once, is included). Three
timings per family:

- step only: `env.step()` with rendering off (how fast the env runs without frames);
- step + numpy render: what `gymnasium.wrappers.RecordVideo` costs per frame;
- step + matplotlib render (reference 1): the same layers drawn with `navdata.worlds.plot`
  (walls, circles, start, goal, trajectory, scan end points) on a new figure per frame and
  read back from an Agg canvas at the same pixel size;
- step + matplotlib, figure reused (reference 2, the fastest plain matplotlib way): the
  world drawn once per episode, only the robot, goal, trajectory and scan artists updated
  per frame, then `canvas.draw()` and read back.

Usage: python benchmarks/render_throughput.py [--seconds 3] [--families corridor,office]
The last printed line is JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import gymnasium
import numpy as np

import navdata  # noqa: F401  (registers the envs)
from navdata.envs import ENV_IDS


def _run(env: gymnasium.Env, draw: Callable[[gymnasium.Env], object] | None,
         seconds: float) -> dict:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    frames = episodes = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        *_, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if draw is not None:
            draw(env)
        frames += 1
        if term or trunc:
            env.reset()
            episodes += 1
    dt = time.perf_counter() - t0
    return {"frames": frames, "episodes": episodes, "fps": round(frames / dt, 1)}


def _matplotlib_drawer(size_px: int) -> Callable[[gymnasium.Env], np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navdata.worlds.plot import plot_world
    from navdata.worlds.tasks import Tasks

    def draw(env: gymnasium.Env) -> np.ndarray:
        u = env.unwrapped
        sim = u.sim
        world = sim.worlds[0]
        pose, goal = np.asarray(sim.pose[0]), np.asarray(sim.goal[0])
        traj = u._render.trails.get(0)
        fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100), dpi=100)
        plot_world(world, ax, tasks=Tasks(pose[None], goal[None]), trajectory=traj, title="")
        scan = u._scan
        ang = pose[2] + np.arange(len(scan)) * (2 * np.pi / len(scan))
        ax.plot(pose[0] + scan * np.cos(ang), pose[1] + scan * np.sin(ang), ".", markersize=1)
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        plt.close(fig)
        return img

    return draw


def _matplotlib_reused_drawer(size_px: int) -> Callable[[gymnasium.Env], np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navdata.worlds.plot import plot_world

    state: dict = {}

    def draw(env: gymnasium.Env) -> np.ndarray:
        u = env.unwrapped
        sim = u.sim
        world = sim.worlds[0]
        if state.get("hash") != world.content_hash:  # new world: draw it once
            if "fig" in state:
                plt.close(state["fig"])
            fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100), dpi=100)
            plot_world(world, ax, title="")
            state.update(hash=world.content_hash, fig=fig,
                         robot=ax.plot([], [], "o", color="navy")[0],
                         goal=ax.plot([], [], "*", color="red")[0],
                         trail=ax.plot([], [], "-", color="orange")[0],
                         scan=ax.plot([], [], ".", markersize=1)[0])
        pose, goal = np.asarray(sim.pose[0]), np.asarray(sim.goal[0])
        traj = u._render.trails.get(0)
        scan = u._scan
        ang = pose[2] + np.arange(len(scan)) * (2 * np.pi / len(scan))
        state["robot"].set_data([pose[0]], [pose[1]])
        state["goal"].set_data([goal[0]], [goal[1]])
        state["trail"].set_data(traj[:, 0], traj[:, 1])
        state["scan"].set_data(pose[0] + scan * np.cos(ang), pose[1] + scan * np.sin(ang))
        state["fig"].canvas.draw()
        return np.asarray(state["fig"].canvas.buffer_rgba())[..., :3].copy()

    return draw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="per timing [s]")
    ap.add_argument("--families", default="corridor,office")
    args = ap.parse_args()
    rows = {}
    for fam in args.families.split(","):
        env_id = ENV_IDS[fam]
        plain = gymnasium.make(env_id)
        rgb = gymnasium.make(env_id, render_mode="rgb_array")
        frame = (rgb.reset(seed=0), rgb.render())[1]
        row = {
            "step_only": _run(plain, None, args.seconds),
            "numpy_render": _run(rgb, lambda e: e.render(), args.seconds),
            "matplotlib_render": _run(rgb, _matplotlib_drawer(frame.shape[0]), args.seconds),
            "matplotlib_reused_figure": _run(rgb, _matplotlib_reused_drawer(frame.shape[0]),
                                             args.seconds),
        }
        np_fps = row["numpy_render"]["fps"]
        mpl_fps, reused_fps = (row[k]["fps"] for k in ("matplotlib_render",
                                                         "matplotlib_reused_figure"))
        row["numpy_over_matplotlib"] = round(np_fps / mpl_fps, 1)
        row["numpy_over_matplotlib_reused"] = round(np_fps / reused_fps, 1)
        row["render_share_of_frame_time"] = round(1 - np_fps / row["step_only"]["fps"], 3)
        rows[fam] = row
        print(f"{fam:9s} step only {row['step_only']['fps']:7.1f}/s | step+numpy render "
              f"{np_fps:6.1f} frames/s | step+matplotlib {mpl_fps:5.1f}, figure reused "
              f"{reused_fps:5.1f} frames/s | numpy x{row['numpy_over_matplotlib']} / "
              f"x{row['numpy_over_matplotlib_reused']}")
        plain.close()
        rgb.close()
    print(json.dumps({"frame_shape": list(frame.shape), "seconds": args.seconds,
                      "machine": f"{platform.machine()} {os.cpu_count()} cores",
                      "families": rows}))


if __name__ == "__main__":
    main()
