"""The two phases' data: bulk offline batches and the online step (Algorithm 2's body).

`offline_sampler` packs the dataset into one (M, 2S + A + 2) float32 tensor and draws the
indices of many batches at once, so an offline update costs one `index_select`.
`OnlinePhase.iteration` steps the batched training envs once (NavVectorEnv over
`BatchSim`, train-split worlds, NEXT_STEP autoreset), stores the transitions, then runs
the due updates on replay batches, feeding |TD| back as priorities.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.buffer import PrioritizedReplay

CHUNK = 1_000
"""Batches of indices drawn per `torch.randint` call."""


def offline_sampler(data: dict[str, np.ndarray], batch: int, rng: np.random.Generator,
                    reward_scale: float = 1.0) -> Callable[[], dict[str, Any]]:
    """A function returning uniform dataset batches (dict of torch tensors, weight 1)."""
    import torch

    s_dim = data["s"].shape[1]
    packed = torch.from_numpy(np.concatenate(
        [data["s"], data["a"], (data["r"] * reward_scale)[:, None], data["s_next"],
         data["terminated"][:, None]], axis=1).astype(np.float32))
    a_dim = packed.shape[1] - 2 * s_dim - 2
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    ones = torch.ones(batch)
    state = {"idx": torch.empty(0, batch, dtype=torch.long), "k": 0}

    def sample() -> dict[str, Any]:
        if state["k"] >= len(state["idx"]):
            state["idx"] = torch.randint(len(packed), (CHUNK, batch), generator=gen)
            state["k"] = 0
        x = packed.index_select(0, state["idx"][state["k"]])
        state["k"] += 1
        o = s_dim + a_dim
        return {"s": x[:, :s_dim], "a": x[:, s_dim:o], "r": x[:, o],
                "s_next": x[:, o + 1:o + 1 + s_dim], "terminated": x[:, -1], "weight": ones}

    return sample


def to_torch(batch: Any) -> dict[str, Any]:
    import torch

    return {k: torch.from_numpy(getattr(batch, k))
            for k in ("s", "a", "r", "s_next", "terminated", "weight")}


class OnlinePhase:
    """Training envs, the replay buffer and the per-iteration step of a `Trainer`."""

    def __init__(self, trainer: Any) -> None:
        from navdata.sim.config import SimConfig
        from navdata.sim.env import NavVectorEnv

        self.t = trainer
        args = trainer.args
        sim = dict(trainer.dataset_info.get("sim") or {})
        sim["max_steps"] = args.env_max_steps
        self.env = NavVectorEnv(args.num_envs, family=args.env_family,
                                config=SimConfig.from_dict(sim))
        obs, _ = self.env.reset(seed=args.seed * 1_000_003 + trainer.it)
        self.s = obs["state"]
        self.autoreset = np.zeros(args.num_envs, bool)
        self.ep_reward = np.zeros(args.num_envs)
        self.debt = 0.0
        self.prioritized = args.regime in ("per-expert", "pretrain-per")
        alpha = args.per_alpha if self.prioritized else 0.0
        n_exp = 0 if args.regime == "scratch" else len(trainer.data["r"])
        self.buffer = PrioritizedReplay(n_exp + args.online_buffer_size,
                                        trainer.data["s"].shape[1], trainer.data["a"].shape[1],
                                        alpha=alpha, eps=args.per_eps,
                                        eps_expert=args.expert_bonus if self.prioritized else 0.0,
                                        seed=args.seed)
        if n_exp:
            d = trainer.data
            self.buffer.add_expert({**d, "r": d["r"] * args.reward_scale})
        trainer.buffer = self.buffer
        self.pretrained = args.regime in ("offline", "pretrain-per")
        self.online_iters = trainer.n_iters - args.offline_updates
        replay = getattr(trainer, "_resume_replay", None)
        if replay is not None and replay[0].is_file():
            self._restore(*replay)

    def _restore(self, path: Any, max_priority: float) -> None:
        z = np.load(path)
        b = self.buffer
        n = len(z["r"])
        if n:
            b.add({k: z[k] for k in ("s", "a", "r", "s_next", "terminated")})
            lo = b.n_expert
            b.tree.set(np.arange(lo, lo + n), z["priority"])
            b._next = int(z["next"][0])
        b.max_priority = max_priority

    def _actions(self) -> np.ndarray:
        import torch

        t, args = self.t, self.t.args
        if not self.pretrained and t.env_steps < args.random_env_steps:
            return self.t.rng.uniform(-1.0, 1.0, (args.num_envs, 2)).astype(np.float32)
        return t.agent.act(torch.from_numpy(self.s)).numpy()

    def iteration(self) -> list[dict[str, Any]]:
        """One vector step of every training env, then the updates due."""
        t, args = self.t, self.t.args
        a = self._actions()
        obs, r, term, trunc, info = self.env.step(a)
        s_next = obs["state"]
        ok = ~self.autoreset  # rows that really stepped (the others were reset)
        self.buffer.add({"s": self.s[ok], "a": a[ok], "r": (r[ok] * args.reward_scale),
                         "s_next": s_next[ok], "terminated": term[ok].astype(np.float32)})
        self.ep_reward[ok] += r[ok]
        done = (term | trunc) & ok
        for i in np.flatnonzero(done):
            t.metrics["episodes"].append({"env_steps": t.env_steps, "reward": self.ep_reward[i],
                                          "success": bool(info["cause"][i] == "success")})
        self.ep_reward[done] = 0.0
        self.autoreset = term | trunc
        self.s = s_next
        t.env_steps += int(ok.sum())
        if len(self.buffer) < args.batch_size:
            return []
        self.debt += args.num_envs * args.updates_per_env_step
        logs = []
        while self.debt >= 1.0:
            self.debt -= 1.0
            logs.append(self._update())
        return logs

    def _update(self) -> dict[str, Any]:
        t, args = self.t, self.t.args
        if args.regime == "rlpd":
            batch = self.buffer.sample_split(args.batch_size, args.rlpd_expert_fraction)
        else:
            frac = (t.it - args.offline_updates) / max(1, self.online_iters)
            beta = args.per_beta + (1.0 - args.per_beta) * min(1.0, frac)
            batch = self.buffer.sample(args.batch_size, beta if self.prioritized else 0.0)
        out = t.agent.update(to_torch(batch))
        if self.prioritized:
            self.buffer.update_priorities(batch.idx, out["td"].numpy())
        return out
