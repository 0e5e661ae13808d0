"""Scores that do not depend on how the harness batches or splits a suite, and the
determinism check that flags the policies whose scores do."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from navdata.cli import main
from navdata.eval.determinism import check_determinism, compare, sample_rows
from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.leaderboard import checks_of, collect, render, track_of
from navdata.eval.results import comparable, read_summary, write_result
from navdata.eval.submission import load_submission
from navdata.eval.suite import load_suite

REPO = Path(__file__).resolve().parents[2]
PUBLISHED = REPO / "results" / "baselines" / "policies" / "pretrain-per-td3bc-all-s0"


@pytest.mark.skipif(not PUBLISHED.is_dir(), reason="published policies not in this checkout")
def test_batch_size_and_workers_do_not_change_the_bytes(tmp_path):
    """A published policy (sandboxed weights) on 20 test tasks: batch sizes 1, 7 and 400
    and 1 or 2 workers give byte-identical episodes.parquet (and equal summaries)."""
    suite = load_suite("navdata-v1-test").subset(5)
    sub = load_submission(str(PUBLISHED), policy_id="p")
    files = {}
    for batch, workers in ((400, 1), (7, 1), (1, 1), (400, 2), (7, 2)):
        res = evaluate(sub, suite, config=EvalConfig(batch_size=batch), workers=workers)
        res.eval_config["batch_size"] = 400  # the recorded config is the one thing that differs
        out = write_result(res, tmp_path / f"b{batch}-w{workers}")
        files[(batch, workers)] = ((out / "episodes.parquet").read_bytes(),
                                   comparable(read_summary(out)))
    first = files[(400, 1)]
    assert read_summary(tmp_path / "b400-w1")["overall"]["episodes"] == 20
    for key, got in files.items():
        assert got[0] == first[0], f"batch {key[0]}, workers {key[1]}: episodes differ"
        assert got[1] == first[1], f"batch {key[0]}, workers {key[1]}: summary differs"


class BatchMean:
    """Steers by the batch's mean bearing: an action that depends on the other robots."""

    privileged = False

    def reset(self, env_ids, *, worlds=None, goals=None):
        pass

    def act(self, obs):
        s = obs["state"]
        w = np.clip(np.full(len(s), s[:, 37].mean()), -1, 1)
        return np.stack([np.full(len(s), 0.6), w], axis=1).astype(np.float32)


def test_determinism_check_flags_a_batch_dependent_policy(tiny_suite):
    res = evaluate(BatchMean(), tiny_suite)
    record = check_determinism(BatchMean(), tiny_suite, res, sample=8)
    assert record["identical"] is False and record["checked"] >= 1
    first = record["first_difference"]
    assert first["task_id"] in set(res.episodes["task_id"]) and first["scored"] != first["rerun"]


def test_determinism_check_passes_the_builtins(tiny_suite):
    res = evaluate("goal-seeker", tiny_suite)
    record = check_determinism("goal-seeker", tiny_suite, res, sample=8)
    assert record == {"checked": 8, "identical": True, "first_difference": None,
                      "batch_size": 3, "order": "reversed"}


def test_compare_skips_failed_episodes_and_samples_evenly():
    eps = {"task_index": np.arange(4), "task_id": np.array(list("abcd")),
           "failed": np.array([False, True, False, False]),
           **{c: np.zeros(4) for c in ("success", "collision", "timeout", "steps",
                                       "path_length", "final_goal_distance", "min_clearance")}}
    other = {k: v.copy() for k, v in eps.items()}
    other["path_length"][1] = 5.0  # a failed episode: not compared
    assert compare(eps, other, [0, 1, 2, 3]) == {"checked": 3, "identical": True,
                                                 "first_difference": None}
    other["path_length"][3] = np.nextafter(0.0, 1.0)  # one ulp is a difference
    assert compare(eps, other, [0, 1, 2, 3])["first_difference"]["task_id"] == "d"
    assert sample_rows(400, 16) == sorted(set(sample_rows(400, 16))) and len(
        sample_rows(400, 16)) == 16
    assert sample_rows(5, 16) == [0, 1, 2, 3, 4]


def test_eval_cli_checks_code_by_default_and_marks_the_row(tmp_path, write_policy, caplog):
    sub = write_policy(tmp_path, "return np.stack([np.full(n, 0.6), "
                       "np.full(n, obs['state'][:, 37].mean())], 1).clip(-1, 1)"
                       ".astype(np.float32)", name="batchy")
    res = tmp_path / "results"
    assert main(["eval", "--policy", str(sub), "--suite", "navdata-v1-test", "--limit", "2",
                 "--out", str(res / "batchy"), "--no-progress"]) == 0
    s = read_summary(res / "batchy")
    assert s["evaluator"] == "code" and s["determinism"]["identical"] is False
    assert "stochastic or batch-dependent: task " in caplog.text
    assert main(["eval", "--policy", "goal-seeker", "--suite", "navdata-v1-test", "--limit",
                 "2", "--out", str(res / "goal-seeker"), "--no-progress"]) == 0
    g = read_summary(res / "goal-seeker")
    assert "determinism" not in g and g["evaluator"] == "builtin"  # builtins: not re-run
    assert g["scored_on"]["cpu"]
    text = render(collect(res))
    row = next(line for line in text.splitlines() if "`batchy`" in line)
    assert "NOT deterministic (task " in row
    assert text.index("### Track: mapless reactive") < text.index("| `goal-seeker` |")
    assert text.index("### Track: open") < text.index("| `batchy` |")


def test_tracks_and_checks():
    weights = {"policy": "w", "policy_kind": "weights", "policy_config":
               {"architecture": "mlp"}, "evaluator": "exact-1"}
    assert (track_of(weights), checks_of(weights)) == ("mapless reactive", "exact")
    old = {k: v for k, v in weights.items() if k != "evaluator"}
    assert checks_of(old) == "non-exact"
    memory = weights | {"policy_config": {"architecture": "gru"}}
    assert track_of(memory) == "learned with memory"
    assert track_of({"policy": "expert", "policy_kind": "builtin"}) == "open"
    assert track_of({"policy": "random", "policy_kind": "builtin"}) == "mapless reactive"
    code = {"policy": "c", "policy_kind": "code"}
    assert (track_of(code), checks_of(code)) == ("open", "unchecked")
    det = {"checked": 16, "identical": True, "first_difference": None}
    assert checks_of(code | {"determinism": det}) == "deterministic (16 re-run)"


def test_summary_machine_fields_stay_out_of_the_parquet(tmp_path, tiny_suite):
    import pyarrow.parquet as pq

    out = write_result(evaluate("goal-seeker", tiny_suite), tmp_path / "r")
    meta = json.loads(pq.read_schema(out / "episodes.parquet").metadata[b"navdata.result"])
    full = read_summary(out)
    assert "scored_on" in full and "scored_on" not in meta
    assert meta == comparable(full)
