"""`expert run --record` and `eval --record`: what the recordings hold, and the hooks."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.cli import main
from navdata.experts.dwa import DWAConfig, lattice
from navdata.experts.policy import ExpertPolicy
from navdata.sim.config import SimConfig
from navdata.viz.expert import ExpertTap, candidate_colors, rejection_points
from navdata.viz.rollout import drive
from navdata.worlds import generate, sample_tasks


def _task(family: str, seed: int):
    w = generate(family, seed)
    t = sample_tasks(w, 1, seed)
    return w, t.starts[0], t.goals[0]


def test_tap_does_not_change_the_expert(capsys):
    world, start, goal = _task("maze", 5)
    cfg = SimConfig(max_steps=60)
    plain = ExpertPolicy(1, cfg)
    assert plain.debug is False
    a = drive(plain, [world], start[None], goal[None], cfg)[0]
    assert plain.last_decision is not None and plain.last_decision.scores == {}
    tap = ExpertTap(ExpertPolicy(1, cfg), max_candidates=50)
    b = drive(tap, [world], start[None], goal[None], cfg)[0]
    np.testing.assert_array_equal(a.pose, b.pose)  # same decisions with debug on
    steps = tap.steps[0]
    assert len(steps) == b.steps and steps[0].path is not None
    for d in steps:
        assert len(d.candidates) <= 51 and d.n_legal <= d.n_window
        if d.best >= 0:
            assert d.best in d.candidates.tolist()
            i = d.candidates.tolist().index(d.best)
            assert np.isfinite(d.total[i])
            # the chosen one has the smallest total among the legal ones shown
            assert d.total[i] <= np.min(d.total[np.isfinite(d.total)]) + 1e-5
            assert sum(d.critics.values()) == pytest.approx(float(d.total[i]), rel=1e-5)


def test_rejection_point_is_where_the_rollout_meets_the_wall():
    cfg = DWAConfig()
    lat = lattice(cfg)
    straight = int(np.flatnonzero((np.abs(lat.w) < 1e-12) & (lat.v == lat.v.max()))[0])
    scan = np.full(360, 6.5, np.float32)
    scan[0] = 0.25  # one return 0.25 m straight ahead
    p = rejection_points(cfg, np.array([straight]), scan)[0]
    reach = cfg.robot_radius + cfg.collision_margin
    spacing = cfg.v_max * cfg.sim_dt  # rollout samples along the straight line [m]
    assert abs(p[1]) < 1e-9 and 0.25 - reach <= p[0] <= 0.25 - reach + spacing + 1e-9


def test_candidate_colors():
    c = candidate_colors(np.array([1.0, np.inf, 3.0, 2.0]))
    assert c.shape == (4, 4) and c.dtype == np.uint8
    assert c[0, 1] > c[0, 0] and c[2, 0] > c[2, 1]  # best green, worst red
    assert tuple(c[1, :3]) == (150, 150, 150)  # rejected: grey


def test_expert_run_record(tmp_path, read_rrd, capsys):
    out = tmp_path / "ex.rrd"
    assert main(["expert", "run", "--family", "corridor", "--seed", "3", "--max-steps", "40",
                 "--record", str(out)]) in (0, 1)
    text = capsys.readouterr().out
    steps = int(text.split(" after ")[1].split()[0])
    assert f"wrote {out} ({steps + 1} frames" in text  # the recording is the reported run
    rrd = read_rrd(out)
    for e in ("/map/expert/candidates", "/map/expert/rejected", "/map/expert/chosen",
              "/map/expert/global_path", "/expert/decision", "/plots/critics/progress",
              "/plots/candidates/legal"):
        assert e in rrd.entities, e
    views = rrd.view_origins()
    assert views["/plots/critics"] == "TimeSeries" and views["/expert"] == "TextLog"
    frames, strips = rrd.rows("/map/expert/candidates", "LineStrips2D:strips")
    assert frames.tolist() == list(range(steps))
    _, colors = rrd.rows("/map/expert/candidates", "LineStrips2D:colors")
    assert all(len(c) == len(s) for c, s in zip(colors, strips, strict=True))
    _, robot = rrd.rows("/map/robot", "Points2D:positions")
    _, chosen = rrd.rows("/map/expert/chosen", "LineStrips2D:strips")
    for t in range(steps):  # every candidate starts at the robot's pose of that frame
        assert np.allclose(strips[t][0][0], robot[t][0], atol=1e-4)
        if chosen[t]:
            assert np.allclose(chosen[t][0][0], robot[t][0], atol=1e-4)
    _, path = rrd.rows("/map/expert/global_path", "LineStrips2D:strips")
    assert len(path[0][0]) > 2
    _, logs = rrd.rows("/expert/decision", "TextLog:text")
    assert len(logs) == steps and "candidates legal" in logs[0][0]


def test_expert_run_record_bad_path(tmp_path, capsys):
    assert main(["expert", "run", "--family", "maze", "--record", str(tmp_path / "x.txt")]) == 2
    assert "--record must end in .rrd" in capsys.readouterr().err


def test_eval_record_failed_first(tmp_path, read_rrd, capsys):
    out = tmp_path / "ev.rrd"
    assert main(["eval", "--policy", "goal-seeker", "--suite", "navdata-v1-test", "--limit", "1",
                 "--out", str(tmp_path / "res"), "--record", str(out),
                 "--record-episodes", "3"]) == 0
    from navdata.eval.results import read_episodes

    eps = read_episodes(tmp_path / "res")
    rrd = read_rrd(out)
    frames, docs = rrd.rows("/info", "TextDocument:text")
    assert len(docs) == 3
    titles = [d[0].splitlines()[0] for d in docs]
    failed = [i for i, s in enumerate(eps["success"]) if not s]
    order = (failed + [i for i in range(len(eps["success"])) if eps["success"][i]])[:3]
    for title, doc, i in zip(titles, docs, order, strict=True):
        assert eps["task_id"][i] in title and eps["family"][i] in title
        assert "differs" not in doc[0]  # the replay is the evaluated episode
        assert f"steps (evaluation): {int(eps['steps'][i])}" in doc[0]
    if failed:
        assert "success" not in titles[0]
    # episodes one after another: each starts right after the previous one's last frame
    steps = [int(eps["steps"][i]) for i in order]
    assert frames.tolist() == [0, steps[0] + 1, steps[0] + steps[1] + 2]


def test_eval_record_bad_input(tmp_path, capsys):
    assert main(["eval", "--policy", "random", "--limit", "1", "--record",
                 str(tmp_path / "a.rrd"), "--record-episodes", "0"]) == 2
    assert "--record-episodes must be in [1, 1000]" in capsys.readouterr().err


POLICY = """
import numpy as np


class Policy:
    privileged = False

    def reset(self, env_ids, *, worlds=None, goals=None):
        pass

    def act(self, obs):
        n = obs["state"].shape[0]  # turns left in a batch of 4, right in a batch of 2
        return np.tile(np.array([[0.0, 0.6 if n > 2 else -0.6]], np.float32), (n, 1))


def make_policy():
    return Policy()
"""


def test_eval_record_replays_the_evaluated_batch_layout(tmp_path, read_rrd, caplog):
    """A batch-dependent code policy is re-run in the layout it was scored in (the same
    batch size and order), so the recording shows the scored episodes."""
    import logging

    caplog.set_level(logging.INFO, logger="navdata.viz.evalrec")
    sub = tmp_path / "batchy"
    sub.mkdir()
    (sub / "policy.py").write_text(POLICY)
    out = tmp_path / "b.rrd"
    assert main(["eval", "--policy", str(sub), "--suite", "navdata-v1-test", "--limit", "1",
                 "--out", str(tmp_path / "res"), "--no-check-determinism",
                 "--record", str(out), "--record-episodes", "2"]) == 0
    _, docs = read_rrd(out).rows("/info", "TextDocument:text")
    assert len(docs) == 2 and not any("differs" in d[0] for d in docs)
    assert "evaluated batch layout" in caplog.text and "the replay differs" not in caplog.text


STOCHASTIC = POLICY.replace(
    "return np.tile(np.array([[0.0, 0.6 if n > 2 else -0.6]], np.float32), (n, 1))",
    "return np.random.default_rng().uniform(-1, 1, (n, 2)).astype(np.float32)")


def test_eval_record_says_when_the_replay_differs(tmp_path, read_rrd, caplog):
    sub = tmp_path / "dice"
    sub.mkdir()
    (sub / "policy.py").write_text(STOCHASTIC)
    out = tmp_path / "b.rrd"
    assert main(["eval", "--policy", str(sub), "--suite", "navdata-v1-test", "--limit", "1",
                 "--record", str(out), "--record-episodes", "2"]) == 0
    _, docs = read_rrd(out).rows("/info", "TextDocument:text")
    assert len(docs) == 2 and any("replay: differs from the evaluation" in d[0] for d in docs)
    assert "the replay differs" in caplog.text


def test_eval_record_of_a_learned_policy_is_the_scored_episode(tmp_path, read_rrd, caplog):
    from pathlib import Path

    policy = (Path(__file__).resolve().parents[2] / "results" / "baselines" / "policies"
              / "pretrain-per-td3bc-all-s0")
    if not policy.is_dir():
        pytest.skip("published policies not in this checkout")
    out = tmp_path / "w.rrd"
    assert main(["eval", "--policy", str(policy), "--suite", "navdata-v1-test", "--limit",
                 "3", "--record", str(out), "--record-episodes", "6", "--no-progress"]) == 0
    _, docs = read_rrd(out).rows("/info", "TextDocument:text")
    assert len(docs) == 6 and not any("differs" in d[0] for d in docs)
    assert "the replay differs" not in caplog.text
