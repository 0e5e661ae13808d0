"""What the exact weights evaluator costs: the numpy forward against `navdata.eval.exact`.

    .venv/bin/python benchmarks/eval_exact.py [--policy results/baselines/policies/NAME]
        [--suite navdata-v1-test] [--rounds 2]

Two measurements, same run, interleaved rounds:

1. the forward pass alone, the reference actor's shape (40-256-256-256-2) at batch 400,
   7 and 1: numpy (``x @ w + b``, OpenBLAS at 1 thread, numpy's ``tanh``: the evaluator
   before `exact-1`) against the exact kernels;
2. the whole evaluation of a published policy on the 400-task suite, sandboxed: as a
   weights submission (the exact evaluator) against the numpy forward of before, run in
   the same sandbox as a code submission holding the same weights (a weights worker
   always runs the exact one): ``sandboxed_exact_over_numpy`` is the issue's ratio
   (target <= 1.2); and in-process (no sandbox), ``inprocess_exact_over_numpy``.

The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.harness import EvalConfig, evaluate
from navdata.eval.mlp import MLPPolicy, load_weights_policy
from navdata.eval.suite import load_suite

REPO = Path(__file__).resolve().parents[1]
DEFAULT_POLICY = REPO / "results" / "baselines" / "policies" / "pretrain-per-td3bc-all-s0"


class NumpyMLP(MLPPolicy):
    """The forward pass of the evaluator before `exact-1` (numpy matmul and tanh)."""

    batch_invariant = False

    def act(self, obs: Any) -> np.ndarray:
        x = np.asarray(obs["state"], np.float32) * self._scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            x = x @ w
            x += b
            if i < last:
                x = np.maximum(x, 0.0, out=x)
        return np.tanh(x)


CODE_SUBMISSION = """
from pathlib import Path

import numpy as np

from navdata.eval.mlp import load_weights_policy


class NumpyMLP:
    privileged = False

    def __init__(self):
        here = Path(__file__).parent
        self.mlp, _ = load_weights_policy(here / "actor.safetensors")

    def reset(self, env_ids, *, worlds=None, goals=None):
        pass

    def act(self, obs):
        x = np.asarray(obs["state"], np.float32) * self.mlp._scale
        last = len(self.mlp.weights) - 1
        for i, (w, b) in enumerate(self.mlp.weights):
            x = x @ w
            x += b
            if i < last:
                x = np.maximum(x, 0.0, out=x)
        return np.tanh(x)


def make_policy():
    return NumpyMLP()
"""
"""The evaluator before `exact-1`, as a code submission (the same sandbox, numpy forward)."""


def _time_forward(policy: MLPPolicy, states: np.ndarray, seconds: float) -> float:
    policy.act({"state": states})
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        policy.act({"state": states})
        n += 1
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=DEFAULT_POLICY)
    ap.add_argument("--suite", default="navdata-v1-test")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=2.0, help="per forward timing")
    args = ap.parse_args()

    from threadpoolctl import threadpool_limits

    exact, _ = load_weights_policy(args.policy / "actor.safetensors")
    plain = NumpyMLP([(w.T, b) for w, b in exact.weights], exact.config)
    suite = load_suite(args.suite)
    rng = np.random.default_rng(0)
    out: dict[str, Any] = {"forward_us": {}, "eval_s": {"numpy": [], "exact": [],
                                                         "sandboxed_exact": []}}
    with threadpool_limits(1):
        for batch in (400, 7, 1):
            s = rng.uniform(0, 3.5, (batch, 40)).astype(np.float32)
            t_np = [_time_forward(plain, s, args.seconds) for _ in range(args.rounds)]
            t_ex = [_time_forward(exact, s, args.seconds) for _ in range(args.rounds)]
            out["forward_us"][str(batch)] = {"numpy": min(t_np), "exact": min(t_ex),
                                             "ratio": min(t_ex) / min(t_np)}
            print(f"forward batch {batch}: numpy {min(t_np):.1f} us, exact {min(t_ex):.1f} us "
                  f"({min(t_ex) / min(t_np):.2f}x)", flush=True)
    cfg = EvalConfig()
    evaluate(exact, suite, tasks=[0], config=cfg)  # compile
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="eval-exact-"))
    for f in ("actor.safetensors", "actor.json"):
        (tmp / f).write_bytes((args.policy / f).read_bytes())
    (tmp / "policy.py").write_text(CODE_SUBMISSION)
    out["eval_s"]["sandboxed_numpy"] = []
    for r in range(args.rounds):
        for name, pol in (("numpy", plain), ("exact", exact),
                          ("sandboxed_numpy", str(tmp)), ("sandboxed_exact", str(args.policy))):
            t0 = time.perf_counter()
            evaluate(pol, suite, config=cfg)
            out["eval_s"][name].append(time.perf_counter() - t0)
            print(f"round {r}: {name} {out['eval_s'][name][-1]:.1f} s", flush=True)
    best = {k: min(v) for k, v in out["eval_s"].items()}
    out["sandboxed_exact_over_numpy"] = best["sandboxed_exact"] / best["sandboxed_numpy"]
    out["inprocess_exact_over_numpy"] = best["exact"] / best["numpy"]
    out["cpu"] = platform.processor() or platform.machine()
    try:
        from navdata.eval.results import cpu_model
        out["cpu"] = cpu_model()
    except ImportError:
        pass
    out["policy"] = args.policy.name
    out["suite"] = args.suite
    print(json.dumps(out))


if __name__ == "__main__":
    main()
