"""Behaviour-cloning probe: how well does a dataset teach the reference actor to drive?

    python -m baselines.bc_probe --dataset out/data/corridor-noisy-v1 --updates 20000

A plain MSE regression of the dataset's actions by the reference actor (40 -> 256 ->
256 -> 256 -> 2, tanh, states normalised by the dataset's mean/std), Adam at `--lr`,
batch `--batch`, one torch thread, seeded; every `--eval-every` updates the actor (and,
with `--ema`, a Polyak average of it) runs the `--family` tasks of navdata-v1-val
through the harness. Prints one line per evaluation: updates, loss, wall seconds and
(success, collision, timeout). It is the evidence behind the data choice in
docs/baselines.md; it shares nothing with the learner but the networks' sizes, so a
result here does not depend on the learner's loop.

`--dart PRESET` regresses the driver's *clean* actions instead (DART-style), on the
frames where they can be recovered exactly from the preset's counter-based noise: not
replaced by a random action and not clipped in either component.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn


def clean_actions(path: str, preset_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(states, clean driver actions) of the frames of dataset `path` whose noise-free
    action is recoverable from `preset_name`'s perturbation (`perturb_actions`)."""
    import pyarrow.parquet as pq

    from navdata.dataset.presets import action_noise, episode_key, get_preset, uniform

    preset = get_preset(preset_name)
    t = pq.read_table(sorted(str(p) for p in Path(path).glob("data/**/*.parquet")))
    state = np.stack(t.column("observation.state").to_numpy(zero_copy_only=False))
    act = np.stack(t.column("action").to_numpy(zero_copy_only=False)).astype(np.float64)
    keys = episode_key(preset, t.column("episode_index").to_numpy().astype(np.uint64))
    frame = t.column("frame_index").to_numpy().astype(np.uint64)
    noise = action_noise(keys, frame)  # the generator's own noise (preset version >= 1.1.0)
    ok = (uniform(keys, frame, 3) >= preset.random_prob) & (np.abs(act) < 1.0 - 1e-6).all(1)
    print(f"recoverable frames: {ok.mean():.3f}")
    clean = np.clip(act[ok] - preset.noise_std * noise[ok], -1.0, 1.0)
    return state[ok].astype(np.float32), clean.astype(np.float32)


def load(paths: list[str], dart: str) -> tuple[np.ndarray, np.ndarray]:
    import navdata.dataset as nd

    states, actions = [], []
    for path in paths:
        if dart:
            s, a = clean_actions(path, dart)
        else:
            tr = nd.load(path).transitions()
            s, a = tr["s"], tr["a"]
        states.append(s)
        actions.append(a)
    return np.concatenate(states).astype(np.float32), np.concatenate(actions).astype(np.float32)


def export(net: nn.Sequential, mu: np.ndarray, sd: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """The weights-only MLP of `net` reading raw states (normalisation folded in)."""
    out = []
    for i, m in enumerate(x for x in net if isinstance(x, nn.Linear)):
        w, b = m.weight.detach().numpy().copy(), m.bias.detach().numpy().copy()
        if i == 0:
            b, w = b - w @ (mu / sd), w / sd
        out.append((w, b))
    return out


def evaluate(net: nn.Sequential, mu: np.ndarray, sd: np.ndarray, suite, tasks) -> tuple:
    from navdata.eval.harness import EvalConfig
    from navdata.eval.harness import evaluate as run
    from navdata.eval.mlp import MLPPolicy

    policy = MLPPolicy(export(net, mu, sd), {"architecture": "mlp",
                                             "layers": [40, 256, 256, 256, 2]})
    o = run(policy, suite, tasks=tasks, config=EvalConfig(blas_threads=1)).summary["overall"]
    return o["success"], o["collision"], o["timeout"]


def main(argv: list[str] | None = None) -> int:
    from navdata.eval.suite import load_suite

    p = argparse.ArgumentParser(prog="python -m baselines.bc_probe", description=__doc__)
    p.add_argument("--dataset", nargs="+", required=True, help="dataset directories")
    p.add_argument("--updates", type=int, default=4000)
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--family", default="corridor", help='val family, or "all"')
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--ema", type=float, default=0.0, help="Polyak rate of an averaged actor")
    p.add_argument("--cosine", action="store_true", help="cosine learning-rate decay")
    p.add_argument("--dart", default="", metavar="PRESET", help="regress clean actions")
    a = p.parse_args(argv)
    torch.manual_seed(a.seed)
    torch.set_num_threads(1)
    s, act = load(a.dataset, a.dart)
    print(f"frames {len(s)}")
    mu, sd = s.mean(0), s.std(0) + 1e-3
    x_all, y_all = torch.from_numpy((s - mu) / sd), torch.from_numpy(act)
    net = nn.Sequential(nn.Linear(40, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                        nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 2))
    opt = torch.optim.AdamW(net.parameters(), lr=a.lr, weight_decay=0.0)
    avg = copy.deepcopy(net)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, a.updates) if a.cosine else None
    suite = load_suite("navdata-v1-val")
    tasks = [i for i, t in enumerate(suite.tasks) if a.family in ("all", t.family)]
    gen = torch.Generator().manual_seed(a.seed)
    t0 = time.time()
    for u in range(1, a.updates + 1):
        idx = torch.randint(len(x_all), (a.batch,), generator=gen)
        loss = (torch.tanh(net(x_all[idx])) - y_all[idx]).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if sched:
            sched.step()
        if a.ema:
            with torch.no_grad():
                for pa, pn in zip(avg.parameters(), net.parameters(), strict=True):
                    pa.lerp_(pn, 1 - a.ema)
        if u % a.eval_every == 0:
            line = f"u {u} loss {loss.item():.4f} t {time.time() - t0:.0f}s eval " \
                   f"{evaluate(net, mu, sd, suite, tasks)}"
            if a.ema:
                line += f" ema {evaluate(avg, mu, sd, suite, tasks)}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
