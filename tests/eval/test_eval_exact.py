"""The exact weights evaluator (`navdata.eval.exact`): the same float32 bits on every CPU,
batch size and row position, proven here without a second kind of CPU:

- the linear kernel equals an oracle built only from elementwise float32 ``*`` and ``+``
  (correctly rounded by IEEE 754 on every CPU), for odd and even shapes;
- the compiled kernels contain no fused multiply-add (which AVX2/AVX-512 would round
  differently from a separate multiply and add);
- the activations are within one float32 ulp of a float64 libm reference;
- pinned reference actions: seeded states through each published policy, the expected
  float32 bits stored in ``tests/eval/data/pinned_actions.npz`` (regenerate only with a
  new `EVALUATOR_VERSION`: ``python tests/eval/test_eval_exact.py --write``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from navdata.eval import exact
from navdata.eval.mlp import (
    WeightsError,
    load_weights_policy,
    random_mlp_weights,
    save_mlp,
)

REPO = Path(__file__).resolve().parents[2]
POLICIES = REPO / "results" / "baselines" / "policies"
PINNED = Path(__file__).parent / "data" / "pinned_actions.npz"


def _published() -> list[str]:
    return sorted(p.name for p in POLICIES.glob("*") if (p / "actor.safetensors").is_file())


def pinned_states(n: int = 300) -> np.ndarray:
    """States in the ranges the simulator produces (beams in [0.12, 6.5] m, goal distance
    up to 20 m, bearing in [-pi, pi], previous action in [-1, 1]) plus a few extremes."""
    rng = np.random.default_rng(20261222)
    s = np.empty((n, 40), np.float32)
    s[:, :36] = rng.uniform(0.12, 6.5, (n, 36))
    s[:, 36] = rng.uniform(0.0, 20.0, n)
    s[:, 37] = rng.uniform(-np.pi, np.pi, n)
    s[:, 38:] = rng.uniform(-1.0, 1.0, (n, 2))
    s[0] = 0.0
    s[1, :36] = 6.5
    s[2, :36] = 0.12
    s[3] = -s[4]
    return s


def test_linear_equals_the_elementwise_oracle():
    rng = np.random.default_rng(0)
    for rows, n_in, n_out in [(1, 40, 256), (3, 7, 5), (4, 40, 2), (5, 41, 3), (9, 256, 256),
                              (400, 40, 256), (7, 1, 1), (0, 4, 3)]:
        x = rng.standard_normal((rows, n_in)).astype(np.float32)
        w = rng.standard_normal((n_in, n_out)).astype(np.float32)
        b = rng.standard_normal(n_out).astype(np.float32)
        got = exact.linear(x, w, b)
        assert got.dtype == np.float32 and got.shape == (rows, n_out)
        np.testing.assert_array_equal(got.view(np.uint32), exact.reference_linear(x, w, b)
                                      .view(np.uint32), err_msg=f"{(rows, n_in, n_out)}")


def test_rows_do_not_depend_on_the_batch():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((400, 40)).astype(np.float32)
    w = rng.standard_normal((40, 64)).astype(np.float32)
    b = rng.standard_normal(64).astype(np.float32)
    full = exact.linear(x, w, b)
    for size in (1, 2, 3, 5, 7, 13):
        parts = np.concatenate([exact.linear(x[i:i + size], w, b) for i in range(0, 400, size)])
        np.testing.assert_array_equal(parts.view(np.uint32), full.view(np.uint32))
    perm = rng.permutation(400)
    np.testing.assert_array_equal(exact.linear(x[perm], w, b).view(np.uint32),
                                  full[perm].view(np.uint32))


def test_no_fused_multiply_add_in_the_compiled_kernels():
    """Compiled afresh here (numba does not disassemble cached code) for this CPU: a fused
    multiply-add would round differently from the separate multiply and add the oracle does."""
    import numba as nb

    x = np.ones((5, 3), np.float32)
    args = {"_linear": (x, np.ones((3, 2), np.float32), np.ones(2, np.float32),
                        np.empty((5, 2), np.float32)),
            "_linear_row": (x[0], np.ones((3, 2), np.float32), np.ones(2, np.float32),
                            np.empty(2, np.float32)),
            "tanh32": (x,), "elu32": (x,)}
    for name, a in args.items():
        fresh = nb.njit(nogil=True)(getattr(exact, name).py_func)
        fresh(*a)
        asm = "\n".join(fresh.inspect_asm().values()).lower()
        assert "mul" in asm, name  # the disassembly is real
        for op in ("vfmadd", "vfnmadd", "vfmsub", "vfnmsub", "fmla", "fmadd"):
            assert op not in asm, f"{name}: {op}"


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ia = a.view(np.int32).astype(np.int64)
    ib = b.view(np.int32).astype(np.int64)
    ia = np.where(ia < 0, -(ia & 0x7FFFFFFF), ia)
    ib = np.where(ib < 0, -(ib & 0x7FFFFFFF), ib)
    return np.abs(ia - ib)


@pytest.mark.parametrize("name", ["tanh", "elu"])
def test_activations_are_within_one_ulp_of_libm(name):
    x = np.concatenate([np.linspace(-12, 12, 100_001), np.linspace(-1e-3, 1e-3, 20_001),
                        [0.0, -0.0, 1e-30, -1e-30, 50.0, -50.0, 1e30, -1e30]]).astype(np.float32)
    if name == "tanh":
        ref = np.array([math.tanh(float(v)) for v in x], np.float32)
        got = x.copy()
        exact.tanh32(got)
    else:
        ref = np.array([v if v > 0 else math.expm1(float(v)) for v in x], np.float32)
        got = x.copy()
        exact.elu32(got)
    assert int(_ulps(got, ref).max()) <= 1
    assert np.all(np.abs(got) <= np.maximum(np.abs(x), 1.0))


def test_activations_keep_nan_and_shape():
    x = np.array([[np.nan, 0.5], [-0.5, np.inf]], np.float32)
    t = x.copy()
    exact.tanh32(t)
    assert np.isnan(t[0, 0]) and t[1, 1] == 1.0 and t.shape == (2, 2)
    e = np.array([np.nan, -np.inf, 2.0], np.float32)
    exact.elu32(e)
    assert np.isnan(e[0]) and e[1] == -1.0 and e[2] == 2.0


def test_exp64_is_accurate():
    for v in np.linspace(-700, 700, 20_001):
        assert exact.exp64(v) == pytest.approx(math.exp(v), rel=4e-16)


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu", "leaky_relu"])
def test_policy_actions_do_not_depend_on_the_batch(tmp_path, activation):
    cfg = {"architecture": "mlp", "layers": [40, 33, 17, 2], "activation": activation,
           "output": "tanh", "inputs": "state"}
    path = save_mlp(tmp_path / "m.safetensors", random_mlp_weights(cfg["layers"], 3), cfg)
    policy, _ = load_weights_policy(path)
    states = pinned_states(64)
    full = policy.act({"state": states})
    for size in (1, 7):
        parts = np.concatenate([policy.act({"state": states[i:i + size]})
                                for i in range(0, 64, size)])
        np.testing.assert_array_equal(parts.view(np.uint32), full.view(np.uint32))
    assert policy.batch_invariant


def test_input_scale_must_be_finite(tmp_path):
    cfg = {"architecture": "mlp", "layers": [40, 8, 2], "activation": "relu",
           "output": "tanh", "inputs": "state"}
    path = save_mlp(tmp_path / "m.safetensors", random_mlp_weights(cfg["layers"], 0), cfg)
    for bad in ("NaN", "Infinity", "[1e39]", "true", '"x"'):
        text = json.dumps(cfg)[:-1] + f', "input_scale": {bad}}}'
        (tmp_path / "m.json").write_text(text)
        with pytest.raises(WeightsError, match="input_scale' must hold finite numbers"):
            load_weights_policy(path)


def _pinned_actions() -> dict[str, np.ndarray]:
    states = pinned_states()
    out = {"states": states, "evaluator": np.array(exact.EVALUATOR_VERSION)}
    for name in _published():
        policy, _ = load_weights_policy(POLICIES / name / "actor.safetensors")
        out[name] = policy.act({"state": states})
    return out


@pytest.mark.skipif(not _published(), reason="published policies not in this checkout")
def test_pinned_reference_actions():
    """The published policies give the stored float32 bits on this CPU (they were written
    on another): the proof that any x86-64 machine scores them the same."""
    stored = np.load(PINNED)
    assert str(stored["evaluator"]) == exact.EVALUATOR_VERSION
    np.testing.assert_array_equal(stored["states"], pinned_states())
    got = _pinned_actions()
    assert sorted(k for k in stored.files if k not in ("states", "evaluator")) == _published()
    for name in _published():
        diff = np.flatnonzero((got[name].view(np.uint32) != stored[name].view(np.uint32))
                              .any(axis=1))
        assert diff.size == 0, f"{name}: {diff.size} of 300 actions differ, first state {diff[:1]}"


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    PINNED.parent.mkdir(exist_ok=True)
    np.savez_compressed(PINNED, **_pinned_actions())
    print(f"wrote {PINNED} ({exact.EVALUATOR_VERSION}, {len(_published())} policies)")


HIST = {"architecture": "history-mlp", "history": 3, "layers": [120, 16, 2],
        "activation": "tanh", "output": "tanh", "inputs": "state"}


def _hist_forward(weights, frames: np.ndarray) -> np.ndarray:
    """The reference: frames (N, K, 40) oldest first -> actions, elementwise float32 only."""
    x = frames.reshape(len(frames), -1).astype(np.float32)
    for w, b in weights:  # hidden and output activations are both tanh here
        x = exact.reference_linear(x, np.ascontiguousarray(w.T), b)
        exact.tanh32(x)
    return x


def test_history_mlp_stacks_each_envs_own_states(tmp_path):
    weights = random_mlp_weights(HIST["layers"], 5)
    policy, _ = load_weights_policy(save_mlp(tmp_path / "h.safetensors", weights, HIST))
    assert policy.batch_invariant and policy.history == 3
    s = pinned_states(4 * 5).reshape(5, 4, 40)  # 5 steps of 4 envs
    policy.reset(np.arange(4))
    got = [policy.act({"state": s[0]})]
    got.append(policy.act({"state": s[1]}))
    policy.reset(np.array([2]))  # env 2 starts a new episode at step 2
    got += [policy.act({"state": s[t]}) for t in (2, 3, 4)]
    # env 0 at step 4: its last three states; at step 1: step 0 padded
    np.testing.assert_array_equal(got[4][0], _hist_forward(weights, s[None, 2:5, 0])[0])
    np.testing.assert_array_equal(got[1][0], _hist_forward(weights, s[None, [0, 0, 1], 0])[0])
    # env 2 after its reset: its new episode only
    np.testing.assert_array_equal(got[2][2], _hist_forward(weights, s[None, [2, 2, 2], 2])[0])
    np.testing.assert_array_equal(got[4][2], _hist_forward(weights, s[None, 2:5, 2])[0])
    # one env alone gives the same bits as in the batch
    alone, _ = load_weights_policy(tmp_path / "h.safetensors")
    seq = [alone.act({"state": s[t, 1:2]}) for t in range(5)]
    for t in range(5):
        np.testing.assert_array_equal(seq[t][0], got[t][1])


def test_history_mlp_config_errors(tmp_path):
    path = save_mlp(tmp_path / "h.safetensors", random_mlp_weights(HIST["layers"], 0), HIST)
    for cfg, msg in [
        (dict(HIST, history=1), r"'history' of a history-mlp must be an integer in \[2, 16\]"),
        (dict(HIST, history=17), "must be an integer in"),
        ({k: v for k, v in HIST.items() if k != "history"}, "must be an integer in"),
        (dict(HIST, layers=[40, 16, 2]), r"must map 3 x 40 state inputs"),
        (dict(HIST, architecture="mlp"), "'history' needs \"architecture\": \"history-mlp\""),
    ]:
        (tmp_path / "h.json").write_text(json.dumps(cfg))
        with pytest.raises(WeightsError, match=msg):
            load_weights_policy(path)


def test_history_mlp_scores_sandboxed_in_the_memory_track(tmp_path, tiny_suite):
    from navdata.eval.determinism import check_determinism
    from navdata.eval.harness import EvalConfig, evaluate
    from navdata.eval.leaderboard import checks_of, track_of
    from navdata.eval.results import read_summary, write_result
    from navdata.eval.submission import load_submission

    d = tmp_path / "hist"
    save_mlp(d / "actor.safetensors", random_mlp_weights(HIST["layers"], 2), HIST)
    sub = load_submission(str(d), policy_id="hist")
    res = evaluate(sub, tiny_suite)
    assert not res.episodes["failed"].any()
    res.extra["determinism"] = check_determinism(sub, tiny_suite, res, sample=8)
    assert res.extra["determinism"]["identical"]
    s = read_summary(write_result(res, tmp_path / "r"))
    assert track_of(s) == "learned with memory" and checks_of(s).startswith("exact")
    again = evaluate(sub, tiny_suite, config=EvalConfig(batch_size=1))
    for col in ("steps", "path_length", "success"):
        np.testing.assert_array_equal(again.episodes[col], res.episodes[col])
