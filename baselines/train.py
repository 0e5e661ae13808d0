"""Offline pre-training then online fine-tuning, one loop with a phase switch.

    python -m baselines.train --algo td3 --regime pretrain-per \\
        --dataset out/corridor-expert-v1 --seed 0 --out runs/td3-pretrain-per-s0

Regimes (the reference paper's three, plus two):

- ``offline``: Algorithm 1 only, `offline_updates` updates on the dataset (uniform).
- ``scratch``: random init, uniform replay of online data only, no expert data.
- ``per-expert``: random init, prioritized replay seeded with the dataset's transitions
  (kept for good, with an expert priority bonus).
- ``pretrain-per``: the method: Algorithm 1, then Algorithm 2 from the pre-trained weights
  with the prioritized expert buffer.
- ``rlpd``: random init, every batch half dataset / half online (uniform), LayerNorm
  critics (Ball et al. 2023; one critic pair and our update ratio, not RLPD's ensemble).

Iterations ``[0, offline_updates)`` are one gradient update each on a dataset batch;
after the switch each iteration steps `num_envs` training envs of the batched simulator
once (train-split world seeds of `env_family`) and then makes
``num_envs * updates_per_env_step`` updates on replay batches. Every `eval_every` online
iterations the deterministic actor runs the `eval_family` tasks of `eval_suite`
(default: the 100 corridor tasks of navdata-v1-val); the first one at or above
`target_success` sets ``env_steps_to_target`` and ``wall_s_to_target`` (training time,
evaluation excluded). Outputs in `out`: ``checkpoint/`` (latest), ``offline/`` (at the
switch), ``best/`` (best eval success), ``metrics.json`` and ``result.json``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines import io
from baselines.io import TrainError

log = logging.getLogger("baselines.train")

ALGOS = ("td3", "ddpg", "sac", "td3bc")
REGIMES = ("offline", "scratch", "per-expert", "pretrain-per", "rlpd")
PRETRAINED = ("offline", "pretrain-per")
RESUME_MAY_CHANGE = ("resume", "online_env_steps", "offline_updates", "stop_at_target",
                     "compile", "threads")


@dataclass(frozen=True)
class TrainArgs:
    """One training run (the resolved copy is saved beside every checkpoint)."""

    algo: str = "td3"
    """Algorithm: td3 | ddpg | sac | td3bc."""
    regime: str = "offline"
    """offline | scratch | per-expert | pretrain-per | rlpd (see the module docstring)."""
    dataset: str = ""
    """navdata dataset directory (expert transitions; its state statistics normalise the
    networks' inputs in every regime, and its simulator config drives the online envs)."""
    out: str = "runs/default"
    """Run directory (checkpoints, metrics, result)."""
    seed: int = 0
    """Seed of network init, sampling, exploration and the training envs."""
    offline_updates: int = 20_000
    """Gradient updates of the offline phase [updates] (offline and pretrain-per only)."""
    online_env_steps: int = 50_000
    """Environment steps of the online phase [env steps] (0 for offline)."""
    num_envs: int = 16
    """Training envs stepped together in one batched simulator [envs]."""
    updates_per_env_step: float = 0.25
    """Gradient updates per environment step online (the paper's 1/delta)."""
    random_env_steps: int = 2_000
    """Initial env steps with uniform random actions, for randomly initialised actors."""
    batch_size: int = 256
    """Transitions per gradient update (paper: 256)."""
    actor_lr: float = 3e-4
    """Actor Adam learning rate (paper: 3e-6; see docs/baselines.md for the choice)."""
    critic_lr: float = 3e-4
    """Critic Adam learning rate."""
    gamma: float = 0.99
    """Discount factor per control step (0.5 s)."""
    tau: float = 0.005
    """Polyak rate of the target networks."""
    reward_scale: float = 1.0
    """Multiplies every reward before learning."""
    online_buffer_size: int = 200_000
    """Online replay slots [transitions] (expert transitions are stored on top)."""
    per_alpha: float = 0.6
    """Priority exponent of prioritized replay (Schaul et al.: 0.6)."""
    per_beta: float = 0.4
    """Initial importance-weight exponent, annealed linearly to 1 over the online phase."""
    per_eps: float = 1e-3
    """Priority floor added to |TD error|."""
    expert_bonus: float = 1.0
    """Priority bonus of expert transitions (DDPGfD's eps_D) [TD-error units]."""
    rlpd_expert_fraction: float = 0.5
    """Share of each rlpd batch drawn from the dataset."""
    obs_norm: bool = True
    """Normalise network inputs by the dataset's state mean/std (folded into the export)."""
    env_family: str = "corridor"
    """World family of the online training envs (train-split seeds): one family, a
    comma-separated list or "all" (env i trains in the (i mod length)-th one)."""
    env_max_steps: int = 300
    """Step limit of a training episode [control steps]."""
    eval_suite: str = "navdata-v1-val"
    """Suite (name or path) of the periodic evaluation."""
    eval_family: str = "corridor"
    """Family of `eval_suite` evaluated periodically ("all" for every task)."""
    eval_every: int = 100
    """Online iterations (vector steps) between evaluations."""
    offline_eval_every: int = 0
    """Offline updates between evaluations (0: only at the end of the offline phase)."""
    final_eval_all: bool = True
    """At the end, evaluate the last actor on every family of `eval_suite`."""
    target_success: float = 0.9
    """Eval success rate that counts as reaching the target."""
    stop_at_target: bool = False
    """End the run at the first evaluation reaching `target_success`."""
    log_every: int = 500
    """Updates between loss log points (the only host syncs of the offline phase)."""
    checkpoint_every: int = 10_000
    """Iterations between checkpoints (and at each phase end)."""
    max_abs_loss: float = 1e8
    """A loss beyond this (or NaN) stops the run, keeping the last good checkpoint."""
    init_from: str = ""
    """Checkpoint directory to start from (skips the offline phase of pretrain-per)."""
    resume: bool = False
    """Continue the run in `out` from its latest checkpoint (same config required)."""
    compile: bool = False
    """torch.compile the networks' forward passes (on the shared 2-core CPU it ran 0.93x
    the eager speed after a 1-2 minute compile, docs/bench/train.md; try it elsewhere)."""
    threads: int = 1
    """torch intra-op threads (1: on a shared 2-core machine 2 threads ran 5x slower)."""
    precision: str = "fp32"
    """Matmul precision of the updates: fp32, or bf16 (the 256 x 256 layers' matmuls in
    bfloat16 with float32 parameters, optimiser state and losses; fast on CPUs with AMX,
    emulated and slow without; docs/baselines.md has its speed and what it learns)."""

    def resolved(self) -> TrainArgs:
        """Check the fields and zero what the regime does not run."""
        if self.algo not in ALGOS:
            raise TrainError(f"unknown algo {self.algo!r} (known: {', '.join(ALGOS)})")
        if self.regime not in REGIMES:
            raise TrainError(f"unknown regime {self.regime!r} (known: {', '.join(REGIMES)})")
        if not self.dataset:
            raise TrainError("--dataset is required")
        from baselines.td3 import PRECISIONS

        if self.precision not in PRECISIONS:
            raise TrainError(f"unknown precision {self.precision!r} "
                             f"(known: {', '.join(PRECISIONS)})")
        for name in ("num_envs", "batch_size", "eval_every", "log_every", "checkpoint_every",
                     "threads"):
            if getattr(self, name) < 1:
                raise TrainError(f"--{name.replace('_', '-')} must be >= 1")
        offline = self.offline_updates if self.regime in PRETRAINED and not self.init_from else 0
        online = 0 if self.regime == "offline" else self.online_env_steps
        return dataclasses.replace(self, offline_updates=max(0, offline),
                                   online_env_steps=max(0, online))


def make_agent(args: TrainArgs, state_dim: int, agent_args: Any) -> Any:
    """The algorithm object (`TD3` or `SAC`) for `args`."""
    kw = dict(actor_lr=args.actor_lr, critic_lr=args.critic_lr, gamma=args.gamma, tau=args.tau,
              layer_norm=args.regime == "rlpd", precision=args.precision)
    if args.algo == "sac":
        from baselines.sac import SAC

        return SAC(agent_args, state_dim, **kw)
    from baselines.td3 import TD3

    return TD3(args.algo, agent_args, state_dim, **kw)


def compile_agent(agent: Any) -> None:
    """Replace every network's forward by its torch.compile'd version (same weights)."""
    import torch

    for name in ("actor", "actor_target", "critics", "critics_target"):
        net = getattr(agent, name, None)
        if net is not None:
            net.forward = torch.compile(net.forward)


def default_agent_args(algo: str) -> Any:
    if algo == "sac":
        from baselines.sac import Args
    else:
        from baselines.td3 import Args
    return Args()


class Trainer:
    """Holds a run's state; `run()` is the one loop."""

    def __init__(self, args: TrainArgs, agent_args: Any | None = None) -> None:
        import torch

        from navdata import __version__
        from navdata.sim.config import STATE_DIM

        self.args = args = args.resolved()
        self.agent_args = agent_args or default_agent_args(args.algo)
        torch.set_num_threads(args.threads)
        torch.manual_seed(args.seed)
        self.rng = np.random.default_rng(args.seed)
        self.out = Path(args.out)
        self.data, self.dataset_info = io.load_dataset(args.dataset, STATE_DIM, 2)
        self.agent = make_agent(args, STATE_DIM, self.agent_args)
        if args.obs_norm:
            s = self.data["s"]
            self.agent.set_normalizer(s.mean(0), s.std(0))
        from baselines.nets import architecture, mlp_config

        self.arch = architecture(self.agent.actor, self.agent.critics)  # td3bc -> td3 is fine
        self.mlp_config = mlp_config(self.agent.actor)
        self.config = {"train": dataclasses.asdict(args),
                       args.algo: dataclasses.asdict(self.agent_args),
                       "dataset": {k: v for k, v in self.dataset_info.items() if k != "sim"},
                       "navdata_version": __version__, "torch_version": torch.__version__,
                       "architecture": self.arch}
        self.n_iters = args.offline_updates + math.ceil(args.online_env_steps / args.num_envs)
        self.it = 0
        self.metrics: dict[str, Any] = {"offline": [], "online": [], "evals": [],
                                        "episodes": [], "result": {}}
        self.train_seconds = 0.0
        self.env_steps = 0
        self.buffer: Any = None
        self._suite: Any = None
        self._pending: list[dict[str, Any]] = []
        self._offline_data: Any = None
        if args.resume:
            self._resume()
        elif args.init_from:
            self._init_from(args.init_from)
        if args.compile:
            compile_agent(self.agent)

    # --- state in and out ----------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        import torch

        mods = {k: (m.detach().clone() if isinstance(m, torch.Tensor) else m.state_dict())
                for k, m in self.agent.modules().items()}
        return {"modules": mods, "it": self.it, "env_steps": self.env_steps,
                "train_seconds": self.train_seconds, "n_updates": self.agent.n_updates,
                "metrics_json": _dumps(self.metrics), "torch_rng": torch.get_rng_state(),
                "max_priority": getattr(self.buffer, "max_priority", 1.0)}

    def _load_modules(self, mods: dict[str, Any], only_networks: bool = False) -> None:
        import torch

        for k, m in self.agent.modules().items():
            if only_networks and (k.endswith("_opt") or k not in mods):
                continue
            if isinstance(m, torch.Tensor):
                with torch.no_grad():
                    m.copy_(mods[k])
            else:
                m.load_state_dict(mods[k])

    def _init_from(self, path: str) -> None:
        d, cfg, state = io.read_checkpoint(path)
        io.check_architecture(cfg.get("architecture", {}), self.arch, str(d))
        self._load_modules(state["modules"], only_networks=True)
        log.info("initialised networks from %s", d)

    def _resume(self) -> None:
        import json

        import torch

        d, cfg, state = io.read_checkpoint(self.out / "checkpoint")
        io.check_architecture(cfg.get("architecture", {}), self.arch, str(d))
        diff = io.config_diff(cfg.get("train", {}), self.config["train"], RESUME_MAY_CHANGE)
        diff = diff or io.config_diff(cfg.get(self.args.algo, {}), self.config[self.args.algo])
        if diff is None and cfg.get("dataset", {}).get("hash") != self.dataset_info["hash"]:
            diff = "dataset hash differs"
        if diff:
            raise TrainError(f"cannot resume {self.out}: config changed ({diff})")
        self._load_modules(state["modules"])
        self.it, self.env_steps = int(state["it"]), int(state["env_steps"])
        self.train_seconds = float(state["train_seconds"])
        self.agent.n_updates = int(state["n_updates"])
        self.metrics = json.loads(state["metrics_json"])
        torch.set_rng_state(state["torch_rng"])
        self._resume_replay = (d / "replay.npz", float(state.get("max_priority", 1.0)))
        log.info("resumed %s at iteration %d", self.out, self.it)

    def save(self, name: str = "checkpoint") -> Path:
        replay = None
        if self.buffer is not None and name == "checkpoint":
            b, lo = self.buffer, self.buffer.n_expert
            replay = {k: v[lo:b.size] for k, v in b.data.items()}
            replay["priority"] = b.tree.leaves(b.size)[lo:]
            replay["next"] = np.array([b._next])
        cfg = {**self.config, "iteration": self.it, "env_steps": self.env_steps,
               "updates": self.agent.n_updates}
        path = io.save_checkpoint(self.out / name, self.agent.actor.export_weights(),
                                  self.mlp_config, cfg, self._state(), replay)
        io.write_json(self.out / "metrics.json", self.metrics)
        return path

    # --- evaluation ----------------------------------------------------------------------

    def evaluate(self, family: str | None = None) -> dict[str, Any]:
        """Run the exported actor on `family` tasks of the eval suite (None: config's)."""
        from navdata.eval.harness import EvalConfig, evaluate
        from navdata.eval.mlp import MLPPolicy
        from navdata.eval.suite import load_suite

        if self._suite is None:
            self._suite = load_suite(self.args.eval_suite)
        fam = family or self.args.eval_family
        tasks = [i for i, t in enumerate(self._suite.tasks) if fam == "all" or t.family == fam]
        if not tasks:
            raise TrainError(f"suite {self._suite.name} has no {fam!r} tasks")
        policy = MLPPolicy(self.agent.actor.export_weights(), self.mlp_config)
        res = evaluate(policy, self._suite, tasks=tasks, config=EvalConfig(blas_threads=1))
        fams = {k: v["success"] for k, v in res.summary["families"].items() if v["episodes"]}
        return {"success": res.summary["overall"]["success"], "families": fams,
                "spl": res.summary["overall"]["spl"],
                "collision": res.summary["overall"]["collision"], "episodes": len(tasks)}

    def _eval_point(self, phase: str) -> dict[str, Any]:
        t0 = time.perf_counter()
        ev = self.evaluate()
        row = {"phase": phase, "iteration": self.it, "updates": self.agent.n_updates,
               "env_steps": self.env_steps, "wall_s": round(self.train_seconds, 3),
               "eval_s": round(time.perf_counter() - t0, 3), **ev}
        eps = self.metrics["episodes"][-100:]
        if phase == "online" and eps:
            row["train_success"] = float(np.mean([e["success"] for e in eps]))
            row["train_reward"] = float(np.mean([e["reward"] for e in eps]))
        self.metrics["evals"].append(row)
        res = self.metrics["result"]
        if ev["success"] > res.get("best_success", -1.0):
            res["best_success"] = ev["success"]
            self.save("best")
        if ev["success"] >= self.args.target_success and "env_steps_to_target" not in res:
            res.update(env_steps_to_target=self.env_steps, wall_s_to_target=row["wall_s"],
                       updates_to_target=self.agent.n_updates)
        log.info("eval %s it %d: success %.3f", phase, self.it, ev["success"])
        return row

    # --- the loop ------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Train to the end (or the target); return the result dict (also result.json)."""
        from tqdm import tqdm

        from baselines.loop import OnlinePhase, offline_sampler

        args = self.args
        self.out.mkdir(parents=True, exist_ok=True)
        self._offline_data = offline_sampler(self.data, args.batch_size, self.rng,
                                             args.reward_scale)
        online = OnlinePhase(self) if args.online_env_steps else None
        bar = tqdm(total=self.n_iters, initial=self.it, desc=f"{args.algo}/{args.regime}",
                   unit="it", file=sys.stderr, dynamic_ncols=True, mininterval=2.0)
        stopped = False
        switched = False  # the agent told of the switch (also on a resume inside the phase)
        try:
            while self.it < self.n_iters and not stopped:
                t0 = time.perf_counter()
                phase = "offline" if self.it < args.offline_updates else "online"
                if phase == "online" and not switched:
                    switched = True
                    self.agent.start_online()
                if phase == "offline":
                    self._pending.append(self.agent.update(self._offline_data()))
                else:
                    self._pending.extend(online.iteration())
                self.it += 1
                if len(self._pending) >= args.log_every:
                    self._flush_logs(phase)
                self.train_seconds += time.perf_counter() - t0
                bar.update(1)
                stopped = self._periodic(phase)
        finally:
            bar.close()
        self._flush_logs("online" if self.it > args.offline_updates else "offline")
        return self._finish()

    def _periodic(self, phase: str) -> bool:
        args = self.args
        at_switch = self.it == args.offline_updates
        if phase == "offline":
            every = args.offline_eval_every
            evaluate = at_switch or bool(every and self.it % every == 0)
        else:
            evaluate = ((self.it - args.offline_updates) % args.eval_every == 0
                        or self.it == self.n_iters)
        save = self.it % args.checkpoint_every == 0 or at_switch
        if evaluate or save:
            self._flush_logs(phase)  # never save or evaluate unchecked weights
        if evaluate:
            self._eval_point(phase)
        if at_switch and args.offline_updates:
            self.save("offline")
        if save:
            self.save()
        return bool(args.stop_at_target and "env_steps_to_target" in self.metrics["result"]
                    and phase == "online")

    def _flush_logs(self, phase: str) -> None:
        """Sync the pending loss tensors (one host transfer), check them, record means."""
        import torch

        if not self._pending:
            return
        keys = ("critic_loss", "actor_loss", "q")
        vals = torch.stack([torch.stack([p[k] for k in keys]) for p in self._pending]).numpy()
        self._pending = []
        bad = ~np.isfinite(vals) | (np.abs(vals) > self.args.max_abs_loss)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            last = io.checkpoint_dir(self.out / "checkpoint")
            raise TrainError(
                f"{keys[col]} diverged ({vals[row, col]:.3g}) near update "
                f"{self.agent.n_updates - len(vals) + row + 1}; last good checkpoint: "
                f"{last if last else 'none'}")
        means = vals.mean(0)
        row_ = {"updates": self.agent.n_updates, "env_steps": self.env_steps,
                **{k: float(v) for k, v in zip(keys, means, strict=True)},
                **{f"{k}_min": float(v) for k, v in zip(keys, vals.min(0), strict=True)},
                **{f"{k}_max": float(v) for k, v in zip(keys, vals.max(0), strict=True)}}
        self.metrics[phase].append(row_)

    def _finish(self) -> dict[str, Any]:
        args, res = self.args, self.metrics["result"]
        res.setdefault("env_steps_to_target", None)
        res.setdefault("wall_s_to_target", None)
        last = self.metrics["evals"][-1] if self.metrics["evals"] else {}
        res.update(final_success=last.get("success"), env_steps=self.env_steps,
                   updates=self.agent.n_updates, train_seconds=round(self.train_seconds, 3),
                   budget={"offline_updates": args.offline_updates,
                           "online_env_steps": args.online_env_steps},
                   target={"suite": args.eval_suite, "family": args.eval_family,
                           "success": args.target_success})
        for phase in ("offline", "online"):
            rows = self.metrics[phase]
            if rows:
                res[f"{phase}_losses"] = _loss_summary(rows)
        if args.final_eval_all:
            res["final_eval"] = self.evaluate("all")
        self.save()
        io.write_json(self.out / "result.json", {"config": self.config, **res})
        return res


def _loss_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The paper's Table I figures over the log points: min, max, end of each loss."""
    out = {}
    for k in ("actor_loss", "critic_loss"):
        out[k] = {"min": min(r[f"{k}_min"] for r in rows), "max": max(r[f"{k}_max"] for r in rows),
                  "end": rows[-1][k]}
    return out


def _dumps(obj: Any) -> str:
    import json

    return json.dumps(obj, default=io.json_default)


def build_parser() -> Any:
    import argparse

    from baselines.sac import Args as SACArgs
    from baselines.td3 import Args as TD3Args

    p = argparse.ArgumentParser(
        prog="python -m baselines.train", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter.__mro__[1])
    io.add_dataclass_args(p, TrainArgs, "run")
    io.add_dataclass_args(p, TD3Args, "td3 / ddpg / td3bc")
    io.add_dataclass_args(p, SACArgs, "sac")
    return p


def main(argv: list[str] | None = None) -> int:
    from baselines.sac import Args as SACArgs
    from baselines.td3 import Args as TD3Args

    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    ns = build_parser().parse_args(argv)
    args = io.from_namespace(TrainArgs, ns)
    agent_args = io.from_namespace(SACArgs if args.algo == "sac" else TD3Args, ns)
    try:
        res = Trainer(args, agent_args).run()
    except TrainError as e:
        print(f"baselines: error: {e}", file=sys.stderr)
        return 2
    print(_dumps({k: v for k, v in res.items() if k != "final_eval"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
