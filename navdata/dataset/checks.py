"""Cheap semantic checks of a dataset: does the data agree with itself and its metadata?

Run by `navdata.dataset.validate` after the byte-level checks pass (no simulation; a
few passes over the columns). Each check returns the first problem as one line, naming
the episode, frame and field (``episode 3, frame 7: next.reward ...``), or None.

Per data file (`check_frames`): cause codes in range and consistent with
terminated / truncated / success; the reward equal to the sum of its terms, each term
consistent with the action, the poses and the next scan; timestamps equal to
frame_index / fps; task indices in range and constant per episode; scan ranges within
the lidar's limits; the state's pooled sectors equal to the scan's; goal features equal
to the state's and consistent with pose and goal; previous velocity equal to the
previous action's command; each episode starting at its recorded start and moving at
most v_max · dt per step; the final observation consistent in the same ways.

Per dataset (`check_episodes`, `check_metadata`): the episodes table's return, cause,
success, task string and family against the frames and the task list; info.json splits;
tasks.parquet against the recorded task list; stats.json, the summary and the world
list recomputed from the data.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt
from navdata.sim.core import CAUSE_COLLISION as COLLISION
from navdata.sim.core import CAUSE_RUNNING as RUNNING
from navdata.sim.core import CAUSE_SUCCESS as SUCCESS
from navdata.sim.core import CAUSE_TIMEOUT as TIMEOUT
from navdata.spec import StateLayout, action_to_command

_ATOL = 1e-5
"""Tolerance of the checks that recompute a transcendental function [m, rad]; replay
verification (`navdata.dataset.replay`) compares bit for bit."""


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap to (−π, π] exactly as the simulator does."""
    return np.pi - ((np.pi - a) % (2.0 * np.pi))


def pooled_sectors(scan: np.ndarray, sectors: int) -> np.ndarray:
    """(K, sectors) min over each sector of scans (K, B) (see `navdata.sim.core`)."""
    k, b = scan.shape
    m = b // sectors
    return np.roll(scan, m // 2, axis=1).reshape(k, sectors, m).min(axis=2)


def _at(cols: Mapping[str, np.ndarray], bad: np.ndarray, field: str, what: str) -> str:
    row = int(np.flatnonzero(bad)[0])
    return (f"episode {int(cols['episode_index'][row])}, frame {int(cols['frame_index'][row])}"
            f": {field} {what}")


def _ep_at(eps: Mapping[str, np.ndarray], bad: np.ndarray, field: str, what: str) -> str:
    i = int(np.flatnonzero(bad)[0])
    return f"episode {int(eps['episode_index'][i])}: {field} {what}"


def next_scan(cols: Mapping[str, np.ndarray], last: np.ndarray,
              final_scan: np.ndarray) -> np.ndarray:
    """(M, B) scan after each frame's action: the next frame's, or the final one."""
    nxt = np.empty_like(cols["observation.scan"])
    nxt[:-1] = cols["observation.scan"][1:]
    nxt[last] = final_scan
    return nxt


def check_frames(cols: dict[str, np.ndarray], eps: dict[str, np.ndarray], sim: Any,
                 n_tasks: int, exact_motion: bool = True, measured: bool = False) -> str | None:
    """First semantic problem of one data file's frames, or None.

    Args:
        cols: every frame column of the file (M rows, whole episodes in order).
        eps: the episodes table's columns, restricted to this file's episodes.
        sim: the dataset's `SimConfig` (meta/navdata.json).
        n_tasks: rows of tasks.parquet.
        exact_motion: the kinematic backend's exact motion (poses move at most v_max·dt a
            step, the next observation's velocity is the action's command); False for a
            physics backend, whose velocity is the measured one.
        measured: real recordings (``source: real``, `navdata.ros`): an episode may start
            in motion (previous velocity not (0, 0)) and the odometry is not bounded by
            v_max·dt per step.
    """
    motion = _check_motion if exact_motion else _check_motion_start
    for check in (_check_codes, _check_reward_sum, _check_time_and_task, _check_scan_state,
                  motion, _check_final, _check_terms):
        if measured and check in (_check_motion_start, _check_final):
            msg = check(cols, eps, sim, n_tasks, measured=True)
        else:
            msg = check(cols, eps, sim, n_tasks)
        if msg:
            return msg
    return None


def _check_codes(cols, eps, sim, n_tasks) -> str | None:
    cause = cols["next.cause"].astype(np.int64)
    bad = ~np.isin(cause, list(fmt.CAUSES))
    if bad.any():
        return _at(cols, bad, "next.cause", f"code {int(cause[bad][0])} is not one of "
                   f"{sorted(fmt.CAUSES)}")
    done = cols["next.done"]
    if ((cause != RUNNING) != done).any():
        return _at(cols, (cause != RUNNING) != done, "next.cause",
                   "is 'running' on a final frame, or not 'running' before it")
    want = {"next.success": cause == SUCCESS,
            "next.terminated": (cause == SUCCESS) | (cause == COLLISION),
            "next.truncated": cause == TIMEOUT}
    for name, expect in want.items():
        bad = cols[name] != expect
        if bad.any():
            code = fmt.CAUSES.get(int(cause[bad][0]), "?")
            return _at(cols, bad, name, f"disagrees with next.cause ({code})")
    return None


def _check_reward_sum(cols, eps, sim, n_tasks) -> str | None:
    terms = [cols[f"next.reward.{t}"] for t in fmt.REWARD_TERMS]
    total = terms[0] + terms[1] + terms[2] + terms[3]
    bad = total != cols["next.reward"]
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        return _at(cols, bad, "next.reward", f"{float(cols['next.reward'][r])!r} is not the sum "
                   f"of its terms ({float(total[r])!r})")
    return None


def _check_time_and_task(cols, eps, sim, n_tasks) -> str | None:
    ts = cols["frame_index"].astype(np.float32) / np.float32(fmt.fps_of(sim.dt) or fmt.FPS)
    bad = cols["timestamp"] != ts
    if bad.any():
        return _at(cols, bad, "timestamp", f"{float(cols['timestamp'][bad][0])!r} is not "
                   f"frame_index / fps ({float(ts[bad][0])!r} s)")
    task = cols["task_index"]
    bad = (task < 0) | (task >= n_tasks)
    if bad.any():
        return _at(cols, bad, "task_index", f"{int(task[bad][0])} is out of range "
                   f"[0, {n_tasks}) of meta/tasks.parquet")
    lo = np.repeat(np.arange(len(eps["length"])), eps["length"])
    first = task[np.concatenate([[0], np.cumsum(eps["length"])[:-1]])]
    bad = task != first[lo]
    if bad.any():
        return _at(cols, bad, "task_index", "changes within the episode")
    return None


def _check_scan_state(cols, eps, sim, n_tasks) -> str | None:
    lid = sim.lidar
    scan, state = cols["observation.scan"], cols["observation.state"]
    bad = ((scan < np.float32(lid.range_min)) | (scan > np.float32(lid.range_max))).any(axis=1)
    if bad.any():
        return _at(cols, bad, "observation.scan", f"has ranges outside the lidar's "
                   f"[{lid.range_min}, {lid.range_max}] m")
    lay = StateLayout.for_width(state.shape[1])
    bad = (pooled_sectors(scan, lay.beams) != state[:, lay.ranges]).any(axis=1)
    if bad.any():
        return _at(cols, bad, "observation.state", "ranges are not the scan's pooled sectors")
    bad = (cols["observation.goal_polar"] != state[:, lay.goal]).any(axis=1)
    if bad.any():
        return _at(cols, bad, "observation.goal_polar", "differs from observation.state's goal "
                   "distance and bearing")
    return None


def _goal_features(pose: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dx, dy = goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1]
    return np.sqrt(dx * dx + dy * dy), wrap_angle(np.arctan2(dy, dx) - pose[:, 2])


def _check_goal(ref, pose, goal, state, field) -> str | None:
    lay = StateLayout.for_width(state.shape[1])
    dist, bearing = _goal_features(pose, goal)
    bad = np.abs(state[:, lay.goal_distance] - dist) > _ATOL * (1 + dist)
    if bad.any():
        got = float(state[bad][0, lay.goal_distance])
        return _at(ref, bad, field, "goal distance disagrees with the pose and the goal "
                   f"({got:.4f} m, expected {float(dist[bad][0]):.4f} m)")
    bad = np.abs(wrap_angle(state[:, lay.goal_bearing] - bearing)) > _ATOL
    if bad.any():
        return _at(ref, bad, field, "goal bearing disagrees with the pose and the goal")
    return None


def _check_motion_start(cols, eps, sim, n_tasks, measured: bool = False) -> str | None:
    """What holds on every backend: the first pose is the start, the goal features agree
    (and, but for `measured` data, the first frame's previous velocity is (0, 0))."""
    return _check_motion(cols, eps, sim, n_tasks, exact=False, at_rest=not measured)


def _check_motion(cols, eps, sim, n_tasks, exact: bool = True,
                  at_rest: bool = True) -> str | None:
    lengths = eps["length"]
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    pose, state = cols["observation.pose"], cols["observation.state"]
    start = np.array(eps["navdata/start"], np.float64).reshape(-1, 3).copy()
    start[:, 2] = wrap_angle(start[:, 2])
    bad0 = np.zeros(len(pose), bool)
    bad0[first] = (pose[first] != start).any(axis=1)
    if bad0.any():
        return _at(cols, bad0, "observation.pose", "of the first frame is not the episode's "
                   "navdata/start")
    ep_row = np.repeat(np.arange(len(lengths)), lengths)
    step = np.hypot(*(pose[1:, :2] - pose[:-1, :2]).T)
    reach = sim.robot.v_max * sim.dt * (1 + 1e-9) + 1e-12
    bad = np.zeros(len(pose), bool)
    bad[1:] = (step > reach) & (ep_row[1:] == ep_row[:-1]) & exact
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        return _at(cols, bad, "observation.pose", f"moved {step[r - 1]:.3f} m in one step "
                   f"(at most v_max·dt = {sim.robot.v_max * sim.dt:.3f} m)")
    goal = np.array(eps["navdata/goal"], np.float64).reshape(-1, 2)
    msg = _check_goal(cols, pose, goal[ep_row], state, "observation.state")
    if msg:
        return msg
    lay = StateLayout.for_width(state.shape[1])
    prev = state[:, lay.prev_command]
    bad = np.zeros(len(pose), bool)
    bad[first] = (prev[first] != 0).any(axis=1) & at_rest
    if bad.any():
        return _at(cols, bad, "observation.state", "previous velocity (prev_v, prev_w) of the "
                   "first frame is not (0, 0)")
    if exact and sim.robot.acc_lim_v is None and sim.robot.acc_lim_w is None:
        # without acceleration limits the applied velocity is the command of the action
        last = np.cumsum(lengths) - 1
        after = np.empty_like(prev)
        after[:-1] = prev[1:]
        after[last] = eps["final/observation.state"][:, lay.prev_command]
        a = cols["action"].astype(np.float64)
        cmd = action_to_command(a, sim.robot)
        bad = (after != cmd.astype(np.float32)).any(axis=1)
        if bad.any():
            return _at(cols, bad, "action", "does not give the velocity (prev_v, prev_w) of the "
                       "next observation")
    return None


def _check_terms(cols, eps, sim, n_tasks) -> str | None:
    """Each reward term against what the simulator computes from the stored data."""
    rc, cause = sim.reward, cols["next.cause"]
    lengths = eps["length"]
    last = np.cumsum(lengths) - 1
    arrive = np.where(cause == SUCCESS, rc.r_success, np.where(cause == COLLISION, rc.r_fail, 0.0))
    bad = cols["next.reward.arrive"] != arrive
    if bad.any():
        return _at(cols, bad, "next.reward.arrive", "disagrees with next.cause")
    a = cols["action"].astype(np.float64)
    v, w = action_to_command(a, sim.robot).T
    vel = (np.where(v < rc.v_slow, rc.linear_penalty, 0.0)
           + np.where(np.abs(w) > rc.w_fast, rc.angular_penalty, 0.0))
    bad = cols["next.reward.velocity"] != vel
    if bad.any():
        return _at(cols, bad, "next.reward.velocity", "disagrees with the action")
    m = next_scan(cols, last, eps["final/observation.scan"]).min(axis=1).astype(np.float64)
    col = np.where(m <= rc.d_threshold, 2.0 * rc.r_c, np.where(m <= 2.0 * rc.d_threshold,
                                                               rc.r_c, 0.0))
    bad = cols["next.reward.collision"] != col
    if bad.any():
        return _at(cols, bad, "next.reward.collision", "disagrees with the next scan's minimum")
    goal = np.array(eps["navdata/goal"], np.float64).reshape(-1, 2)
    ep_row = np.repeat(np.arange(len(lengths)), lengths)
    pose_next = np.empty_like(cols["observation.pose"])
    pose_next[:-1] = cols["observation.pose"][1:]
    pose_next[last] = eps["final/observation.pose"]
    d_before = _goal_features(cols["observation.pose"], goal[ep_row])[0]
    d_after = _goal_features(pose_next, goal[ep_row])[0]
    dist = rc.w_distance * (d_before - d_after)
    bad = np.abs(cols["next.reward.distance"] - dist) > _ATOL * abs(rc.w_distance)
    if bad.any():
        return _at(cols, bad, "next.reward.distance", "disagrees with the poses before and "
                   "after the step")
    return None


def _check_final(cols, eps, sim, n_tasks, measured: bool = False) -> str | None:
    """The episodes table's final observation against the last frame (its pose within
    v_max·dt of the last frame's, but for `measured` data)."""
    lengths = eps["length"]
    last = np.cumsum(lengths) - 1
    state, scan = eps["final/observation.state"], eps["final/observation.scan"]
    pose = eps["final/observation.pose"]
    ref = {"episode_index": eps["episode_index"], "frame_index": lengths - 1}
    lid = sim.lidar
    bad = ((scan < np.float32(lid.range_min)) | (scan > np.float32(lid.range_max))).any(axis=1)
    if bad.any():
        return _at(ref, bad, "final/observation.scan", "has ranges outside the lidar's limits")
    lay = StateLayout.for_width(state.shape[1])
    bad = (pooled_sectors(scan, lay.beams) != state[:, lay.ranges]).any(axis=1)
    if bad.any():
        return _at(ref, bad, "final/observation.state", "ranges are not the final scan's "
                   "pooled sectors")
    bad = (eps["final/observation.goal_polar"] != state[:, lay.goal]).any(axis=1)
    if bad.any():
        return _at(ref, bad, "final/observation.goal_polar", "differs from the final state")
    goal = np.array(eps["navdata/goal"], np.float64).reshape(-1, 2)
    msg = _check_goal(ref, pose, goal, state, "final/observation.state")
    if msg:
        return msg
    step = np.hypot(*(pose[:, :2] - cols["observation.pose"][last, :2]).T)
    bad = (step > sim.robot.v_max * sim.dt * (1 + 1e-9) + 1e-12) & (not measured)
    if bad.any():
        return _at(ref, bad, "final/observation.pose", "is more than v_max·dt from the last "
                   "frame's pose")
    return None


# --- the episodes table and the metadata -----------------------------------------------------


def episode_columns(eps: pa.Table) -> dict[str, np.ndarray]:
    """The episodes-table columns the checks use, as numpy (extra columns are ignored)."""
    keys = ["episode_index", "length", "dataset_from_index", "navdata/return",
            "navdata/success", "navdata/cause", "navdata/start", "navdata/goal",
            *(f"final/{k}" for k in fmt.OBSERVATION_KEYS)]
    out = {k: fmt.to_numpy(eps.column(k)) for k in keys}
    out["navdata/family"] = np.array(eps.column("navdata/family").to_pylist(), dtype=object)
    out["tasks"] = eps.column("tasks").to_pylist()
    return out


def check_episode_outcomes(cols: dict[str, np.ndarray], eps: dict[str, np.ndarray],
                           tasks: list[str], families: list[str] | None) -> str | None:
    """The episodes table's outcome columns (restricted to one data file's episodes)
    against the frames: return, cause, success, task string, family."""
    lengths = eps["length"]
    last = np.cumsum(lengths) - 1
    ep_row = np.repeat(np.arange(len(lengths)), lengths)
    ret = np.bincount(ep_row, weights=cols["next.reward"], minlength=len(lengths))
    bad = ret != eps["navdata/return"]
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        return _ep_at(eps, bad, "navdata/return", f"{float(eps['navdata/return'][i])!r} is not the "
                      f"sum of its rewards ({float(ret[i])!r})")
    cause = cols["next.cause"][last]
    bad = eps["navdata/cause"] != cause
    if bad.any():
        return _ep_at(eps, bad, "navdata/cause", "differs from the last frame's next.cause")
    bad = eps["navdata/success"] != (cause == SUCCESS)
    if bad.any():
        return _ep_at(eps, bad, "navdata/success", "disagrees with the episode's cause")
    task = cols["task_index"][last]
    want = [[tasks[int(t)]] for t in task]
    bad = np.array([a != b for a, b in zip(eps["tasks"], want, strict=True)], bool)
    if bad.any():
        return _ep_at(eps, bad, "tasks", "is not the task string of its frames' task_index")
    if families is not None:
        fam = np.array([families[int(t)] if t < len(families) else None for t in task], object)
        bad = fam != eps["navdata/family"]
        if bad.any():
            return _ep_at(eps, bad, "navdata/family", "is not the family of its task")
    return None


def check_metadata(root: Path, info: fmt.Info, meta: dict[str, Any], eps: pa.Table,
                   stats: dict[str, Any]) -> list[str]:
    """info.json splits, tasks.parquet, stats.json and the navdata.json summaries."""
    problems = []
    msg = check_splits(info)
    if msg:
        problems.append(msg)
    dt = (meta.get("sim") or {}).get("dt") if isinstance(meta.get("sim"), dict) else None
    if isinstance(dt, (int, float)) and dt > 0 and fmt.fps_of(dt) != info.fps:
        problems.append(f"{fmt.INFO_PATH}: fps {info.fps} is not 1 / the control period "
                        f"sim.dt = {dt} s of {fmt.NAVDATA_PATH}")
    tasks = read_tasks(root)
    if isinstance(tasks, str):
        problems.append(tasks)
    elif len(tasks) != info.total_tasks:
        problems.append(f"{fmt.INFO_PATH}: total_tasks {info.total_tasks}, {fmt.TASKS_PATH} has "
                        f"{len(tasks)}")
    problems += compare_stats(read_stats(root), stats)
    from navdata.dataset.writer import summarize, world_specs

    for key, want in (("summary", summarize(eps, info.total_frames)),
                      ("worlds", world_specs(eps))):
        got = meta.get(key)
        if isinstance(want, dict) and isinstance(got, dict):
            got = {k: got.get(k) for k in want}
        if got != want:
            problems.append(f"{fmt.NAVDATA_PATH}: {key!r} differs from the one recomputed from "
                            "the episodes table")
    return problems


def check_splits(info: fmt.Info) -> str | None:
    """Every split is "a:b" with 0 <= a <= b <= total_episodes, splits disjoint."""
    n, spans = info.total_episodes, []
    if not info.splits:
        return f"{fmt.INFO_PATH}: no splits"
    for name, span in info.splits.items():
        try:
            a, b = (int(x) for x in str(span).split(":"))
        except ValueError:
            return f"{fmt.INFO_PATH}: split {name!r} is {span!r}, not 'start:stop'"
        if not 0 <= a <= b <= n:
            return f"{fmt.INFO_PATH}: split {name!r} {span!r} is outside the {n} episodes"
        spans.append((a, b, name))
    spans.sort()
    for (_, b0, n0), (a1, _, n1) in zip(spans, spans[1:], strict=False):
        if a1 < b0:
            return f"{fmt.INFO_PATH}: splits {n0!r} and {n1!r} overlap"
    covered = sum(b - a for a, b, _ in spans)
    if covered != n:
        return f"{fmt.INFO_PATH}: splits cover {covered} of the {n} episodes"
    return None


def read_tasks(root: Path) -> list[str] | str:
    """The task strings of tasks.parquet in task_index order, or the problem."""
    try:
        t = pq.read_table(root / fmt.TASKS_PATH)
        idx = fmt.to_numpy(t.column("task_index"))
        names = t.column("task").to_pylist()
    except (pa.ArrowException, OSError, KeyError) as e:
        return f"{fmt.TASKS_PATH}: unreadable ({str(e).splitlines()[0]})"
    if not np.array_equal(idx, np.arange(len(idx))):
        return f"{fmt.TASKS_PATH}: task_index is not 0..{len(idx) - 1} in order"
    if not all(isinstance(x, str) for x in names) or len(set(names)) != len(names):
        return f"{fmt.TASKS_PATH}: task strings are not distinct strings"
    return names


def read_stats(root: Path) -> Any:
    try:
        return fmt.read_json(root / fmt.STATS_PATH, fmt.STATS_PATH)
    except fmt.DatasetFormatError as e:
        return str(e)


def compare_stats(stored: Any, recomputed: dict[str, Any]) -> list[str]:
    """stats.json against the statistics recomputed from the frames (stored keys that the
    recomputation does not produce, e.g. quantiles, are not compared)."""
    if isinstance(stored, str):
        return [stored]
    if not isinstance(stored, dict):
        return [f"{fmt.STATS_PATH}: not a JSON object"]
    for feat, want in recomputed.items():
        got = stored.get(feat)
        if not isinstance(got, dict):
            return [f"{fmt.STATS_PATH}: no statistics of {feat!r}"]
        for k, v in want.items():
            if got.get(k) != v:
                return [f"{fmt.STATS_PATH}: {feat} {k} differs from the recomputed value"]
    return []
