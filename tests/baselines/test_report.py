"""Results collection and BASELINES.md rendering from run directories."""

from __future__ import annotations

import json

from baselines import report


def _run(root, name, regime, seed, steps_to_target, reward, success):
    d = root / name
    d.mkdir(parents=True)
    cfg = {"train": {"algo": "td3", "regime": regime, "seed": seed},
           "dataset": {"name": "corridor-expert-v1", "version": "1.0.0", "hash": "ab" * 32,
                       "episodes": 10, "frames": 900}}
    res = {"config": cfg, "env_steps_to_target": steps_to_target,
           "wall_s_to_target": None if steps_to_target is None else 10.0,
           "final_success": success, "best_success": success, "updates": 100,
           "train_seconds": 12.0, "budget": {"offline_updates": 0, "online_env_steps": 800},
           "target": {"suite": "navdata-v1-val", "family": "corridor", "success": 0.9},
           "offline_losses": {"actor_loss": {"min": -3.0, "max": -1.0, "end": -2.0},
                              "critic_loss": {"min": 1.0, "max": 9.0, "end": 2.0}},
           "final_eval": {"success": 0.5, "families": {"corridor": 0.5}}}
    evals = [{"phase": "online", "env_steps": k * 400, "success": success * k / 2,
              "train_reward": reward, "train_success": 0.1, "wall_s": k * 5.0}
             for k in (1, 2)]
    met = {"offline": [{"updates": 50, "actor_loss": -1.0, "critic_loss": 3.0, "q": 1.0}],
           "evals": evals}
    (d / "result.json").write_text(json.dumps(res))
    (d / "metrics.json").write_text(json.dumps(met))


def test_collect_aggregates_seeds_and_states_the_claims(tmp_path):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        _run(runs, f"pretrain-per-s{seed}", "pretrain-per", seed, 400 * (seed + 1), 60.0, 0.95)
        _run(runs, f"scratch-s{seed}", "scratch", seed, 2000 + 400 * seed, 20.0, 0.9)
        _run(runs, f"per-expert-s{seed}", "per-expert", seed, None if seed else 800, 30.0, 0.5)
    _run(runs, "offline-td3", "offline", 0, None, None, 0.1)
    off, reg = report.collect(runs)
    assert [r["algo"] for r in off["runs"]] == ["td3"] and off["runs"][0]["table1"]
    agg = reg["regimes"]
    assert agg["pretrain-per"]["env_steps_to_target_mean"] == 600
    assert agg["per-expert"]["reached"] == 1
    assert agg["per-expert"]["env_steps_to_target_mean"] is None  # one seed never got there
    c = reg["claims"]
    assert c["step_ratio_scratch_over_pretrain_per"] == (2000 + 2400) / 2 / 600
    assert c["step_ratio_per-expert_over_pretrain_per"] is None
    # its budget (800) counted for the seed that never got there: a lower bound
    assert c["step_ratio_per-expert_over_pretrain_per_at_least"] == (800 + 800) / 2 / 600
    assert c["step_ratio_scratch_over_pretrain_per_at_least"] is None  # an exact ratio instead
    assert c["reward_ratio_pretrain_per_over_scratch"] == 3.0
    md = tmp_path / "B.md"
    report.render(off, reg, md)
    text = md.read_text()
    assert text.startswith("<!-- GENERATED FILE") and "| pretrain-per | [0, 1] | 2/2 |" in text
    pngs = report.plot(off, reg, tmp_path / "img")
    assert all(p.stat().st_size > 1000 for p in pngs)


def test_steps_to_levels_count_the_pretrained_policy_at_env_step_zero(tmp_path):
    curve = [{"phase": "offline", "env_steps": 0, "success": 0.62, "wall_s": 30.0},
             {"phase": "online", "env_steps": 800, "success": 0.55, "wall_s": 40.0},
             {"phase": "online", "env_steps": 1600, "success": 0.81, "wall_s": 50.0}]
    got = report.steps_to_levels(curve)
    assert got["0.5"] == {"env_steps": 0, "wall_s": 30.0}  # the pre-trained actor already
    assert got["0.7"]["env_steps"] == 1600 and got["0.8"]["env_steps"] == 1600
    assert got["0.9"] == {"env_steps": None, "wall_s": None}
    runs = tmp_path / "runs"
    for seed in (0, 1):
        _run(runs, f"scratch-s{seed}", "scratch", seed, None, 10.0, 1.0)  # 0.5 at 400, 1 at 800
        _run(runs, f"pretrain-per-s{seed}", "pretrain-per", seed, None, 10.0, 0.6)  # 0.6 at 800
    met = json.loads((runs / "pretrain-per-s0" / "metrics.json").read_text())
    met["evals"].insert(0, {"phase": "offline", "env_steps": 0, "success": 0.5, "wall_s": 1.0})
    (runs / "pretrain-per-s0" / "metrics.json").write_text(json.dumps(met))
    _, reg = report.collect(runs)
    lv = reg["regimes"]["pretrain-per"]["steps_to_level"]
    assert lv["0.5"]["env_steps"] == [0, 800] and lv["0.5"]["env_steps_mean"] == 400
    assert lv["0.7"] == {"reached": 0, "env_steps": [None, None], "env_steps_mean": None,
                         "wall_s_mean": None}
    ratios = reg["claims"]["levels"]
    assert ratios["0.5"]["ratio_scratch"] == 400 / 400 and ratios["0.6"]["ratio_scratch"] == 1.0
    assert ratios["0.7"]["ratio_scratch"] is None  # pretrain-per never got there
    md = tmp_path / "B.md"
    report.render(*report.collect(runs), md)
    assert "### Env steps to each val corridor success level" in md.read_text()


def test_regimes_of_another_algorithm_are_their_own_group(tmp_path):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        _run(runs, f"pretrain-per-s{seed}", "pretrain-per", seed, 400, 60.0, 0.95)
        _run(runs, f"scratch-s{seed}", "scratch", seed, None, 20.0, 0.3)
        _run(runs, f"scratch-td3-s{seed}", "scratch", seed, 2400, 20.0, 0.9)
    for seed in (0, 1):  # the comparison's learner is pretrain-per's algorithm
        for name in (f"pretrain-per-s{seed}", f"scratch-s{seed}"):
            res = json.loads((runs / name / "result.json").read_text())
            res["config"]["train"]["algo"] = "td3bc"
            (runs / name / "result.json").write_text(json.dumps(res))
    _, reg = report.collect(runs)
    assert list(reg["regimes"]) == ["scratch", "scratch [td3]", "pretrain-per"]
    assert reg["regimes"]["scratch"]["reached"] == 0
    assert reg["regimes"]["scratch [td3]"]["env_steps_to_target_mean"] == 2400
    assert reg["claims"]["step_ratio_scratch_over_pretrain_per"] is None  # same learner only


def test_walltime_runs_get_their_own_file_and_section(tmp_path):
    runs, wall_runs, out = tmp_path / "runs", tmp_path / "wall", tmp_path / "results"
    _run(runs, "pretrain-per-s0", "pretrain-per", 0, 400, 60.0, 0.95)
    _run(runs, "scratch-s0", "scratch", 0, None, 20.0, 0.5)  # sorts after pretrain-per
    _run(wall_runs, "pretrain-per-s0", "pretrain-per", 0, 400, 60.0, 0.95)
    (wall_runs / "half-written").mkdir()  # no result.json: skipped
    md = tmp_path / "B.md"
    assert report.main(["--runs", str(runs), "--walltime-runs", str(wall_runs), "--out",
                        str(out), "--markdown", str(md), "--img", str(tmp_path / "img"),
                        "--precision-runs", str(tmp_path / "none")]) == 0
    wall = json.loads((out / "walltime.json").read_text())
    assert [(r["run"], r["env_steps_to_target"], r["wall_s_to_target"])
            for r in wall["runs"]] == [("pretrain-per-s0", 400, 10.0)]
    first = md.read_text()
    assert "| pretrain-per-s0 | 0 | 0 | 400 | 10 |" in first
    # re-rendering from the results alone gives the same file (the JSON's sorted keys do
    # not reorder the regimes); no walltime runs, no section
    md.unlink()
    assert report.main(["--out", str(out), "--markdown", str(md), "--img",
                        str(tmp_path / "img"), "--render-only"]) == 0
    assert md.read_text() == first and "Pipeline wall time" in first
    assert report.collect_walltime(tmp_path / "missing") is None


def test_precision_runs_pair_fp32_and_bf16_per_seed(tmp_path):
    runs, prec_runs, out = tmp_path / "runs", tmp_path / "prec", tmp_path / "results"
    _run(runs, "pretrain-per-s0", "pretrain-per", 0, 400, 60.0, 0.95)
    for prec, secs in (("fp32", 12.0), ("bf16", 8.0)):
        name = f"pretrain-per-td3bc-{prec}-s0"
        _run(prec_runs, name, "pretrain-per", 0, 400, 60.0, 0.95)
        res = json.loads((prec_runs / name / "result.json").read_text())
        res["config"]["train"]["precision"] = prec
        res["train_seconds"], res["wall_s_to_target"] = secs, secs / 2
        (prec_runs / name / "result.json").write_text(json.dumps(res))
        met = json.loads((prec_runs / name / "metrics.json").read_text())
        met["evals"].insert(0, {"phase": "offline", "env_steps": 0, "success": secs / 20,
                                "wall_s": 1.0})
        (prec_runs / name / "metrics.json").write_text(json.dumps(met))
    md, img = tmp_path / "B.md", tmp_path / "img"
    assert report.main(["--runs", str(runs), "--walltime-runs", str(tmp_path / "none"),
                        "--precision-runs", str(prec_runs), "--out", str(out),
                        "--markdown", str(md), "--img", str(img)]) == 0
    prec = json.loads((out / "precision.json").read_text())
    assert [r["precision"] for r in prec["runs"]] == ["bf16", "fp32"]  # sorted by run name
    assert prec["per_seed_ratios"] == {"updates_per_train_s_bf16_over_fp32": [1.5],
                                       "wall_s_to_target_fp32_over_bf16": [1.5]}
    assert [r["success_at_switch"] for r in prec["runs"]] == [0.4, 0.6]
    assert prec["by_precision"]["fp32"]["updates_per_train_s_mean"] == 100 / 12
    text = md.read_text()
    assert "## bf16 matmuls against fp32" in text and "| pretrain-per-td3bc-fp32-s0 | 8.3 |" in text
    assert (img / "baselines_precision.png").stat().st_size > 1000
