"""The committed reference results and LEADERBOARD.md are current and reproducible.

If one of these fails after a change to the simulator, the expert or the generators,
regenerate (and say so in the commit):

    navdata suite build --check   # a frozen suite must not change; else a new version
    navdata leaderboard --rerun-reference
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navdata.eval.harness import evaluate
from navdata.eval.leaderboard import collect, render
from navdata.eval.results import comparable, read_episodes, read_summary, summary_dict
from navdata.eval.submission import load_submission
from navdata.eval.suite import REPO_SUITES_DIR, load_suite

REPO = REPO_SUITES_DIR.parent
RESULTS = REPO / "results"
REFERENCE = ("expert", "goal-seeker", "random")
SUITE_DIRS = {"navdata-v1-test": RESULTS, "navdata-v1-val": RESULTS / "val"}

pytestmark = pytest.mark.skipif(not (RESULTS / "expert").is_dir(),
                                reason="reference results not in this checkout")


@pytest.fixture(scope="module")
def test_suite():
    return load_suite("navdata-v1-test")


def test_leaderboard_is_generated_from_results():
    text = (REPO / "LEADERBOARD.md").read_text()
    assert text == render(collect(RESULTS), base=REPO), "LEADERBOARD.md is stale or hand-edited"


@pytest.mark.parametrize("suite_name", sorted(SUITE_DIRS))
def test_reference_results_are_on_the_shipped_suite(suite_name):
    suite = load_suite(suite_name, resolve=False)
    for name in REFERENCE:
        s = read_summary(SUITE_DIRS[suite_name] / name)
        assert s["policy"] == name and s["suite"] == suite_name
        assert s["suite_hash"] == suite.content_hash
        assert s["overall"]["episodes"] == 400
        assert s["policy_hash"] == load_submission(name).policy_hash, f"{name}: config changed"


def test_val_reference_reproduces():
    val = load_suite("navdata-v1-val")
    assert comparable(summary_dict(evaluate("goal-seeker", val))) == comparable(read_summary(
        SUITE_DIRS["navdata-v1-val"] / "goal-seeker"))


def test_demo_and_user_val_results_share_a_section(tmp_path, capsys):
    """The demo's val results (`navdata.demo`: the val suite's first N tasks per family)
    and a user's `navdata eval --suite navdata-v1-val --limit N` land in one section."""
    from navdata.cli import main
    from navdata.demo import DemoConfig
    from navdata.eval.results import write_result

    cfg = DemoConfig.small()
    full = load_suite(cfg.suite)
    suite = full.subset(cfg.tasks_per_family)  # what the demo evaluates
    write_result(evaluate("random", suite), tmp_path / "demo" / "results" / "random")
    assert main(["eval", "--policy", "goal-seeker", "--suite", cfg.suite, "--limit",
                 str(cfg.tasks_per_family), "--out", str(tmp_path / "mine"), "--name",
                 "mine", "--no-progress"]) == 0
    text = render(collect(tmp_path))
    assert text.count("\n## ") == 1 and "`random`" in text and "`mine`" in text
    # the default demo: all 100 tasks per family, the same suite (and section)
    assert full.subset(DemoConfig().tasks_per_family) is full


@pytest.mark.parametrize("name", ["goal-seeker", "random"])
def test_cheap_reference_results_reproduce(test_suite, name):
    assert comparable(summary_dict(evaluate(name, test_suite))) == comparable(
        read_summary(RESULTS / name))


def test_expert_results_reproduce_on_a_sample(test_suite):
    idx = [0, 100, 200, 300]  # the first task of every family
    res = evaluate("expert", test_suite, tasks=idx)
    stored = read_episodes(RESULTS / "expert")
    for col in ("task_id", "success", "collision", "steps"):
        np.testing.assert_array_equal(res.episodes[col], stored[col][idx])
    np.testing.assert_allclose(res.episodes["path_length"], stored["path_length"][idx],
                               rtol=1e-9)


def test_results_dir_has_only_readable_results():
    for p in Path(RESULTS).rglob("summary.json"):
        read_summary(p)


PUBLISHED = sorted(
    p.name for p in (RESULTS / "baselines" / "policies").glob("*")
    if (p / "actor.safetensors").is_file()
    and (RESULTS / "baselines" / f"test-{p.name}" / "summary.json").is_file())


@pytest.mark.parametrize("name", PUBLISHED)
def test_published_learned_policies_reproduce_their_rows(test_suite, name):
    """The weights committed beside a learned leaderboard row give its 400 episodes, episode
    by episode and bit for bit (the exact evaluator: on any x86-64 CPU), and its policy
    hash; the row says it was scored exactly and checked for determinism."""
    from navdata.eval.exact import EVALUATOR_VERSION

    row = RESULTS / "baselines" / f"test-{name}"
    sub = load_submission(str(RESULTS / "baselines" / "policies" / name), policy_id=name)
    res = evaluate(sub, test_suite)
    stored = read_episodes(row)
    summary = read_summary(row)
    assert summary["evaluator"] == EVALUATOR_VERSION and summary["determinism"]["identical"]
    for col in stored:
        if res.episodes[col].dtype.kind == "f":
            same = (res.episodes[col].view(np.uint64) == stored[col].view(np.uint64)) | (
                np.isnan(res.episodes[col]) & np.isnan(stored[col]))
        else:
            same = res.episodes[col] == stored[col]
        bad = np.flatnonzero(~same)
        assert bad.size == 0, (f"{name}: {bad.size} episodes differ in {col}, first "
                               f"{stored['task_id'][bad[0]]}")
    assert sub.policy_hash == summary["policy_hash"]
    again = summary_dict(res)
    for key in ("overall", "families", "env_steps", "sim_config", "suite_hash", "evaluator"):
        assert again[key] == summary[key], key
