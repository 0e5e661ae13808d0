"""Where one TD3 update of our trainer spends its time (the profile behind docs/bench/train.md).

    .venv/bin/python benchmarks/train_profile.py [--updates 200] [--threads 1] [--precision fp32]

On the reference networks at batch 256 (synthetic transitions, as in
`train_throughput.py`), after a warm-up, it reports:

- ops: `torch.profiler`'s self CPU time per ATen op over `--updates` updates, as shares of
  the total, grouped (matmul, Adam, ReLU forward/backward, bias broadcast copies, Polyak,
  sampling, other elementwise);
- dispatches: ATen calls per update (counted by a `TorchDispatchMode`);
- sections: wall time of each part of one update, timed alone on the same batch (target
  actor and critics forward, the critic step's hand-written backward, its Adam step, the
  actor step (every second update), the Polyak step, batch sampling);
- ceiling: the time of every matmul of one update at the networks' shapes
  (`train_throughput.ceiling_updates_per_s`), timed in alternation with the update on
  fresh batches (3 times each, medians), and their ratio (with ``--precision bf16`` the
  ceiling's matmuls are those of `train_throughput.update_matmuls` in the trainer's
  dtypes: the 256 x 256 ones in bfloat16).

The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile
from torch.utils._python_dispatch import TorchDispatchMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from train_throughput import B, S, ceiling_updates_per_s, synthetic  # noqa: E402

from baselines.loop import offline_sampler  # noqa: E402
from baselines.td3 import TD3, Args, adam_step  # noqa: E402

GROUPS = {
    "matmul": ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "aten::linear",
               "aten::matmul"),
    "adam": ("aten::_fused_adam_", "aten::_foreach_add_"),
    "relu forward/backward": ("aten::clamp_min_", "aten::clamp_min", "aten::relu_",
                              "aten::relu", "aten::threshold_backward"),
    "copies (bias broadcasts, dtype casts)": ("aten::copy_", "aten::_to_copy"),
    "polyak": ("aten::_foreach_lerp_", "aten::lerp_"),
    "sampling": ("aten::index_select", "aten::randint"),
}


class _Count(TorchDispatchMode):
    def __init__(self) -> None:
        super().__init__()
        self.ops: Counter[str] = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.ops[str(func)] += 1
        return func(*args, **(kwargs or {}))


def _us(fn, n: int = 100) -> float:
    for _ in range(5):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--precision", default="fp32", choices=("fp32", "bf16"),
                    help="the trainer's --precision")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    agent = TD3("td3", Args(), S, actor_lr=3e-4, critic_lr=3e-4, gamma=0.99, tau=0.005,
                precision=args.precision)
    lowp = agent.lowp
    sample = offline_sampler(synthetic(200_000), B, np.random.default_rng(0))
    for _ in range(50):
        agent.update(sample())

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.updates):
            agent.update(sample())
    self_us = {e.key: e.self_cpu_time_total for e in prof.key_averages()}
    total = sum(self_us.values())
    shares = {g: sum(self_us.get(k, 0.0) for k in keys) / total for g, keys in GROUPS.items()}
    shares["other"] = 1.0 - sum(shares.values())
    top = sorted(self_us.items(), key=lambda kv: -kv[1])[:12]

    count = _Count()
    with count:
        for _ in range(2):
            agent.update(sample())

    b = sample()
    with torch.inference_mode():
        y = b["r"].clone()
        sections = {
            "update": _us(lambda: agent._update(b)),
            "target actor forward": _us(lambda: agent.actor_target.forward_saved(
                b["s_next"], agent.actor_target.matmul_weights(lowp))),
            "target critics forward": _us(lambda: agent.critics_target(
                b["s_next"], b["a"], ws=agent.critics_target.matmul_weights(lowp))),
            "critic backward (td_backward)": _us(
                lambda: agent.critics.td_backward(b["s"], b["a"], y, b["weight"], lowp)),
            "critic Adam": _us(lambda: adam_step(agent.critic_opt)),
            "actor step (every 2nd update)": _us(lambda: agent._actor_step_manual(b)),
            "polyak (every 2nd update)": _us(
                lambda: torch._foreach_lerp_(agent._target, agent._online, agent.tau)),
        }
    sections["sampling"] = _us(sample)
    # the update (fresh batches) and the matmul ceiling timed in alternation, 3 times each,
    # medians (this machine's speed drifts within seconds)
    upd, ceil = [], []
    for _ in range(3):
        upd.append(_us(lambda: agent.update(sample()), 200))
        ceil.append(1e6 / ceiling_updates_per_s(1.5, lowp))
    sections["update (fresh batches)"] = statistics.median(upd)
    ceiling_us = statistics.median(ceil)
    out = {
        "op_shares": {k: round(v, 3) for k, v in shares.items()},
        "top_ops_self_ms_per_update": {k: round(v / args.updates / 1e3, 3) for k, v in top},
        "aten_dispatches_per_update": sum(count.ops.values()) / 2,
        "sections_us": {k: round(v, 1) for k, v in sections.items()},
        "ceiling_matmul_us_per_update": round(ceiling_us, 1),
        "fraction_of_ceiling": round(ceiling_us / sections["update (fresh batches)"], 3),
        "threads": args.threads, "precision": args.precision, "batch": B,
        "torch": torch.__version__,
    }
    for k, v in out.items():
        if isinstance(v, dict):
            print(f"{k}:")
            for kk, vv in v.items():
                print(f"  {kk:36s} {vv}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
