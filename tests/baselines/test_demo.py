"""The pipeline in miniature (`python -m baselines.demo --small`) end to end: every stage runs
and every artefact it names exists and is valid."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from baselines import demo
from baselines.demo import STAGES, PipelineConfig

rerun = pytest.importorskip("rerun", reason="the viz extra (rerun-sdk) is not installed")


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> tuple[Path, dict, str]:
    out = tmp_path_factory.mktemp("demo") / "out"
    cfg = dataclasses.replace(PipelineConfig.small(out), episodes=3, tasks_per_family=1)
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        argv = ["--small", "--out", str(out), "--episodes", str(cfg.episodes),
                "--tasks-per-family", str(cfg.tasks_per_family)]
        assert demo.main(argv) == 0
    return out, json.loads((out / "demo.json").read_text()), buf.getvalue()


def _read(path: Path) -> dict[str, list]:
    """entity path -> its chunks' record batches, read with Rerun's own reader."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for ch in RrdReader(str(path)).stream().to_chunks():
        out.setdefault(ch.entity_path, []).append(ch.to_record_batch())
    return out


def _texts(rrd: dict[str, list], entity: str) -> list[str]:
    return [t for b in rrd.get(entity, []) if "TextDocument:text" in b.schema.names
            for v in b.column("TextDocument:text").to_pylist() if v for t in v]


def test_every_stage_ran_and_is_reported(small):
    out, rep, stdout = small
    assert list(rep["stages"]) == list(STAGES)
    assert all(s >= 0 for s in rep["stages"].values())
    assert rep["config"]["episodes"] == 3 and rep["config"]["bc_updates"] == 300
    assert rep["pretrain"]["updates"] == 300
    assert rep["finetune"]["env_steps"] > 0 and rep["finetune"]["updates"] > 0
    for name in ("td3bc-pretrain-per-demo", "expert", "goal-seeker", "random"):
        assert name in rep["scores"]
        assert f"\n{name} " in stdout  # the printed score table has its row
    for key in ("success", "collision", "timeout", "spl"):
        assert key in stdout.splitlines()[[i for i, ln in enumerate(stdout.splitlines())
                                           if ln.startswith("policy")][0]]
    for p in rep["paths"].values():
        assert Path(p).exists(), p
        assert p in stdout


def test_dataset_validates_and_checkpoint_loads(small):
    out, rep, _ = small
    from navdata.dataset import load, validate
    from navdata.eval.mlp import load_weights_policy
    from navdata.sim.config import STATE_DIM

    ds_path = rep["paths"]["dataset"]
    assert validate(ds_path) == []
    assert len(load(ds_path)) == 3
    ckpt = Path(rep["paths"]["checkpoint"])
    assert (ckpt / "actor.safetensors").is_file() and (ckpt / "actor.json").is_file()
    cfg = json.loads((ckpt / "config.json").read_text())
    assert cfg["train"]["regime"] == "pretrain-per" and cfg["train"]["init_from"]
    policy, _ = load_weights_policy(ckpt / "actor.safetensors")
    state = np.random.default_rng(0).uniform(0.0, 3.0, (5, STATE_DIM)).astype(np.float32)
    a = policy.act({"state": state})
    assert a.shape == (5, 2) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)


def test_learned_row_in_results_and_leaderboard(small):
    out, rep, _ = small
    from navdata.eval.results import read_summary

    s = read_summary(out / "results" / "td3bc-pretrain-per-demo")
    assert s["policy"] == "td3bc-pretrain-per-demo"
    assert s["overall"]["episodes"] == 4  # one task of each of the four families
    assert rep["scores"]["td3bc-pretrain-per-demo"]["overall"] == s["overall"]
    board = (out / "LEADERBOARD.md").read_text()
    for name in ("td3bc-pretrain-per-demo", "expert", "goal-seeker", "random"):
        assert name in board


def test_recordings_are_readable_rrds(small):
    out, rep, _ = small
    from navdata.eval.results import read_episodes

    learned = _read(out / "learned.rrd")
    assert {"/map/robot", "/map/world/walls", "/map/goal", "/info"} <= set(learned)
    docs = _texts(learned, "/info")
    assert rep["record"]["learned_episodes"] == len(docs) == 2
    ids = set(read_episodes(out / "results" / "td3bc-pretrain-per-demo")["task_id"])
    assert all(any(t in d.splitlines()[0] for t in ids) for d in docs)
    view = _read(out / "dataset.rrd")
    assert {"/map/robot", "/map/world/walls", "/map/scan"} <= set(view)


def test_bad_settings_are_one_line_errors(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert demo.main(["--small", "--out", str(f)]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    assert demo.main(["--small", "--out", str(tmp_path / "o"), "--episodes", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("baselines.demo: error: episodes must be >= 1") and "\n" == err[-1]
    assert not (tmp_path / "o").exists()


def test_a_missing_extra_stops_before_any_stage(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "safetensors" else real(name, *a))
    assert demo.main(["--small", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == "baselines.demo: error: the learner needs safetensors: pip install " \
        "'navdata[train]'\n"
    assert not (tmp_path / "o").exists()
