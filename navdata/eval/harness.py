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
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from navdata.eval.metrics import barn_score, spl, summarize
from navdata.eval.sandbox import PolicyFailure
from navdata.eval.suite import Suite
from navdata.policy import check_actions
from navdata.sim.config import SimConfig

log = logging.getLogger(__name__)

EPISODE_COLUMNS = (
    "task_index", "task_id", "family", "success", "collision", "timeout", "failed",
    "failure_reason", "steps", "path_length", "shortest_path", "spl", "time_to_goal",
    "min_clearance", "smoothness", "t_opt", "barn", "final_goal_distance",
)


@dataclass(frozen=True)
class EvalConfig:
    """How the harness runs a suite (recorded in every result)."""

    batch_size: int = 400
    """Episodes stepped together in one BatchSim [envs]."""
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

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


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


class _Recorder:
    """Per-slot running accumulators and the finished episode rows."""

    def __init__(self, n: int, n_tasks: int) -> None:
        self.path = np.zeros(n)
        self.min_clear = np.full(n, np.inf)
        self.sum_dw = np.zeros(n)
        self.last_w = np.zeros(n)
        self.rows: dict[int, dict[str, Any]] = {}
        self.n_tasks = n_tasks

    def start(self, ids: np.ndarray, clearance: np.ndarray) -> None:
        self.path[ids] = 0.0
        self.min_clear[ids] = clearance[ids]
        self.sum_dw[ids] = 0.0
        self.last_w[ids] = 0.0

    def step(self, active: np.ndarray, prev_pose: np.ndarray, out: Any) -> None:
        d = np.hypot(out.pose[:, 0] - prev_pose[:, 0], out.pose[:, 1] - prev_pose[:, 1])
        self.path[active] += d[active]
        self.min_clear[active] = np.minimum(self.min_clear[active], out.clearance[active])
        w = out.velocity[:, 1]
        self.sum_dw[active] += np.abs(w - self.last_w)[active]
        self.last_w[active] = w[active]


def _finish_row(rec: _Recorder, slot: int, task_index: int, task: Any, cause: str, steps: int,
                dt: float, v_max: float, goal_dist: float, reason: str = "") -> None:
    success = cause == "success"
    shortest = float(task.shortest_path)
    path = float(rec.path[slot])
    t = steps * dt if success else math.nan
    t_opt = shortest / v_max
    rec.rows[task_index] = {
        "task_index": task_index, "task_id": task.id, "family": task.family,
        "success": success, "collision": cause == "collision", "timeout": cause == "timeout",
        "failed": cause == "failed", "failure_reason": reason, "steps": int(steps),
        "path_length": path, "shortest_path": shortest,
        "spl": float(spl(np.array([success]), np.array([path]), np.array([shortest]))[0]),
        "time_to_goal": t, "min_clearance": float(rec.min_clear[slot]),
        "smoothness": float(rec.sum_dw[slot] / steps) if steps else math.nan,
        "t_opt": t_opt,
        "barn": float(barn_score(np.array([success]), np.array([t]), np.array([t_opt]))[0]),
        "final_goal_distance": float(goal_dist),
    }


def _unrun_row(rec: _Recorder, task_index: int, task: Any, v_max: float, reason: str) -> None:
    rec.rows[task_index] = {
        "task_index": task_index, "task_id": task.id, "family": task.family,
        "success": False, "collision": False, "timeout": False, "failed": True,
        "failure_reason": reason, "steps": 0, "path_length": 0.0,
        "shortest_path": float(task.shortest_path), "spl": 0.0, "time_to_goal": math.nan,
        "min_clearance": math.nan, "smoothness": math.nan,
        "t_opt": float(task.shortest_path) / v_max, "barn": 0.0,
        "final_goal_distance": math.nan,
    }


def _call_policy(policy: Any, fn: str, *args: Any, **kwargs: Any) -> Any:
    try:
        return getattr(policy, fn)(*args, **kwargs)
    except PolicyFailure:
        raise
    except Exception as e:  # noqa: BLE001 - any error of the policy is a failure, not a crash
        msg = f"{type(e).__name__}: {e}".strip().splitlines()[0][:300]
        raise PolicyFailure(f"policy raised {msg}") from e


class _EpisodeLoop:
    """State of one `run_tasks` call: the sim, which task runs in which env, the rows."""

    def __init__(self, policy: Any, suite: Suite, indices: Sequence[int],
                 sim_config: SimConfig, config: EvalConfig) -> None:
        from navdata.sim.core import BatchSim

        self.policy, self.suite, self.config = policy, suite, config
        n = self.n = max(1, min(config.batch_size, len(indices)))
        self.cfg = dataclasses.replace(
            sim_config, max_steps=max(suite.tasks[i].max_steps for i in indices))
        self.sim = BatchSim(n, config=self.cfg, seed=config.seed)
        self.privileged = bool(getattr(policy, "privileged", False))
        self.pending = deque(int(i) for i in indices)
        self.slot_task = np.full(n, -1, np.int64)
        self.limit = np.zeros(n, np.int64)
        self.active = np.zeros(n, bool)
        self.rec = _Recorder(n, len(suite.tasks))
        self.failures = self.env_steps = 0
        self.obs: dict[str, np.ndarray] = {}

    def fill(self) -> None:
        """Start pending tasks in the inactive envs (and tell the policy)."""
        take = np.flatnonzero(~self.active)[: len(self.pending)]
        if take.size == 0:
            return
        tasks = self.suite.tasks
        idx = np.array([self.pending.popleft() for _ in take], np.int64)
        starts = np.array([tasks[i].start for i in idx])
        goals = np.array([tasks[i].goal for i in idx])
        worlds = [self.suite.worlds[i] for i in idx]
        self.obs = self.sim.reset(take, worlds, starts, goals,
                                  seeds=self.config.seed * 1_000_003 + idx)
        self.slot_task[take] = idx
        self.limit[take] = [tasks[i].max_steps for i in idx]
        self.active[take] = True
        self.rec.start(take, np.asarray(self.sim.clearance))
        priv = self.privileged
        _call_policy(self.policy, "reset", take.astype(np.int64),
                     worlds=worlds if priv else None, goals=goals if priv else None)

    def _finish(self, slot: int, cause: str, goal_dist: float, reason: str = "") -> None:
        task_index = int(self.slot_task[slot])
        _finish_row(self.rec, slot, task_index, self.suite.tasks[task_index], cause,
                    int(self.sim.steps[slot]), self.cfg.dt, self.cfg.robot.v_max, goal_dist,
                    reason)

    def fail_running(self, reason: str) -> None:
        """The policy failed: fail the running episodes; restart it or give up."""
        self.failures += 1
        for s in np.flatnonzero(self.active):
            self._finish(int(s), "failed", math.nan, reason)
        self.active[:] = False
        log.warning("policy failure %d: %s", self.failures, reason)
        policy = self.policy
        if (self.failures > self.config.max_policy_failures
                or getattr(policy, "time_exhausted", False)):
            while self.pending:
                i = self.pending.popleft()
                _unrun_row(self.rec, i, self.suite.tasks[i], self.cfg.robot.v_max,
                           f"not run: policy failed ({reason})")
            return
        if hasattr(policy, "restart"):
            try:
                policy.restart()
            except PolicyFailure as e:
                self.fail_running(str(e))

    def actions(self) -> np.ndarray:
        """The policy's checked actions for all envs (PolicyFailure on bad output)."""
        obs = dict(self.obs)
        if self.privileged:
            obs["pose"] = np.array(self.sim.pose)
            obs["goal"] = np.array(self.sim.goal)
        raw = _call_policy(self.policy, "act", obs)
        try:
            actions = check_actions(raw, self.n)
        except ValueError as e:
            raise PolicyFailure(str(e)) from None
        actions[~self.active] = 0.0
        return actions

    def step(self, actions: np.ndarray) -> None:
        from navdata.sim.core import CAUSE_NAMES, CAUSE_RUNNING

        active = self.active
        prev = np.array(self.sim.pose)
        out = self.sim.step(actions, active)
        self.env_steps += int(active.sum())
        self.rec.step(active, prev, out)
        self.obs = out.obs
        ended = active & (out.terminated | out.truncated | (out.steps >= self.limit))
        gdist = np.hypot(out.goal[:, 0] - out.pose[:, 0], out.goal[:, 1] - out.pose[:, 1])
        for s in np.flatnonzero(ended):
            c = int(out.cause[s])
            self._finish(int(s), "timeout" if c == CAUSE_RUNNING else CAUSE_NAMES[c],
                         float(gdist[s]))
        active &= ~ended

    def run(self) -> None:
        while True:
            if self.pending and not self.active.all():
                try:
                    self.fill()
                except PolicyFailure as e:
                    self.fail_running(str(e))
                    continue
            if not self.active.any():
                return
            try:
                actions = self.actions()
            except PolicyFailure as e:
                self.fail_running(str(e))
                continue
            self.step(actions)


class _ProgressRows(dict):
    """The finished-episode rows; calls `on_row()` for every episode recorded."""

    def __init__(self, on_row: Callable[[], None]) -> None:
        super().__init__()
        self._on_row = on_row

    def __setitem__(self, key: int, value: dict[str, Any]) -> None:
        super().__setitem__(key, value)
        self._on_row()


def run_tasks(policy: Any, suite: Suite, indices: Sequence[int], sim_config: SimConfig,
              config: EvalConfig, on_episode: Callable[[], None] | None = None
              ) -> tuple[dict[int, dict[str, Any]], int]:
    """Run the tasks `indices` of `suite`; return ({task index: episode row}, env steps).
    `on_episode()` is called after every finished (or abandoned) episode."""
    loop = _EpisodeLoop(policy, suite, indices, sim_config, config)
    if on_episode is not None:
        loop.rec.rows = _ProgressRows(on_episode)
    loop.run()
    return loop.rec.rows, loop.env_steps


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

    v_max = sim_config.robot.v_max
    n = max(1, min(config.batch_size, len(indices)))
    cfg = dataclasses.replace(sim_config, max_steps=max(suite.tasks[i].max_steps for i in indices))
    try:
        policy = submission.build(n, cfg) if isinstance(submission, Submission) else submission
    except PolicyFailure as e:
        rec = _Recorder(1, len(suite.tasks))
        for i in indices:
            _unrun_row(rec, i, suite.tasks[i], v_max, f"not run: {e}")
            if on_episode is not None:
                on_episode()
        return rec.rows, 0, {"kind": "bubblewrap", "start_failed": str(e)}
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


@contextlib.contextmanager
def _progress_bar(enabled: bool, total: int, name: str) -> Any:
    if not enabled:
        yield None
        return
    from tqdm.auto import tqdm

    with tqdm(total=total, desc=f"eval {name}", unit="episode", file=sys.stderr,
              dynamic_ncols=True, leave=False, disable=None) as bar:
        yield bar


def _run_parallel(sub: Any, suite: Suite, indices: list[int], sim_config: SimConfig,
                  config: EvalConfig, workers: int, executor: Any, bar: Any) -> list[Any]:
    chunks = [indices[k::workers] for k in range(workers)]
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
