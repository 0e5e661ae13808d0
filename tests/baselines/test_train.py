"""The training loop end to end on a tiny generated dataset: it learns, it checkpoints in the
harness's format, it resumes, and every bad input stops with one line and no torn files."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines import io, train
from baselines.td3 import TD3, Args
from navdata.dataset import generate
from navdata.eval.mlp import load_weights_policy
from navdata.eval.suite import load_suite


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("baselines")
    data = root / "smoke"
    generate("smoke-v1", episodes=8, out=data)
    suite = root / "suite.json"
    load_suite("navdata-v1-val").subset(1).save(suite)
    return {"data": data, "suite": suite, "root": root}


def _argv(smoke, out, *extra) -> list[str]:
    return ["--dataset", str(smoke["data"]), "--out", str(out), "--eval-suite",
            str(smoke["suite"]), "--eval-family", "all", "--final-eval-all", "false",
            "--batch-size", "64", "--log-every", "10", *extra]


def _no_torn_files(out: Path) -> None:
    assert not list(out.glob("*.tmp")) and not list(out.glob("*.old"))


def _offline(smoke, out, **kw) -> train.Trainer:
    args = train.TrainArgs(algo="td3bc", regime="offline", dataset=str(smoke["data"]),
                           out=str(out), offline_updates=150, eval_every=150, log_every=50,
                           batch_size=64, eval_suite=str(smoke["suite"]), eval_family="all",
                           final_eval_all=False)
    return train.Trainer(args, Args(**kw))


def _td3bc_objective(agent, actor, s, a) -> float:
    """TD3+BC's actor loss of `actor` under the agent's (final) critic, whole dataset."""
    with torch.no_grad():
        pi = actor(s)
        q = agent.critics(s, pi)[0]
        return float(-2.5 / q.abs().mean() * q.mean() + (pi - a).square().mean())


def test_offline_td3bc_improves_its_objective_and_exports_for_the_harness(smoke, tmp_path):
    out = tmp_path / "run"
    trainer = _offline(smoke, out)
    s, a = (torch.from_numpy(trainer.data[k]) for k in ("s", "a"))
    initial = copy.deepcopy(trainer.agent.actor)
    res = trainer.run()
    # the trained actor beats its own initialisation under the critic it was trained with
    before = _td3bc_objective(trainer.agent, initial, s, a)
    after = _td3bc_objective(trainer.agent, trainer.agent.actor, s, a)
    assert after < before - 0.5, (before, after)
    assert res["updates"] == 150 and res["offline_losses"]["critic_loss"]["end"] > 0
    # the checkpoint is a weights-only submission reproducing the trained actor
    policy, _ = load_weights_policy(out / "checkpoint" / "actor.safetensors")
    with torch.no_grad():
        want = trainer.agent.actor(s[:32]).numpy()
    np.testing.assert_allclose(policy.act({"state": s[:32].numpy()}), want, atol=1e-4)
    cfg = json.loads((out / "checkpoint" / "config.json").read_text())
    assert cfg["train"]["algo"] == "td3bc" and cfg["dataset"]["name"] == "smoke-v1"
    assert len(cfg["dataset"]["hash"]) == 64 and cfg["navdata_version"]
    assert (out / "offline" / "actor.json").is_file() and (out / "best").is_dir()
    _no_torn_files(out)


def test_bc_term_alone_imitates_the_data(smoke, tmp_path):
    trainer = _offline(smoke, tmp_path / "bc", bc_alpha=0.0)  # lambda = 0: pure BC
    s, a = (torch.from_numpy(trainer.data[k]) for k in ("s", "a"))
    with torch.no_grad():
        before = float((trainer.agent.actor(s) - a).square().mean())
    trainer.run()
    with torch.no_grad():
        after = float((trainer.agent.actor(s) - a).square().mean())
    assert after < 0.5 * before, (before, after)


def test_online_bc_alpha_takes_over_at_the_phase_switch(smoke, tmp_path):
    args = train.TrainArgs(algo="td3bc", regime="pretrain-per", dataset=str(smoke["data"]),
                           out=str(tmp_path / "run"), offline_updates=30, online_env_steps=40,
                           num_envs=4, eval_every=1000, log_every=10, batch_size=64,
                           eval_suite=str(smoke["suite"]), eval_family="all",
                           final_eval_all=False)
    trainer = train.Trainer(args, Args(bc_alpha=0.0, online_bc_alpha=0.4))
    seen = []
    update = trainer.agent.update
    trainer.agent.update = lambda b: (seen.append(trainer.agent.bc_alpha), update(b))[1]
    trainer.run()
    assert seen[:30] == [0.0] * 30 and set(seen[30:]) == {0.4} and len(seen) > 30


@pytest.mark.parametrize("regime", ["pretrain-per", "rlpd"])
def test_online_regimes_step_the_batched_sim_and_resume(smoke, tmp_path, regime):
    out = tmp_path / regime
    argv = _argv(smoke, out, "--algo", "td3", "--regime", regime, "--offline-updates", "20",
                 "--num-envs", "4", "--random-env-steps", "8", "--eval-every", "1000",
                 "--checkpoint-every", "10")
    assert train.main([*argv, "--online-env-steps", "120"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["env_steps"] >= 100 and res["updates"] > 20
    assert (out / "checkpoint" / "replay.npz").is_file()
    first = res["updates"]
    assert train.main([*argv, "--online-env-steps", "200", "--resume", "true"]) == 0
    res2 = json.loads((out / "result.json").read_text())
    assert res2["env_steps"] > res["env_steps"] and res2["updates"] > first
    _no_torn_files(out)


def test_help_comes_from_the_dataclass_docstrings(capsys):
    with pytest.raises(SystemExit):
        train.main(["--help"])
    text = capsys.readouterr().out
    assert "--expert-bonus" in text and "DDPGfD" in text and "--bc-alpha" in text


def _fails(capsys, argv, match) -> None:
    assert train.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("baselines: error: ") and match in err[-1], err[-1]


def test_bf16_precision_trains_and_is_recorded(smoke, tmp_path, capsys):
    out = tmp_path / "bf16"
    argv = _argv(smoke, out, "--algo", "td3bc", "--regime", "pretrain-per",
                 "--offline-updates", "30", "--online-env-steps", "32", "--num-envs", "4",
                 "--eval-every", "1000")
    assert train.main([*argv, "--precision", "bf16"]) == 0
    cfg = json.loads((out / "checkpoint" / "config.json").read_text())
    assert cfg["train"]["precision"] == "bf16"
    res = json.loads((out / "result.json").read_text())
    assert res["updates"] > 30 and np.isfinite(res["offline_losses"]["critic_loss"]["end"])
    load_weights_policy(out / "checkpoint" / "actor.safetensors")  # float32 weights, as ever
    # a resume must not switch the precision (a changed config)
    _fails(capsys, [*argv, "--precision", "fp32", "--resume", "true"], "precision")
    _fails(capsys, _argv(smoke, tmp_path / "o", "--precision", "fp16"),
           "unknown precision 'fp16'")


def test_dataset_failing_validation(smoke, tmp_path, capsys):
    bad = tmp_path / "bad"
    shutil.copytree(smoke["data"], bad)
    parquet = next(bad.glob("data/*/*.parquet"))
    parquet.write_bytes(parquet.read_bytes()[:-100])
    _fails(capsys, _argv({**smoke, "data": bad}, tmp_path / "o", "--regime", "offline"),
           "fails validation")
    assert not (tmp_path / "o" / "checkpoint").exists()


def test_dataset_with_wrong_state_dimension(smoke, tmp_path, capsys, monkeypatch):
    from navdata.dataset.reader import NavDataset

    real = NavDataset.transitions

    def narrow(self, *a, **k):
        t = real(self, *a, **k)
        return {**t, "s": t["s"][:, :36], "s_next": t["s_next"][:, :36]}

    monkeypatch.setattr(NavDataset, "transitions", narrow)
    _fails(capsys, _argv(smoke, tmp_path / "o", "--regime", "offline"), "(M, 40)")
    with pytest.raises(io.TrainError, match="actions"):
        io.check_transitions({"s": np.zeros((3, 40)), "a": np.zeros((3, 3))}, 40, 2, "x")


def test_checkpoint_of_another_architecture_and_changed_resume(smoke, tmp_path, capsys):
    sac = tmp_path / "sac"
    assert train.main(_argv(smoke, sac, "--algo", "sac", "--regime", "offline",
                            "--offline-updates", "10", "--eval-every", "10")) == 0
    _fails(capsys, _argv(smoke, tmp_path / "td3", "--algo", "td3", "--regime",
                         "pretrain-per", "--init-from", str(sac / "checkpoint")),
           "another architecture")
    _fails(capsys, _argv(smoke, sac, "--algo", "sac", "--regime", "offline",
                         "--offline-updates", "10", "--eval-every", "10", "--resume", "true",
                         "--actor-lr", "1e-3"), "config changed (actor_lr")
    _no_torn_files(sac)


def test_diverging_loss_stops_and_keeps_the_last_good_checkpoint(smoke, tmp_path, capsys,
                                                                 monkeypatch):
    real = TD3.update

    def poisoned(self, b):
        out = real(self, b)
        if self.n_updates > 25:
            out["critic_loss"] = out["critic_loss"] * float("nan")
        return out

    monkeypatch.setattr(TD3, "update", poisoned)
    out = tmp_path / "nan"
    _fails(capsys, _argv(smoke, out, "--algo", "td3", "--regime", "offline",
                         "--offline-updates", "100", "--eval-every", "1000",
                         "--checkpoint-every", "20"), "critic_loss diverged")
    d, cfg, state = io.read_checkpoint(out / "checkpoint")
    assert cfg["updates"] == 20 and state["n_updates"] == 20
    assert all(torch.isfinite(v).all() for v in state["modules"]["critics"].values())
    _no_torn_files(out)


def test_interrupted_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    from baselines.nets import Actor, mlp_config

    actor = Actor(40)
    w = actor.export_weights()
    io.save_checkpoint(tmp_path / "ck", w, mlp_config(actor), {"n": 1}, {"x": torch.ones(2)})

    def crash(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(OSError):
        io.save_checkpoint(tmp_path / "ck", w, mlp_config(actor), {"n": 2}, {})
    d, cfg, state = io.read_checkpoint(tmp_path / "ck")
    assert cfg == {"n": 1} and d == tmp_path / "ck"
    load_weights_policy(d / "actor.safetensors")


def test_same_seed_and_config_give_the_same_actor_bytes(smoke, tmp_path):
    blobs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        assert train.main(_argv(smoke, out, "--algo", "td3", "--regime", "pretrain-per",
                                "--offline-updates", "15", "--online-env-steps", "64",
                                "--num-envs", "4", "--random-env-steps", "8",
                                "--eval-every", "1000", "--seed", "3")) == 0
        blobs.append((out / "checkpoint" / "actor.safetensors").read_bytes())
    assert blobs[0] == blobs[1]
