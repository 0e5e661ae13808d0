"""Weights-only policies: push-policy to the Hub stand-in, serve with olah, eval hf://..."""

from __future__ import annotations

import json
from pathlib import Path

import hubservers
import pytest
from conftest import FAKE_TOKEN, require_olah

from navdata.cli import main
from navdata.eval.mlp import random_mlp_weights, save_mlp
from navdata.hub import HubError, card_header, pull_policy, push_policy
from navdata.sources import load_submission

CFG = {"architecture": "mlp", "layers": [40, 16, 2]}


def _ckpt(root: Path, seed: int = 0) -> Path:
    save_mlp(root / "actor.safetensors", random_mlp_weights(CFG["layers"], seed), CFG)
    (root / "optimizer.pt").write_bytes(b"not for the Hub")
    return root


def _eval(capsys, policy: str, out: Path | None = None) -> dict:
    argv = ["eval", "--policy", policy, "--suite", "navdata-v1-test", "--limit", "1", "--json"]
    assert main(argv + (["--out", str(out)] if out else [])) == 0
    return json.loads(capsys.readouterr().out)


def test_push_policy_with_results_then_eval_from_hub(mirrors, standin, hf_env, tmp_path,
                                                     monkeypatch, capsys, request, repo_id):
    require_olah()
    ckpt = _ckpt(tmp_path / "ckpt")
    local = _eval(capsys, str(ckpt / "actor.safetensors"), tmp_path / "result")
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    with pytest.raises(HubError, match="results are for policy hash"):  # not this policy's
        push_policy(_ckpt(tmp_path / "other", seed=1), repo_id, results=tmp_path / "result")
    assert standin.commits == []
    assert main(["push-policy", str(ckpt), repo_id, "--results", str(tmp_path / "result"),
                 "--version", "1.0.0"]) == 0
    assert "tagged v1.0.0" in capsys.readouterr().out
    repo = mirrors / "models" / repo_id
    files = hubservers.git(repo, "ls-tree", "-r", "--name-only", "main").split()
    assert sorted(files) == [".gitattributes", "README.md", "actor.json", "actor.safetensors",
                             "eval/summary.json"]  # weights only: no optimizer, no code
    card = hubservers.git(repo, "show", "main:README.md") + "\n"
    meta = card_header(card)
    assert meta["navdata"]["policy_hash"] == local["policy_hash"]
    res = meta["navdata"]["results"]
    assert (res["suite"], res["suite_hash"]) == (local["suite"], local["suite_hash"])
    assert res["success"] == local["overall"]["success"]
    [entry] = meta["model-index"]
    assert entry["results"][0]["dataset"]["revision"] == local["suite_hash"]
    assert FAKE_TOKEN not in card

    request.getfixturevalue("olah")  # HF_ENDPOINT -> the session's olah
    remote = _eval(capsys, f"hf://{repo_id}@v1.0.0")
    assert remote["policy"] == f"{repo_id}@v1.0.0" and remote["policy_kind"] == "weights"
    assert remote["policy_hash"] == local["policy_hash"]
    assert remote["overall"] == local["overall"]  # the same weights, the same numbers


def test_tampered_or_foreign_policies_are_refused(mirrors, olah, hf_env, tmp_path, repo_id):
    ckpt = _ckpt(tmp_path / "ckpt")
    # a repo holding code and no navdata card: refused, and its code is never downloaded
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "policy.py").write_text("raise SystemExit('must never run')\n")
    for name in ("actor.safetensors", "actor.json"):
        (foreign / name).write_bytes((ckpt / name).read_bytes())
    hubservers.serve_folder(mirrors, repo_id + "-foreign", foreign, [], repo_type="models")
    with pytest.raises(HubError, match="not a navdata weights-only policy"):
        load_submission(f"hf://{repo_id}-foreign")
    assert not list(hf_env.rglob("policy.py"))

    # a navdata card whose weights were swapped afterwards: sha256 mismatch, refused
    from navdata.eval.mlp import check_config, load_weights_policy
    from navdata.hub import _sha256_bytes, render_model_card

    _, h = load_weights_policy(ckpt / "actor.safetensors")
    blobs = {n: (ckpt / n).read_bytes() for n in ("actor.safetensors", "actor.json")}
    good = tmp_path / "good"
    good.mkdir()
    (good / "README.md").write_text(render_model_card(
        repo_id + "-swapped", h, check_config(CFG), {k: _sha256_bytes(v) for k, v in blobs.items()},
        None))
    _ckpt(good, seed=7)
    hubservers.serve_folder(mirrors, repo_id + "-swapped", good, ["v1.0.0"], repo_type="models")
    with pytest.raises(HubError, match="actor.safetensors is missing or does not match"):
        pull_policy(f"hf://{repo_id}-swapped@v1.0.0")
    assert not list(hf_env.glob("hub/models--navdata--*-swapped/snapshots/*"))
