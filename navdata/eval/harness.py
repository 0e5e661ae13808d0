"""The evaluation harness: every task of a suite through `BatchSim`, batched.

`evaluate(policy, suite)` keeps up to `EvalConfig.batch_size` episodes running in
one `BatchSim`; the policy sees all of them as one batched observation per
control step. When an episode ends (success, collision, or its task's step
limit: timeout), its env is marked inactive and, while tasks are pending,
reset to the next one (``policy.reset`` is told, with worlds and goals only for
privileged policies). A policy that raises, returns NaN, the wrong shape or
out-of-range actions (or, sandboxed, hangs, prints too much, runs out of memory)
fails the episodes that were running; they are recorded with ``failed = True``
and the reason, the policy is restarted (sandboxed) and the remaining tasks go
on, up to `EvalConfig.max_policy_failures`; after that, or when the sandbox's
total time limit is spent, every remaining task is recorded as failed.

With ``workers > 1`` the tasks are split round-robin over that many processes
(spawned; a code submission gets one sandbox per process). Results do not depend
on the batch size or the worker count, except for policies whose actions depend on
the batch composition.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from navdata.eval.metrics import barn_score, spl, summarize
from navdata.eval.protocol import clean_text
from navdata.eval.sandbox import PolicyFailure
from navdata.eval.suite import Suite
from navdata.sim.config import SimConfig
from navdata.sim.runner import (
    ActionError,
    EpisodeBatch,
    EpisodeList,
    EpisodeRunner,
    EpisodeStats,
    RunnerHooks,
    Step,
)
from navdata.sim.threads import set_threading

log = logging.getLogger(__name__)

EPISODE_COLUMNS = (
    "task_index", "task_id", "family", "success", "collision", "timeout", "failed",
    "failure_reason", "steps", "path_length", "shortest_path", "spl", "time_to_goal",
    "min_clearance", "smoothness", "t_opt", "barn", "final_goal_distance",
)


@dataclass(frozen=True)
class EvalConfig:
    """How the harness runs a suite (recorded in every result)."""

    batch_size: int | None = None
    """Episodes stepped together in one BatchSim [envs]; None: the backend's default
    (`DEFAULT_BATCH`). Episodes do not depend on it (slots are refilled as episodes end)."""
    max_policy_failures: int = 5
    """Policy failures (each fails the running episodes) before the rest is abandoned."""
    seed: int = 0
    """Base seed of the lidar noise streams (task i uses seed·1_000_003 + i)."""
    blas_threads: int | None = 1
    """BLAS threads during the run (in-process policies' matmuls; via threadpoolctl when
    installed). Multi-threaded BLAS on small batches is up to 30x slower on a loaded
    2-core machine; None leaves the library default."""
    start_method: str = "fork"
    """multiprocessing start method of `workers > 1` (fork reuses the parent's compiled
    numba kernels; use spawn for policies holding threads, e.g. torch)."""
    backend: str = "kinematic"
    """Simulator backend (`navdata.sim.backends.BACKENDS`): "kinematic" (exact, the
    reference) or "pybullet" (a wheeled TurtleBot3's rigid-body dynamics)."""

    def __post_init__(self) -> None:
        from navdata.sim.backends import check_backend

        object.__setattr__(self, "backend", check_backend(self.backend))
        if self.batch_size is None:
            object.__setattr__(self, "batch_size", DEFAULT_BATCH[self.backend])

    def to_dict(self) -> dict[str, Any]:
        """The recorded config; `backend` only when not the default kinematic one, so the
        results written before backends existed keep their bytes."""
        d = dataclasses.asdict(self)
        if d["backend"] == "kinematic":
            del d["backend"]
        return d


@dataclass(eq=False)
class EvalResult:
    """Outcome of `evaluate`: per-episode columns (in suite order) plus their summary."""

    suite_name: str
    suite_hash: str
    episodes: dict[str, np.ndarray]
    summary: dict[str, Any]
    sim_config: dict[str, Any]
    eval_config: dict[str, Any]
    env_steps: int = 0
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        o = self.summary["overall"]
        return (f"EvalResult(suite={self.suite_name!r}, episodes={o['episodes']}, "
                f"success={o['success']:.3f}, spl={o['spl']:.3f})")


class _Rows(RunnerHooks):
    """The episode rows of an evaluation: one per finished, failed or unrun task."""

    def __init__(self, n: int, suite: Suite, dt: float, v_max: float,
                 on_row: Callable[[], None] | None = None) -> None:
        self.stats = EpisodeStats(n)
        self.suite, self.dt, self.v_max = suite, dt, v_max
        self.rows: dict[int, dict[str, Any]] = {}
        self.on_row = on_row

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        from navdata.sim.core import CAUSE_NAMES

        steps = np.asarray(runner.sim.steps)
        if step is not None:
            out = step.result
            gdist = np.hypot(out.goal[envs, 0] - out.pose[envs, 0],
                             out.goal[envs, 1] - out.pose[envs, 1])
        errors = getattr(runner.sim, "errors", None)  # a physics backend's blow-ups
        for j, s in enumerate(envs):
            task_index, why = int(runner.keys[s]), reason or ""
            if step is None:
                cause, goal_dist = "failed", math.nan
            else:
                cause, goal_dist = CAUSE_NAMES[int(step.cause[s])], float(gdist[j])
                if errors is not None and errors[s]:
                    cause, why = "failed", errors[s]
            self.rows[task_index] = _finish_row(
                self.stats, int(s), task_index, self.suite.tasks[task_index], cause,
                int(steps[s]), self.dt, self.v_max, goal_dist, why)
            if self.on_row is not None:
                self.on_row()

    def on_unrun(self, runner: EpisodeRunner, batch: EpisodeBatch, reason: str) -> None:
        for i in batch.keys:
            self.rows[int(i)] = _unrun_row(int(i), self.suite.tasks[int(i)], self.v_max, reason)
            if self.on_row is not None:
                self.on_row()


def _finish_row(st: EpisodeStats, slot: int, task_index: int, task: Any, cause: str,
                steps: int, dt: float, v_max: float, goal_dist: float,
                reason: str = "") -> dict[str, Any]:
    success = cause == "success"
    shortest = float(task.shortest_path)
    path = float(st.path_length[slot])
    t = steps * dt if success else math.nan
    t_opt = shortest / v_max
    return {
        "task_index": task_index, "task_id": task.id, "family": task.family,
        "success": success, "collision": cause == "collision", "timeout": cause == "timeout",
        "failed": cause == "failed", "failure_reason": reason, "steps": int(steps),
        "path_length": path, "shortest_path": shortest,
        "spl": float(spl(np.array([success]), np.array([path]), np.array([shortest]))[0]),
        "time_to_goal": t, "min_clearance": float(st.min_clearance[slot]),
        "smoothness": float(st.sum_dw[slot] / steps) if steps else math.nan,
        "t_opt": t_opt,
        "barn": float(barn_score(np.array([success]), np.array([t]), np.array([t_opt]))[0]),
        "final_goal_distance": float(goal_dist),
    }


def _unrun_row(task_index: int, task: Any, v_max: float, reason: str) -> dict[str, Any]:
    return {
        "task_index": task_index, "task_id": task.id, "family": task.family,
        "success": False, "collision": False, "timeout": False, "failed": True,
        "failure_reason": reason, "steps": 0, "path_length": 0.0,
        "shortest_path": float(task.shortest_path), "spl": 0.0, "time_to_goal": math.nan,
        "min_clearance": math.nan, "smoothness": math.nan,
        "t_opt": float(task.shortest_path) / v_max, "barn": 0.0,
        "final_goal_distance": math.nan,
    }


def _failure_reason(e: Exception) -> str:
    """One line for the result table and the log: what the policy did wrong (made safe by
    `clean_text`: a policy's message cannot break the result files or the terminal)."""
    if isinstance(e, (PolicyFailure, ActionError)):
        return clean_text(e, 400)
    lines = f"{type(e).__name__}: {e}".strip().splitlines()
    return f"policy raised {clean_text(lines[0] if lines else type(e).__name__)}"


class _Failures:
    """The runner's error handler: fail the running episodes, restart the policy or, after
    `EvalConfig.max_policy_failures` (or the sandbox's time limit), drop the rest unrun."""

    def __init__(self, policy: Any, max_failures: int) -> None:
        self.policy, self.max_failures, self.count = policy, max_failures, 0

    def __call__(self, runner: EpisodeRunner, error: Exception) -> None:
        reason = _failure_reason(error)
        self.count += 1
        runner.stop(np.flatnonzero(runner.active), reason)
        log.warning("policy failure %d: %s", self.count, reason)
        policy = self.policy
        if self.count > self.max_failures or getattr(policy, "time_exhausted", False):
            runner.drop_pending(f"not run: policy failed ({reason})")
            return
        if hasattr(policy, "restart"):
            try:
                policy.restart()
            except PolicyFailure as e:
                self(runner, e)


def run_tasks(policy: Any, suite: Suite, indices: Sequence[int], sim_config: SimConfig,
              config: EvalConfig, on_episode: Callable[[], None] | None = None
              ) -> tuple[dict[int, dict[str, Any]], int]:
    """Run the tasks `indices` of `suite`; return ({task index: episode row}, env steps).
    `on_episode()` is called after every finished (or abandoned) episode."""
    from navdata.sim.backends import make_sim

    n = max(1, min(config.batch_size, len(indices)))
    tasks = suite.tasks
    idx = np.asarray(indices, np.int64)
    cfg = dataclasses.replace(sim_config, max_steps=max(tasks[i].max_steps for i in indices))
    source = EpisodeList(
        idx, [suite.worlds[i] for i in idx], np.array([tasks[i].start for i in idx]),
        np.array([tasks[i].goal for i in idx]), seeds=config.seed * 1_000_003 + idx,
        max_steps=np.array([tasks[i].max_steps for i in idx], np.int64))
    rows = _Rows(n, suite, cfg.dt, cfg.robot.v_max, on_episode)
    sim = make_sim(n, cfg, config.seed, config.backend)
    try:
        runner = EpisodeRunner(sim, policy, source, [rows.stats, rows],
                               on_error=_Failures(policy, config.max_policy_failures))
        runner.run()
    finally:
        if hasattr(sim, "close"):
            sim.close()
    return rows.rows, runner.env_steps


def episodes_table(rows: Mapping[int, Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Rows (task index → row) → columns in task order."""
    order = sorted(rows)
    out = {}
    for col in EPISODE_COLUMNS:
        vals = [rows[i][col] for i in order]
        out[col] = np.array(vals, dtype=object if col in ("task_id", "family",
                                                          "failure_reason") else None)
    for col in ("task_id", "family", "failure_reason"):
        out[col] = out[col].astype(str)
    out["failure_reason"] = np.array([clean_text(r, 500) for r in out["failure_reason"]],
                                     dtype=str)
    return out


def blas_limit(threads: int | None) -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS threads inside the context (no-op without threadpoolctl or for None)."""
    if threads is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        log.debug("threadpoolctl not installed: BLAS threads not limited")
        return contextlib.nullcontext()
    return threadpool_limits(limits=threads, user_api="blas")


def _run_chunk(submission: Any, suite: Suite, indices: list[int], sim_config: SimConfig,
               config: EvalConfig, on_episode: Callable[[], None] | None = None
               ) -> tuple[dict[int, dict[str, Any]], int, dict[str, Any]]:
    """Build the policy, run `indices`, close it; never raises for policy failures (the
    harness's own failures, `SandboxUnavailable`, propagate)."""
    from navdata.eval.submission import Submission

    set_threading()  # the task's entry point (a pool or Dask worker, or evaluate itself)
    v_max = sim_config.robot.v_max
    n = max(1, min(config.batch_size, len(indices)))
    cfg = dataclasses.replace(sim_config, max_steps=max(suite.tasks[i].max_steps for i in indices))
    try:
        policy = submission.build(n, cfg) if isinstance(submission, Submission) else submission
    except PolicyFailure as e:
        rows = {}
        for i in indices:
            rows[i] = _unrun_row(i, suite.tasks[i], v_max, f"not run: {e}")
            if on_episode is not None:
                on_episode()
        return rows, 0, {"kind": "bubblewrap", "start_failed": str(e)}
    try:
        with blas_limit(config.blas_threads):
            rows, steps = run_tasks(policy, suite, indices, sim_config, config, on_episode)
        iso = policy.isolation() if hasattr(policy, "isolation") else {"kind": "in-process"}
        return dict(rows), steps, iso
    finally:
        if hasattr(policy, "close"):
            policy.close()


def _check_inputs(suite: Suite, sim_config: SimConfig, indices: list[int], workers: int,
                  config: EvalConfig) -> None:
    if not indices:
        raise ValueError("no tasks to evaluate")
    if any(not 0 <= i < len(suite.tasks) for i in indices):
        raise ValueError(f"task indices must be in [0, {len(suite.tasks)})")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not (isinstance(config.seed, int) and 0 <= config.seed <= MAX_SEED):
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {config.seed!r}")
    if not (isinstance(config.batch_size, int) and 1 <= config.batch_size <= MAX_BATCH):
        raise ValueError(f"batch size must be in [1, {MAX_BATCH}], got {config.batch_size!r}")
    if abs(sim_config.robot.radius - suite.robot_radius) > 1e-9:
        raise ValueError(f"suite {suite.name} was built for robot radius {suite.robot_radius} m, "
                         f"the sim config has {sim_config.robot.radius} m")


def evaluate(policy: Any, suite: Suite | str, *, sim_config: SimConfig | None = None,
             config: EvalConfig | None = None, workers: int = 1,
             tasks: Sequence[int] | None = None, executor: Any = None,
             progress: bool = False) -> EvalResult:
    """Evaluate `policy` (object, builtin name, weights/code path or `Submission`) on `suite`
    (a `Suite`, name or path); `tasks` restricts to those task indices.

    Code and weights submissions are snapshotted once (`Submission.prepared`) and run
    sandboxed. With ``workers > 1`` the tasks are split round-robin into that many chunks,
    run in a local process pool, or on `executor` when given: anything with
    ``submit(fn, *args)`` returning a future with ``result()`` (a `concurrent.futures`
    executor, a ``dask.distributed.Client``; the snapshot must be readable there).
    `progress` shows a tqdm bar on stderr (episodes done / total; per chunk with workers).
    Raises `SandboxUnavailable` when the harness cannot run the sandbox at all."""
    from navdata.eval.submission import Submission, load_submission
    from navdata.eval.suite import load_suite

    sim_config = sim_config or SimConfig()
    config = config or EvalConfig()
    if isinstance(suite, str):
        suite = load_suite(suite)
    sub = policy if isinstance(policy, Submission) else load_submission(policy)
    indices = list(range(len(suite.tasks))) if tasks is None else [int(i) for i in tasks]
    _check_inputs(suite, sim_config, indices, workers, config)
    t0 = time.perf_counter()
    workers = min(workers, len(indices))
    with sub.prepared() as sub, _progress_bar(progress, len(indices), sub.policy_id) as bar:
        if workers == 1:
            rows, steps, iso = _run_chunk(sub, suite, indices, sim_config, config,
                                          bar.update if bar is not None else None)
            isolation = [iso]
        else:
            results = _run_parallel(sub, suite, indices, sim_config, config, workers,
                                    executor, bar)
            rows = {k: v for r in results for k, v in r[0].items()}
            steps = sum(r[1] for r in results)
            isolation = [r[2] for r in results]
        described = sub.describe()  # while the snapshot (what ran) still exists
    seconds = time.perf_counter() - t0
    eps = episodes_table(rows)
    summary = summarize(eps, suite.families)
    res = EvalResult(suite.name, suite.content_hash, eps, summary, sim_config.to_dict(),
                     config.to_dict(), steps, seconds)
    res.extra.update(submission=described, isolation=_merge_isolation(isolation),
                     workers=workers, suite_version=suite.version)
    if suite.build.get("private"):
        res.extra["private"] = True
    log.info("%s on %s: %d episodes, %d env steps in %.1f s", sub.policy_id, suite.name,
             len(indices), steps, seconds)
    return res


MAX_SEED = 2**32 - 1
"""Largest `EvalConfig.seed`."""
MAX_BATCH = 1 << 16
"""Largest `EvalConfig.batch_size` [envs]."""
DEFAULT_BATCH = {"kinematic": 400, "pybullet": 32}
"""`EvalConfig.batch_size` when not given [envs]: a whole 400-task suite at once on the
kinematic backend (peak RSS ~0.6 GB); 32 on pybullet, whose every env holds its own
client (~35 MB: 400 at once peaked at 14.5 GB), so a 400-task eval stays under 2 GiB
(BENCHMARKS.md, "Eval memory")."""


@contextlib.contextmanager
def _progress_bar(enabled: bool, total: int, name: str) -> Any:
    if not enabled:
        yield None
        return
    from tqdm.auto import tqdm

    with tqdm(total=total, desc=f"eval {name}", unit="episode", file=sys.stderr,
              dynamic_ncols=True, leave=False, disable=None) as bar:
        yield bar


def split_tasks(indices: Sequence[int], workers: int) -> list[list[int]]:
    """The chunks `evaluate` runs with `workers` (round-robin, each in task order): a task's
    batch neighbours are the other tasks of its chunk (`navdata.viz.evalrec` replays them)."""
    return [list(indices[k::workers]) for k in range(workers)]


def _run_parallel(sub: Any, suite: Suite, indices: list[int], sim_config: SimConfig,
                  config: EvalConfig, workers: int, executor: Any, bar: Any) -> list[Any]:
    chunks = split_tasks(indices, workers)
    if executor is not None:
        futs = [executor.submit(_run_chunk, sub, suite, c, sim_config, config) for c in chunks]
        return [_done(f.result(), bar) for f in futs]
    ctx = get_context(config.start_method)
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        futs = [pool.submit(_run_chunk, sub, suite, c, sim_config, config) for c in chunks]
        return [_done(f.result(), bar) for f in futs]


def _done(result: Any, bar: Any) -> Any:
    if bar is not None:
        bar.update(len(result[0]))
    return result


def _merge_isolation(items: list[dict[str, Any]]) -> dict[str, Any]:
    first = dict(items[0])
    if "network_isolated" in first:
        first["network_isolated"] = all(bool(i.get("network_isolated")) for i in items)
    return first
