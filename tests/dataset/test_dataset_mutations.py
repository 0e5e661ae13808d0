"""Mutation tests: data edited as an attacker would (checksums, self-hash, summaries and, where
said, stats recomputed afterwards) is reported with its episode, frame and field.

The smoke dataset (conftest) has 10 episodes in one data file; episode 3 ends in a collision,
episodes 0 and 2 are corridor episodes of 40 frames.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from navdata.dataset import format as fmt
from navdata.dataset import validate
from navdata.dataset.replay import verify

DATA0 = fmt.DATA_PATH.format(chunk_index=0, file_index=0)
EPISODES0 = fmt.EPISODES_PATH.format(chunk_index=0, file_index=0)
E, T = 1, 5
"""The episode and frame most mutations touch."""


def reseal(root: Path, *, stats: bool = False) -> None:
    """Recompute what an attacker can: the summary and world list, optionally stats.json,
    the manifest of every file and the self-hash of meta/navdata.json."""
    from navdata.dataset.reader import read_episodes
    from navdata.dataset.writer import Moments, summarize, world_specs

    meta = json.loads((root / fmt.NAVDATA_PATH).read_text())
    eps = read_episodes(root)
    if stats:
        info = fmt.Info.load(root)
        t = pq.read_table(root / DATA0)
        m = {k: Moments() for k in info.features}
        for k in info.features:
            m[k].add(fmt.to_numpy(t.column(k)))
        fmt.write_json(root / fmt.STATS_PATH, {k: v.to_dict() for k, v in m.items()})
    meta["summary"] = summarize(eps, int(fmt.to_numpy(eps.column("length")).sum()))
    meta["worlds"] = world_specs(eps)
    meta["files"] = fmt.file_manifest(root)
    fmt.write_json(root / fmt.NAVDATA_PATH, fmt.seal_meta(meta))


def _edit_table(path: Path, fn: Callable[[dict[str, np.ndarray]], None]) -> None:
    t = pq.read_table(path)
    cols = {k: (fmt.to_numpy(t.column(k)).copy() if not pa.types.is_string(t.schema.field(k).type)
                and not pa.types.is_list(t.schema.field(k).type)
                else t.column(k).to_pylist()) for k in t.column_names}
    fn(cols)
    arrays = [fmt.to_arrow(np.asarray(cols[f.name]), f.type)
              if isinstance(cols[f.name], np.ndarray) else pa.array(cols[f.name], f.type)
              for f in t.schema]
    fmt.write_parquet(path, pa.Table.from_arrays(arrays, schema=t.schema))


def edit_frames(root: Path, fn: Callable[[dict[str, np.ndarray], Callable], None]) -> None:
    """fn(columns, row) edits the frame columns in place; row(e, t) is frame t of episode e."""
    lo = fmt.to_numpy(pq.read_table(root / EPISODES0).column("dataset_from_index"))
    _edit_table(root / DATA0, lambda c: fn(c, lambda e, t: int(lo[e] + t)))


def edit_episodes(root: Path, fn: Callable[[dict[str, np.ndarray]], None]) -> None:
    _edit_table(root / EPISODES0, fn)


def _length(root: Path, e: int) -> int:
    return int(fmt.to_numpy(pq.read_table(root / EPISODES0).column("length"))[e])


def _set(col: str, e: int, t: int | None, value, comp: int | None = None):
    def fn(c, row):
        r = row(e, t if t is not None else 0)
        if comp is None:
            c[col][r] = value
        else:
            c[col][r, comp] = value
    return fn


def _flip_action(c, row):
    r = row(E, T)
    a = c["action"][r]
    c["action"][r] = (a[0], -a[1]) if abs(a[1]) > 1e-3 else (-a[0], a[1])


def _reverse(c, row):
    rows = np.arange(row(E, 0), row(E, 0) + 40)
    for k in ("observation.state", "observation.scan", "observation.goal_polar",
              "observation.pose", "action"):
        c[k][rows] = c[k][rows[::-1]]


def _copy_0_over_2(c, row):
    a, b = row(0, 0), row(2, 0)
    for k in c:
        if k not in ("index", "episode_index"):
            c[k][b:b + 40] = c[k][a:a + 40]


def _success_with_collision(c, row):
    c["next.success"][row(3, 38)] = True  # episode 3 ends in a collision at frame 38


def _bump(col: str, e: int, t: int, delta: float, comp: int):
    def fn(c, row):
        c[col][row(e, t), comp] += delta
    return fn


FRAME_MUTATIONS = {
    "state_not_the_scan": (_bump("observation.state", E, T, 0.5, 3), "observation.state", T),
    "pose_moved_50m": (_bump("observation.pose", E, T, 50.0, 0), "observation.pose", T),
    "goal_polar_not_the_state": (_bump("observation.goal_polar", E, T, 1.0, 0),
                                 "observation.goal_polar", T),
    "action_flipped": (_flip_action, "action", T),
    "reward_1e6": (_set("next.reward", E, T, 1e6), "next.reward", T),
    "success_with_collision": (_success_with_collision, "next.success", 38),
    "cause_99": (_set("next.cause", E, T, 99), "next.cause", T),
    "negative_timestamp": (_set("timestamp", E, T, -1.0), "timestamp", T),
    "task_index_99": (_set("task_index", E, T, 99), "task_index", T),
    "negative_range": (_set("observation.scan", E, T, -0.5, comp=10), "observation.scan", T),
    "frames_reversed": (_reverse, "observation.pose", 0),
}


def _ep_mutation(col, fn):
    def edit(c):
        fn(c[col])
    return edit


EPISODE_MUTATIONS = {
    "start": (_ep_mutation("navdata/start", lambda v: v.__setitem__((E, 0), v[E, 0] + 0.3)),
              "observation.pose", 0),
    "goal": (_ep_mutation("navdata/goal", lambda v: v.__setitem__((E, 1), v[E, 1] + 0.5)),
             "observation.state", 0),
    "family": (_ep_mutation("navdata/family", lambda v: v.__setitem__(E, "corridor")),
               "navdata/family", None),
    "task_string": (_ep_mutation("tasks", lambda v: v.__setitem__(
        E, ["navigate to the goal in a corridor world"])), "tasks", None),
    "final_observation_pose": (_ep_mutation("final/observation.pose", lambda v: v.__setitem__(
        (E, 0), v[E, 0] + 0.05)), "final/observation.", 39),
    "final_observation_scan": (_ep_mutation("final/observation.scan", lambda v: v.__setitem__(
        (E, 7), v[E, 7] * 0.5)), "final/observation.", 39),
}


def _success_and_return_flipped(c):
    c["navdata/success"][E] = not c["navdata/success"][E]
    c["navdata/return"][E] = -c["navdata/return"][E]


def _assert_names(problems: list[str], episode: int, field: str, frame: int | None) -> None:
    assert len(problems) == 1, problems
    msg = problems[0]
    where = f"episode {episode}, frame {frame}: " if frame is not None else f"episode {episode}"
    assert where in msg and field in msg, msg


@pytest.mark.parametrize("name", sorted(FRAME_MUTATIONS))
def test_frame_mutation_is_reported(smoke_copy, name):
    fn, field, frame = FRAME_MUTATIONS[name]
    episode = 3 if name == "success_with_collision" else E
    edit_frames(smoke_copy, fn)
    reseal(smoke_copy, stats=True)
    _assert_names(validate(smoke_copy, replay=True), episode, field, frame)


@pytest.mark.parametrize("name", sorted(EPISODE_MUTATIONS))
def test_episodes_table_mutation_is_reported(smoke_copy, name):
    fn, field, frame = EPISODE_MUTATIONS[name]
    edit_episodes(smoke_copy, fn)
    reseal(smoke_copy)
    _assert_names(validate(smoke_copy, replay=True), E, field, frame)


def test_success_and_return_flipped_in_the_episodes_table(smoke_copy):
    edit_episodes(smoke_copy, _success_and_return_flipped)
    reseal(smoke_copy)
    (msg,) = validate(smoke_copy)
    assert msg.startswith(f"{DATA0}: episode {E}: navdata/return") and "sum of its rewards" in msg


def test_episode_copied_over_another_is_reported(smoke_copy):
    """Frames only: the copy does not start where the episode does."""
    edit_frames(smoke_copy, _copy_0_over_2)
    reseal(smoke_copy, stats=True)
    _assert_names(validate(smoke_copy), 2, "observation.pose", 0)


def test_whole_episode_copied_over_another_is_caught_by_replay(smoke_copy):
    """Frames and episodes row: self-consistent, but not what the preset derives."""
    edit_frames(smoke_copy, _copy_0_over_2)

    def copy_row(c):
        for k in c:
            if k not in ("episode_index", "dataset_from_index", "dataset_to_index"):
                c[k][2] = c[k][0]

    edit_episodes(smoke_copy, copy_row)
    reseal(smoke_copy, stats=True)
    assert validate(smoke_copy) == []  # consistent with itself ...
    (msg,) = validate(smoke_copy, replay=True)  # ... but not the preset's episode 2
    # episodes 0 and 2 share a world: the task slot is what gives the copy away
    assert msg == "replay: episode 2: navdata/task_slot 0 differs from the preset's episode spec 1"


def test_wrong_world_hash_is_caught_by_replay(smoke_copy):
    edit_episodes(smoke_copy, _ep_mutation("navdata/world_hash",
                                           lambda v: v.__setitem__(E, "0" * 64)))
    reseal(smoke_copy)
    assert validate(smoke_copy) == []
    (msg,) = validate(smoke_copy, replay=True)
    assert msg.startswith(f"replay: episode {E}: navdata/world_hash 000000000000 is not the hash")


def test_wrong_task_slot_is_caught_by_replay(smoke_copy):
    edit_episodes(smoke_copy, _ep_mutation("navdata/task_slot", lambda v: v.__setitem__(E, 1)))
    reseal(smoke_copy)
    (msg,) = validate(smoke_copy, replay=True)
    assert f"episode {E}: navdata/task_slot 1 differs from the preset's episode spec 0" in msg


@pytest.mark.parametrize(("name", "field"), [
    ("action_flipped", "next.reward"), ("pose_moved_50m", "observation.pose"),
    ("state_not_the_scan", "observation.state"), ("negative_range", "observation.scan"),
])
def test_replay_alone_names_the_first_differing_frame_and_field(smoke_copy, name, field):
    edit_frames(smoke_copy, FRAME_MUTATIONS[name][0])
    reseal(smoke_copy, stats=True)
    (msg,) = verify(smoke_copy)
    assert msg.startswith(f"replay: episode {E}, frame {T}: {field}"), msg
    if name == "action_flipped":
        assert "action does not lead to its stored outcome" in msg


def test_replay_alone_checks_the_final_observation(smoke_copy):
    edit_episodes(smoke_copy, EPISODE_MUTATIONS["final_observation_scan"][0])
    reseal(smoke_copy)
    (msg,) = verify(smoke_copy)
    assert msg.startswith(f"replay: episode {E}, frame 39: final/observation.scan differs"), msg


def test_stats_json_recomputed(smoke_copy):
    p = smoke_copy / fmt.STATS_PATH
    s = json.loads(p.read_text())
    s["observation.state"]["mean"][0] += 1.0
    fmt.write_json(p, s)
    reseal(smoke_copy)
    assert validate(smoke_copy) == [
        f"{fmt.STATS_PATH}: observation.state mean differs from the recomputed value"]


@pytest.mark.parametrize(("change", "expect"), [
    ({"total_frames": 1}, "episodes hold"),
    ({"total_tasks": 1}, "total_tasks"),
    ({"splits": {"train": "0:99"}}, "split 'train' '0:99' is outside the 10 episodes"),
    ({"splits": {"train": "0:10", "test": "5:10"}}, "overlap"),
    ({"splits": {"train": "0:8"}}, "splits cover 8 of the 10 episodes"),
])
def test_info_json_totals_and_splits(smoke_copy, change, expect):
    p = smoke_copy / fmt.INFO_PATH
    d = json.loads(p.read_text())
    for k, v in change.items():
        d[k] = d[k] + v if isinstance(v, int) else v
    fmt.write_json(p, d)
    reseal(smoke_copy)
    (msg,) = validate(smoke_copy)
    assert msg.startswith(fmt.INFO_PATH) or msg.startswith(EPISODES0)
    assert expect in msg


def test_tasks_parquet_changed(smoke_copy):
    fmt.write_parquet(smoke_copy / fmt.TASKS_PATH, fmt.tasks_table(
        ["navigate to the goal in a corridor world", "navigate to the goal in a house world"]))
    reseal(smoke_copy)
    assert validate(smoke_copy) == [
        f"{fmt.TASKS_PATH}: tasks differ from {fmt.NAVDATA_PATH}'s task list"]


def test_simulator_config_edited_and_resealed(smoke_copy):
    """meta/navdata.json holds the config replay trusts: an edit that keeps the file sealed
    still disagrees with the data."""
    p = smoke_copy / fmt.NAVDATA_PATH
    meta = json.loads(p.read_text())
    meta["sim"]["reward"]["w_distance"] = 25.0
    fmt.write_json(p, meta)
    assert validate(smoke_copy) == [f"{fmt.NAVDATA_PATH}: self-hash mismatch (file modified or "
                                    "corrupt)"]
    reseal(smoke_copy)
    (msg,) = validate(smoke_copy)
    assert "episode 0, frame 0: next.reward.distance" in msg


def _edit_meta(root: Path, fn) -> None:
    p = root / fmt.NAVDATA_PATH
    meta = json.loads(p.read_text())
    fn(meta)
    fmt.write_json(p, meta)
    reseal(root)


def test_replay_without_a_recorded_preset_still_checks_worlds_and_frames(smoke_copy):
    _edit_meta(smoke_copy, lambda m: m.pop("preset"))
    assert validate(smoke_copy, replay=True) == []
    edit_frames(smoke_copy, FRAME_MUTATIONS["action_flipped"][0])
    reseal(smoke_copy, stats=True)
    (msg,) = verify(smoke_copy)
    assert msg.startswith(f"replay: episode {E}, frame {T}: next.reward"), msg


def test_unreadable_preset_is_one_line(smoke_copy):
    _edit_meta(smoke_copy, lambda m: m["preset"].__setitem__("from_the_future", 1))
    (msg,) = validate(smoke_copy, replay=True)
    assert msg.startswith(f"{fmt.NAVDATA_PATH}: cannot rebuild the simulator config or preset")
