"""The shared contract (`navdata.spec`): the action mapping and the state layout are the
ones the simulator applies and writes."""

from __future__ import annotations

import numpy as np

from navdata.sim.core import BatchSim
from navdata.spec import (
    RobotConfig,
    SimConfig,
    StateLayout,
    action_to_command,
    command_to_action,
)
from navdata.worlds import generate, sample_tasks


def test_action_mapping_is_what_the_simulator_applies_and_round_trips():
    robot = RobotConfig()
    a = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.25], [0.5, -0.5]])
    cmd = action_to_command(a, robot)
    np.testing.assert_array_equal(cmd[:2], [[0.0, -robot.w_max], [robot.v_max, robot.w_max]])
    np.testing.assert_allclose(command_to_action(cmd, robot), a, atol=1e-15)
    world = generate("corridor", 0)
    tasks = sample_tasks(world, len(a), 0)
    sim = BatchSim(len(a))
    sim.reset(np.arange(len(a)), world, tasks.starts, tasks.goals)
    out = sim.step(a.astype(np.float32))
    np.testing.assert_array_equal(out.velocity, cmd)  # no acceleration limits by default


def test_state_layout_names_the_parts_the_simulator_writes():
    cfg = SimConfig()
    lay = cfg.state_layout
    assert lay == StateLayout(36) == StateLayout.for_width(40) and lay.dim == cfg.state_dim
    world = generate("house", 3)
    tasks = sample_tasks(world, 4, 1)
    sim = BatchSim(4)
    sim.reset(np.arange(4), world, tasks.starts, tasks.goals)
    state = sim.observe()["state"]
    np.testing.assert_array_equal(state[:, lay.prev_command], 0.0)
    d = np.hypot(*(tasks.goals - tasks.starts[:, :2]).T)
    np.testing.assert_allclose(state[:, lay.goal_distance], d, rtol=1e-6)
    assert state[:, lay.goal].shape == (4, 2) and state[:, lay.ranges].shape == (4, 36)
    out = sim.step(np.full((4, 2), 0.5, np.float32))
    np.testing.assert_array_equal(out.obs["state"][:, lay.prev_command],
                                  out.velocity.astype(np.float32))
