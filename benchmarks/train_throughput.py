"""TD3 gradient updates per second: our trainer vs a plain PyTorch TD3 loop vs the ceiling.

    .venv/bin/python benchmarks/train_throughput.py [--seconds 5] [--rounds 3] [--threads 1,2]

All on the reference networks (actor 40-256-256-256-2; twin critics 40->128 | 2->128,
256, 256, 1) at batch 256, on synthetic transitions (200,000 rows), in one process:

- ours: `baselines.td3.TD3` fed by `baselines.loop.offline_sampler` (stacked twin critics,
  hand-written critic and actor gradients (`Critics.td_backward`, `Critics.q1_action_grad`,
  `Actor.backward_by_hand`), the fused Adam kernel called directly (`td3.adam_step`), one
  foreach Polyak step, indices drawn in bulk, no host sync per update);
- autograd: the same agent with ``_manual = False``: the previous path (gradients through
  autograd, `Optimizer.step`), kept to measure what the hand-written gradients give;
- plain: the straightforward loop as people write it (cleanrl's td3_continuous_action.py
  structure): two separate critic modules, `torch.optim.Adam` defaults, a per-parameter
  Polyak loop, a numpy index draw and tensor copy per batch, `.item()` logging every 100;
- compiled: the same as ours with every network's forward `torch.compile`d
  (`--compile true` in the trainer; compile time reported, not counted; with the
  hand-written gradients only the target critics' forward still goes through `forward`);
- ceiling: 1 / (time of every matmul of one update, timed back to back with preallocated
  outputs at the networks' own shapes), i.e. what this machine allows if everything but
  the matmuls were free. Also reported: the measured float32 GFLOP/s at 256^3 and the
  analytic FLOPs of one update.
- bf16 (only where the CPU has AMX or AVX512-BF16): ours with ``--precision bf16`` (the
  256 x 256 layers' matmuls in bfloat16, `baselines.nets`), the plain loop under
  ``torch.autocast("cpu", dtype=torch.bfloat16)`` (how people switch a loop to bf16), and
  the bf16 ceiling (the same matmuls, the wide ones in bfloat16). The fp32 figures stay
  the headline (`updates_per_s`, `ceiling_updates_per_s`); the bf16 ones are `bf16_*`.

Within each of `--rounds` rounds the update loops alternate in blocks of 10 updates for
about `--seconds` each (a shared machine's load changes within seconds, so every method
sees the same load), then the ceiling and a 256^3 matmul are timed; the median round is
reported. All of that runs once per torch thread count of `--threads` (default 1 and 2,
the issue's reference plain loop was measured on 2); OpenMP waits passively unless
OMP_WAIT_POLICY says otherwise. The last line is JSON: its top-level figures are those of
the thread count at which ours is fastest (`threads`), `by_threads` holds each.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

# OpenMP threads that spin-wait between kernels fight other processes for the cores: on the
# shared 2-core machine 2 threads then ran 5x slower than 1; waiting passively fixes that.
# It must be set before torch loads its OpenMP runtime.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from torch import nn  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines.loop import offline_sampler  # noqa: E402
from baselines.nets import LOWP_MIN_WIDTH  # noqa: E402
from baselines.td3 import TD3, Args  # noqa: E402

S, A, B, H, HS = 40, 2, 256, 256, 128
ACTOR = [(S, H), (H, H), (H, H), (H, A)]
CRITIC = [(S, HS), (A, H - HS), (H, H), (H, 1)]


def synthetic(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"s": rng.normal(size=(n, S)).astype(np.float32),
            "a": rng.uniform(-1, 1, (n, A)).astype(np.float32),
            "r": rng.normal(size=n).astype(np.float32),
            "s_next": rng.normal(size=(n, S)).astype(np.float32),
            "terminated": (rng.random(n) < 0.01).astype(np.float32)}


# --- the plain loop ------------------------------------------------------------------------

class PlainActor(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.fc1, self.fc2, self.fc3 = nn.Linear(S, H), nn.Linear(H, H), nn.Linear(H, H)
        self.mu = nn.Linear(H, A)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        x = F.relu(self.fc3(x))
        return torch.tanh(self.mu(x))


class PlainQ(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.fs, self.fa = nn.Linear(S, HS), nn.Linear(A, H - HS)
        self.fc2, self.fc3 = nn.Linear(H, H), nn.Linear(H, 1)

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        x = torch.cat([F.relu(self.fs(s)), F.relu(self.fa(a))], 1)
        return self.fc3(F.relu(self.fc2(x)))


class PlainTD3:
    """cleanrl-style TD3 update, one method, no tricks."""

    def __init__(self, data: dict[str, np.ndarray]) -> None:
        self.data = data
        self.actor, self.actor_t = PlainActor(), PlainActor()
        self.q1, self.q2, self.q1_t, self.q2_t = PlainQ(), PlainQ(), PlainQ(), PlainQ()
        for t, o in ((self.actor_t, self.actor), (self.q1_t, self.q1), (self.q2_t, self.q2)):
            t.load_state_dict(o.state_dict())
        self.q_opt = torch.optim.Adam(list(self.q1.parameters()) + list(self.q2.parameters()),
                                      lr=3e-4)
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=3e-4)
        self.step = 0
        self.logged = 0.0

    def update(self) -> None:
        idx = np.random.randint(0, len(self.data["r"]), B)
        s = torch.tensor(self.data["s"][idx])
        a = torch.tensor(self.data["a"][idx])
        r = torch.tensor(self.data["r"][idx])
        s2 = torch.tensor(self.data["s_next"][idx])
        d = torch.tensor(self.data["terminated"][idx])
        with torch.no_grad():
            noise = (torch.randn_like(a) * 0.2).clamp(-0.5, 0.5)
            a2 = (self.actor_t(s2) + noise).clamp(-1, 1)
            q_next = torch.min(self.q1_t(s2, a2), self.q2_t(s2, a2)).view(-1)
            y = r + 0.99 * (1 - d) * q_next
        q1, q2 = self.q1(s, a).view(-1), self.q2(s, a).view(-1)
        q_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.q_opt.zero_grad()
        q_loss.backward()
        self.q_opt.step()
        if self.step % 2 == 0:
            actor_loss = -self.q1(s, self.actor(s)).mean()
            self.a_opt.zero_grad()
            actor_loss.backward()
            self.a_opt.step()
            for net, tgt in ((self.actor, self.actor_t), (self.q1, self.q1_t),
                             (self.q2, self.q2_t)):
                for p, tp in zip(net.parameters(), tgt.parameters(), strict=True):
                    tp.data.copy_(0.005 * p.data + 0.995 * tp.data)
        if self.step % 100 == 0:
            self.logged = q_loss.item()
        self.step += 1


# --- the ceiling ---------------------------------------------------------------------------

def update_matmuls() -> list[tuple[int, int, int, int]]:
    """(batch-count, m, k, n) of every matmul of one TD3 update (policy delay 2, averaged
    by counting the actor step's matmuls with weight 1/2 via duplication over 2 updates)."""
    fwd_a = [(1, B, i, o) for i, o in ACTOR]
    fwd_c = [(2, B, i, o) for i, o in CRITIC]
    fwd_c1 = [(1, B, i, o) for i, o in CRITIC]

    def bwd(layers, weights=True, skip_first_input=True):
        out = []
        for j, (k, m, i, o) in enumerate(layers):
            if weights:
                out.append((k, i, m, o))  # grad W = x^T g
            if not (skip_first_input and j == 0):
                out.append((k, m, o, i))  # grad x = g W^T
        return out

    crit_bwd = [x for x in bwd(fwd_c) if x[3] != A]
    one = fwd_a + fwd_c + fwd_c + crit_bwd  # target actor, target critics, critics fwd+bwd
    # the actor step: actor fwd, critic-1 fwd (at s and pi), input grads through the
    # critic (no weight grads), actor backward
    actor_step = fwd_a + fwd_c1 + bwd(fwd_c1, weights=False, skip_first_input=False)[1:] \
        + bwd(fwd_a)
    return one * 2 + actor_step  # two updates' worth


def flops_per_update() -> float:
    return sum(2.0 * k * m * kk * n for k, m, kk, n in update_matmuls()) / 2


def ceiling_updates_per_s(seconds: float, lowp: torch.dtype | None = None) -> float:
    """Updates/s if only the matmuls took time; with `lowp`, the wide ones (every side
    >= `baselines.nets.LOWP_MIN_WIDTH`, as in the trainer) in that dtype."""
    def dtype(*sides: int) -> torch.dtype:
        return lowp if lowp is not None and min(sides) >= LOWP_MIN_WIDTH else torch.float32

    mats = [(torch.randn(k, m, kk, dtype=dt), torch.randn(k, kk, n, dtype=dt),
             torch.empty(k, m, n, dtype=dt))
            for k, m, kk, n in update_matmuls() for dt in [dtype(m, kk, n)]]
    for x, y, o in mats:
        torch.bmm(x, y, out=o)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for x, y, o in mats:
            torch.bmm(x, y, out=o)
        n += 1
    return 2 * n / (time.perf_counter() - t0)


def gflops_256(seconds: float) -> float:
    x, y, o = torch.randn(256, 256), torch.randn(256, 256), torch.empty(256, 256)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        torch.mm(x, y, out=o)
        n += 1
    return 2 * 256**3 * n / (time.perf_counter() - t0) / 1e9


def rate(fn, seconds: float, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def interleaved(fns: dict[str, object], seconds: float, block: int = 10) -> dict[str, float]:
    """Rates (calls/s) of several functions run in alternating blocks of `block` calls for
    about `seconds` in all, so that every one of them sees the same load over time."""
    for fn in fns.values():
        for _ in range(5):
            fn()
    spent = dict.fromkeys(fns, 0.0)
    calls = dict.fromkeys(fns, 0)
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(block):
                fn()
            spent[name] += time.perf_counter() - t0
            calls[name] += block
    return {k: calls[k] / spent[k] for k in fns}


def measure(fns: dict[str, object], seconds: float, rounds_n: int) -> dict[str, list[float]]:
    """`rounds_n` rounds of the interleaved methods, each followed by the ceiling and a 256^3
    matmul, at the current torch thread count."""
    bf16 = "ours_bf16" in fns
    rounds: dict[str, list[float]] = {k: [] for k in (*fns, "ceiling", "gflops")}
    if bf16:
        rounds["bf16_ceiling"] = []
    for _ in range(rounds_n):
        for k, v in interleaved(fns, seconds * len(fns)).items():
            rounds[k].append(v)
        rounds["ceiling"].append(ceiling_updates_per_s(seconds / 2))
        if bf16:
            rounds["bf16_ceiling"].append(ceiling_updates_per_s(seconds / 2, torch.bfloat16))
        rounds["gflops"].append(gflops_256(seconds / 4))
    return rounds


def summary(rounds: dict[str, list[float]]) -> dict[str, object]:
    med = {k: statistics.median(v) for k, v in rounds.items()}

    def per_round(k: str) -> list[float]:
        return [round(o / p, 3) for o, p in zip(rounds[k], rounds["plain"], strict=True)]

    out = {
        "updates_per_s": round(med["ours"], 1),
        "plain_updates_per_s": round(med["plain"], 1),
        "ceiling_updates_per_s": round(med["ceiling"], 1),
        "speedup_vs_plain": round(med["ours"] / med["plain"], 3),
        "speedup_per_round": per_round("ours"),
        "fraction_of_ceiling": round(med["ours"] / med["ceiling"], 3),
        "autograd_updates_per_s": round(med["autograd"], 1),
        "autograd_speedup_vs_plain": round(med["autograd"] / med["plain"], 3),
        "autograd_speedup_per_round": per_round("autograd"),
        "compiled_updates_per_s": None, "compiled_speedup_vs_plain": None,
        "gflops_256": round(med["gflops"], 1),
        "rounds": {k: [round(x, 1) for x in v] for k, v in rounds.items()},
    }
    if "compiled" in med:
        out["compiled_updates_per_s"] = round(med["compiled"], 1)
        out["compiled_speedup_vs_plain"] = round(med["compiled"] / med["plain"], 3)
    for k in ("bf16_updates_per_s", "bf16_speedup_vs_plain", "bf16_speedup_per_round",
              "plain_bf16_updates_per_s", "bf16_speedup_vs_plain_bf16",
              "bf16_ceiling_updates_per_s", "bf16_fraction_of_ceiling",
              "bf16_fraction_of_fp32_ceiling"):
        out[k] = None
    if "ours_bf16" in med:
        out.update({
            "bf16_updates_per_s": round(med["ours_bf16"], 1),
            "bf16_speedup_vs_plain": round(med["ours_bf16"] / med["plain"], 3),
            "bf16_speedup_per_round": per_round("ours_bf16"),
            "plain_bf16_updates_per_s": round(med["plain_bf16"], 1),
            "bf16_speedup_vs_plain_bf16": round(med["ours_bf16"] / med["plain_bf16"], 3),
            "bf16_ceiling_updates_per_s": round(med["bf16_ceiling"], 1),
            "bf16_fraction_of_ceiling": round(med["ours_bf16"] / med["bf16_ceiling"], 3),
            "bf16_fraction_of_fp32_ceiling": round(med["ours_bf16"] / med["ceiling"], 3)})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="per method per round [s]")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", default="1,2",
                    help="comma-separated torch thread counts, each measured in full")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the torch.compile'd variant (its compile takes 1-2 min here)")
    ap.add_argument("--no-bf16", action="store_true",
                    help="skip the bf16 variants (skipped anyway without AMX / AVX512-BF16)")
    args = ap.parse_args()
    threads = [int(t) for t in str(args.threads).split(",")]
    torch.set_num_threads(threads[0])
    torch.manual_seed(0)
    np.random.seed(0)
    data = synthetic(200_000)
    sample = offline_sampler(data, B, np.random.default_rng(0))

    def trainer_update(precision: str):
        agent = TD3("td3", Args(), S, actor_lr=3e-4, critic_lr=3e-4, gamma=0.99, tau=0.005,
                    precision=precision)
        pending: list = []

        def update() -> None:
            pending.append(agent.update(sample()))
            if len(pending) >= 500:  # the trainer's log flush: one sync per 500 updates
                torch.stack([p["critic_loss"] for p in pending]).numpy()
                pending.clear()
        return update

    ours_update = trainer_update("fp32")

    autograd = TD3("td3", Args(), S, actor_lr=3e-4, critic_lr=3e-4, gamma=0.99, tau=0.005)
    autograd._manual = False  # the previous path: critic gradients through autograd
    plain = PlainTD3(data)
    fns = {"plain": plain.update, "ours": ours_update,
           "autograd": lambda: autograd.update(sample())}
    bf16 = not args.no_bf16 and (torch.cpu._is_amx_tile_supported()
                                 or torch.cpu._is_avx512_bf16_supported())
    if bf16:
        plain_bf16 = PlainTD3(data)

        def plain_autocast() -> None:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                plain_bf16.update()

        fns["ours_bf16"] = trainer_update("bf16")
        fns["plain_bf16"] = plain_autocast
    compile_s = None
    if not args.no_compile:
        from baselines.train import compile_agent

        compiled = TD3("td3", Args(), S, actor_lr=3e-4, critic_lr=3e-4, gamma=0.99, tau=0.005)
        compile_agent(compiled)
        t0 = time.perf_counter()
        for _ in range(4):
            compiled.update(sample())
        compile_s = round(time.perf_counter() - t0, 1)
        fns["compiled"] = lambda: compiled.update(sample())
    by_threads = {}
    for t in threads:
        torch.set_num_threads(t)
        by_threads[str(t)] = summary(measure(fns, args.seconds, args.rounds))
    # the headline is the thread count at which our trainer runs fastest (on the 2-core
    # build machine that is 1: two threads slowed every method, the matmul too)
    best = max(threads, key=lambda t: by_threads[str(t)]["updates_per_s"])
    out = {**by_threads[str(best)], "threads": best, "by_threads": by_threads,
           "compile_s": compile_s, "gflop_per_update": round(flops_per_update() / 1e9, 4),
           "bf16_hardware": bf16,
           "batch": B, "torch": torch.__version__,
           "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
           "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "load_avg_1m": round(os.getloadavg()[0], 2)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
