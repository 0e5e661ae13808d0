"""render_mode="rgb_array" / "human": check_env with rendering, what a frame shows, the
vector env's frames, refusals."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import navdata  # noqa: F401  (registers the envs)
from navdata.envs import ENV_IDS
from navdata.sim import render as R
from navdata.sim.config import SimConfig
from navdata.sim.env import NavEnv, NavVectorEnv
from navdata.sim.render import FrameRenderer, RenderConfig, RenderError, display_available

SHORT = SimConfig(max_steps=12)
FORWARD = np.array([1.0, 0.0], np.float32)


def _count(frame: np.ndarray, color: np.ndarray) -> int:
    return int((frame == color).all(axis=2).sum())


@pytest.mark.filterwarnings("ignore:.*maximum value is infinity")
@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_check_env_with_rgb_array_rendering(env_id):
    env = gymnasium.make(env_id, config=SHORT, render_mode="rgb_array")
    assert NavEnv.metadata["render_modes"] == ["rgb_array", "human"]
    human = ["human"] if display_available() else []  # check_env opens each listed mode
    assert env.metadata["render_modes"] == ["rgb_array", *human]
    assert env.metadata["render_fps"] == 10  # 5x real time at dt = 0.5 s
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    env.close()


def test_frame_shows_robot_goal_trajectory_and_scan():
    env = NavEnv(family="house", config=SHORT, render_mode="rgb_array")
    env.reset(seed=4)
    first = env.render()
    sim = env.sim
    view = env._render.renderer.view(sim.worlds[0])
    (gr, gc), = np.rint(view.px(np.asarray(sim.goal)[:1])).astype(int)
    (pr, pc), = np.rint(view.px(np.asarray(sim.pose)[:1, :2])).astype(int)
    assert (first[gr, gc] == R.GOAL).all()
    assert _count(first[pr - 3:pr + 4, pc - 3:pc + 4], R.ROBOT) > 10
    assert _count(first, R.HIT) > 20 and _count(first, R.WALL) > 500
    assert _count(first, R.TRAIL) == 0
    for _ in range(6):
        *_, term, trunc, _ = env.step(FORWARD)
        if term or trunc:
            break
    later = env.render()
    assert _count(later, R.TRAIL) > 0 and not np.array_equal(first, later)
    assert env.render() is not later and np.array_equal(env.render(), later)  # new arrays
    env.reset(seed=4)
    assert np.array_equal(env.render(), first)  # trail cleared, same episode redrawn


def test_frames_are_one_size_for_every_world():
    r = FrameRenderer(config=RenderConfig(width=320, height=240))
    from navdata.worlds import generate

    for fam in ("corridor", "maze"):
        w = generate(fam, 0)
        c = np.mean(w.bounds[0::2]), np.mean(w.bounds[1::2])
        f = r.frame(w, np.array([c[0], c[1], 0.0]), np.array(c), None, None)
        assert f.shape == (240, 320, 3)


def test_vector_env_frames_replay_the_single_env():
    venv = gymnasium.make_vec("navdata/Maze-v0", num_envs=3, config=SHORT,
                              vectorization_mode="vector_entry_point", render_mode="rgb_array")
    assert venv.render_mode == "rgb_array"
    venv.reset(seed=10)
    for _ in range(3):
        venv.step(np.tile(FORWARD, (3, 1)))
    frames = venv.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    compared = 0
    for i in (0, 1, 2):
        env = NavEnv(family="maze", config=SHORT, render_mode="rgb_array")
        env.reset(seed=10 + i)
        for _ in range(3):
            *_, term, trunc, _ = env.step(FORWARD)
            if term or trunc:
                break
        if not (term or trunc):  # (an ended env's autoreset differs; 3 steps rarely end)
            assert np.array_equal(frames[i], env.render())
            compared += 1
    assert compared >= 2
    venv.close()


def test_no_render_mode_renders_nothing_and_bad_modes_are_refused():
    env = NavEnv(family="office", config=SHORT)
    env.reset(seed=0)
    assert env.render() is None
    for cls, kw in ((NavEnv, {}), (NavVectorEnv, {"num_envs": 2})):
        with pytest.raises(ValueError, match="render_mode 'ansi' is not supported"):
            cls(family="office", render_mode="ansi", **kw)
    with pytest.raises(ValueError, match="multiple of 16"):
        RenderConfig(width=500)


def test_human_mode_without_a_display_is_one_clear_error(monkeypatch):
    import matplotlib

    monkeypatch.setattr(R.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert NavEnv(family="maze").metadata["render_modes"] == ["rgb_array"]
    with pytest.raises(RenderError, match="needs a display .DISPLAY/WAYLAND_DISPLAY") as e:
        gymnasium.make("navdata/Corridor-v0", render_mode="human")
    assert len(str(e.value).splitlines()) == 1 and "rgb_array" in str(e.value)
    monkeypatch.setenv("DISPLAY", ":99")  # a display, but matplotlib cannot open windows
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    with pytest.raises(RenderError, match="matplotlib's backend is 'agg'"):
        NavVectorEnv(2, family="maze", render_mode="human")


def test_human_mode_shows_frames_in_a_window(monkeypatch):
    shown = []

    class FakeWindow:
        def __init__(self, fps):
            self.fps = fps

        def show(self, frame):
            shown.append(frame)

        def close(self):
            shown.append("closed")

    monkeypatch.setattr("navdata.sim.env.HumanWindow", FakeWindow)
    env = NavEnv(family="corridor", config=SHORT, render_mode="human")
    env.reset(seed=1)
    env.step(FORWARD)
    assert env.render() is None
    env.close()
    assert len(shown) == 4 and shown[-1] == "closed"
    assert all(f.shape == (512, 512, 3) for f in shown[:3])


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb (a virtual X display)")
def test_human_mode_opens_a_matplotlib_window_on_a_real_display(tmp_path):
    display = f":{90 + os.getpid() % 100}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)  # let the server come up
        code = (
            "import gymnasium, numpy as np, matplotlib, navdata\n"
            "import matplotlib.pyplot as plt\n"
            "env = gymnasium.make('navdata/Maze-v0', render_mode='human')\n"
            "env.reset(seed=0); env.step(np.array([1.0, 0.0], np.float32))\n"
            "print(matplotlib.get_backend(), len(plt.get_fignums()))\n"
            "env.close(); print(len(plt.get_fignums()))\n"
        )
        env = {**os.environ, "DISPLAY": display, "MPLBACKEND": ""}
        env.pop("MPLBACKEND")
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 0, out.stderr[-2000:]
        backend_line, after_close = out.stdout.split("\n")[:2]
        backend, windows = backend_line.split()
        if backend.lower() == "agg":
            pytest.skip("no interactive matplotlib backend (tkinter) in this Python")
        assert windows == "1" and after_close == "0"
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
