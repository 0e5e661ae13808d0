"""End-to-end evaluation on a tiny suite: each submission kind, failures, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.mlp import load_weights_policy, random_mlp_weights, save_mlp
from navdata.eval.sandbox import SandboxConfig
from navdata.eval.submission import load_submission
from navdata.policies import GoalSeekerPolicy

GOAL_SEEK = """
b = obs["state"][:, 37]
return np.stack([np.where(np.abs(b) < 0.5, 1.0, -1.0), np.clip(1.5 * b / 2.84, -1, 1)],
                axis=1).astype(np.float32)
"""
FAST = SandboxConfig(step_timeout=5.0, startup_timeout=60.0, memory_limit=1 << 30)


class Recording(GoalSeekerPolicy):
    """Goal-seeker that records what the harness tells it."""

    def __init__(self):
        super().__init__()
        self.resets, self.keys = [], set()

    def reset(self, env_ids, *, worlds=None, goals=None):
        assert worlds is None and goals is None  # not privileged
        self.resets.extend(np.asarray(env_ids).tolist())

    def act(self, obs):
        self.keys |= set(obs)
        return super().act(obs)


def _check_columns(res, n):
    e = res.episodes
    assert len(e["task_id"]) == n
    outcome = (e["success"].astype(int) + e["collision"] + e["timeout"] + e["failed"])
    assert (outcome == 1).all()
    assert ((e["spl"] > 0) <= e["success"]).all()
    assert (e["path_length"] >= 0).all()


def test_in_process_object(tiny_suite):
    p = Recording()
    res = evaluate(p, tiny_suite, config=EvalConfig(batch_size=3))
    _check_columns(res, 8)
    assert p.keys == {"state", "scan"} and len(p.resets) == 8
    assert res.summary["families"].keys() == {"corridor", "house", "office", "maze"}
    ref = evaluate("goal-seeker", tiny_suite)
    np.testing.assert_array_equal(res.episodes["success"], ref.episodes["success"])
    np.testing.assert_allclose(res.episodes["path_length"], ref.episodes["path_length"])


def test_expert_succeeds(tiny_suite):
    res = evaluate("expert", tiny_suite)
    _check_columns(res, 8)
    assert res.summary["overall"]["success"] >= 0.75
    ok = res.episodes["success"]
    assert (res.episodes["spl"][ok] > 0.5).all()
    assert (res.episodes["min_clearance"][ok] > 0).all()


def test_code_submission_matches_in_process(tiny_suite, tmp_path, write_policy):
    d = write_policy(tmp_path, GOAL_SEEK)
    sub = load_submission(str(d), sandbox=FAST)
    res = evaluate(sub, tiny_suite)
    ref = evaluate("goal-seeker", tiny_suite)
    np.testing.assert_array_equal(res.episodes["success"], ref.episodes["success"])
    np.testing.assert_allclose(res.episodes["path_length"], ref.episodes["path_length"])
    assert res.extra["isolation"]["kind"] == "bubblewrap"
    h = res.extra["submission"]["hash"]
    assert len(h) == 64 and evaluate(sub, tiny_suite, tasks=[0]).extra["submission"]["hash"] == h


def test_weights_submission(tiny_suite, tmp_path):
    path = save_mlp(tmp_path / "a.safetensors", random_mlp_weights([40, 16, 2], 0),
                    {"architecture": "mlp", "layers": [40, 16, 2]})
    res = evaluate(str(path), tiny_suite)
    _check_columns(res, 8)
    assert res.extra["submission"]["kind"] == "weights"
    assert res.extra["isolation"]["kind"] == "bubblewrap"  # the same limits as code
    assert res.extra["submission"]["hash"] == load_submission(str(path)).policy_hash
    in_process = evaluate(load_weights_policy(path)[0], tiny_suite)
    np.testing.assert_array_equal(res.episodes["steps"], in_process.episodes["steps"])


@pytest.mark.parametrize("body, reason", [
    ("return np.full((n, 2), np.nan, np.float32)", "NaN"),
    ("return np.full((n, 2), 3.0, np.float32)", "outside"),
], ids=["nan", "out-of-range"])
def test_bad_actions_fail_episodes_and_harness_goes_on(tiny_suite, tmp_path, write_policy,
                                                       body, reason):
    sub = load_submission(str(write_policy(tmp_path, body)), sandbox=FAST)
    res = evaluate(sub, tiny_suite, config=EvalConfig(batch_size=4, max_policy_failures=1))
    e = res.episodes
    assert e["failed"].all() and len(e["failed"]) == 8
    assert all(reason in r for r in e["failure_reason"])
    assert res.summary["overall"]["failed"] == 1.0


def test_flaky_policy_only_fails_affected_episodes(tiny_suite):
    class Flaky(GoalSeekerPolicy):
        calls = 0

        def act(self, obs):
            Flaky.calls += 1
            if Flaky.calls == 3:
                raise RuntimeError("transient")
            return super().act(obs)

    res = evaluate(Flaky(), tiny_suite, config=EvalConfig(batch_size=2))
    e = res.episodes
    assert e["failed"].sum() == 2
    assert set(e["failure_reason"][e["failed"]]) == {"policy raised RuntimeError: transient"}
    assert (~e["failed"]).sum() == 6


def test_workers_give_same_results(tiny_suite):
    one = evaluate("goal-seeker", tiny_suite)
    two = evaluate("goal-seeker", tiny_suite, workers=2)
    for k in ("success", "collision", "steps", "path_length", "spl"):
        np.testing.assert_array_equal(one.episodes[k], two.episodes[k])
    assert one.summary == two.summary


def test_total_time_limit_records_every_task(tiny_suite, tmp_path, write_policy):
    body = "import time\ntime.sleep(0.3)\n" + GOAL_SEEK.strip()
    cfg = SandboxConfig(step_timeout=2.0, total_timeout=1.5, memory_limit=1 << 30)
    sub = load_submission(str(write_policy(tmp_path, body)), sandbox=cfg)
    res = evaluate(sub, tiny_suite, config=EvalConfig(batch_size=2))
    e = res.episodes
    assert len(e["task_id"]) == 8 and e["failed"].any()
    reasons = " ".join(e["failure_reason"][e["failed"]])
    assert "total time limit" in reasons and "not run" in reasons


def test_module_factory_submission(tiny_suite):
    sub = load_submission("navdata.policies:GoalSeekerPolicy", sandbox=FAST)
    assert sub.kind == "code"
    res = evaluate(sub, tiny_suite)
    ref = evaluate("goal-seeker", tiny_suite)
    np.testing.assert_array_equal(res.episodes["steps"], ref.episodes["steps"])


def test_robot_radius_must_match_suite(tiny_suite):
    from navdata.sim.config import RobotConfig, SimConfig

    with pytest.raises(ValueError, match="built for robot radius 0.105"):
        evaluate("random", tiny_suite, sim_config=SimConfig(robot=RobotConfig(radius=0.2)))


def test_custom_executor(tiny_suite):
    from concurrent.futures import ThreadPoolExecutor

    one = evaluate("goal-seeker", tiny_suite)
    with ThreadPoolExecutor(2) as ex:
        two = evaluate("goal-seeker", tiny_suite, workers=2, executor=ex)
    assert one.summary == two.summary


def test_dask_cluster_gives_the_same_summary(tiny_suite):
    """Chunks of the suite as tasks on a real dask.distributed cluster (loopback only)."""
    distributed = pytest.importorskip("distributed")

    one = evaluate("goal-seeker", tiny_suite)
    with distributed.LocalCluster(n_workers=2, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        two = evaluate("goal-seeker", tiny_suite, workers=2, executor=client)
    assert one.summary == two.summary
    assert two.extra["workers"] == 2
