"""Drive the expert through a list of episodes in the batched simulator.

`run_episodes` keeps N envs busy: whenever an episode ends, the env is reset with
the next one from the queue (the policy is told through its `reset`), so a large
list of episodes runs at the batched speed. Used by the CLI, the quality and
throughput benchmarks and the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navdata.experts.policy import ExpertConfig, ExpertPolicy
from navdata.sim.config import SimConfig
from navdata.sim.core import CAUSE_NAMES, BatchSim
from navdata.worlds.world import World


@dataclass(frozen=True)
class Episode:
    """One task: a world, a start pose (x, y, θ) [m, rad] and a goal (x, y) [m]."""

    world: World
    start: np.ndarray
    goal: np.ndarray


@dataclass(frozen=True)
class EpisodeOutcome:
    """How one episode ended.

    Attributes:
        cause: CAUSE_* code (1 success, 2 collision, 3 timeout).
        steps: control steps taken.
        path_length: length of the driven trajectory (sum of per-step displacements) [m].
        ret: undiscounted return (sum of rewards).
        replans: A* replans after the first plan.
        plan_failures: A* queries that failed.
        trajectory: (steps + 1, 3) poses if recorded, else None.
    """

    cause: int
    steps: int
    path_length: float
    ret: float
    replans: int
    plan_failures: int
    trajectory: np.ndarray | None = None

    @property
    def cause_name(self) -> str:
        return CAUSE_NAMES[self.cause]


def _obs(sim: BatchSim) -> dict[str, np.ndarray]:
    obs = sim.observe()
    obs["pose"] = np.array(sim.pose)
    obs["goal"] = np.array(sim.goal)
    return obs


def run_episodes(
    episodes: Sequence[Episode],
    n_envs: int = 64,
    sim_config: SimConfig | None = None,
    expert_config: ExpertConfig | None = None,
    record: bool = False,
    policy: ExpertPolicy | None = None,
) -> list[EpisodeOutcome]:
    """Run every episode to its end with the expert; outcomes in episode order.

    Args:
        episodes: the tasks.
        n_envs: batch size N (clipped to the number of episodes).
        sim_config: simulator config (default `SimConfig()`).
        expert_config: expert config (default `ExpertConfig()`).
        record: keep each episode's (steps + 1, 3) pose trajectory.
        policy: an existing ExpertPolicy over n_envs envs (its configs win).
    """
    if not episodes:
        return []
    n = max(1, min(int(n_envs), len(episodes)))
    sim_config = sim_config or SimConfig()
    pol = policy or ExpertPolicy(n, sim_config, expert_config)
    if pol.n_envs != n:
        raise ValueError(f"policy has {pol.n_envs} envs, run_episodes uses {n}")
    sim = BatchSim(n, pol.sim_config)
    owner = np.full(n, -1, np.int64)
    length = np.zeros(n)
    ret = np.zeros(n)
    trajs: list[list[np.ndarray]] = [[] for _ in range(n)]
    results: list[EpisodeOutcome | None] = [None] * len(episodes)
    nxt = 0

    def start(ids: np.ndarray) -> None:
        nonlocal nxt
        ids = ids[: max(0, len(episodes) - nxt)]
        if ids.size == 0:
            return
        eps = episodes[nxt : nxt + ids.size]
        worlds = [e.world for e in eps]
        goals = np.stack([np.asarray(e.goal, float)[:2] for e in eps])
        sim.reset(ids, worlds, np.stack([np.asarray(e.start, float) for e in eps]), goals)
        pol.reset(ids, worlds=worlds, goals=goals)
        owner[ids] = np.arange(nxt, nxt + ids.size)
        length[ids] = 0.0
        ret[ids] = 0.0
        for i in ids:
            trajs[i] = [np.array(sim.pose[i])] if record else []
        nxt += ids.size

    start(np.arange(n))
    while (owner >= 0).any():
        active = owner >= 0
        prev = np.array(sim.pose)
        out = sim.step(pol.act(_obs(sim)), active)
        length += np.where(active, np.hypot(*(out.pose[:, :2] - prev[:, :2]).T), 0.0)
        ret += out.reward
        ended = np.flatnonzero(active & (out.terminated | out.truncated))
        if record:
            for i in np.flatnonzero(active):
                trajs[i].append(out.pose[i].copy())
        for i in ended:
            results[owner[i]] = EpisodeOutcome(
                cause=int(out.cause[i]), steps=int(out.steps[i]), path_length=float(length[i]),
                ret=float(ret[i]), replans=int(pol.replans[i]),
                plan_failures=int(pol.plan_failures[i]),
                trajectory=np.stack(trajs[i]) if record else None,
            )
            owner[i] = -1
        start(ended)
    return [r for r in results if r is not None]



def family_episodes(family: str, n: int, first_seed: int | None = None) -> list[Episode]:
    """n episodes of a family: world seeds first_seed, first_seed + 1, ... (default: the
    start of the train split), one task each from `sample_tasks(world, 1, seed)` with its
    default arguments."""
    from navdata.worlds import SEED_SPLITS, generate, sample_tasks

    lo = SEED_SPLITS["train"][0] if first_seed is None else int(first_seed)
    eps = []
    for seed in range(lo, lo + n):
        w = generate(family, seed)
        t = sample_tasks(w, 1, seed)
        eps.append(Episode(w, t.starts[0], t.goals[0]))
    return eps


@dataclass(frozen=True)
class QualitySummary:
    """Rates over a set of episodes (fractions) and SPL with a bootstrap 95% CI."""

    n: int
    success: float
    collision: float
    timeout: float
    spl: float
    spl_ci95: tuple[float, float]
    mean_steps: float
    max_steps: int

    def to_dict(self) -> dict:
        return {
            "n": self.n, "success": self.success, "collision": self.collision,
            "timeout": self.timeout, "spl": self.spl, "spl_ci95": list(self.spl_ci95),
            "mean_steps": self.mean_steps, "max_steps": self.max_steps,
        }


def spl_values(outcomes: Sequence[EpisodeOutcome], shortest: Sequence[float]) -> np.ndarray:
    """Per-episode SPL: success · S / max(P, S), S the shortest collision-free path length."""
    out = []
    for o, s in zip(outcomes, shortest, strict=True):
        ok = o.cause == 1 and np.isfinite(s) and s > 0
        out.append(s / max(o.path_length, s) if ok else 0.0)
    return np.array(out)


def summarize(
    outcomes: Sequence[EpisodeOutcome], shortest: Sequence[float], seed: int = 0
) -> QualitySummary:
    """Success / collision / timeout rates and SPL (mean, bootstrap 95% CI, 2000 resamples)."""
    causes = np.array([o.cause for o in outcomes])
    spl = spl_values(outcomes, shortest)
    rng = np.random.default_rng(seed)
    boots = spl[rng.integers(0, spl.size, (2000, spl.size))].mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return QualitySummary(
        n=int(causes.size), success=float((causes == 1).mean()),
        collision=float((causes == 2).mean()), timeout=float((causes == 3).mean()),
        spl=float(spl.mean()), spl_ci95=(float(lo), float(hi)),
        mean_steps=float(np.mean([o.steps for o in outcomes])),
        max_steps=int(max(o.steps for o in outcomes)),
    )
