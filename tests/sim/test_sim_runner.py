"""The batched episode runner: refills, ends, limits, stops, errors, hooks."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.policies import GoalSeekerPolicy
from navdata.sim.config import CAUSE_RUNNING, CAUSE_TIMEOUT, SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.runner import (
    ActionError,
    EpisodeEnds,
    EpisodeList,
    EpisodeRunner,
    EpisodeStats,
    RunnerHooks,
    StepLog,
)
from navdata.worlds.world import World


def make_box_world() -> World:
    segs = np.array([[0, 0, 10, 0], [10, 0, 10, 8], [10, 8, 0, 8], [0, 8, 0, 0]], float)
    return World("custom", -1, "test", (0, 0, 10, 8), segs, np.zeros((0, 3)))


def _source(k: int, max_steps=None) -> EpisodeList:
    w = make_box_world()
    rng = np.random.default_rng(0)
    starts = np.c_[rng.uniform(1, 3, k), rng.uniform(1, 7, k), rng.uniform(-3, 3, k)]
    goals = np.c_[rng.uniform(6, 9, k), rng.uniform(1, 7, k)]
    return EpisodeList(np.arange(k) + 100, [w] * k, starts, goals, max_steps=max_steps)


def _run(n: int, k: int, **kw):
    ends, stats = EpisodeEnds(), EpisodeStats(n)
    runner = EpisodeRunner(BatchSim(n, SimConfig(max_steps=60)), GoalSeekerPolicy(), _source(k),
                           [stats, ends], **kw)
    runner.run()
    return runner, ends.arrays()


def test_every_episode_ends_once_and_batch_size_does_not_matter():
    _, a = _run(3, 8)
    _, b = _run(8, 8)
    assert sorted(a["key"].tolist()) == list(range(100, 108))
    for arr in (a, b):
        order = np.argsort(arr["key"])
        arr.update({k: v[order] for k, v in arr.items()})
    np.testing.assert_array_equal(a["cause"], b["cause"])
    np.testing.assert_array_equal(a["steps"], b["steps"])
    assert (a["cause"] != CAUSE_RUNNING).all()


def test_per_episode_step_limit_is_a_timeout_and_truncation():
    log = StepLog(lambda s: {"trunc": s.truncated, "cause": s.cause})
    ends = EpisodeEnds()
    src = _source(4, max_steps=np.array([2, 3, 4, 5]))
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=60)), GoalSeekerPolicy(), src,
                           [log, ends])
    runner.run()
    e = ends.arrays()
    assert dict(zip(e["key"].tolist(), e["steps"].tolist(), strict=True)) == {
        100: 2, 101: 3, 102: 4, 103: 5}
    assert (e["cause"] == CAUSE_TIMEOUT).all()
    rows = log.sorted()
    assert rows["trunc"].sum() == 4 and (rows["cause"][rows["trunc"]] == CAUSE_TIMEOUT).all()
    assert runner.env_steps == 14 and runner.done


def test_run_in_chunks_equals_one_run():
    full = EpisodeRunner(BatchSim(3, SimConfig(max_steps=60)), GoalSeekerPolicy(), _source(7),
                         [ends_a := EpisodeEnds()])
    full.run()
    part = EpisodeRunner(BatchSim(3, SimConfig(max_steps=60)), GoalSeekerPolicy(), _source(7),
                         [ends_b := EpisodeEnds()])
    while not part.done:
        assert part.run(max_steps=5) <= 5
    for key in ("key", "cause", "steps"):
        np.testing.assert_array_equal(ends_a.arrays()[key], ends_b.arrays()[key])
    assert full.env_steps == part.env_steps


class _Privileged:
    privileged = True

    def __init__(self) -> None:
        self.seen, self.worlds = [], 0

    def reset(self, env_ids, *, worlds=None, goals=None):
        assert worlds is not None and goals.shape == (len(env_ids), 2)
        self.worlds += len(worlds)

    def act(self, obs):
        self.seen.append(sorted(obs))
        return np.zeros((obs["pose"].shape[0], 2), np.float32)


def test_privileged_policy_gets_pose_goal_and_worlds():
    pol = _Privileged()
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=3)), pol, _source(3))
    runner.run()
    assert pol.worlds == 3 and pol.seen[0] == ["goal", "pose", "scan", "state"]


class _Recorder(RunnerHooks):
    def __init__(self) -> None:
        self.stopped, self.unrun = [], []

    def on_end(self, runner, envs, step, reason):
        if step is None:
            self.stopped += [(int(runner.keys[i]), reason) for i in envs]

    def on_unrun(self, runner, batch, reason):
        self.unrun += [(int(k), reason) for k in batch.keys]


class _Flaky:
    privileged = False

    def __init__(self, bad_call: int, kind: str) -> None:
        self.calls, self.bad_call, self.kind = 0, bad_call, kind

    def reset(self, env_ids, **_):
        return None

    def act(self, obs):
        self.calls += 1
        n = obs["state"].shape[0]
        if self.calls == self.bad_call:
            if self.kind == "raise":
                raise RuntimeError("boom")
            return np.full((n, 2), np.nan)
        return np.zeros((n, 2), np.float32)


def test_policy_error_propagates_without_handler():
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=20)), _Flaky(3, "raise"), _source(4))
    with pytest.raises(RuntimeError, match="boom"):
        runner.run()
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=20)), _Flaky(3, "nan"), _source(4))
    with pytest.raises(ActionError, match="NaN"):
        runner.run()


def test_handler_stops_running_episodes_and_can_drop_the_rest():
    errors = []

    def handler(runner, e):
        errors.append(e)
        runner.stop(np.flatnonzero(runner.active), f"failed: {e}")
        runner.drop_pending("not run")

    rec = _Recorder()
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=20)), _Flaky(3, "nan"), _source(5),
                           [rec], on_error=handler)
    runner.run()
    assert len(errors) == 1 and isinstance(errors[0], ActionError)
    assert [k for k, _ in rec.stopped] == [100, 101]
    assert rec.stopped[0][1].startswith("failed: policy returned NaN")
    assert rec.unrun == [(102, "not run"), (103, "not run"), (104, "not run")]
    assert runner.done and runner.env_steps == 4


def test_handler_that_does_nothing_still_progresses():
    rec = _Recorder()
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=20)), _Flaky(1, "raise"), _source(3),
                           [rec], on_error=lambda r, e: None)
    runner.run()
    assert [r for _, r in rec.stopped] == ["boom", "boom"]  # stopped by the runner itself
    assert runner.done


def test_action_filter_and_stop_from_a_hook():
    class StopAt2(RunnerHooks):
        def on_step(self, runner, step):
            runner.stop(np.flatnonzero(runner.active & (runner.sim.steps >= 2)), "enough")

    log = StepLog(lambda s: {"a": s.actions, "raw": s.policy_actions})
    rec = _Recorder()
    runner = EpisodeRunner(BatchSim(3, SimConfig(max_steps=60)), GoalSeekerPolicy(), _source(4),
                           [log, StopAt2(), rec],
                           action_filter=lambda r, a: np.clip(a * 0.5, -1, 1))
    runner.run()
    rows = log.sorted()
    np.testing.assert_allclose(rows["a"], rows["raw"] * 0.5)
    assert sorted(k for k, _ in rec.stopped) == [100, 101, 102, 103]
    assert (np.bincount(rows["key"] - 100) == 2).all()


def test_episode_list_checks_and_worlds_callable():
    w = make_box_world()
    src = EpisodeList([5, 6], lambda k: w, np.zeros((2, 3)), np.ones((2, 2)))
    b = src.take(5)
    assert b.keys.tolist() == [5, 6] and b.worlds == [w, w] and src.take(1) is None
    assert src.remaining == 0


def test_state_beams_is_honoured_end_to_end(tmp_path):
    """K = 18 state sectors: sim state, gymnasium space, goal-seeker and dataset schema."""
    import dataclasses

    from navdata.dataset import format as fmt
    from navdata.dataset.presets import get_preset
    from navdata.dataset.rollout import run_episodes
    from navdata.sim.config import LidarConfig
    from navdata.sim.core import build_state
    from navdata.sim.env import observation_space

    cfg = SimConfig(lidar=LidarConfig(state_beams=18), max_steps=30)
    assert cfg.state_dim == 22 and SimConfig().state_dim == 40
    log = StepLog(lambda s: {"next_state": s.result.obs["state"], "scan": s.result.obs["scan"],
                             "pose": s.result.pose, "goal": s.result.goal,
                             "vel": s.result.velocity})
    EpisodeRunner(BatchSim(2, cfg), GoalSeekerPolicy(), _source(2), [log]).run()
    r = log.stacked()
    assert r["next_state"].shape[1] == 22
    np.testing.assert_array_equal(
        r["next_state"], build_state(r["scan"], r["pose"], r["goal"], r["vel"], 18))
    assert observation_space(cfg)["state"].shape == (22,)
    assert observation_space(cfg)["state"].contains(r["next_state"][0])

    preset = dataclasses.replace(get_preset("smoke-v1"), sim=dataclasses.replace(
        get_preset("smoke-v1").sim, lidar=LidarConfig(state_beams=18)))
    frames, episodes = run_episodes(preset, range(3))
    state = fmt.to_numpy(frames.column("observation.state"))
    assert state.shape[1] == 22
    np.testing.assert_array_equal(fmt.to_numpy(frames.column("observation.goal_polar")),
                                  state[:, 18:20])
    feats = fmt.frame_features(360, 18)
    assert feats["observation.state"].shape == (22,)
    assert feats["observation.state"].names[17:19] == ("range_17_m", "goal_distance_m")
    assert fmt.Info(features=feats).state_beams == 18


def test_cycling_list_is_endless_with_running_keys():
    w = make_box_world()
    src = EpisodeList([7, 8, 9], [w] * 3, np.full((3, 3), 2.0), np.arange(6.0).reshape(3, 2),
                      cycle=True)
    a, b = src.take(2), src.take(4)
    assert a.keys.tolist() == [0, 1] and b.keys.tolist() == [2, 3, 4, 5]
    assert b.goals[:, 0].tolist() == [4.0, 0.0, 2.0, 4.0] and src.remaining is None
    runner = EpisodeRunner(BatchSim(2, SimConfig(max_steps=5)), GoalSeekerPolicy(), src)
    assert runner.run(max_steps=12) == 12
    with pytest.raises(ValueError, match="finite"):
        runner.drop_pending("x")


def test_the_pybullet_backend_runs_under_the_runner():
    pytest.importorskip("pybullet")
    from navdata.sim.backends import make_sim

    ends, stats = EpisodeEnds(), EpisodeStats(2)
    sim = make_sim(2, SimConfig(max_steps=15), backend="pybullet")
    runner = EpisodeRunner(sim, GoalSeekerPolicy(), _source(3), [stats, ends])
    runner.run()
    e = ends.arrays()
    assert sorted(e["key"].tolist()) == [100, 101, 102] and runner.done
    assert (e["cause"] != CAUSE_RUNNING).all() and (stats.path_length[:2] > 0).all()
