"""The pybullet backend: calibration, agreement with the kinematic backend, the contract.

Tolerances (stated in docs/physics.md): commanded vs achieved (v, ω) within 3 % in free
space at steady state; smooth action sequences stay within 6 cm and 0.1 rad of the
kinematic trajectory over 10 s; scans at the same pose agree within 1 cm for the median
beam and 2.5 cm at the 95th percentile (walls are 4 mm thick boxes there, lines here).
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

pytest.importorskip("pybullet")

from navdata.sim.backends import check_backend, make_sim  # noqa: E402
from navdata.sim.config import SimConfig  # noqa: E402
from navdata.sim.core import CAUSE_COLLISION, CAUSE_SUCCESS, CAUSE_TIMEOUT, BatchSim  # noqa: E402
from navdata.sim.physics import PybulletSim  # noqa: E402
from navdata.worlds import generate  # noqa: E402
from navdata.worlds.tasks import sample_tasks  # noqa: E402
from navdata.worlds.world import World  # noqa: E402


def box_world(half: float = 9.0, circles=()) -> World:
    h = half
    seg = [[-h, -h, h, -h], [h, -h, h, h], [h, h, -h, h], [-h, h, -h, -h]]
    cir = np.array(circles, float).reshape(-1, 3)
    return World("test", 0, "test/1", (-h, -h, h, h), np.array(seg, float), cir)


def drive(sim, world, actions, start=(0.0, 0.0, 0.0), goal=(8.5, 8.5)):
    """Step `actions` until the episode ends; the StepResults."""
    sim.reset([0], [world], np.array([start]), np.array([goal]))
    outs = []
    for a in actions:
        outs.append(sim.step(np.asarray(a, np.float32)[None]))
        if outs[-1].terminated[0] or outs[-1].truncated[0]:
            break
    return outs


@pytest.mark.parametrize("action", [(1.0, 0.0), (0.0, 0.0), (-0.6, 0.0), (1.0, 0.3),
                                    (0.0, 0.5), (-1.0, 1.0), (0.2, -0.2)])
def test_commanded_velocity_is_achieved_in_free_space(action):
    cfg = SimConfig()
    outs = drive(PybulletSim(1), box_world(), [action] * 10)
    p = np.array([o.pose[0] for o in outs[3:]])  # steady state: the last 7 control periods
    dth = np.diff(np.unwrap(p[:, 2]))
    chord = np.hypot(*np.diff(p[:, :2], axis=0).T)
    # arc length of each period from its chord: chord = 2 R sin(Δθ/2), arc = R Δθ
    safe = np.where(np.abs(dth) > 1e-6, np.abs(dth), 1.0)
    arc = np.where(np.abs(dth) > 1e-6, chord * safe / (2 * np.sin(safe / 2)), chord)
    v_cmd = (action[0] + 1) / 2 * cfg.robot.v_max
    w_cmd = action[1] * cfg.robot.w_max
    v = arc.sum() / (cfg.dt * len(arc))
    w = dth.sum() / (cfg.dt * len(dth))
    assert v == pytest.approx(v_cmd, rel=0.03, abs=2e-3)
    assert w == pytest.approx(w_cmd, rel=0.03, abs=5e-3)


def test_smooth_trajectories_agree_with_the_kinematic_backend():
    t = np.arange(20)
    acts = np.stack([np.sin(t / 3) * 0.8, np.cos(t / 4) * 0.6], 1)
    kin = np.array([o.pose[0] for o in drive(BatchSim(1), box_world(), acts)])
    phy = np.array([o.pose[0] for o in drive(PybulletSim(1), box_world(), acts)])
    assert np.hypot(*(kin[:, :2] - phy[:, :2]).T).max() < 0.06
    assert np.abs(np.angle(np.exp(1j * (kin[:, 2] - phy[:, 2])))).max() < 0.1


@pytest.mark.parametrize("obstacle", ["wall", "box"])
def test_both_backends_detect_driving_into_an_obstacle(obstacle):
    w = box_world(4.0) if obstacle == "wall" else box_world(6.0, circles=[(2.0, 0.0, 0.3)])
    steps = {}
    for name, sim in (("kinematic", BatchSim(1)), ("pybullet", PybulletSim(1))):
        outs = drive(sim, w, [(1.0, 0.0)] * 60, goal=(-3.0, 3.0))
        ended = [k for k, o in enumerate(outs) if o.terminated[0]]
        assert ended, f"{name}: never collided"
        assert outs[ended[0]].cause[0] == CAUSE_COLLISION
        assert outs[ended[0]].reward_terms["r_arrive"][0] == SimConfig().reward.r_fail
        steps[name] = ended[0]
        with pytest.raises(ValueError, match="has ended"):
            sim.step(np.zeros((1, 2), np.float32))
    assert abs(steps["kinematic"] - steps["pybullet"]) <= 1


def test_scans_agree_at_the_same_pose():
    w = generate("house", 3)
    tasks = sample_tasks(w, 16, seed=0)
    ids = np.arange(16)
    a = BatchSim(16).reset(ids, w, tasks.starts, tasks.goals)
    b = PybulletSim(16).reset(ids, w, tasks.starts, tasks.goals)
    d = np.abs(a["scan"] - b["scan"])
    assert np.median(d) < 0.01 and np.percentile(d, 95) < 0.025
    # the state is built the same way from the scan: goal features agree exactly
    np.testing.assert_allclose(a["state"][:, 36:38], b["state"][:, 36:38], atol=1e-5)


def test_reaches_a_goal_and_truncates_like_the_kinematic_backend():
    sim = PybulletSim(1, SimConfig(max_steps=30))
    outs = drive(sim, box_world(), [(1.0, 0.0)] * 30, goal=(1.0, 0.0))
    ends = [o for o in outs if o.terminated[0] or o.truncated[0]]
    assert ends[0].cause[0] == CAUSE_SUCCESS and not ends[0].truncated[0]
    sim2 = PybulletSim(1, SimConfig(max_steps=5))
    outs = drive(sim2, box_world(), [(-1.0, 1.0)] * 5)
    assert outs[-1].truncated[0] and not outs[-1].terminated[0]
    assert outs[-1].cause[0] == CAUSE_TIMEOUT
    for o in outs:
        total = sum(o.reward_terms[k] for k in o.reward_terms)
        np.testing.assert_allclose(o.reward, total)


def test_make_sim_and_backend_names():
    assert isinstance(make_sim(2, backend="pybullet"), PybulletSim)
    assert isinstance(make_sim(2), BatchSim)
    assert check_backend("default") == "kinematic"
    with pytest.raises(ValueError, match="unknown simulator backend 'gazebo'"):
        check_backend("gazebo")


def test_a_physics_blow_up_ends_the_episode_with_a_reason(monkeypatch):
    sim = PybulletSim(1)
    sim.reset([0], [box_world()], np.array([[0.0, 0.0, 0.0]]), np.array([[5.0, 5.0]]))
    monkeypatch.setattr(sim._envs[0], "pose", lambda: (math.nan, 0.0, 0.0))
    out = sim.step(np.zeros((1, 2), np.float32))
    assert out.terminated[0] and out.cause[0] == CAUSE_COLLISION
    assert "non-finite" in sim.errors[0]
    assert np.isfinite(out.pose).all()


def test_a_world_pybullet_cannot_build_is_a_clear_error(monkeypatch):
    sim = PybulletSim(1)

    def boom(*a, **k):
        raise sim._pb.error("createCollisionShape failed")

    monkeypatch.setattr(sim._pb, "createCollisionShape", boom)
    with pytest.raises(ValueError, match="pybullet cannot build world"):
        sim.reset([0], [box_world()], np.array([[0.0, 0.0, 0.0]]), np.array([[5.0, 5.0]]))


def test_missing_pybullet_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet", None)
    with pytest.raises(ImportError, match=r"navdata\[physics\]"):
        PybulletSim(1)


# --- everything above the sim takes backend="pybullet" -----------------------------------


def test_gym_env_on_pybullet_passes_the_env_checker():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import navdata.envs  # noqa: F401  (registers navdata/*-v0)

    env = gym.make("navdata/House-v0", backend="pybullet", config=SimConfig(max_steps=8))
    try:
        assert isinstance(env.unwrapped.sim, PybulletSim)
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=3)
        obs2, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert np.isfinite(reward) and obs2["state"].shape == obs["state"].shape
    finally:
        env.close()


def test_vector_env_on_pybullet_steps():
    from navdata.sim.env import NavVectorEnv

    env = NavVectorEnv(2, family="corridor", backend="pybullet",
                       config=SimConfig(max_steps=5))
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(6):  # past the step limit: NEXT_STEP autoreset
            obs, reward, terminated, truncated, _ = env.step(np.zeros((2, 2), np.float32))
        assert obs["state"].shape[0] == 2 and np.isfinite(reward).all()
    finally:
        env.close()


def test_env_bad_backend():
    from navdata.sim.env import NavEnv

    with pytest.raises(ValueError, match="unknown simulator backend 'mujoco'"):
        NavEnv(family="corridor", backend="mujoco")


def test_sim_and_expert_cli_take_the_backend(capsys):
    from navdata.cli import main

    assert main(["sim", "run", "--family", "corridor", "--envs", "2", "--max-steps", "5",
                 "--backend", "pybullet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["backend"] == "pybullet" and summary["episodes"] == 2
    assert main(["expert", "run", "--family", "corridor", "--max-steps", "5",
                 "--backend", "pybullet"]) in (0, 1)
    assert "(pybullet backend)" in capsys.readouterr().out
    for verb in (["sim", "run"], ["expert", "run"]):
        assert main([*verb, "--family", "corridor", "--backend", "ode"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("navdata: error:") and "unknown simulator backend" in err
