"""Why the expert did what it did: its A* path and DWA candidates in a recording.

`ExpertTap` wraps an `ExpertPolicy` (same actions; it switches the policy's
``debug`` on so the DWA keeps its per-critic scores) and keeps, per env and step, a
compact copy of the decision: a subsample of the candidates in the dynamic window
with their total scores (inf = rejected by the obstacle critic), the chosen one and
its per-critic scores, and the global path whenever it changed. `log_expert` adds to
a recording (paths under the episode's prefix ``P``)::

    P/map/expert/global_path   LineStrips2D  the A* path (logged when it changes)
    P/map/expert/candidates    LineStrips2D  rollouts, green (best score) .. red (worst),
                                             grey when a critic rejected them
    P/map/expert/rejected      Points2D      where a rejected rollout first hits the scan
    P/map/expert/chosen        LineStrips2D  the chosen rollout
    P/plots/critics/<critic>   Scalars       weighted score of the chosen candidate
    P/plots/candidates/{legal,window}  Scalars  candidate counts
    P/expert/decision          TextLog       command and scores, or "recovery"
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from navdata.experts.dwa import CRITICS, DWAConfig, rollouts
from navdata.viz.frames import EpisodeFrames, scan_robot_points

LEGAL_GOOD = np.array([40, 200, 60])
LEGAL_BAD = np.array([230, 50, 40])
REJECTED = (150, 150, 150, 90)
REJECT_MARK = (255, 0, 200)
CHOSEN = (0, 220, 255)
PATH = (80, 120, 255)


@dataclass(frozen=True)
class StepDecision:
    """One env's DWA decision at one step.

    Attributes:
        candidates: (C,) lattice indices shown (a subsample of the window, best included).
        total: (C,) float32 weighted total score (inf: rejected by the obstacle critic).
        best: chosen lattice index, -1 when recovering (no legal candidate).
        command: (2,) chosen (v [m/s], ω [rad/s]).
        n_legal: legal candidates in the window; n_window: candidates in the window.
        critics: critic name -> weighted score of the chosen candidate (empty on recovery).
        path: (M, 2) global path [m] when it changed at this step, else None.
    """

    candidates: np.ndarray
    total: np.ndarray
    best: int
    command: np.ndarray
    n_legal: int
    n_window: int
    critics: dict[str, float]
    path: np.ndarray | None


class ExpertTap:
    """An `ExpertPolicy` that also keeps its decisions (`steps[i]`: env i's per-step list).

    Args:
        expert: the ExpertPolicy to drive (its `debug` is switched on).
        max_candidates: most candidates kept per step (evenly spread over the window).
    """

    privileged = True

    def __init__(self, expert: Any, max_candidates: int = 150) -> None:
        self.expert = expert
        expert.debug = True
        self.max_candidates = int(max_candidates)
        n = expert.n_envs
        self.steps: list[list[StepDecision]] = [[] for _ in range(n)]
        self._last_path: list[np.ndarray | None] = [None] * n

    @property
    def dwa(self) -> DWAConfig:
        return self.expert.config.dwa

    def reset(self, env_ids: np.ndarray, *, worlds: Sequence[Any] | None = None,
              goals: np.ndarray | None = None) -> None:
        self.expert.reset(env_ids, worlds=worlds, goals=goals)
        for i in np.asarray(env_ids).reshape(-1):
            self.steps[int(i)] = []
            self._last_path[int(i)] = None

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        actions = self.expert.act(obs)
        d = self.expert.last_decision
        weights = dict(zip(CRITICS, self.dwa.weights, strict=True))
        for i in range(self.expert.n_envs):
            self.steps[i].append(self._keep(i, d, weights))
        return actions

    def _keep(self, i: int, d: Any, weights: dict[str, float]) -> StepDecision:
        window = np.flatnonzero(np.isfinite(d.scores["obstacle"][i]))
        best = int(d.best[i])
        shown = window
        if window.size > self.max_candidates:
            pick = np.linspace(0, window.size - 1, self.max_candidates).round().astype(int)
            shown = np.unique(np.concatenate([window[pick], [best] if best >= 0 else []])
                              ).astype(np.int64)
        critics = ({c: float(weights[c] * d.scores[c][i, best]) for c in CRITICS}
                   if best >= 0 else {})
        path = self.expert.path(i)
        last = self._last_path[i]
        changed = last is None or last.shape != path.shape or not np.array_equal(last, path)
        if changed:
            self._last_path[i] = path
        return StepDecision(
            candidates=shown, total=d.scores["total"][i, shown].astype(np.float32), best=best,
            command=d.command[i].copy(), n_legal=int(d.n_legal[i]), n_window=int(window.size),
            critics=critics, path=path if changed else None,
        )


def _world(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Robot-frame points (..., 2) at pose (3,) -> world frame."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.stack([pose[0] + c * pts[..., 0] - s * pts[..., 1],
                     pose[1] + s * pts[..., 0] + c * pts[..., 1]], axis=-1)


def candidate_colors(total: np.ndarray) -> np.ndarray:
    """(C, 4) uint8 RGBA: legal green (best) .. red (worst of this step), rejected grey."""
    out = np.tile(np.array(REJECTED, np.uint8), (total.size, 1))
    legal = np.isfinite(total)
    if legal.any():
        t = total[legal]
        q = (t - t.min()) / max(float(t.max() - t.min()), 1e-9)
        rgb = LEGAL_GOOD[None] * (1 - q[:, None]) + LEGAL_BAD[None] * q[:, None]
        out[legal, :3] = rgb.round().astype(np.uint8)
        out[legal, 3] = 170
    return out


@lru_cache(maxsize=4)
def rollout_points(cfg: DWAConfig) -> np.ndarray:
    """(K, S + 1, 2) robot-frame rollout positions [m] of every candidate, origin first."""
    r = rollouts(cfg)[..., :2]
    out = np.concatenate([np.zeros((r.shape[0], 1, 2)), r], axis=1)
    out.setflags(write=False)
    return out


def rejection_points(cfg: DWAConfig, candidates: np.ndarray, scan: np.ndarray) -> np.ndarray:
    """(C, 2) robot-frame point [m] where each candidate's rollout first comes within
    robot_radius + collision_margin of a scan point (its closest approach if never)."""
    traj = rollout_points(cfg)[candidates]
    pts = scan_robot_points(scan)
    pts = pts[scan < cfg.range_cut]
    if len(pts) == 0 or len(candidates) == 0:
        return traj[:, -1]
    dist = np.linalg.norm(traj[:, :, None, :] - pts[None, None], axis=-1).min(axis=2)
    hit = dist <= cfg.robot_radius + cfg.collision_margin
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), dist.argmin(axis=1))
    return traj[np.arange(len(candidates)), first]


def log_expert(rec: Any, ep: EpisodeFrames, steps: Sequence[StepDecision], cfg: DWAConfig,
               prefix: str = "", first_frame: int = 0) -> None:
    """Add the expert's decisions (one per step of `ep`) to a recording."""
    from navdata.viz.record import require_rerun, step_times

    rr = require_rerun()
    steps = list(steps)[: ep.steps]
    n = len(steps)
    frames = first_frame + np.arange(n, dtype=np.int64)
    roll = rollout_points(cfg)
    strips, colors, counts, marks, mcount, chosen, ccount = [], [], [], [], [], [], []
    for t, d in enumerate(steps):
        pose = ep.pose[t]
        strips.append(_world(pose, roll[d.candidates]))
        colors.append(candidate_colors(d.total))
        counts.append(len(d.candidates))
        bad = d.candidates[~np.isfinite(d.total)]
        marks.append(_world(pose, rejection_points(cfg, bad, ep.scan[t])))
        mcount.append(len(bad))
        if d.best >= 0:
            chosen.append(_world(pose, roll[d.best]))
        ccount.append(int(d.best >= 0))
        if d.path is not None:
            rec.set_time("frame", sequence=int(frames[t]))
            rec.set_time("sim_time", duration=float(frames[t]) * ep.sim.dt)
            rec.log(f"{prefix}map/expert/global_path",
                    rr.LineStrips2D([d.path], colors=PATH, radii=0.008, labels="A* path"))
    rec.reset_time()
    idx = step_times(rr, frames, ep.sim.dt)
    rec.log(f"{prefix}map/expert/candidates", rr.LineStrips2D.from_fields(radii=0.006),
            static=True)
    rec.send_columns(f"{prefix}map/expert/candidates", indexes=idx,
                     columns=rr.LineStrips2D.columns(
                         strips=np.concatenate(strips), colors=np.concatenate(colors)
                     ).partition(counts))
    rec.log(f"{prefix}map/expert/rejected",
            rr.Points2D.from_fields(colors=REJECT_MARK, radii=0.015), static=True)
    rec.send_columns(f"{prefix}map/expert/rejected", indexes=idx,
                     columns=rr.Points2D.columns(
                         positions=np.concatenate(marks).reshape(-1, 2)).partition(mcount))
    rec.log(f"{prefix}map/expert/chosen", rr.LineStrips2D.from_fields(colors=CHOSEN, radii=0.012),
            static=True)
    rec.send_columns(f"{prefix}map/expert/chosen", indexes=idx,
                     columns=rr.LineStrips2D.columns(
                         strips=np.array(chosen).reshape(-1, roll.shape[1], 2)).partition(ccount))
    _log_scores(rr, rec, steps, idx, prefix)


def _log_scores(rr: Any, rec: Any, steps: list[StepDecision], idx: list[Any],
                prefix: str) -> None:
    for c in CRITICS:
        vals = np.array([d.critics.get(c, np.nan) for d in steps], np.float64)
        rec.log(f"{prefix}plots/critics/{c}", rr.SeriesLines(names=c), static=True)
        rec.send_columns(f"{prefix}plots/critics/{c}", indexes=idx,
                         columns=rr.Scalars.columns(scalars=vals))
    for name, vals in (("legal", [d.n_legal for d in steps]),
                       ("window", [d.n_window for d in steps])):
        rec.log(f"{prefix}plots/candidates/{name}", rr.SeriesLines(names=name), static=True)
        rec.send_columns(f"{prefix}plots/candidates/{name}", indexes=idx,
                         columns=rr.Scalars.columns(scalars=np.asarray(vals, np.float64)))
    text = [_describe(d) for d in steps]
    rec.send_columns(f"{prefix}expert/decision", indexes=idx,
                     columns=rr.TextLog.columns(text=text))


def _describe(d: StepDecision) -> str:
    v, w = d.command
    head = f"v={v:.3f} m/s ω={w:+.3f} rad/s, {d.n_legal}/{d.n_window} candidates legal"
    if d.best < 0:
        return f"recovery (no legal candidate): rotate in place; {head}"
    parts = ", ".join(f"{c} {s:.3f}" for c, s in d.critics.items())
    return f"{head}; chosen total {sum(d.critics.values()):.3f} = {parts}"


def record_expert(world: Any, start: np.ndarray, goal: np.ndarray, sim_config: Any,
                  path: Any, *, spawn: bool = False, max_candidates: int = 150,
                  label: str = "expert") -> tuple[EpisodeFrames, ExpertTap]:
    """Drive one episode with a fresh `ExpertPolicy` and record it with its decisions
    to `path` (.rrd) or the spawned viewer; returns the frames and the tap."""
    from navdata.experts.policy import ExpertPolicy
    from navdata.viz.record import write_episodes
    from navdata.viz.rollout import drive

    tap = ExpertTap(ExpertPolicy(1, sim_config), max_candidates)
    ep = drive(tap, [world], np.asarray(start)[None], np.asarray(goal)[None], sim_config,
               labels=[label])[0]

    def extra(rec: Any, k: int, frames: EpisodeFrames, prefix: str, first: int) -> None:
        log_expert(rec, frames, tap.steps[0], tap.dwa, prefix, first)

    write_episodes([ep], path, spawn=spawn, extra=extra,
                   extra_plots=("critics", "candidates"), text_logs=("expert",))
    return ep, tap
