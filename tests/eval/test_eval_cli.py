"""CLI verbs: eval --json, result files, leaderboard regeneration, one-line errors."""

from __future__ import annotations

import json

import pytest

from navdata.cli import main
from navdata.eval.leaderboard import HEADER, write_leaderboard
from navdata.eval.mlp import random_mlp_weights, save_mlp
from navdata.eval.results import read_episodes, read_summary


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err, err
    assert match in err, err


def test_eval_json_and_result_files(tiny_suite_file, tmp_path, capsys):
    out = tmp_path / "res" / "gs"
    assert main(["eval", "--policy", "goal-seeker", "--suite", str(tiny_suite_file),
                 "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    summary = read_summary(out)
    assert printed == summary
    assert summary["suite"] == "navdata-v1-test" and summary["policy"] == "goal-seeker"
    for group in [summary["overall"], *summary["families"].values()]:
        assert {"success", "collision", "timeout", "spl"} <= group.keys()
    assert set(summary["families"]) == {"corridor", "house", "office", "maze"}
    eps = read_episodes(out)
    assert len(eps["task_id"]) == 8 and eps["success"].dtype == bool
    first = [(out / f).read_bytes() for f in ("summary.json", "episodes.parquet")]
    assert main(["eval", "--policy", "goal-seeker", "--suite", str(tiny_suite_file),
                 "--out", str(out)]) == 0
    again = [(out / f).read_bytes() for f in ("summary.json", "episodes.parquet")]
    assert again == first  # deterministic bytes


def test_leaderboard_regenerates_from_results(tiny_suite_file, tmp_path, capsys):
    res = tmp_path / "results"
    for policy in ("goal-seeker", "random"):
        assert main(["eval", "--policy", policy, "--suite", str(tiny_suite_file),
                     "--out", str(res / policy)]) == 0
    out = tmp_path / "LEADERBOARD.md"
    assert main(["leaderboard", "--results", str(res), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith(HEADER)
    assert "## navdata-v1-test (suite version 1" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "`" in ln]
    assert len(rows) == 2 and "`goal-seeker`" in rows[0] and "`random`" in rows[1]
    assert "corridor" in text and "maze" in text
    write_leaderboard(res, out)
    assert out.read_text() == text
    (res / "random" / "summary.json").unlink()
    write_leaderboard(res, out)
    assert "| `random` |" not in out.read_text()


def test_weights_cli(tiny_suite_file, tmp_path, capsys):
    path = save_mlp(tmp_path / "w" / "actor.safetensors", random_mlp_weights([40, 8, 2], 0),
                    {"architecture": "mlp", "layers": [40, 8, 2]})
    assert main(["eval", "--policy", str(path), "--suite", str(tiny_suite_file), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["policy"] == "actor" and s["policy_kind"] == "weights"
    assert s["policy_config"]["layers"] == [40, 8, 2]
    (tmp_path / "w" / "actor.json").write_text(json.dumps(
        {"architecture": "mlp", "layers": [40, 16, 2]}))
    _one_line_error(capsys, ["eval", "--policy", str(path), "--suite", str(tiny_suite_file)],
                    "has shape (8, 40)")
    (tmp_path / "w" / "actor.json").write_text(json.dumps({"architecture": "resnet"}))
    _one_line_error(capsys, ["eval", "--policy", str(path), "--suite", str(tiny_suite_file)],
                    "unknown architecture 'resnet'")


@pytest.mark.parametrize("argv, match", [
    (["eval", "--policy", "/no/such/policy_dir", "--suite", "SUITE"],
     "policy path does not exist: /no/such/policy_dir"),
    (["eval", "--policy", "random", "--suite", "no-such-suite"], "unknown suite 'no-such-suite'"),
    (["eval", "--policy", "random", "--suite", "SUITE", "--workers", "0"], "--workers"),
    (["leaderboard", "--results", "/no/such/results"], "results directory not found"),
    (["suite", "show", "/no/such/suite.json"], "suite file not found"),
], ids=["missing-policy", "unknown-suite", "bad-workers", "no-results", "no-suite-file"])
def test_cli_one_line_errors(capsys, tiny_suite_file, argv, match):
    argv = [str(tiny_suite_file) if a == "SUITE" else a for a in argv]
    _one_line_error(capsys, argv, match)


def test_cli_wrong_suite_hash(capsys, tiny_suite_file, tmp_path):
    doc = json.loads(tiny_suite_file.read_text())
    doc["tasks"][0]["goal"][0] += 0.01
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(bad)],
                    "content_hash mismatch")


def test_suite_cli(capsys, tmp_path, tiny_suite_file):
    _one_line_error(capsys, ["suite", "build", "--check", "--out", str(tmp_path)],
                    "does not exist (run `navdata suite build`)")
    assert main(["suite", "show", str(tiny_suite_file)]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["tasks"] == 8 and shown["families"]["maze"] == 2
    (tmp_path / "bad.json").write_text("{not json")
    _one_line_error(capsys, ["suite", "seal", str(tmp_path / "bad.json")], "cannot read suite")


def test_sim_config_option(capsys, tmp_path, tiny_suite_file):
    from navdata.sim.config import LidarConfig, SimConfig

    cfg = tmp_path / "noisy.json"
    cfg.write_text(json.dumps(SimConfig(lidar=LidarConfig(noise_std=0.05)).to_dict()))
    assert main(["eval", "--policy", "goal-seeker", "--suite", str(tiny_suite_file),
                 "--sim-config", str(cfg), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sim_config"]["lidar"]["noise_std"] == 0.05
    cfg.write_text(json.dumps({"dt": 0.5, "warp": 9}))
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             "--sim-config", str(cfg)], "unknown config keys ['warp']")


def test_eval_defaults_to_the_val_suite_and_says_so(capsys):
    from navdata.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default: navdata-v1-val" in text and "validation suite" in text


@pytest.mark.parametrize("option, value", [
    ("--step-timeout", "nan"), ("--step-timeout", "0"), ("--total-timeout", "1e300"),
    ("--total-timeout", "inf"), ("--memory-mb", "0"), ("--seed", "99999999999999999999999"),
    ("--seed", "-1"), ("--batch-size", "x"), ("--max-processes", "0"), ("--limit", "0"),
])
def test_numeric_options_are_validated(capsys, tiny_suite_file, option, value):
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             option, value], option)


def test_weights_directory_and_row_name_from_out(tiny_suite_file, tmp_path, capsys):
    d = tmp_path / "my-actor"
    save_mlp(d / "actor.safetensors", random_mlp_weights([40, 8, 2], 0),
             {"architecture": "mlp", "layers": [40, 8, 2]})
    out = tmp_path / "results" / "team-a.v2"
    assert main(["eval", "--policy", str(d), "--suite", str(tiny_suite_file), "--out",
                 str(out), "--no-progress"]) == 0
    s = read_summary(out)
    assert s["policy"] == "team-a.v2" and s["policy_kind"] == "weights"
    capsys.readouterr()
    assert main(["eval", "--policy", str(d), "--suite", str(tiny_suite_file), "--json",
                 "--name", "other"]) == 0
    assert json.loads(capsys.readouterr().out)["policy"] == "other"


def test_reserved_and_unsafe_names_are_refused(tiny_suite_file, tmp_path, capsys, write_policy):
    d = write_policy(tmp_path, "return np.zeros((n, 2), np.float32)", name="expert")
    _one_line_error(capsys, ["eval", "--policy", str(d), "--suite", str(tiny_suite_file)],
                    "reserved")
    _one_line_error(capsys, ["eval", "--policy", "random", "--name", "expert", "--suite",
                             str(tiny_suite_file)], "reserved")
    _one_line_error(capsys, ["eval", "--policy", str(d), "--name", "x\n## injected",
                             "--suite", str(tiny_suite_file)], "not allowed")


def test_out_refuses_symlinks(tiny_suite_file, tmp_path, capsys):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "summary.json").write_text("precious")
    (tmp_path / "link").symlink_to(victim)
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             "--out", str(tmp_path / "link")], "symlink")
    out = tmp_path / "real"
    out.mkdir()
    (out / "summary.json").symlink_to(victim / "summary.json")
    _one_line_error(capsys, ["eval", "--policy", "random", "--suite", str(tiny_suite_file),
                             "--out", str(out)], "symlink")
    assert (victim / "summary.json").read_text() == "precious"


def _result(tmp_path, tiny_suite_file, policy, out, *extra):
    assert main(["eval", "--policy", policy, "--suite", str(tiny_suite_file), "--out",
                 str(out), "--no-progress", *extra]) == 0


def test_leaderboard_refuses_duplicates_spoofs_and_malformed(tiny_suite_file, tmp_path, capsys):
    res = tmp_path / "results"
    _result(tmp_path, tiny_suite_file, "random", res / "random")
    _result(tmp_path, tiny_suite_file, "random", res / "again" / "random")
    _one_line_error(capsys, ["leaderboard", "--results", str(res), "--out",
                             str(tmp_path / "LB.md")], "two results for 'random'")
    import shutil

    shutil.rmtree(res / "again")
    spoof = json.loads((res / "random" / "summary.json").read_text())
    (res / "fake").mkdir()
    (res / "fake" / "summary.json").write_text(json.dumps(
        spoof | {"policy": "expert", "policy_kind": "code"}))
    _one_line_error(capsys, ["leaderboard", "--results", str(res), "--out",
                             str(tmp_path / "LB.md")], "reserved")
    for bad, match in [({"overall": []}, "overall is not an object"),
                       ({"policy": ["x"]}, "'policy' is not a non-empty string"),
                       ({"overall": spoof["overall"] | {"success": "1.0"}},
                        "overall.success is not a number")]:
        (res / "fake" / "summary.json").write_text(json.dumps(spoof | bad))
        _one_line_error(capsys, ["leaderboard", "--results", str(res), "--out",
                                 str(tmp_path / "LB.md")], match)
    (res / "fake" / "summary.json").write_text(json.dumps(
        spoof | {"policy": "evil|\n## heading", "policy_kind": "code"}))
    assert main(["leaderboard", "--results", str(res), "--out", str(tmp_path / "LB.md")]) == 0
    text = (tmp_path / "LB.md").read_text()
    assert "`evil??## heading`" in text
    assert not any(ln.startswith("## heading") for ln in text.splitlines())


def test_harness_failures_are_errors_without_results(tiny_suite_file, tmp_path, capsys,
                                                     write_policy, monkeypatch):
    from navdata.eval import isolation

    d = write_policy(tmp_path, "return np.zeros((n, 2), np.float32)")
    out = tmp_path / "res"

    def missing():
        raise isolation.SandboxUnavailable("bubblewrap (bwrap) not found: code submissions "
                                           "need it")

    monkeypatch.setattr(isolation, "find_bwrap", missing)
    _one_line_error(capsys, ["eval", "--policy", str(d), "--suite", str(tiny_suite_file),
                             "--out", str(out)], "bwrap) not found")
    assert not (out / "summary.json").exists()
    monkeypatch.undo()
    # an install the worker cannot use (nothing mounted): the worker never says hello
    monkeypatch.setattr(isolation, "runtime_paths", lambda exe: [])
    _one_line_error(capsys, ["eval", "--policy", str(d), "--suite", str(tiny_suite_file),
                             "--out", str(out)], "could not start")
    assert not (out / "summary.json").exists()
