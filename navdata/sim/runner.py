"""The batched episode runner: one loop for experts, datasets, evaluation and tools.

`EpisodeRunner` keeps the N envs of a backend busy::

    fill:  reset the free envs with the next episodes of the source, tell the policy
    loop:  obs -> policy.act -> check -> action filter -> backend.step(active)
           -> detect the ends (terminated, truncated, per-episode step limit)
           -> hooks.on_step, hooks.on_end -> refill the ended envs

Everything a caller records (dataset frames, evaluation rows, trajectories for a plot,
transitions for a learner, a live viewer) is a hook (`RunnerHooks`): it sees batched
arrays, once per step, so the runner adds no per-env Python work. Episodes can be
stopped early (`stop`, e.g. a failed policy), and the episodes still pending in the
source can be reported as never run (`drop_pending`). See docs/runner.md.

A backend is any object with `BatchSim`'s contract: ``n_envs``, ``config``
(``max_steps``), ``reset(env_ids, worlds, starts, goals, seeds=None)``,
``step(actions, active) -> StepResult``, ``observe()`` and the read-only views
``pose``, ``goal``, ``steps``, ``clearance``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from navdata.policy import check_actions, policy_observation
from navdata.sim.config import CAUSE_RUNNING, CAUSE_TIMEOUT

if TYPE_CHECKING:
    from navdata.sim.core import StepResult
    from navdata.worlds.world import World


@dataclass(frozen=True)
class EpisodeBatch:
    """K episodes to start.

    Attributes:
        keys: (K,) int64, the caller's id of each episode (episode or task index); hooks
            see them as `EpisodeRunner.keys`.
        worlds: K worlds.
        starts: (K, 3) float64 start poses (x [m], y [m], θ [rad]).
        goals: (K, 2) float64 goals (x, y) [m].
        seeds: (K,) int64 lidar-noise seeds, or None for the backend's default streams.
        max_steps: (K,) int64 per-episode step limits [steps], or None for the backend's
            `config.max_steps`. An episode that reaches its limit ends with cause timeout
            (and `Step.truncated`).
    """

    keys: np.ndarray
    worlds: Sequence[World]
    starts: np.ndarray
    goals: np.ndarray
    seeds: np.ndarray | None = None
    max_steps: np.ndarray | None = None

    def __len__(self) -> int:
        return int(len(self.keys))


class EpisodeSource(Protocol):
    """Where the runner draws its episodes from."""

    def take(self, k: int) -> EpisodeBatch | None:
        """Up to `k` next episodes; None (or an empty batch) once there are no more."""
        ...


class EpisodeList:
    """A finite source over K prepared episodes, taken in order.

    Args:
        keys, worlds, starts, goals, seeds, max_steps: as in `EpisodeBatch`, for all
            episodes; `worlds` may also be a callable ``key -> World`` (looked up when the
            episode is taken, e.g. through a cache).
        cycle: endless: start over after the last episode; the batches' keys are then the
            running episode count (0, 1, 2, ...), episode i being list entry i mod K.
    """

    def __init__(self, keys: Iterable[int], worlds: Sequence[World] | Callable[[int], World],
                 starts: np.ndarray, goals: np.ndarray, seeds: np.ndarray | None = None,
                 max_steps: np.ndarray | None = None, *, cycle: bool = False) -> None:
        self.keys = np.asarray(list(keys) if not isinstance(keys, np.ndarray) else keys,
                               np.int64)
        k = self.keys.size
        self.worlds = worlds
        self.starts = np.asarray(starts, np.float64).reshape(k, 3)
        self.goals = np.asarray(goals, np.float64).reshape(k, 2)
        self.seeds = None if seeds is None else np.asarray(seeds, np.int64).reshape(k)
        self.max_steps = None if max_steps is None else np.asarray(max_steps, np.int64).reshape(k)
        self.cycle = bool(cycle)
        if self.cycle and k == 0:
            raise ValueError("EpisodeList(cycle=True) needs at least one episode")
        self.next = 0

    @property
    def remaining(self) -> int | None:
        """Episodes not taken yet (None for an endless, cycling list)."""
        return None if self.cycle else int(self.keys.size - self.next)

    def take(self, k: int) -> EpisodeBatch | None:
        if self.cycle:
            run = np.arange(self.next, self.next + max(0, int(k)), dtype=np.int64)
            self.next += run.size
            return self._batch(run % self.keys.size, run) if run.size else None
        lo, hi = self.next, min(self.keys.size, self.next + max(0, int(k)))
        if hi <= lo:
            return None
        self.next = hi
        sl = np.arange(lo, hi)
        return self._batch(sl, self.keys[sl])

    def _batch(self, sl: np.ndarray, keys: np.ndarray) -> EpisodeBatch:
        if callable(self.worlds):
            worlds = [self.worlds(int(key)) for key in self.keys[sl]]
        else:
            worlds = [self.worlds[int(i)] for i in sl]
        return EpisodeBatch(
            keys, worlds, self.starts[sl], self.goals[sl],
            None if self.seeds is None else self.seeds[sl],
            None if self.max_steps is None else self.max_steps[sl],
        )


@dataclass(frozen=True)
class Step:
    """One batched step, as the hooks see it (arrays over all N envs).

    Attributes:
        active: (N,) bool, the envs that were stepped.
        obs: the observation the policy acted on (`state`, `scan`, and `pose`, `goal` for a
            privileged policy); rows of inactive envs are stale.
        pose: (N, 3) poses before the step.
        frame: (N,) int64 step index within the episode (0 for the first step).
        actions: (N, 2) float32 actions as applied (after the filter; 0 where inactive).
        policy_actions: (N, 2) float32 checked policy output before the filter.
        result: the backend's `StepResult` (observation after the step, rewards, ...).
        terminated: (N,) bool, `result.terminated` of active envs.
        truncated: (N,) bool, step limit reached (the backend's or the episode's).
        cause: (N,) int8 CAUSE_* with per-episode limits counted as timeouts.
        ended: (N,) bool, terminated | truncated (these envs are refilled next).
    """

    active: np.ndarray
    obs: dict[str, np.ndarray]
    pose: np.ndarray
    frame: np.ndarray
    actions: np.ndarray
    policy_actions: np.ndarray
    result: StepResult
    terminated: np.ndarray
    truncated: np.ndarray
    cause: np.ndarray
    ended: np.ndarray


class RunnerHooks:
    """What a caller records; override the methods it needs (all default to nothing).

    Every method gets batched arrays; `runner` gives access to `keys` (N,) (the episode
    key running in each env), `active`, `sim` and `stop`.
    """

    def on_start(self, runner: EpisodeRunner, envs: np.ndarray, batch: EpisodeBatch) -> None:
        """Episodes of `batch` started in envs `envs` (K,) (after the backend's reset,
        before the policy's)."""

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        """A batched step happened (before `on_end` of the episodes it ended)."""

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        """Episodes in envs `envs` (K,) ended: naturally at `step` (reason None), or were
        stopped (`step` None, `reason` says why; `runner.sim.steps` has their length).
        `runner.keys[envs]` are their keys."""

    def on_unrun(self, runner: EpisodeRunner, batch: EpisodeBatch, reason: str) -> None:
        """Episodes of `batch` were dropped from the source unrun (`drop_pending`)."""


ErrorHandler = Callable[["EpisodeRunner", Exception], None]
ActionFilter = Callable[["EpisodeRunner", np.ndarray], np.ndarray]


class ActionError(ValueError):
    """The policy's actions failed `check_actions` (shape, dtype, NaN, range)."""


class EpisodeRunner:
    """Drive `policy` through the episodes of `source` in the N envs of `sim`.

    Args:
        sim: the backend (`BatchSim` or anything with its contract, see module docstring).
        policy: a `navdata.policy.Policy` over N envs (privileged ones get pose, goal and
            the worlds).
        source: an `EpisodeSource` (e.g. `EpisodeList`).
        hooks: `RunnerHooks` called in order.
        action_filter: ``(runner, actions (N, 2)) -> actions (N, 2)`` applied to the
            checked policy output before stepping (e.g. exploration noise).
        on_error: called with the exception when the policy's `reset` or `act` raises or
            its actions fail the check (`ActionError`); without it the exception
            propagates. After the handler returns, every episode still running is stopped
            with the error as reason, so the loop always progresses.
    """

    def __init__(self, sim: Any, policy: Any, source: EpisodeSource,
                 hooks: Sequence[RunnerHooks] = (), *, action_filter: ActionFilter | None = None,
                 on_error: ErrorHandler | None = None) -> None:
        self.sim, self.policy, self.source = sim, policy, source
        self.hooks = list(hooks)
        self.action_filter = action_filter
        self.on_error = on_error
        self.privileged = bool(getattr(policy, "privileged", False))
        n = self.n_envs = int(sim.n_envs)
        self.keys = np.full(n, -1, np.int64)
        """(N,) key of the episode in each env (-1 before the first)."""
        self.active = np.zeros(n, bool)
        """(N,) bool, the env runs an episode."""
        self.limit = np.zeros(n, np.int64)
        """(N,) step limit of each env's episode."""
        self.env_steps = 0
        """Env steps taken so far (sum over envs)."""
        self.exhausted = False
        """The source has no more episodes."""
        self._obs: dict[str, np.ndarray] | None = None

    @property
    def done(self) -> bool:
        """No episode runs and the source is exhausted."""
        return self.exhausted and not self.active.any()

    # --- the loop ----------------------------------------------------------------------

    def run(self, max_steps: int | None = None) -> int:
        """Step until every episode of the source ended (or after `max_steps` batched
        steps; a later call goes on). Returns the batched steps taken by this call."""
        taken = 0
        while max_steps is None or taken < max_steps:
            if not self.exhausted and not self.active.all() and not self._fill():
                continue
            if not self.active.any():
                if self.exhausted:
                    break
                continue
            actions = self._actions()
            if actions is None:
                continue
            self._step(*actions)
            taken += 1
        return taken

    def _fill(self) -> bool:
        """Start the next episodes in the free envs; False if the policy failed."""
        free = np.flatnonzero(~self.active)
        batch = self.source.take(free.size)
        if batch is None or len(batch) == 0:
            self.exhausted = True
            return True
        if len(batch) > free.size:
            raise ValueError(f"source returned {len(batch)} episodes for {free.size} free envs")
        envs = free[: len(batch)]
        self.sim.reset(envs, list(batch.worlds), batch.starts, batch.goals, seeds=batch.seeds)
        self.keys[envs] = batch.keys
        self.limit[envs] = (self.sim.config.max_steps if batch.max_steps is None
                            else batch.max_steps)
        self.active[envs] = True
        self._obs = None
        for h in self.hooks:
            h.on_start(self, envs, batch)
        priv = self.privileged
        return self._guard(self.policy.reset, envs.astype(np.int64),
                           worlds=list(batch.worlds) if priv else None,
                           goals=batch.goals if priv else None) is not _FAILED

    def _actions(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray] | None:
        sim = self.sim
        if self._obs is None:
            self._obs = sim.observe()
        obs = policy_observation(self._obs, sim.pose, sim.goal, self.privileged)
        raw = self._guard(self._checked_act, obs)
        if raw is _FAILED:
            return None
        acts = raw if self.action_filter is None else self.action_filter(self, raw)
        if acts is raw:
            acts = raw.copy()
        acts[~self.active] = 0.0
        return obs, raw, acts

    def _checked_act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        out = self.policy.act(obs)
        try:
            return check_actions(out, self.n_envs)
        except ValueError as e:
            raise ActionError(str(e)) from None

    def _step(self, obs: dict[str, np.ndarray], raw: np.ndarray, acts: np.ndarray) -> None:
        sim = self.sim
        active = self.active.copy()
        pose, frame = np.array(sim.pose), np.array(sim.steps)
        out = sim.step(acts, active)
        self.env_steps += int(active.sum())
        self._obs = out.obs
        term = out.terminated & active
        over = active & ~term & (out.steps >= self.limit)
        trunc = (out.truncated & active) | over
        cause = out.cause
        if over.any():
            cause = cause.copy()
            cause[over & (cause == CAUSE_RUNNING)] = CAUSE_TIMEOUT
        ended = term | trunc
        step = Step(active, obs, pose, frame, acts, raw, out, term, trunc, cause, ended)
        self.active &= ~ended
        for h in self.hooks:
            h.on_step(self, step)
        envs = np.flatnonzero(ended)
        if envs.size:
            for h in self.hooks:
                h.on_end(self, envs, step, None)

    def _guard(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        if self.on_error is None:
            return fn(*args, **kwargs)
        try:
            return fn(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 - the handler decides; see on_error
            self.on_error(self, e)
            self.stop(np.flatnonzero(self.active), str(e) or type(e).__name__)
            return _FAILED

    # --- stopping ----------------------------------------------------------------------

    def stop(self, envs: np.ndarray | Sequence[int], reason: str) -> None:
        """End the running episodes of `envs` now (hooks get `on_end` with `reason`);
        envs that run nothing are ignored. The envs are refilled by the loop."""
        envs = np.asarray(envs, np.int64).reshape(-1)
        envs = envs[self.active[envs]]
        if envs.size == 0:
            return
        self.active[envs] = False
        for h in self.hooks:
            h.on_end(self, envs, None, reason)

    def drop_pending(self, reason: str) -> int:
        """Take every remaining episode from the (finite) source unrun: hooks get
        `on_unrun`. Returns how many. The running episodes are not affected."""
        if getattr(self.source, "remaining", 0) is None:
            raise ValueError("drop_pending needs a finite source")
        dropped = 0
        while True:
            batch = self.source.take(max(1, self.n_envs))
            if batch is None or len(batch) == 0:
                break
            dropped += len(batch)
            for h in self.hooks:
                h.on_unrun(self, batch, reason)
        self.exhausted = True
        return dropped


_FAILED = object()


class EpisodeStats(RunnerHooks):
    """Per-env running sums of the current episodes, for outcome rows.

    Attributes (N,) float64: `path_length` [m] driven, `ret` (sum of rewards),
    `min_clearance` [m] (from the start pose on), `sum_dw` (sum of |Δω| between applied
    commands [rad/s]).
    """

    def __init__(self, n: int) -> None:
        self.path_length = np.zeros(n)
        self.ret = np.zeros(n)
        self.min_clearance = np.full(n, np.inf)
        self.sum_dw = np.zeros(n)
        self.last_w = np.zeros(n)

    def on_start(self, runner: EpisodeRunner, envs: np.ndarray, batch: EpisodeBatch) -> None:
        self.path_length[envs] = 0.0
        self.ret[envs] = 0.0
        self.min_clearance[envs] = np.asarray(runner.sim.clearance)[envs]
        self.sum_dw[envs] = 0.0
        self.last_w[envs] = 0.0

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        out, a, prev = step.result, step.active, step.pose
        d = np.hypot(out.pose[:, 0] - prev[:, 0], out.pose[:, 1] - prev[:, 1])
        self.path_length[a] += d[a]
        self.ret[a] += out.reward[a]
        self.min_clearance[a] = np.minimum(self.min_clearance[a], out.clearance[a])
        w = out.velocity[:, 1]
        self.sum_dw[a] += np.abs(w - self.last_w)[a]
        self.last_w[a] = w[a]


class StepLog(RunnerHooks):
    """Batched per-step records of the active envs, concatenated at the end.

    `fields(step)` returns the arrays (N, ...) to keep for a step; the rows of the active
    envs are appended, with the episode key under ``"key"`` and the frame index under
    ``"frame"``. `stacked()` gives (M, ...) arrays, `sorted()` the same in (key, frame)
    order.
    """

    def __init__(self, fields: Callable[[Step], dict[str, np.ndarray]]) -> None:
        self.fields = fields
        self.cols: dict[str, list[np.ndarray]] = {}

    def on_step(self, runner: EpisodeRunner, step: Step) -> None:
        ids = np.flatnonzero(step.active)
        self.add(key=runner.keys[ids], frame=step.frame[ids],
                 **{k: np.asarray(v)[ids] for k, v in self.fields(step).items()})

    def add(self, **arrays: np.ndarray) -> None:
        for k, v in arrays.items():
            self.cols.setdefault(k, []).append(np.asarray(v))

    def stacked(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) for k, v in self.cols.items()}

    def sorted(self) -> dict[str, np.ndarray]:
        cols = self.stacked()
        if not cols:
            return cols
        order = np.lexsort((cols["frame"], cols["key"]))
        return {k: v[order] for k, v in cols.items()}



class EpisodeEnds(RunnerHooks):
    """Key, cause, length and stop reason of every ended episode, in the order they ended.

    `arrays()` gives ``key`` (E,) int64, ``cause`` (E,) int8 (CAUSE_RUNNING for stopped
    episodes), ``steps`` (E,) int64 and ``reason`` (E,) str ("" for natural ends).
    """

    def __init__(self) -> None:
        self._cols: dict[str, list[np.ndarray]] = {"key": [], "cause": [], "steps": [],
                                                   "reason": []}

    def on_end(self, runner: EpisodeRunner, envs: np.ndarray, step: Step | None,
               reason: str | None) -> None:
        c = self._cols
        c["key"].append(runner.keys[envs])
        c["steps"].append(np.asarray(runner.sim.steps)[envs])
        if step is None:
            c["cause"].append(np.full(envs.size, CAUSE_RUNNING, np.int8))
        else:
            c["cause"].append(np.asarray(step.cause[envs], np.int8))
        c["reason"].append(np.full(envs.size, reason or "", dtype=object))

    def arrays(self) -> dict[str, np.ndarray]:
        empty = {"key": np.int64, "cause": np.int8, "steps": np.int64, "reason": object}
        return {k: np.concatenate(v) if v else np.zeros(0, empty[k])
                for k, v in self._cols.items()}
