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
import time
from collections import deque
from collections.abc import Mapping, Sequence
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


def _observation(sim: Any, obs: Mapping[str, np.ndarray], privileged: bool) -> dict:
    out = dict(obs)
    if privileged:
        out["pose"] = np.array(sim.pose)
        out["goal"] = np.array(sim.goal)
    return out


def run_tasks(policy: Any, suite: Suite, indices: Sequence[int], sim_config: SimConfig,
              config: EvalConfig) -> tuple[dict[int, dict[str, Any]], int]:
    """Run the tasks `indices` of `suite`; return ({task index: episode row}, env steps)."""
    from navdata.sim.core import CAUSE_NAMES, BatchSim

    tasks = suite.tasks
    n = max(1, min(config.batch_size, len(indices)))
    cfg = dataclasses.replace(sim_config, max_steps=max(tasks[i].max_steps for i in indices))
    sim = BatchSim(n, config=cfg, seed=config.seed)
    privileged = bool(getattr(policy, "privileged", False))
    pending = deque(int(i) for i in indices)
    slot_task = np.full(n, -1, np.int64)
    limit = np.zeros(n, np.int64)
    active = np.zeros(n, bool)
    rec = _Recorder(n, len(tasks))
    dt, v_max = cfg.dt, cfg.robot.v_max
    failures, env_steps = 0, 0
    obs: dict[str, np.ndarray] = {}

    def fill(free: np.ndarray) -> None:
        nonlocal obs
        take = free[: len(pending)]
        if take.size == 0:
            return
        idx = np.array([pending.popleft() for _ in take], np.int64)
        starts = np.array([tasks[i].start for i in idx])
        goals = np.array([tasks[i].goal for i in idx])
        ws = [suite.worlds[i] for i in idx]
        seeds = config.seed * 1_000_003 + idx
        obs = sim.reset(take, ws, starts, goals, seeds=seeds)
        slot_task[take], limit[take], active[take] = idx, [tasks[i].max_steps for i in idx], True
        rec.start(take, np.asarray(sim.clearance))
        _call_policy(policy, "reset", take.astype(np.int64),
                     worlds=ws if privileged else None, goals=goals if privileged else None)

    def fail_running(reason: str) -> None:
        nonlocal failures
        failures += 1
        for s in np.flatnonzero(active):
            _finish_row(rec, int(s), int(slot_task[s]), tasks[slot_task[s]], "failed",
                        int(sim.steps[s]), dt, v_max, math.nan, reason)
        active[:] = False
        log.warning("policy failure %d: %s", failures, reason)
        if failures > config.max_policy_failures or getattr(policy, "time_exhausted", False):
            while pending:
                i = pending.popleft()
                _unrun_row(rec, i, tasks[i], v_max, f"not run: policy failed ({reason})")
            return
        if hasattr(policy, "restart"):
            try:
                policy.restart()
            except PolicyFailure as e:
                fail_running(str(e))

    while True:
        if pending and not active.all():
            try:
                fill(np.flatnonzero(~active))
            except PolicyFailure as e:
                fail_running(str(e))
                continue
        if not active.any():
            break
        try:
            raw = _call_policy(policy, "act", _observation(sim, obs, privileged))
            try:
                actions = check_actions(raw, n)
            except ValueError as e:
                raise PolicyFailure(str(e)) from None
        except PolicyFailure as e:
            fail_running(str(e))
            continue
        actions[~active] = 0.0
        prev = np.array(sim.pose)
        out = sim.step(actions, active)
        env_steps += int(active.sum())
        rec.step(active, prev, out)
        obs = out.obs
        steps = out.steps
        ended = active & (out.terminated | out.truncated | (steps >= limit))
        gdist = np.hypot(out.goal[:, 0] - out.pose[:, 0], out.goal[:, 1] - out.pose[:, 1])
        for s in np.flatnonzero(ended):
            c = int(out.cause[s])
            name = CAUSE_NAMES[c] if c != 0 else "timeout"
            _finish_row(rec, int(s), int(slot_task[s]), tasks[slot_task[s]], name,
                        int(steps[s]), dt, v_max, float(gdist[s]))
        active &= ~ended
    return rec.rows, env_steps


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
               config: EvalConfig) -> tuple[dict[int, dict[str, Any]], int, dict[str, Any]]:
    """Build the policy, run `indices`, close it; never raises for policy failures."""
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
        return rec.rows, 0, {"kind": "subprocess", "start_failed": str(e)}
    try:
        with blas_limit(config.blas_threads):
            rows, steps = run_tasks(policy, suite, indices, sim_config, config)
        iso = policy.isolation() if hasattr(policy, "isolation") else {"kind": "in-process"}
        return rows, steps, iso
    finally:
        if hasattr(policy, "close"):
            policy.close()


def evaluate(policy: Any, suite: Suite | str, *, sim_config: SimConfig | None = None,
             config: EvalConfig | None = None, workers: int = 1,
             tasks: Sequence[int] | None = None) -> EvalResult:
    """Evaluate `policy` (object, builtin name, weights/code path or `Submission`) on `suite`
    (a `Suite`, name or path); `tasks` restricts to those task indices."""
    from navdata.eval.submission import Submission, load_submission
    from navdata.eval.suite import load_suite

    sim_config = sim_config or SimConfig()
    config = config or EvalConfig()
    if isinstance(suite, str):
        suite = load_suite(suite)
    sub = policy if isinstance(policy, Submission) else load_submission(policy)
    indices = list(range(len(suite.tasks))) if tasks is None else [int(i) for i in tasks]
    if not indices:
        raise ValueError("no tasks to evaluate")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if abs(sim_config.robot.radius - suite.robot_radius) > 1e-9:
        raise ValueError(f"suite {suite.name} was built for robot radius {suite.robot_radius} m, "
                         f"the sim config has {sim_config.robot.radius} m")
    t0 = time.perf_counter()
    workers = min(workers, len(indices))
    if workers == 1:
        rows, steps, iso = _run_chunk(sub, suite, indices, sim_config, config)
        isolation = [iso]
    else:
        chunks = [indices[k::workers] for k in range(workers)]
        with ProcessPoolExecutor(workers, mp_context=get_context(config.start_method)) as pool:
            futs = [pool.submit(_run_chunk, sub, suite, c, sim_config, config) for c in chunks]
            results = [f.result() for f in futs]
        rows = {k: v for r in results for k, v in r[0].items()}
        steps = sum(r[1] for r in results)
        isolation = [r[2] for r in results]
    seconds = time.perf_counter() - t0
    eps = episodes_table(rows)
    summary = summarize(eps, suite.families)
    res = EvalResult(suite.name, suite.content_hash, eps, summary, sim_config.to_dict(),
                     config.to_dict(), steps, seconds)
    res.extra.update(submission=sub.describe(), isolation=_merge_isolation(isolation),
                     workers=workers, suite_version=suite.version)
    log.info("%s on %s: %d episodes, %d env steps in %.1f s", sub.policy_id, suite.name,
             len(indices), steps, seconds)
    return res


def _merge_isolation(items: list[dict[str, Any]]) -> dict[str, Any]:
    first = dict(items[0])
    if "network_isolated" in first:
        first["network_isolated"] = all(bool(i.get("network_isolated")) for i in items)
    return first
