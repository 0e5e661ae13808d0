"""Reward terms on constructed situations, the state layout, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.sim.config import LidarConfig, SimConfig
from navdata.sim.core import CAUSE_COLLISION, CAUSE_SUCCESS, BatchSim, build_state, reward_terms

FAR = np.array([[90.0, 90.0]])


def _one(world, start, goal=FAR, config=None):
    sim = BatchSim(1, config)
    obs = sim.reset([0], world, np.array([start], float), np.asarray(goal, float))
    return sim, obs


def test_r_distance_is_weighted_progress(box_world):
    sim, _ = _one(box_world(100, 100), [10.0, 10.0, 0.0], goal=[[20.0, 10.0]])
    out = sim.step(np.array([[1.0, 0.0]]))
    assert out.reward_terms["r_distance"][0] == pytest.approx(20.0 * 0.11)
    sim.step(np.array([[-1.0, 1.0]]))  # turn 2 x 1.42 rad away, then drive: distance grows
    sim.step(np.array([[-1.0, 1.0]]))
    out = sim.step(np.array([[1.0, 0.0]]))
    assert out.reward_terms["r_distance"][0] < 0


@pytest.mark.parametrize("wall_dist, expected", [(1.0, 0.0), (0.35, -1.0), (0.41, 0.0),
                                                 (0.25, -1.0), (0.18, -2.0), (0.199, -2.0)])
def test_r_collision_three_cases(box_world, wall_dist, expected):
    # spin in place at a distance from the wall x = 0; min(scan) = wall_dist
    sim, obs = _one(box_world(100, 100), [wall_dist, 50.0, 0.0])
    assert obs["scan"].min() == pytest.approx(wall_dist, abs=1e-6)
    out = sim.step(np.array([[-1.0, 0.0]]))
    assert out.reward_terms["r_collision"][0] == expected


def test_r_collision_boundaries_exact():
    # d_threshold 0.25: boundaries 0.25 and 0.5 are exact in float32; both are inclusive
    from navdata.sim.config import RewardConfig

    cfg = SimConfig(reward=RewardConfig(d_threshold=0.25))
    mins = [0.125, 0.25, 0.375, 0.5, 0.625]
    t = reward_terms(np.zeros(5), np.zeros(5), np.array(mins, np.float32), np.full((5, 2), 0.2),
                     np.zeros(5, np.int8), cfg)
    np.testing.assert_array_equal(t["r_collision"], [-2.0, -2.0, -1.0, -1.0, 0.0])


@pytest.mark.parametrize("a, expected", [((1.0, 0.0), 0.0), ((-1.0, 0.0), -4.0),
                                         ((1.0, 0.5), -1.0), ((-1.0, -0.5), -5.0),
                                         ((-0.09, 0.1), 0.0), ((-0.1, 0.1), -4.0)])
def test_r_velocity_uses_commanded_velocity(box_world, a, expected):
    # a0 = -0.1 -> v = 0.099 < 0.1 m/s; a0 = -0.09 -> v = 0.1001; a1 = 0.1 -> ω = 0.284
    sim, _ = _one(box_world(100, 100), [50.0, 50.0, 0.0])
    out = sim.step(np.array([a]))
    v = (a[0] + 1) / 2 * 0.22
    w = a[1] * 2.84
    manual = (-4.0 if v < 0.1 else 0.0) + (-1.0 if abs(w) > 0.5 else 0.0)
    assert out.reward_terms["r_velocity"][0] == manual == expected


def test_reward_is_sum_of_terms_and_arrive_cases():
    cfg = SimConfig()
    cause = np.array([0, CAUSE_SUCCESS, CAUSE_COLLISION], np.int8)
    t = reward_terms(np.array([1.0, 0.1, 2.0]), np.array([1.1, 0.2, 2.0]),
                     np.full(3, 3.0, np.float32), np.array([[0.2, 0.0]] * 3), cause, cfg)
    np.testing.assert_array_equal(t["r_arrive"], [0.0, 100.0, -100.0])


def test_state_layout_min_pool_sectors(box_world):
    scan = np.full((1, 360), 5.0, np.float32)
    scan[0, 355] = 1.0  # -5° belongs to sector 0 (centred on 0°: [-5°, 5°))
    scan[0, 5] = 2.0  # +5° belongs to sector 1
    scan[0, 14] = 3.0  # 14° -> sector 1 ([5°, 15°))
    scan[0, 15] = 0.5  # 15° -> sector 2
    st = build_state(scan, np.zeros((1, 3)), np.array([[1.0, 0.0]]), np.array([[0.1, -0.2]]), 36)
    assert st.shape == (1, 40) and st.dtype == np.float32
    assert st[0, 0] == 1.0 and st[0, 1] == 2.0 and st[0, 2] == 0.5 and st[0, 3] == 5.0
    np.testing.assert_allclose(st[0, 36:], [1.0, 0.0, 0.1, -0.2], rtol=1e-6)


def test_simulator_state_equals_build_state(soup_world, free_poses):
    world = soup_world(3)
    poses = free_poses(world, 64, 3)
    goals = free_poses(world, 64, 4)[:, :2]
    sim = BatchSim(64)
    sim.reset(np.arange(64), world, poses, goals)
    out = sim.step(np.random.default_rng(0).uniform(-1, 1, (64, 2)))
    ref = build_state(out.obs["scan"], out.pose, out.goal, out.velocity, 36)
    np.testing.assert_array_equal(out.obs["state"], ref)


@pytest.mark.parametrize("goal, bearing", [((0.0, 1.0), np.pi / 2), ((0.0, -1.0), -np.pi / 2),
                                           ((-1.0, 0.0), np.pi), ((1.0, 1.0), np.pi / 4)])
def test_goal_bearing_ccw_positive(goal, bearing):
    st = build_state(np.ones((1, 36), np.float32), np.array([[0.0, 0.0, 0.0]]),
                     np.array([goal]), np.zeros((1, 2)), 36)
    assert st[0, 37] == pytest.approx(bearing, abs=1e-6)
    # with the robot turned by +90°, a goal on the world's +y axis is straight ahead
    st = build_state(np.ones((1, 36), np.float32), np.array([[0.0, 0.0, np.pi / 2]]),
                     np.array([[0.0, 2.0]]), np.zeros((1, 2)), 36)
    assert st[0, 37] == pytest.approx(0.0, abs=1e-6) and st[0, 36] == pytest.approx(2.0)


def test_state_after_reset_and_step(box_world):
    sim, obs = _one(box_world(100, 100), [50.0, 50.0, 0.0], goal=[[50.0, 53.0]])
    st = obs["state"][0]
    assert st[36] == pytest.approx(3.0) and st[37] == pytest.approx(np.pi / 2)
    np.testing.assert_array_equal(st[38:], [0.0, 0.0])
    np.testing.assert_array_equal(st[:36], np.full(36, 6.5, np.float32))
    out = sim.step(np.array([[0.0, 0.5]]))
    np.testing.assert_allclose(out.obs["state"][0, 38:], [0.11, 1.42], rtol=1e-6)
    cfg = SimConfig(lidar=LidarConfig(beams=72, state_beams=36))
    sim, obs = _one(box_world(100, 100), [50.0, 50.0, 0.0], config=cfg)
    assert obs["scan"].shape == (1, 72) and obs["state"].shape == (1, 40)


@pytest.mark.parametrize("actions, match", [
    (np.array([[np.nan, 0.0]]), "NaN"),
    (np.array([[0.0, np.inf]]), "NaN or Inf"),
    (np.array([[1.5, 0.0]]), "outside"),
    (np.array([[0.0, -1.01]]), "outside"),
    (np.zeros((2, 2)), "shape"),
    (np.zeros(2), "shape"),
    (np.array([["a", "b"]]), "non-numeric"),
])
def test_bad_actions_raise(box_world, actions, match):
    sim, _ = _one(box_world(), [5.0, 4.0, 0.0])
    with pytest.raises(ValueError, match=match):
        sim.step(actions)


def test_action_within_tolerance_accepted(box_world):
    sim, _ = _one(box_world(), [5.0, 4.0, 0.0])
    out = sim.step(np.array([[1.0 + 5e-7, -1.0 - 5e-7]]))
    np.testing.assert_allclose(out.velocity[0], [0.22, -2.84])


def test_bad_reset_input(box_world):
    sim = BatchSim(2)
    w, s, g = box_world(), np.array([[5.0, 4.0, 0.0]]), np.array([[6.0, 4.0]])
    with pytest.raises(ValueError, match="env_ids must be in"):
        sim.reset([2], w, s, g)
    with pytest.raises(ValueError, match="starts must have shape"):
        sim.reset([0], w, s[:, :2], g)
    with pytest.raises(ValueError, match="goals must have shape"):
        sim.reset([0], w, s, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        sim.reset([0], w, np.array([[np.nan, 4.0, 0.0]]), g)
    with pytest.raises(ValueError, match="duplicates"):
        sim.reset([0, 0], w, np.repeat(s, 2, 0), np.repeat(g, 2, 0))
    with pytest.raises(ValueError, match="World objects"):
        sim.reset([0], ["not a world"], s, g)
    with pytest.raises(ValueError, match="never reset"):
        sim.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="n_envs"):
        BatchSim(0)


def test_simulator_reward_equals_reward_terms(soup_world, free_poses):
    world = soup_world(5)
    n = 64
    sim = BatchSim(n)
    sim.reset(np.arange(n), world, free_poses(world, n, 5), free_poses(world, n, 6)[:, :2])
    rng = np.random.default_rng(1)
    active = np.ones(n, bool)
    cfg = SimConfig()
    for _ in range(6):
        prev = np.hypot(*(sim.goal - sim.pose[:, :2]).T)
        a = rng.uniform(-1, 1, (n, 2))
        out = sim.step(a, active=active)
        cmd = np.c_[(a[:, 0].astype(np.float32).astype(np.float64) + 1) / 2 * 0.22,
                    a[:, 1].astype(np.float32).astype(np.float64) * 2.84]
        ref = reward_terms(np.hypot(*(out.goal - out.pose[:, :2]).T), prev,
                           out.obs["scan"].min(axis=1), cmd, out.cause, cfg)
        for k, v in ref.items():
            np.testing.assert_allclose(out.reward_terms[k][active], v[active], atol=1e-9)
            assert (out.reward_terms[k][~active] == 0).all()
        np.testing.assert_allclose(out.reward, sum(out.reward_terms.values()))
        active &= ~(out.terminated | out.truncated)
