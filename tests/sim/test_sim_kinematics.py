"""Kinematics against closed form, collision, goal and step-limit termination."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.sim.config import RobotConfig, SimConfig
from navdata.sim.core import CAUSE_COLLISION, CAUSE_RUNNING, CAUSE_SUCCESS, CAUSE_TIMEOUT, BatchSim

FAR = np.array([[90.0, 90.0]])  # a goal nobody reaches


def _sim(world, start, goal=FAR, **cfg):
    sim = BatchSim(1, SimConfig(**cfg))
    sim.reset([0], world, np.array([start], float), np.asarray(goal, float))
    return sim


def test_straight_line(box_world):
    sim = _sim(box_world(100, 100), [10.0, 10.0, 0.3])
    for _ in range(4):
        out = sim.step(np.array([[1.0, 0.0]]))
    d = 4 * 0.22 * 0.5
    np.testing.assert_allclose(out.pose[0], [10 + d * np.cos(0.3), 10 + d * np.sin(0.3), 0.3],
                               atol=1e-12)
    np.testing.assert_allclose(out.velocity[0], [0.22, 0.0])
    assert out.steps[0] == 4 and out.cause[0] == CAUSE_RUNNING


def test_in_place_rotation_wraps_heading(box_world):
    sim = _sim(box_world(100, 100), [10.0, 10.0, 3.0])
    out = sim.step(np.array([[-1.0, 0.5]]))  # v = 0, ω = 1.42 rad/s
    np.testing.assert_allclose(out.pose[0, :2], [10.0, 10.0], atol=1e-12)
    expected = (3.0 + 0.71 + np.pi) % (2 * np.pi) - np.pi
    assert out.pose[0, 2] == pytest.approx(expected)
    assert -np.pi < out.pose[0, 2] <= np.pi


def test_arc_closed_form(box_world):
    sim = _sim(box_world(100, 100), [50.0, 50.0, 0.0])
    a = np.array([[0.0, -0.25]])  # v = 0.11, ω = -0.71
    for _ in range(3):
        out = sim.step(a)
    v, w, t = 0.11, -0.71, 1.5
    r = v / w  # signed radius; the centre is at (0, r) from the start
    x, y = 50 + r * np.sin(w * t), 50 + r - r * np.cos(w * t)
    np.testing.assert_allclose(out.pose[0], [x, y, w * t], atol=1e-12)


def test_acceleration_limits_ramp(box_world):
    robot = RobotConfig(acc_lim_v=0.1, acc_lim_w=1.0)
    sim = _sim(box_world(100, 100), [50.0, 50.0, 0.0], robot=robot)
    out = sim.step(np.array([[1.0, 1.0]]))
    np.testing.assert_allclose(out.velocity[0], [0.05, 0.5])  # acc·dt, below the command
    # v and ω ramp by acc·h per sub-step (h = 0.05 s); integrate the arcs in closed form
    x, y, th, h = 50.0, 50.0, 0.0, 0.05
    for k in range(1, 11):
        v, w = 0.005 * k, 0.05 * k
        x, y = x + v / w * (np.sin(th + w * h) - np.sin(th)), y - v / w * (
            np.cos(th + w * h) - np.cos(th))
        th += w * h
    np.testing.assert_allclose(out.pose[0], [x, y, th], atol=1e-12)
    out = sim.step(np.array([[1.0, 1.0]]))
    np.testing.assert_allclose(out.velocity[0], [0.1, 1.0])


def test_drive_into_wall_collides_and_stays_outside(box_world):
    world = box_world(10, 8)
    sim = _sim(world, [9.0, 4.0, 0.0])
    for _ in range(30):
        out = sim.step(np.array([[1.0, 0.0]]))
        if out.terminated[0]:
            break
    assert out.cause[0] == CAUSE_COLLISION and out.terminated[0] and not out.truncated[0]
    assert out.reward_terms["r_arrive"][0] == -100.0
    x = out.pose[0, 0]
    assert 10.0 - 0.105 - 0.011 - 1e-9 <= x <= 10.0 - 0.105  # last collision-free sub-step
    assert out.clearance[0] >= 0.0
    with pytest.raises(ValueError, match="has ended"):
        sim.step(np.array([[1.0, 0.0]]))


def test_no_tunnelling_through_thin_walls(box_world):
    """Many robots driven at a zero-thickness wall at random angles: none passes it."""
    rng = np.random.default_rng(0)
    n = 200
    world = box_world(20, 20)
    wall = np.array([[10.0, 2.0, 10.0, 18.0]])
    from navdata.worlds.world import World

    world = World("custom", -1, "t", world.bounds, np.concatenate([world.segments, wall]),
                  world.circles)
    starts = np.c_[rng.uniform(9.0, 9.85, n), rng.uniform(5, 15, n), rng.uniform(-1.2, 1.2, n)]
    sim = BatchSim(n, SimConfig(robot=RobotConfig(v_max=0.5)))
    sim.reset(np.arange(n), world, starts, np.repeat(FAR, n, 0))
    active = np.ones(n, bool)
    for _ in range(40):
        out = sim.step(np.c_[np.ones(n), rng.uniform(-0.05, 0.05, n)], active=active)
        assert (out.pose[:, 0] <= 10.0 - 0.105 + 1e-9).all()
        active &= ~out.terminated
    assert not active.any()  # every robot hit the wall


def test_goal_reached_stops_at_first_substep_within_tolerance(box_world):
    sim = _sim(box_world(100, 100), [10.0, 10.0, 0.0], goal=[[10.5, 10.0]])
    out = sim.step(np.array([[1.0, 0.0]]))
    assert out.cause[0] == CAUSE_RUNNING
    np.testing.assert_allclose(out.pose[0, 0], 10.11)
    out = sim.step(np.array([[1.0, 0.0]]))
    assert out.cause[0] == CAUSE_RUNNING  # 10.22: still 0.28 m away
    out = sim.step(np.array([[1.0, 0.0]]))
    assert out.cause[0] == CAUSE_SUCCESS and out.terminated[0]
    assert out.pose[0, 0] == pytest.approx(10.0 + 0.011 * 28)  # 10.308 >= 10.5 - 0.2
    assert out.reward_terms["r_arrive"][0] == 100.0


def test_step_limit_truncates_not_terminates(box_world):
    sim = _sim(box_world(100, 100), [10.0, 10.0, 0.0], max_steps=5)
    for k in range(5):
        out = sim.step(np.array([[-1.0, 1.0]]))  # spin in place
        assert out.truncated[0] == (k == 4)
        assert not out.terminated[0]
    assert out.cause[0] == CAUSE_TIMEOUT and out.steps[0] == 5
    assert out.reward_terms["r_arrive"][0] == 0.0


def test_start_inside_geometry_is_rejected(box_world):
    sim = BatchSim(1)
    with pytest.raises(ValueError, match="overlaps the world's geometry"):
        sim.reset([0], box_world(), np.array([[0.05, 4.0, 0.0]]), np.array([[5.0, 5.0]]))


def test_inactive_envs_do_not_move(box_world):
    world = box_world(100, 100)
    sim = BatchSim(2)
    sim.reset([0, 1], world, np.array([[10.0, 10.0, 0.0], [20.0, 20.0, 0.0]]), np.repeat(FAR, 2, 0))
    obs0 = sim.observe()
    out = sim.step(np.ones((2, 2)), active=np.array([True, False]))
    np.testing.assert_array_equal(out.pose[1], [20.0, 20.0, 0.0])
    np.testing.assert_array_equal(out.obs["state"][1], obs0["state"][1])
    assert out.reward[1] == 0.0 and out.steps[1] == 0 and out.steps[0] == 1
