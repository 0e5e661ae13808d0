"""Drive the expert through a list of episodes in the batched simulator.

`run_episodes` keeps N envs busy: whenever an episode ends, the env is reset with
the next one from the queue (the policy is told through its `reset`), so a large
list of episodes runs at the batched speed. Used by the CLI, the quality and
throughput benchmarks and the tests.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navdata import stats
from navdata.experts.policy import ExpertConfig, ExpertPolicy
from navdata.sim.config import SimConfig
from navdata.sim.core import (
    CAUSE_COLLISION,
    CAUSE_NAMES,
    CAUSE_SUCCESS,
    CAUSE_TIMEOUT,
)
from navdata.sim.runner import (
    EpisodeBatch,
    EpisodeList,
    EpisodeRunner,
    EpisodeStats,
    RunnerHooks,
    Step,
    StepLog,
)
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


class _Outcomes(RunnerHooks):
    """Collects an `EpisodeOutcome` per ended episode (and trajectories when asked)."""

    def __init__(self, n: int, n_episodes: int, policy: ExpertPolicy, record: bool) -> None:
        self.stats = EpisodeStats(n)
        self.policy = policy
        self.results: list[EpisodeOutcome | None] = [None] * n_episodes
        self.poses = StepLog(lambda step: {"pose": step.result.pose}) if record else None

    def on_start(self, runner: EpisodeRunner, envs: np.ndarray, batch: EpisodeBatch) -> None:
        if self.poses is not None:
            self.poses.add(key=batch.keys, frame=np.full(len(batch), -1, np.int64),
                           pose=np.array(runner.sim.pose)[envs])

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        if self.poses is not None:
            self.poses.on_step(runner, step)

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        assert step is not None, reason  # run_episodes never stops episodes
        st, pol = self.stats, self.policy
        for i in envs:
            self.results[runner.keys[i]] = EpisodeOutcome(
                cause=int(step.cause[i]), steps=int(step.result.steps[i]),
                path_length=float(st.path_length[i]), ret=float(st.ret[i]),
                replans=int(pol.replans[i]), plan_failures=int(pol.plan_failures[i]),
            )

    def outcomes(self) -> list[EpisodeOutcome]:
        res = [r for r in self.results if r is not None]
        if self.poses is None:
            return res
        log = self.poses.sorted()
        bounds = np.searchsorted(log["key"], np.arange(len(res) + 1))
        return [dataclasses.replace(r, trajectory=log["pose"][bounds[k]:bounds[k + 1]])
                for k, r in enumerate(res)]


def run_episodes(
    episodes: Sequence[Episode],
    n_envs: int = 64,
    sim_config: SimConfig | None = None,
    expert_config: ExpertConfig | None = None,
    record: bool = False,
    policy: ExpertPolicy | None = None,
    backend: str = "kinematic",
) -> list[EpisodeOutcome]:
    """Run every episode to its end with the expert; outcomes in episode order.

    Args:
        episodes: the tasks.
        n_envs: batch size N (clipped to the number of episodes).
        sim_config: simulator config (default `SimConfig()`).
        expert_config: expert config (default `ExpertConfig()`).
        record: keep each episode's (steps + 1, 3) pose trajectory.
        policy: an existing ExpertPolicy over n_envs envs (its configs win).
        backend: simulator backend (`navdata.sim.backends.BACKENDS`).
    """
    if not episodes:
        return []
    n = max(1, min(int(n_envs), len(episodes)))
    sim_config = sim_config or SimConfig()
    pol = policy or ExpertPolicy(n, sim_config, expert_config)
    if pol.n_envs != n:
        raise ValueError(f"policy has {pol.n_envs} envs, run_episodes uses {n}")
    from navdata.sim.backends import make_sim

    sim = make_sim(n, pol.sim_config, 0, backend)
    source = EpisodeList(
        range(len(episodes)), [e.world for e in episodes],
        np.stack([np.asarray(e.start, float) for e in episodes]),
        np.stack([np.asarray(e.goal, float)[:2] for e in episodes]),
    )
    rec = _Outcomes(n, len(episodes), pol, record)
    try:
        EpisodeRunner(sim, pol, source, [rec.stats, rec]).run()
    finally:
        if hasattr(sim, "close"):
            sim.close()
    return rec.outcomes()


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
    if len(outcomes) != len(shortest):
        raise ValueError(f"{len(outcomes)} outcomes but {len(shortest)} shortest paths")
    return stats.spl(np.array([o.cause == CAUSE_SUCCESS for o in outcomes], bool),
                     np.array([o.path_length for o in outcomes], np.float64),
                     np.asarray(shortest, np.float64))


def summarize(
    outcomes: Sequence[EpisodeOutcome], shortest: Sequence[float], seed: int = 0
) -> QualitySummary:
    """Success / collision / timeout rates and SPL (mean, bootstrap 95% CI, 2000 resamples)."""
    causes = np.array([o.cause for o in outcomes])
    spl = spl_values(outcomes, shortest)
    lo, hi = stats.bootstrap_interval(spl, seed=seed)
    return QualitySummary(
        n=int(causes.size), success=float((causes == CAUSE_SUCCESS).mean()),
        collision=float((causes == CAUSE_COLLISION).mean()),
        timeout=float((causes == CAUSE_TIMEOUT).mean()),
        spl=float(spl.mean()), spl_ci95=(lo, hi),
        mean_steps=float(np.mean([o.steps for o in outcomes])),
        max_steps=int(max(o.steps for o in outcomes)),
    )
