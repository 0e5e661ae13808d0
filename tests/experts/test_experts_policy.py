"""ExpertPolicy: protocol, determinism, bad input, and the small-scale quality bar."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from navdata.experts.astar import shortest_path_length
from navdata.experts.policy import ExpertPolicy
from navdata.experts.rollout import Episode, family_episodes, run_episodes, summarize
from navdata.policy import Policy, check_actions
from navdata.sim.core import BatchSim
from navdata.worlds import FAMILIES, generate, sample_tasks
from navdata.worlds.world import World


def drive(world: World, n: int, steps: int, seed: int = 3) -> tuple[str, np.ndarray]:
    """Drive n tasks for `steps` steps; return a digest of all actions and the last ones."""
    tasks = sample_tasks(world, n, seed)
    sim = BatchSim(n)
    pol = ExpertPolicy(n)
    sim.reset(np.arange(n), world, tasks.starts, tasks.goals)
    pol.reset(np.arange(n), worlds=[world] * n, goals=tasks.goals)
    h = hashlib.sha256()
    active = np.ones(n, bool)
    a = np.zeros((n, 2), np.float32)
    for _ in range(steps):
        obs = sim.observe()
        obs["pose"], obs["goal"] = np.array(sim.pose), np.array(sim.goal)
        a = pol.act(obs)
        assert a.dtype == np.float32 and a.shape == (n, 2)
        check_actions(a, n)
        h.update(a.tobytes())
        out = sim.step(a, active)
        active &= ~(out.terminated | out.truncated)
        if not active.any():
            break
    return h.hexdigest(), a


def test_policy_protocol_and_determinism() -> None:
    pol = ExpertPolicy(2)
    assert isinstance(pol, Policy) and pol.privileged
    world = generate("house", 11)
    d1, a1 = drive(world, 3, 40)
    d2, a2 = drive(world, 3, 40)
    assert d1 == d2
    assert np.abs(a1).max() <= 1.0


def test_policy_bad_input() -> None:
    pol = ExpertPolicy(2)
    obs = {"state": np.zeros((2, 40), np.float32), "scan": np.ones((2, 360), np.float32),
           "pose": np.zeros((2, 3)), "goal": np.ones((2, 2))}
    with pytest.raises(ValueError, match="before every env was reset"):
        pol.act(obs)
    with pytest.raises(ValueError, match="World"):
        pol.reset(np.array([0, 1]))
    with pytest.raises(ValueError, match="env_ids"):
        pol.reset(np.array([5]), worlds=[generate("maze", 1)])
    pol.reset(np.array([0, 1]), worlds=[generate("maze", 1)] * 2)
    with pytest.raises(ValueError, match="finite .N, 2. goals"):
        pol.act({k: v for k, v in obs.items() if k != "goal"})
    pol.reset(np.array([0, 1]), worlds=[generate("maze", 1)] * 2, goals=np.ones((2, 2)))
    with pytest.raises(ValueError, match="pose"):
        pol.act({k: v for k, v in obs.items() if k != "pose"})
    with pytest.raises(ValueError, match="shape"):
        pol.act({**obs, "pose": np.zeros((3, 3))})


def test_unreachable_goal_is_counted_not_raised() -> None:
    walls = [[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0], [2, 0, 2, 4]]
    world = World("custom", -1, "t", (0.0, 0.0, 4.0, 4.0), np.array(walls, float),
                  np.zeros((0, 3)))
    ep = Episode(world, np.array([1.0, 1.0, 0.0]), np.array([3.0, 3.0]))
    from navdata.sim.config import SimConfig

    pol = ExpertPolicy(1, SimConfig(max_steps=30))
    (out,) = run_episodes([ep], n_envs=1, policy=pol)
    assert out.cause in (2, 3) and out.plan_failures >= 1  # bounded: ends by the step limit
    assert out.steps <= 30


def test_small_scale_quality_bar() -> None:
    """10 train-split tasks per family: all must succeed, none may collide."""
    for fam in FAMILIES:
        eps = family_episodes(fam, 10, first_seed=100)
        outs = run_episodes(eps, n_envs=10)
        shortest = [shortest_path_length(e.world, e.start[:2], e.goal) for e in eps]
        q = summarize(outs, shortest)
        assert q.collision == 0.0, (fam, [o.cause_name for o in outs])
        assert q.success == 1.0, (fam, [o.cause_name for o in outs])
        assert 0.8 < q.spl <= 1.0 and q.spl_ci95[0] <= q.spl <= q.spl_ci95[1]


def test_replans_when_the_robot_strays_from_its_path() -> None:
    world = generate("office", 7)
    tasks = sample_tasks(world, 2, 7)
    sim = BatchSim(1)
    pol = ExpertPolicy(1)
    sim.reset(np.array([0]), world, tasks.starts[:1], tasks.goals[:1])
    pol.reset(np.array([0]), worlds=[world], goals=tasks.goals[:1])

    def act() -> np.ndarray:
        obs = sim.observe()
        obs["pose"], obs["goal"] = np.array(sim.pose), np.array(sim.goal)
        return pol.act(obs)

    act()
    first = pol.path(0)
    assert pol.replans[0] == 0
    # teleport the robot (a new start the policy is not told about): far from its path
    sim.reset(np.array([0]), world, tasks.starts[1:], tasks.goals[:1])
    act()
    assert pol.replans[0] == 1
    act()  # the replan happens at this step, from the new pose
    np.testing.assert_allclose(pol.path(0)[0], tasks.starts[1, :2])
    assert not np.array_equal(pol.path(0)[0], first[0])


def test_expert_config_round_trips_through_json() -> None:
    import json

    from navdata.experts.policy import ExpertConfig

    cfg = ExpertPolicy(1).config
    again = ExpertConfig(**json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and ExpertConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown config keys"):
        ExpertConfig.from_dict({"planner": {"resolution": 0.1, "bogus": 1}})
