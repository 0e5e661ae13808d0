"""Transfer scores: `eval --backend pybullet`, results that record it, the leaderboard's
kinematic-vs-physics table, and the one-line errors of a bad backend."""

from __future__ import annotations

import json
import math

import pytest

from navdata.cli import main
from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.leaderboard import collect, render
from navdata.eval.results import ResultFileError, read_summary, result_backend, write_result


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err, err
    assert match in err, err


def test_kinematic_config_records_no_backend():
    """The default keeps the recorded eval config of before backends (pinned results)."""
    assert "backend" not in EvalConfig().to_dict()
    assert EvalConfig(backend="pybullet").to_dict()["backend"] == "pybullet"
    assert EvalConfig(backend="default").backend == "kinematic"
    with pytest.raises(ValueError, match="unknown simulator backend 'bullet'"):
        EvalConfig(backend="bullet")


def test_results_without_backend_read_as_kinematic():
    assert result_backend({"eval_config": {"seed": 0}}) == "kinematic"
    assert result_backend({"backend": "pybullet"}) == "pybullet"


@pytest.mark.parametrize("argv", [["--backend", "bullet"], ["--backend", ""]])
def test_bad_backend_is_one_line(capsys, tiny_suite_file, argv):
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             *argv], "unknown simulator backend")


def test_missing_pybullet_names_the_extra(capsys, tiny_suite_file, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pybullet", None)  # import pybullet -> ImportError
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             "--backend", "pybullet"], "pip install 'navdata[physics]'")


def test_record_needs_the_kinematic_backend(capsys, tiny_suite_file, tmp_path):
    pytest.importorskip("pybullet")
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             "--backend", "pybullet", "--record", str(tmp_path / "r.rrd")],
                    "kinematic backend only")


@pytest.fixture(scope="module")
def physics_results(tiny_suite, tmp_path_factory):
    """goal-seeker on one task per family of the tiny suite, on both backends."""
    pytest.importorskip("pybullet")
    suite = tiny_suite.subset(1)
    root = tmp_path_factory.mktemp("results")
    out = {}
    for backend in ("kinematic", "pybullet"):
        res = evaluate("goal-seeker", suite, config=EvalConfig(backend=backend))
        out[backend] = write_result(res, root / f"goal-seeker-{backend}")
    return root, out


def test_pybullet_eval_records_the_backend(physics_results):
    _, out = physics_results
    phys, kin = read_summary(out["pybullet"]), read_summary(out["kinematic"])
    assert phys["backend"] == "pybullet" and phys["eval_config"]["backend"] == "pybullet"
    assert "backend" not in kin and "backend" not in kin["eval_config"]
    assert phys["suite"] == kin["suite"] and phys["suite_hash"] == kin["suite_hash"]
    assert phys["overall"]["episodes"] == 4 and phys["overall"]["failed"] == 0.0
    assert phys["env_steps"] > 0


def test_leaderboard_shows_both_backends_side_by_side(physics_results, tmp_path):
    root, out = physics_results
    text = render(collect(root))  # the same policy and suite on two backends: no duplicate
    assert "## Physics transfer (sim-to-sim)" in text
    phys = read_summary(out["pybullet"])["overall"]["success"]
    kin = read_summary(out["kinematic"])["overall"]["success"]
    row = next(ln for ln in text.splitlines() if ln.startswith("| 1 | `goal-seeker` |")
               and "builtin" not in ln)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2].startswith(f"{kin:.2f} /") and cells[3].startswith(f"{phys:.2f} /")
    assert cells[4] == f"{phys - kin:+.2f}"
    assert " — pybullet backend)" in text
    # two results of one policy on the same suite AND backend are still duplicates
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / "summary.json").write_text(json.dumps(read_summary(out["pybullet"])))
    with pytest.raises(ResultFileError, match="two results for 'goal-seeker'"):
        render(collect(root) + collect(tmp_path))


def test_no_transfer_table_without_physics_results(physics_results):
    root, out = physics_results
    text = render([(p, d) for p, d in collect(root) if result_backend(d) == "kinematic"])
    assert "Physics transfer" not in text and "pybullet" not in text


def test_physics_blow_up_is_a_failed_episode(tiny_suite, monkeypatch):
    """A non-finite pose ends the episode; the harness records it as failed, with the
    reason, and the other episodes go on."""
    pytest.importorskip("pybullet")
    import numpy as np

    from navdata.sim import physics

    real = physics._Env.pose
    calls = {"n": 0}

    def pose(self):
        calls["n"] += 1
        x, y, th = real(self)
        return (math.nan, y, th) if calls["n"] == 30 else (x, y, th)

    monkeypatch.setattr(physics._Env, "pose", pose)
    res = evaluate("goal-seeker", tiny_suite.subset(1), config=EvalConfig(backend="pybullet"))
    failed = np.flatnonzero(res.episodes["failed"])
    assert len(failed) == 1, res.episodes["failure_reason"]
    assert "physics blow-up" in res.episodes["failure_reason"][failed[0]]
    assert res.summary["overall"]["episodes"] == 4
    assert res.episodes["steps"][[i for i in range(4) if i != failed[0]]].min() > 0


def test_pybullet_episodes_do_not_depend_on_the_batch_size(tiny_suite):
    """Every episode runs on a fresh pybullet client, so a slot that ran another episode
    (here of the same world: 2 tasks per world) gives the same episode as a new slot; the
    default batch size bounds the clients alive at once."""
    pytest.importorskip("pybullet")
    import numpy as np

    from navdata.eval.harness import DEFAULT_BATCH

    assert EvalConfig(backend="pybullet").batch_size == DEFAULT_BATCH["pybullet"] <= 64
    assert EvalConfig().batch_size == 400  # the recorded kinematic config keeps its bytes
    runs = [evaluate("goal-seeker", tiny_suite, config=EvalConfig(backend="pybullet",
                                                                  batch_size=b))
            for b in (8, 1, 3)]
    for res in runs[1:]:
        for col, ref in runs[0].episodes.items():
            np.testing.assert_array_equal(res.episodes[col], ref, err_msg=col)  # NaN == NaN
