"""DWA: trajectory generator, clearance table, critics, window and recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navdata.experts import dwa
from navdata.sim.core import BatchSim
from navdata.worlds.world import World

CFG = dwa.DWAConfig()
B = 360
ANG = 2 * np.pi * np.arange(B) / B


def wall_scan(distance: float, range_max: float = 6.5) -> np.ndarray:
    """Exact scan (1, B) of an infinite wall x = distance in front of the robot."""
    with np.errstate(divide="ignore"):
        r = np.where(np.cos(ANG) > 1e-9, distance / np.cos(ANG), np.inf)
    return np.minimum(r, range_max)[None]


def straight_path(n: int = 2, heading: float = 0.0, length: float = 5.0) -> dwa.PathBatch:
    pb = dwa.PathBatch(n)
    t = np.linspace(0.0, length, int(length / 0.05) + 1)
    for i in range(n):
        pb.set(i, np.stack([t * math.cos(heading), t * math.sin(heading)], axis=1))
    return pb


def decide(scan: np.ndarray, paths: dwa.PathBatch, vel=(0.0, 0.0), **kw) -> dwa.DWADecision:
    n = scan.shape[0]
    return dwa.decide(CFG, np.zeros((n, 3)), np.tile(vel, (n, 1)), scan, paths,
                      np.zeros(n, np.int64), debug=True, **kw)


def index(v: float, w: float) -> int:
    lat = dwa.lattice(CFG)
    return int(np.argmin(np.abs(lat.v - v) + np.abs(lat.w - w)))


def test_lattice_window_sizes() -> None:
    lat = dwa.lattice(CFG)
    assert lat.v_levels[0] == 0.0 and lat.v_levels[-1] == pytest.approx(CFG.v_max)
    assert np.abs(lat.w_levels).max() <= CFG.w_max
    assert len(lat.v_levels) == CFG.vx_samples  # the v window spans [0, v_max]
    # the ω window (±acc_lim_w·period) holds vth_samples lattice levels
    inside = np.abs(lat.w_levels) <= CFG.acc_lim_w * CFG.control_period + 1e-9
    assert inside.sum() == CFG.vth_samples - (1 - CFG.vth_samples % 2)


def test_rollouts_match_the_simulator() -> None:
    world = World("custom", -1, "t", (-20.0, -20.0, 20.0, 20.0), np.zeros((0, 4)),
                  np.zeros((0, 3)))
    roll = dwa.rollouts(CFG)
    lat = dwa.lattice(CFG)
    ks = [index(0.22, 0.0), index(0.15, 1.2), index(0.1, -2.5)]
    sim = BatchSim(len(ks))
    sim.reset(np.arange(len(ks)), world, np.zeros((len(ks), 3)), np.full((len(ks), 2), 19.0))
    act = np.stack([2 * lat.v[ks] / 0.22 - 1, lat.w[ks] / 2.84], axis=1)
    for _ in range(round(CFG.sim_time / 0.5)):
        sim.step(act)
    np.testing.assert_allclose(sim.pose[:, :2], roll[ks, -1, :2], atol=1e-9)
    world_roll = dwa.rollouts_world(CFG, np.array([[1.0, 2.0, math.pi / 2]]))
    np.testing.assert_allclose(world_roll[0, :, -1, 0], 1.0 - roll[:, -1, 1], atol=1e-12)
    np.testing.assert_allclose(world_roll[0, :, -1, 1], 2.0 + roll[:, -1, 0], atol=1e-12)


def test_clearance_table_is_a_tight_lower_bound() -> None:
    table = dwa.clearance_table(CFG, B)
    roll = dwa.rollouts(CFG)[..., :2]
    roll = np.concatenate([np.zeros((roll.shape[0], 1, 2)), roll], axis=1)  # origin included
    rng = np.random.default_rng(0)
    for _ in range(300):
        b, k = int(rng.integers(B)), int(rng.integers(roll.shape[0]))
        r = rng.uniform(0.1, CFG.range_cut - 0.03)
        p = r * np.array([math.cos(ANG[b]), math.sin(ANG[b])])
        exact = np.linalg.norm(roll[k] - p, axis=1).min()
        est = table[b, int(r / CFG.range_bin), k] * 0.004
        assert est <= exact + 1e-12
        assert est >= min(exact, 1.0) - CFG.range_bin - 0.004 - 1e-9


def test_obstacle_critic_marks_trajectory_through_wall_illegal() -> None:
    d = decide(wall_scan(0.3), straight_path(1))
    total = d.scores["total"][0]
    assert math.isinf(total[index(0.22, 0.0)])  # straight into the wall at full speed
    assert d.scores["obstacle"][0, index(0.22, 0.0)] == 1.0
    assert np.isfinite(total[index(0.0, 0.0)])  # standing still / turning stays legal
    v, _ = d.command[0]
    assert v * CFG.sim_time < 0.3 - CFG.robot_radius  # it does not plan into the wall
    # with the wall far away the same candidate is legal
    far = decide(wall_scan(3.0), straight_path(1))
    assert np.isfinite(far.scores["total"][0, index(0.22, 0.0)])


def test_progress_critic_prefers_moving_toward_the_lookahead() -> None:
    free = np.full((1, B), 6.5)
    d = decide(free, straight_path(1))
    pr = d.scores["progress"][0]
    assert pr[index(0.22, 0.0)] < pr[index(0.1, 0.0)] < pr[index(0.0, 0.0)]
    assert d.command[0, 0] == pytest.approx(CFG.v_max) and abs(d.command[0, 1]) < 0.1
    left = decide(free, straight_path(1, heading=math.pi / 2))
    assert left.command[0, 1] > 0.5  # path to the left: turn left
    right = decide(free, straight_path(1, heading=-math.pi / 2))
    assert right.command[0, 1] < -0.5


def test_dynamic_window_limits_the_change_of_velocity() -> None:
    free = np.full((1, B), 6.5)
    d = decide(free, straight_path(1, heading=-math.pi / 2), vel=(0.22, 2.84))
    assert d.command[0, 1] >= 2.84 - CFG.acc_lim_w * CFG.control_period - 1e-9
    assert np.isinf(d.scores["total"][0, index(0.22, -2.5)])  # outside the window


def test_recovery_when_nothing_is_legal() -> None:
    boxed = np.full((1, B), CFG.robot_radius + 0.001)
    d = decide(boxed, straight_path(1, heading=math.pi / 2))
    assert d.recovery[0] and d.n_legal[0] == 0 and d.best[0] == -1
    assert d.command[0, 0] == 0.0 and d.command[0, 1] > 0  # rotate in place toward the path


def test_batch_rows_are_independent() -> None:
    scans = np.concatenate([wall_scan(0.3), np.full((1, B), 6.5)])
    both = decide(scans, straight_path(2))
    one = decide(scans[1:], straight_path(1))
    np.testing.assert_array_equal(both.command[1], one.command[0])
    assert both.command[0, 0] < both.command[1, 0]


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="scans"):
        dwa.decide(CFG, np.zeros((2, 3)), np.zeros((2, 2)), np.ones((3, B)), straight_path(2),
                   np.zeros(2, np.int64))
    with pytest.raises(ValueError, match="weights"):
        dwa.DWAConfig(weights=(1.0, 1.0))
    with pytest.raises(ValueError, match="sim_time"):
        dwa.DWAConfig(sim_time=0.0)
    with pytest.raises(ValueError, match="at least one point"):
        dwa.PathBatch(1).set(0, np.zeros((0, 2)))
