"""Weights-only submissions: loading, shape checks, and the numpy forward pass."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navdata.eval.mlp import WeightsError, load_weights_policy, random_mlp_weights, save_mlp

LAYERS = [40, 32, 32, 2]
CFG = {"architecture": "mlp", "layers": LAYERS, "activation": "relu", "output": "tanh",
       "inputs": "state"}


def _save(tmp_path, layers=LAYERS, cfg=CFG):
    return save_mlp(tmp_path / "m.safetensors", random_mlp_weights(layers, 0), cfg)


def test_forward_matches_hand_computation(tmp_path):
    w = random_mlp_weights(LAYERS, 1)
    path = save_mlp(tmp_path / "m.safetensors", w, CFG)
    policy, h = load_weights_policy(path)
    x = np.random.default_rng(0).random((5, 40), dtype=np.float32)
    ref = x
    for i, (wi, bi) in enumerate(w):
        ref = ref @ wi.T + bi
        if i < len(w) - 1:
            ref = np.maximum(ref, 0)
    np.testing.assert_allclose(policy.act({"state": x}), np.tanh(ref), rtol=1e-5, atol=1e-6)
    assert len(h) == 64 and load_weights_policy(path)[1] == h


def test_matches_torch_actor(tmp_path):
    torch = pytest.importorskip("torch")
    from safetensors.torch import save_file

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(40, 256), torch.nn.ReLU(),
                              torch.nn.Linear(256, 256), torch.nn.ReLU(),
                              torch.nn.Linear(256, 256), torch.nn.ReLU(),
                              torch.nn.Linear(256, 2), torch.nn.Tanh())
    save_file({f"net.{k}": v.contiguous() for k, v in net.state_dict().items()},
              str(tmp_path / "actor.safetensors"))
    cfg = dict(CFG, layers=[40, 256, 256, 256, 2])
    (tmp_path / "actor.json").write_text(json.dumps(cfg))
    policy, _ = load_weights_policy(tmp_path / "actor.safetensors")
    x = np.random.default_rng(1).random((7, 40), dtype=np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(policy.act({"state": x}), ref, rtol=1e-4, atol=1e-5)


def test_wrong_shapes_are_one_line_errors(tmp_path):
    path = _save(tmp_path)
    (tmp_path / "m.json").write_text(json.dumps(dict(CFG, layers=[40, 64, 32, 2])))
    with pytest.raises(WeightsError, match=r"tensor 'layers.0.weight' has shape \(32, 40\)"):
        load_weights_policy(path)
    (tmp_path / "m.json").write_text(json.dumps(dict(CFG, layers=[40, 32, 2])))
    with pytest.raises(WeightsError, match="3 weight tensors, config 'layers' needs 2"):
        load_weights_policy(path)


def test_bad_configs(tmp_path):
    path = _save(tmp_path)
    for cfg, msg in [
        (dict(CFG, architecture="transformer"), "unknown architecture 'transformer'"),
        (dict(CFG, layers=[36, 32, 32, 2]), "must map 40 state inputs"),
        (dict(CFG, activation="gelu"), "unknown activation 'gelu'"),
        (dict(CFG, inputs="scan"), "unknown inputs 'scan'"),
    ]:
        (tmp_path / "m.json").write_text(json.dumps(cfg))
        with pytest.raises(WeightsError, match=msg) as e:
            load_weights_policy(path)
        assert "\n" not in str(e.value)


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(WeightsError, match="weights file not found"):
        load_weights_policy(tmp_path / "none.safetensors")
    path = _save(tmp_path)
    (tmp_path / "m.json").unlink()
    with pytest.raises(WeightsError, match="weights config not found"):
        load_weights_policy(path)
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00not json")
    (tmp_path / "bad.json").write_text(json.dumps(CFG))
    with pytest.raises(WeightsError, match="not a valid safetensors file"):
        load_weights_policy(bad)


def test_oversized_weights_file_refused(tmp_path):
    path = save_mlp(tmp_path / "m.safetensors", random_mlp_weights([40, 2], 0),
                    dict(CFG, layers=[40, 2]))
    with path.open("ab") as f:
        f.write(b"\0" * (2 << 20))
    with pytest.raises(WeightsError, match="larger than the .* bytes the config.s layers allow"):
        load_weights_policy(path)


def test_sparse_weights_file_and_huge_configs_refused(tmp_path):
    """A sparse 4 GiB file is refused after reading at most the config's bound (no
    MemoryError); a config whose layers alone exceed the limit is refused unread."""
    path = _save(tmp_path)
    with path.open("r+b") as f:
        f.truncate(4 << 30)
    with pytest.raises(WeightsError, match="larger than"):
        load_weights_policy(path)
    (tmp_path / "m.json").write_text(json.dumps(dict(CFG, layers=[40, 1 << 20, 1 << 20, 2])))
    with pytest.raises(WeightsError, match="more than the limit"):
        load_weights_policy(path)


def test_weights_run_under_the_sandbox_limits(tmp_path, tiny_suite):
    """A valid but slow MLP hits the step and total time limits; one that does not fit the
    memory limit fails to start: the evaluation goes on and records why."""
    from navdata.eval.harness import EvalConfig, evaluate
    from navdata.eval.sandbox import SandboxConfig
    from navdata.eval.submission import load_submission

    layers = [40, 2048, 2048, 2]  # 16 MiB of weights, a few ms per batch-1 step
    path = save_mlp(tmp_path / "slow" / "actor.safetensors", random_mlp_weights(layers, 0),
                    dict(CFG, layers=layers))
    slow = SandboxConfig(step_timeout=0.001, total_timeout=20.0, startup_timeout=30.0)
    res = evaluate(load_submission(str(path.parent), sandbox=slow), tiny_suite, tasks=[0, 1],
                   config=EvalConfig(max_policy_failures=0))
    assert res.episodes["failed"].all()
    assert "timed out" in res.episodes["failure_reason"][0]
    small = SandboxConfig(memory_limit=256 << 20, startup_timeout=30.0)
    big = [40, 4096, 4096, 2]  # 64 MiB of float32 weights: read, parsed, transposed
    zeros = [(np.zeros((o, i), np.float32), np.zeros(o, np.float32))
             for i, o in zip(big[:-1], big[1:], strict=True)]
    path = save_mlp(tmp_path / "big" / "actor.safetensors", zeros, dict(CFG, layers=big))
    res = evaluate(load_submission(str(path.parent), sandbox=small), tiny_suite, tasks=[0])
    assert res.episodes["failed"].all()
    assert "memory" in res.episodes["failure_reason"][0]
