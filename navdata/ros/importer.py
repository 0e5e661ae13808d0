"""ROS bags -> a navdata LeRobot v3 dataset of real episodes (`navdata import-bag`).

Semantics (docs/ros.md states the same for users):

- **Frames.** Each episode is sampled on a grid of the control period `dt` (the
  simulator's 0.5 s; any period with a whole number of frames per second, recorded as
  the dataset's ``sim.dt`` and fps) from its first time; frame k at t_k holds the latest scan at or
  before t_k (resampled, `navdata.ros.scan`), the odometry pose and twist linearly
  interpolated at t_k (yaw along the shorter arc), and the goal. The state is
  `navdata.sim.core.build_state` of those (the simulator's own pooling); its
  previous-velocity entries are the odometry twist (v, ω) at t_k.
- **Action.** The command in force over [t_k, t_k + dt) (each command holds until the
  next; before the first one the robot is commanded to stand still), averaged over
  the period when it changes, normalised by the robot config's v_max / w_max as
  a = (2 v / v_max − 1, ω / w_max) and clipped to [-1, 1]² (clipped commands are
  counted in meta/navdata.json).
- **Goals.** A goal message starts an episode; the goal (x, y) is taken into the
  odometry frame through the bag's /tf and /tf_static when it is given in another
  frame. With ``goal_from="final-pose"`` there is no goal topic and each episode's last
  pose is its goal.
- **Splits.** Episodes also end at gaps longer than `max_gap` in the scans or the
  odometry and every `split_every` seconds.
- **Outcome.** After step k: collision if the next scan's minimum is below
  robot radius + `collision_margin`; success if the next pose is within the goal
  tolerance (collision first, as the simulator checks it first). The episode ends
  there (terminated); an episode that ends otherwise (new goal, gap, split, end of
  bag) is truncated with cause "timeout". The four reward terms are
  `navdata.sim.core.reward_terms` of the stored data.

Nothing is written under `out` unless the whole import succeeds: the dataset is
written into a temporary sibling directory and renamed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from navdata.dataset import format as fmt
from navdata.ros.bag import BagError, Streams, Topics, bag_sha256, read_bag, transform_goal
from navdata.ros.scan import resample
from navdata.sim.config import CAUSE_COLLISION, CAUSE_SUCCESS, CAUSE_TIMEOUT, SimConfig
from navdata.sim.core import build_state, reward_terms

log = logging.getLogger(__name__)

FAMILY = "real"
"""`navdata/family` of imported episodes."""
TASK = "navigate to the goal in a real recording"
PRESET_NAME = "ros-import"
IMPORT_VERSION = "1.0.0"
"""Version of the import semantics (recorded in meta/navdata.json)."""
GOAL_FROM = ("topic", "final-pose")


@dataclass(frozen=True)
class ImportOptions:
    """How bags become episodes (every field is recorded in meta/navdata.json)."""

    topics: Topics = field(default_factory=Topics)
    dt: float = SimConfig.dt
    """Control period [s] (the dataset's frame period)."""
    max_gap: float = 1.0
    """Longest gap between two scans or two odometry messages inside an episode [s]."""
    split_every: float | None = None
    """Split episodes every this many seconds [s] (None: no time split)."""
    goal_from: str = "topic"
    """"topic" (the goal topic) or "final-pose" (each episode's last pose)."""
    max_jump: float = 1.0
    """Largest odometry displacement between consecutive messages [m]; more is an error."""
    collision_margin: float | None = None
    """Collision when min(scan) < robot radius + this margin [m]. None: one simulator
    sub-step of travel at full speed, v_max·dt/substeps (1.1 cm): the simulator stops a
    colliding robot at its last collision-free sub-step, so its final scan's minimum is
    below radius + that."""
    clock: str = "header"
    """"header": header stamps (recording time for messages without one); "bag": the
    recording time of every message."""
    scan_offset: float = 0.0
    """Yaw of the laser in the robot frame [rad]."""
    scan_flipped: bool = False
    """The laser is mounted upside down (mirrored angles)."""
    sim: SimConfig = field(default_factory=SimConfig)
    """Robot (radius, v_max, w_max), lidar (beams, limits, state sectors), reward and goal
    tolerance of the dataset."""

    def __post_init__(self) -> None:
        for name in ("dt", "max_gap", "max_jump"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"--{name.replace('_', '-')} must be positive, got {v}")
        if self.split_every is not None and not self.split_every >= self.dt:
            raise ValueError(f"--split-every must be at least --dt ({self.dt} s), got "
                             f"{self.split_every}")
        if self.goal_from not in GOAL_FROM:
            raise ValueError(f"--goal-from must be one of {', '.join(GOAL_FROM)}, got "
                             f"{self.goal_from!r}")
        m = self.collision_margin
        if m is not None and not (math.isfinite(m) and m >= 0):
            raise ValueError(f"--collision-margin must be >= 0, got {m}")
        if fmt.fps_of(self.dt) is None:
            raise ValueError(f"--dt {self.dt} s: 1 / dt must be a whole number of frames per "
                             "second (LeRobot's fps is an integer): 0.5, 0.25, 0.2, 0.1, ...")
        if self.sim.dt != self.dt:  # the dataset's control period is the frame period
            object.__setattr__(self, "sim", dataclasses.replace(self.sim, dt=float(self.dt)))

    @property
    def margin(self) -> float:
        """The collision margin in force [m] (`collision_margin` or its default)."""
        if self.collision_margin is not None:
            return float(self.collision_margin)
        return self.sim.robot.v_max * self.sim.dt / self.sim.substeps

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("sim")
        d["collision_margin"] = self.margin
        return d


@dataclass
class BagReport:
    """What the import made of one bag (meta/navdata.json ``bags``)."""

    name: str
    sha256: str
    storage: str
    topics: dict[str, str]
    used: dict[str, str | None]
    duration_s: float
    episodes: int = 0
    frames: int = 0
    clipped_v: int = 0
    clipped_w: int = 0
    dropped_frames: int = 0
    """Grid frames after an episode's success or collision and before its next goal."""
    note: str = ""
    """Why the bag gave no episode (empty when it gave some)."""


@dataclass
class _Episode:
    t: np.ndarray  # (F + 1,) ns
    goal: np.ndarray | None  # (2,) or None: final pose
    slot: int  # goal index in the bag
    span: int  # the (goal x data run) span it was cut from by --split-every


def _runs(t: np.ndarray, gap_ns: int) -> list[tuple[int, int]]:
    """Maximal [first, last] time spans of `t` without a gap longer than gap_ns."""
    if len(t) == 0:
        return []
    cut = np.flatnonzero(np.diff(t) > gap_ns)
    a = np.concatenate([[0], cut + 1])
    b = np.concatenate([cut, [len(t) - 1]])
    return [(int(t[i]), int(t[j])) for i, j in zip(a, b, strict=True)]


def _intersect(xs: list[tuple[int, int]], ys: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out = []
    for a0, a1 in xs:
        for b0, b1 in ys:
            lo, hi = max(a0, b0), min(a1, b1)
            if lo <= hi:
                out.append((lo, hi))
    return sorted(out)


def _check_odometry(s: Streams, opts: ImportOptions) -> None:
    step = np.hypot(*np.diff(s.odom_pose[:, :2], axis=0).T)
    gap = np.diff(s.odom_t)
    bad = (step > opts.max_jump) & (gap <= opts.max_gap * 1e9)
    bad |= ~np.isfinite(s.odom_pose[1:]).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise BagError(f"{s.path.name}: topic {s.used['odom']} at t={s.rel(s.odom_t[i + 1]):.3f}"
                       f" s: odometry jumps {step[i]:.2f} m in {gap[i] * 1e-9:.3f} s (more than "
                       f"--max-jump {opts.max_jump} m between messages)")


def plan_episodes(s: Streams, opts: ImportOptions) -> list[_Episode]:
    """The grid times and goal of each episode of one bag (before outcomes cut them)."""
    dt_ns, gap_ns = round(opts.dt * 1e9), round(opts.max_gap * 1e9)
    valid = _intersect(_runs(s.scan.t, gap_ns), _runs(s.odom_t, gap_ns))
    if opts.goal_from == "final-pose":
        spans = [(lo, hi, None, 0) for lo, hi in valid]
    else:
        if s.used.get("goal") is None:
            raise BagError(f"{s.path.name}: topic /goal_pose at t=0.000 s: no goal topic in the "
                           "bag (give --goal TOPIC, or --goal-from final-pose)")
        if len(s.goal_t) == 0:
            raise BagError(f"{s.path.name}: topic {s.used['goal']} at t=0.000 s: no goal "
                           "messages")
        goals = [np.array(transform_goal(s, i, s.odom_frame)) for i in range(len(s.goal_t))]
        ends = list(s.goal_t[1:] - 1) + [np.iinfo(np.int64).max]
        spans = [(lo, hi, goals[j], j) for j, (g0, g1) in enumerate(zip(s.goal_t, ends,
                                                                        strict=True))
                 for lo, hi in _intersect([(int(g0), int(g1))], valid)]
    chunk = None if opts.split_every is None else max(1, int(opts.split_every / opts.dt + 1e-9))
    out = []
    for span, (lo, hi, goal, slot) in enumerate(spans):
        n = (hi - lo) // dt_ns  # frames (grid times - 1)
        t = lo + dt_ns * np.arange(n + 1, dtype=np.int64)
        step = chunk or max(n, 1)
        for a in range(0, n, step):
            out.append(_Episode(t[a:min(a + step, n) + 1], goal, slot, span))
    return out


def _commands(s: Streams, t: np.ndarray, dt_ns: int) -> np.ndarray:
    """(F, 2) mean commanded (v, ω) over [t_k, t_k + dt) (zero-order hold; 0 before any)."""
    if len(s.cmd_t) == 0:
        return np.zeros((len(t), 2))
    ct = s.cmd_t
    vals = np.vstack([np.zeros((1, 2)), s.cmd])  # index 0: before the first command
    ia = np.searchsorted(ct, t, "right")
    ib = np.searchsorted(ct, t + dt_ns, "left")
    out = vals[ia].copy()
    mixed = np.flatnonzero(ib > ia)
    for k in mixed:  # the command changes inside the period: time-weighted mean
        edges = np.concatenate([[t[k]], ct[ia[k]:ib[k]], [t[k] + dt_ns]]).astype(np.float64)
        w = np.diff(edges)
        out[k] = (vals[ia[k]:ib[k] + 1] * w[:, None]).sum(axis=0) / dt_ns
    return out


def _observe(s: Streams, t: np.ndarray, opts: ImportOptions) -> tuple[np.ndarray, ...]:
    """(scan (T, B) float32, pose (T, 3), vel (T, 2)) at times t."""
    lid = opts.sim.lidar
    si = np.searchsorted(s.scan.t, t, "right") - 1
    scans = np.empty((len(t), lid.beams), np.float32)
    groups: dict[Any, list[int]] = {}
    for k, i in enumerate(si):
        groups.setdefault((s.scan.geometry[i], *s.scan.limits[i]), []).append(k)
    for (geom, lo, hi), ks in groups.items():
        raw = np.stack([s.scan.ranges[si[k]] for k in ks])
        scans[ks] = resample(geom, raw, lo, hi, lid)
    ot = s.odom_t
    j = np.clip(np.searchsorted(ot, t, "right") - 1, 0, len(ot) - 1)
    j1 = np.minimum(j + 1, len(ot) - 1)
    span = (ot[j1] - ot[j]).astype(np.float64)
    alpha = np.where(span > 0, (t - ot[j]) / np.where(span > 0, span, 1.0), 0.0)
    alpha = np.clip(alpha, 0.0, 1.0)
    p0, p1 = s.odom_pose[j], s.odom_pose[j1]
    pose = p0 + alpha[:, None] * (p1 - p0)
    dyaw = np.pi - ((np.pi - (p1[:, 2] - p0[:, 2])) % (2 * np.pi))
    yaw = p0[:, 2] + alpha * dyaw
    pose[:, 2] = np.pi - ((np.pi - yaw) % (2 * np.pi))
    v0, v1 = s.odom_vel[j], s.odom_vel[j1]
    vel = v0 + alpha[:, None] * (v1 - v0)
    return scans, pose, vel


def _episode_arrays(s: Streams, ep: _Episode, opts: ImportOptions, rep: BagReport
                    ) -> dict[str, np.ndarray] | None:
    """Frames and final observation of one planned episode (cut at its outcome), or None."""
    sim, dt_ns = opts.sim, round(opts.dt * 1e9)
    scan, pose, vel = _observe(s, ep.t, opts)
    goal = ep.goal if ep.goal is not None else pose[-1, :2].copy()
    goals = np.broadcast_to(goal, (len(ep.t), 2))
    state = build_state(scan, pose, goals, vel, sim.lidar.state_beams)
    d2 = (pose[:, 0] - goal[0]) ** 2 + (pose[:, 1] - goal[1]) ** 2
    scan_min = scan.min(axis=1)
    hit = scan_min[1:] < sim.robot.radius + opts.margin
    arrived = d2[1:] <= sim.goal_tolerance * sim.goal_tolerance
    ended = np.flatnonzero(hit | arrived)
    n = len(ep.t) - 1 if len(ended) == 0 else int(ended[0]) + 1
    rep.dropped_frames += len(ep.t) - 1 - n
    if n < 1:
        return None
    cause = np.zeros(n, np.int8)
    cause[-1] = (CAUSE_TIMEOUT if len(ended) == 0 else
                 CAUSE_COLLISION if hit[n - 1] else CAUSE_SUCCESS)
    cmd = _commands(s, ep.t[:n], dt_ns)
    v_max, w_max = sim.robot.v_max, sim.robot.w_max
    raw = np.stack([2.0 * cmd[:, 0] / v_max - 1.0, cmd[:, 1] / w_max], axis=1)
    rep.clipped_v += int((np.abs(raw[:, 0]) > 1).sum())
    rep.clipped_w += int((np.abs(raw[:, 1]) > 1).sum())
    action = np.clip(raw, -1.0, 1.0).astype(np.float32)
    a = action.astype(np.float64)
    cmd_applied = np.stack([(a[:, 0] + 1.0) * 0.5 * v_max, a[:, 1] * w_max], axis=1)
    dist = np.hypot(goal[0] - pose[:, 0], goal[1] - pose[:, 1])
    terms = reward_terms(dist[1:n + 1], dist[:n], scan_min[1:n + 1], cmd_applied, cause, sim)
    return {"scan": scan[:n + 1], "pose": pose[:n + 1], "state": state[:n + 1],
            "action": action, "terms": terms, "cause": cause, "goal": goal,
            "slot": np.int64(ep.slot)}


def _tables(eps: list[dict[str, Any]], first_index: int, world_seed: int, world_hash: str,
            sim: SimConfig) -> tuple[pa.Table, pa.Table]:
    """(frames, episodes) tables of one bag's episodes (global numbering from first_index)."""
    feats = fmt.frame_features(sim.lidar.beams, sim.lidar.state_beams)
    cat = {k: np.concatenate([e[k][:-1] for e in eps]) for k in ("scan", "pose", "state")}
    lengths = np.array([len(e["action"]) for e in eps], np.int64)
    ep_idx = np.repeat(np.arange(first_index, first_index + len(eps)), lengths)
    frame = np.concatenate([np.arange(n) for n in lengths])
    terms = {t: np.concatenate([e["terms"][f"r_{t}"] for e in eps]) for t in fmt.REWARD_TERMS}
    reward = terms["distance"] + terms["collision"] + terms["velocity"] + terms["arrive"]
    cause = np.concatenate([e["cause"] for e in eps])
    term = (cause == CAUSE_SUCCESS) | (cause == CAUSE_COLLISION)
    cols = {
        "observation.state": cat["state"], "observation.scan": cat["scan"],
        "observation.goal_polar": cat["state"][:, -4:-2], "observation.pose": cat["pose"],
        "action": np.concatenate([e["action"] for e in eps]), "next.reward": reward,
        **{f"next.reward.{t}": v for t, v in terms.items()},
        "next.done": cause != 0, "next.success": cause == CAUSE_SUCCESS,
        "next.terminated": term, "next.truncated": cause == CAUSE_TIMEOUT,
        "next.cause": cause.astype(np.float32),
        "timestamp": frame.astype(np.float32) / np.float32(fmt.fps_of(sim.dt)),
        "frame_index": frame, "episode_index": ep_idx,
        "index": np.arange(len(frame), dtype=np.int64),
        "task_index": np.zeros(len(frame), np.int64),
    }
    frames = fmt.table_from_arrays(cols, {k: f.arrow_type for k, f in feats.items()})
    returns = np.bincount(ep_idx - first_index, weights=reward, minlength=len(eps))
    last_cause = np.array([e["cause"][-1] for e in eps], np.int8)
    final_state = np.stack([e["state"][-1] for e in eps])
    ecols: dict[str, Any] = {
        "episode_index": np.arange(first_index, first_index + len(eps), dtype=np.int64),
        "length": lengths, "task_index": np.zeros(len(eps), np.int64),
        "navdata/family": np.array([FAMILY] * len(eps), dtype=object),
        "navdata/world_seed": np.full(len(eps), world_seed, np.int64),
        "navdata/world_generator_version": np.array(["ros-bag"] * len(eps), dtype=object),
        "navdata/world_hash": np.array([world_hash] * len(eps), dtype=object),
        "navdata/task_slot": np.array([e["slot"] for e in eps], np.int64),
        "navdata/start": np.stack([e["pose"][0] for e in eps]),
        "navdata/goal": np.stack([e["goal"] for e in eps]).astype(np.float64),
        "navdata/return": returns, "navdata/success": last_cause == CAUSE_SUCCESS,
        "navdata/cause": last_cause,
        "final/observation.state": final_state,
        "final/observation.scan": np.stack([e["scan"][-1] for e in eps]),
        "final/observation.goal_polar": final_state[:, -4:-2],
        "final/observation.pose": np.stack([e["pose"][-1] for e in eps]),
    }
    types = {"episode_index": pa.int64(), "length": pa.int64(), "task_index": pa.int64()}
    types.update(fmt.EPISODE_NAVDATA_COLUMNS)
    for key in fmt.OBSERVATION_KEYS:
        types[f"final/{key}"] = feats[key].arrow_type
    return frames, fmt.table_from_arrays(ecols, types)


def import_bag_tables(path: str | Path, opts: ImportOptions, first_index: int = 0,
                      world_seed: int = 0) -> tuple[pa.Table | None, pa.Table | None, BagReport]:
    """Read one bag and build its (frames, episodes) tables (None, None: no episode)."""
    s = read_bag(path, opts.topics, clock=opts.clock, scan_offset=opts.scan_offset,
                 scan_flipped=opts.scan_flipped)
    _check_odometry(s, opts)
    rep = BagReport(name=s.path.name, sha256=bag_sha256(s.path), storage=s.storage,
                    topics=dict(sorted(s.topics.items())), used=dict(s.used),
                    duration_s=(s.end_ns - s.start_ns) * 1e-9)
    eps, ended = [], set()
    for ep in plan_episodes(s, opts):
        if ep.span in ended:  # the goal was reached (or the robot collided) in an earlier
            rep.dropped_frames += len(ep.t) - 1  # --split-every piece of this span
            continue
        e = _episode_arrays(s, ep, opts, rep)
        if e is not None:
            eps.append(e)
            if e["cause"][-1] != CAUSE_TIMEOUT and ep.goal is not None:
                ended.add(ep.span)
    rep.episodes = len(eps)
    rep.frames = sum(len(e["action"]) for e in eps)
    if not eps:
        goals = ", ".join(f"{s.rel(t):.3f}" for t in s.goal_t[:3]) or "none"
        rep.note = (f"scans {s.rel(s.scan.t[0]):.3f}-{s.rel(s.scan.t[-1]):.3f} s, odometry "
                    f"{s.rel(s.odom_t[0]):.3f}-{s.rel(s.odom_t[-1]):.3f} s, goals at {goals} s, "
                    f"{rep.dropped_frames} frames after successes or collisions")
        return None, None, rep
    frames, episodes = _tables(eps, first_index, world_seed, rep.sha256, opts.sim)
    return frames, episodes, rep


def import_bags(bags: Sequence[str | Path], out: str | Path, opts: ImportOptions | None = None
                ) -> Path:
    """Import bags (each its own recording, episodes in bag order) into dataset `out`.

    Raises BagError (one line) for a bag that cannot be imported and ValueError if `out`
    exists; on any error nothing is left under `out`."""
    from navdata import __version__
    from navdata.dataset.writer import write_dataset

    opts = opts or ImportOptions()
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"--out {out} exists (give a new directory)")
    if not bags:
        raise ValueError("give at least one bag")
    parts, reports = [], []
    for b, path in enumerate(bags):
        first = sum(p[1].num_rows for p in parts)
        frames, episodes, rep = import_bag_tables(path, opts, first, b)
        reports.append(rep)
        if frames is not None:
            parts.append((frames, episodes))
    if not parts:
        r = reports[-1]
        raise BagError(f"{r.name}: topic {r.used.get('scan')} at t=0.000 s: no episode of at "
                       f"least one frame after splitting ({r.note}; check --goal, --dt, "
                       "--max-gap, --split-every)")
    meta = _meta(opts, reports, __version__)
    tmp = out.with_name(f".{out.name}.importing")
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        write_dataset(tmp, parts, scan_beams=opts.sim.lidar.beams,
                      state_beams=opts.sim.lidar.state_beams, tasks=[TASK], navdata_meta=meta,
                      render_card=lambda summary: _card(meta, summary),
                      fps=fmt.fps_of(opts.dt) or fmt.FPS)
        if out.exists():
            out.rmdir()
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("imported %d bags into %s", len(bags), out)
    return out


def _meta(opts: ImportOptions, reports: list[BagReport], version: str) -> dict[str, Any]:
    sim = opts.sim
    return {
        "format": fmt.NAVDATA_FORMAT_VERSION,
        "navdata_version": version,
        "source": "real",
        "backend": "real",
        "preset": {"name": PRESET_NAME, "version": IMPORT_VERSION, "families": [FAMILY],
                   "driver": "recorded"},
        "dataset_version": IMPORT_VERSION,
        "driver": "recorded",
        "sim": sim.to_dict(),
        "split": "train",
        "causes": {str(k): v for k, v in fmt.CAUSES.items()},
        "tasks": [TASK],
        "import": {"version": IMPORT_VERSION, "options": opts.to_dict(),
                   "collision": f"min(scan) < robot radius {sim.robot.radius} m + margin "
                                f"{opts.margin:.4g} m",
                   "truncated": "an episode ended by a new goal, a gap, --split-every or the "
                                "end of the bag: truncated, cause timeout"},
        "bags": [dataclasses.asdict(r) for r in reports],
        "transitions": "s'_t is observation.* of frame t+1 in the same episode; after an "
        "episode's last frame it is the final/observation.* columns of meta/episodes",
    }


def _card(meta: dict[str, Any], summary: dict[str, Any]) -> str:
    import string

    from navdata.dataset.card import TEMPLATE_PATH, size_category

    text = (TEMPLATE_PATH.parent / "real_dataset_card.md").read_text()
    bags = meta["bags"]
    rows = ["| bag | storage | sha256 | duration | episodes | frames |",
            "| --- | --- | --- | --- | --- | --- |"]
    rows += [f"| `{b['name']}` | {b['storage']} | `{b['sha256'][:16]}…` | "
             f"{b['duration_s']:.1f} s | {b['episodes']} | {b['frames']} |" for b in bags]
    used = bags[0]["used"]
    ret = summary.get("return", {"mean": 0.0, "std": 0.0})
    values = {
        "episodes": summary["episodes"], "frames": summary["frames"],
        "size_category": size_category(int(summary["frames"])),
        "success_rate": f"{100 * summary.get('success_rate', 0.0):.1f} %",
        "return_mean": f"{ret['mean']:.2f}", "return_std": f"{ret['std']:.2f}",
        "causes": ", ".join(f"{k} {v}" for k, v in summary.get("causes", {}).items()),
        "bags_table": "\n".join(rows),
        "topics": ", ".join(f"{k} `{v}`" for k, v in used.items() if v),
        "options": ", ".join(f"{k}={v}" for k, v in meta["import"]["options"].items()
                             if k != "topics"),
        "collision": meta["import"]["collision"], "dt": meta["sim"]["dt"],
        "fps": fmt.fps_of(meta["sim"]["dt"]),
        "v_max": meta["sim"]["robot"]["v_max"], "w_max": meta["sim"]["robot"]["w_max"],
        "beams": meta["sim"]["lidar"]["beams"], "navdata_version": meta["navdata_version"],
    }
    return string.Template(text).substitute(values)
