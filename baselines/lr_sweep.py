"""The evidence for the default learning rate: short offline runs at several rates.

    python -m baselines.lr_sweep --dataset out/data/corridor-expert-v1 --updates 1000 \\
        --out results/baselines/lr_sweep.json

For each rate (actor = critic), `--algo` runs `--updates` offline updates on the dataset
and records, over the whole dataset: the mean squared distance of the actor's action
to the expert's (imitation), the critic's TD loss against its own targets, and the
mean Q of the expert actions. The paper's 3e-6 is one of the rates.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from baselines.io import write_json
from baselines.train import TrainArgs, Trainer


def measure(trainer: Trainer) -> dict[str, float]:
    agent = trainer.agent
    s, a, r, s2, d = (torch.from_numpy(trainer.data[k])
                      for k in ("s", "a", "r", "s_next", "terminated"))
    with torch.no_grad():
        pi = agent.actor(s)
        q = agent.critics(s, a)
        y = r + agent.gamma * (1 - d) * agent.critics_target(s2, agent.actor(s2)).amin(0)
        return {"bc_mse": float((pi - a).square().mean()),
                "td_loss": float((q - y).square().mean()), "q_data": float(q[0].mean())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.lr_sweep", description=__doc__)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--algo", default="td3bc")
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--rates", default="3e-6,3e-5,3e-4,1e-3")
    ap.add_argument("--out", type=Path, default=Path("results/baselines/lr_sweep.json"))
    a = ap.parse_args(argv)
    rows = []
    for lr in (float(x) for x in a.rates.split(",")):
        args = TrainArgs(algo=a.algo, regime="offline", dataset=a.dataset, out=f"out/lr/{lr:g}",
                         offline_updates=a.updates, actor_lr=lr, critic_lr=lr,
                         final_eval_all=False)
        t = Trainer(args)
        init = measure(t)
        res = t.run()
        rows.append({"lr": lr, "init": init, "end": measure(t),
                     "val_corridor_success": res["final_success"],
                     "train_seconds": res["train_seconds"]})
        print(json.dumps(rows[-1]), flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(a.out, {"algo": a.algo, "updates": a.updates, "dataset": a.dataset,
                       "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
