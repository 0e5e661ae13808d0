"""`navdata import-bag` on bags written by rosbags: every storage, alignment and
interpolation, goals and splits, the dataset contract (validate, source: real)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from ros_bags import SEC, T0, arc_pose, ranges_of, write_synthetic

from navdata.dataset import load, validate
from navdata.ros import ImportOptions, Topics, import_bags
from navdata.ros.bag import read_bag
from navdata.ros.importer import plan_episodes
from navdata.sim.config import SimConfig

V, W = 0.15, 0.2


@pytest.mark.parametrize("storage,name", [("ros1", "run.bag"), ("sqlite3", "run_db3"),
                                          ("mcap", "run_mcap")])
def test_each_storage_imports_and_validates(tmp_path, storage, name):
    bag = write_synthetic(tmp_path / name, storage, goals=[(0.0, 3.0, 3.0)])
    out = import_bags([bag], tmp_path / "ds")
    assert validate(out) == []
    meta = json.loads((out / "meta/navdata.json").read_text())
    assert meta["source"] == "real"
    assert meta["bags"][0]["name"] == name
    assert meta["bags"][0]["storage"] == {"ros1": "ros1", "sqlite3": "ros2-sqlite3",
                                          "mcap": "ros2-mcap"}[storage]
    assert len(meta["bags"][0]["sha256"]) == 64
    assert meta["bags"][0]["used"] == {"scan": "/scan", "odom": "/odom", "cmd_vel": "/cmd_vel",
                                       "goal": "/goal_pose"}
    assert "source: real" in (out / "README.md").read_text()
    ds = load(out)
    ep = ds.episode(0)
    # 4 s of bag at dt 0.5 s: 9 grid times, 8 frames, no goal reached: truncated (timeout)
    assert len(ep.action) == 8 and ep.truncated[-1] and ep.cause[-1] == 3
    t = ds.transitions()
    assert t["s"].shape == (8, 40) and t["a"].shape == (8, 2)
    with pytest.raises(ValueError, match="replay does not apply"):
        validate(out, replay=True)


def test_alignment_and_interpolation(tmp_path):
    """Scans at 5 Hz, odometry at 7 Hz (frame times fall between messages), commands at
    10 Hz: poses are interpolated, the scan is the latest at or before the frame."""
    bag = write_synthetic(tmp_path / "b", odom_hz=7.0, seconds=3.0, goals=[(0.1, 3.0, 3.0)])
    ds = load(import_bags([bag], tmp_path / "ds"))
    ep = ds.episode(0)
    times = 0.1 + 0.5 * np.arange(len(ep.action))
    scene = ranges_of(np.arange(360) * 2 * math.pi / 360)
    scene[scene > 3.5] = 6.5  # beyond the message's range_max: no return
    for k, t in enumerate(times):
        # linear interpolation of the 7 Hz arc between its two messages
        a, b = math.floor(t * 7) / 7, math.floor(t * 7 + 1) / 7
        pa, pb = np.array(arc_pose(a, V, W)), np.array(arc_pose(b, V, W))
        want = pa + (t - a) / (b - a) * (pb - pa)
        np.testing.assert_allclose(ep.pose[k], want, atol=1e-12)
        # the latest scan at or before t (the scene's scan is pose-independent)
        np.testing.assert_allclose(ep.scan[k], scene, atol=1e-6)
        np.testing.assert_allclose(ep.state[k, 38:], [V, W], atol=1e-12)
    np.testing.assert_allclose(ep.action[:, 0], 2 * V / 0.22 - 1, atol=1e-7)
    np.testing.assert_allclose(ep.action[:, 1], W / 2.84, atol=1e-7)
    # goal features: distance and bearing from the interpolated pose
    d = np.hypot(3.0 - ep.pose[:, 0], 3.0 - ep.pose[:, 1])
    np.testing.assert_allclose(ep.state[:, 36], d, rtol=1e-6)


def test_commands_are_averaged_over_the_period_and_clipped(tmp_path):
    from navdata.ros.importer import _commands

    s = read_bag(write_synthetic(tmp_path / "b", seconds=1.0))
    s.cmd_t = np.array([T0, T0 + SEC // 4], np.int64)  # 0.1 then 0.3 m/s from 0.25 s
    s.cmd = np.array([[0.1, 0.0], [0.3, -4.0]])
    got = _commands(s, np.array([T0, T0 + SEC // 2]), SEC // 2)
    np.testing.assert_allclose(got, [[0.2, -2.0], [0.3, -4.0]])
    before = _commands(s, np.array([T0 - SEC]), SEC // 2)
    np.testing.assert_array_equal(before, [[0.0, 0.0]])  # no command yet: stand still
    bag = write_synthetic(tmp_path / "fast", v=0.5, w=-3.5, seconds=2.0,
                          goals=[(0.0, 9.0, 9.0)])
    out = import_bags([bag], tmp_path / "ds")
    assert validate(out) == []  # measured motion: faster than v_max·dt per step is data
    rep = json.loads((out / "meta/navdata.json").read_text())["bags"][0]
    assert rep["clipped_v"] == rep["frames"] == rep["clipped_w"] == 4
    assert (load(out).episode(0).action == np.float32([1.0, -1.0])).all()


def test_each_goal_starts_an_episode_and_success_ends_it(tmp_path):
    """Goal 1 at t=0 is reached (the arc passes it); goal 2 at t=2.5 s is not."""
    reach = arc_pose(1.6, V, W)
    bag = write_synthetic(tmp_path / "b", seconds=4.0,
                          goals=[(0.0, reach[0], reach[1]), (2.5, 5.0, 5.0)])
    out = import_bags([bag], tmp_path / "ds")
    assert validate(out) == []
    ds = load(out)
    assert len(ds) == 2
    e0, e1 = ds.episode(0), ds.episode(1)
    assert e0.cause[-1] == 1 and e0.terminated[-1] and e0.reward_terms["arrive"][-1] == 100.0
    assert np.hypot(*(e0.final_pose[:2] - reach[:2])) <= SimConfig().goal_tolerance
    assert e1.cause[-1] == 3 and np.allclose(e1.goal, [5.0, 5.0])
    np.testing.assert_allclose(e1.pose[0], arc_pose(2.5, V, W), atol=1e-12)
    rep = json.loads((out / "meta/navdata.json").read_text())["bags"][0]
    assert rep["dropped_frames"] > 0  # frames after the success, before goal 2


def test_gap_and_split_every_split_episodes(tmp_path):
    bag = write_synthetic(tmp_path / "b", seconds=8.0, skip=(3.1, 5.4), goals=[(0.0, 9, 9)])
    s = read_bag(bag)
    eps = plan_episodes(s, ImportOptions())
    assert [(len(e.t) - 1) for e in eps] == [6, 5]  # [0, 3.0] and [5.6, 8.0]
    eps = plan_episodes(s, ImportOptions(split_every=1.0))
    assert [(len(e.t) - 1) for e in eps] == [2, 2, 2, 2, 2, 1]
    out = import_bags([bag], tmp_path / "ds", ImportOptions(split_every=1.0))
    assert validate(out) == [] and len(load(out)) == 6


def test_goal_from_final_pose(tmp_path):
    bag = write_synthetic(tmp_path / "b", seconds=3.0, goals=[])
    with pytest.raises(ValueError, match="no goal topic"):
        import_bags([bag], tmp_path / "x")
    out = import_bags([bag], tmp_path / "ds", ImportOptions(goal_from="final-pose"))
    assert validate(out) == []
    ep = load(out).episode(0)
    # the goal is the pose at the end of the span (3 s); the episode succeeds at the first
    # frame within the goal tolerance of it
    np.testing.assert_allclose(ep.goal, arc_pose(3.0, V, W)[:2], atol=1e-12)
    assert ep.cause[-1] == 1
    assert np.hypot(*(ep.final_pose[:2] - ep.goal)) <= SimConfig().goal_tolerance


@pytest.mark.parametrize("when", [-1, 0.0, 1.0])  # static, at the goal, first after it
def test_goal_in_map_frame_through_tf(tmp_path, when):
    """A goal in 'map' with map -> odom = (1, 2, 90°): in odom it is R(-90°)(g - t)."""
    tf = [(when, "map", "odom", 1.0, 2.0, math.pi / 2)]
    bag = write_synthetic(tmp_path / "b", goals=[(0.0, 1.0, 5.0)], goal_frame="map", tf=tf)
    ep = load(import_bags([bag], tmp_path / "ds")).episode(0)
    np.testing.assert_allclose(ep.goal, [3.0, 0.0], atol=1e-12)


def test_move_base_simple_goal_is_found_by_default(tmp_path):
    bag = write_synthetic(tmp_path / "b.bag", "ros1", goal_topic="/move_base_simple/goal",
                          goals=[(0.0, 4.0, 4.0)])
    out = import_bags([bag], tmp_path / "ds")
    meta = json.loads((out / "meta/navdata.json").read_text())
    assert meta["bags"][0]["used"]["goal"] == "/move_base_simple/goal"
    assert meta["import"]["options"]["topics"] == {"scan": "/scan", "odom": "/odom",
                                                   "cmd_vel": "/cmd_vel", "goal": None}


def test_several_bags_one_dataset(tmp_path):
    a = write_synthetic(tmp_path / "a", goals=[(0.0, 5, 5)])
    b = write_synthetic(tmp_path / "b.bag", "ros1", goals=[(0.0, -5, 5)])
    out = import_bags([a, b], tmp_path / "ds", ImportOptions(topics=Topics()))
    assert validate(out) == []
    ds = load(out)
    assert len(ds) == 2 and ds.episode(1).goal.tolist() == [-5.0, 5.0]
    meta = json.loads((out / "meta/navdata.json").read_text())
    assert [w["seed"] for w in meta["worlds"]] == [0, 1]


def test_twist_stamped_commands(tmp_path):
    bag = write_synthetic(tmp_path / "b", cmd_stamped=True, goals=[(0.0, 5, 5)])
    ep = load(import_bags([bag], tmp_path / "ds")).episode(0)
    np.testing.assert_allclose(ep.action[:, 1], W / 2.84, atol=1e-7)


def test_move_base_action_goal_in_a_ros1_bag(tmp_path):
    """The move_base action goal (its type travels in the ROS 1 bag's connection header)."""
    from ros_bags import goal_msg, odom_msg, scan_msg, twist_msg
    from rosbags.typesys import get_types_from_msg

    from navdata.ros.messages import BagWriter

    path = tmp_path / "mb.bag"
    with BagWriter(path, "ros1") as bw:
        types = get_types_from_msg("geometry_msgs/PoseStamped target_pose",
                                   "move_base_msgs/msg/MoveBaseGoal")
        types.update(get_types_from_msg(
            "std_msgs/Header header\nactionlib_msgs/GoalID goal_id\n"
            "move_base_msgs/MoveBaseGoal goal", "move_base_msgs/msg/MoveBaseActionGoal"))
        bw.store.register(types)
        goal = bw.msg("move_base_msgs/msg/MoveBaseActionGoal", header=bw.header(T0, "odom"),
                      goal={"target_pose": goal_msg(bw, T0, 2.0, -1.0)})
        bw.write("/move_base/goal", "move_base_msgs/msg/MoveBaseActionGoal", T0, goal)
        ang = np.arange(360) * 2 * math.pi / 360
        for k in range(11):
            t = T0 + k * SEC // 5
            bw.write("/scan", "sensor_msgs/msg/LaserScan", t,
                     scan_msg(bw, t, ranges_of(ang), 0.0, 2 * math.pi / 360))
            bw.write("/odom", "nav_msgs/msg/Odometry", t,
                     odom_msg(bw, t, (0.01 * k, 0.0, 0.0), (0.05, 0.0)))
            bw.write("/cmd_vel", "geometry_msgs/msg/Twist", t, twist_msg(bw, 0.05, 0.0))
    out = import_bags([path], tmp_path / "ds")
    meta = json.loads((out / "meta/navdata.json").read_text())
    assert meta["bags"][0]["used"]["goal"] == "/move_base/goal"
    ep = load(out).episode(0)
    assert ep.goal.tolist() == [2.0, -1.0] and len(ep.action) == 4


def test_view_draws_a_real_episode(tmp_path, capsys):
    from navdata.cli import main

    out = import_bags([write_synthetic(tmp_path / "b", goals=[(0.0, 5, 5)])], tmp_path / "ds")
    assert main(["view", str(out), "--episode", "0", "--png", str(tmp_path / "v.png")]) == 0
    assert (tmp_path / "v.png").stat().st_size > 1000


def test_lerobot_reads_an_imported_dataset(tmp_path):
    """The real `lerobot` 0.4.4 reader (the separate .venv-lerobot of `make lerobot-env`)."""
    import os
    import subprocess
    from pathlib import Path

    peer = Path(__file__).resolve().parents[2] / ".venv-lerobot" / "bin" / "python"
    if not peer.exists() or os.environ.get("NAVDATA_SKIP_PEERS") == "1":
        pytest.skip("no .venv-lerobot (make lerobot-env)")
    out = import_bags([write_synthetic(tmp_path / "b", goals=[(0.0, 5, 5)])], tmp_path / "ds")
    code = ("from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
            f"ds = LeRobotDataset('navdata/real', root={str(out)!r})\n"
            "print(len(ds), ds.num_episodes, tuple(ds[0]['observation.state'].shape))\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("VIRTUAL_ENV")}
    env.update(HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", HF_HOME=str(tmp_path / "hf"))
    res = subprocess.run([str(peer), "-c", code], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["8", "1", "(40,)"]


def test_split_pieces_after_success_are_dropped(tmp_path):
    reach = arc_pose(3.5, V, W)  # within the 0.2 m tolerance from about 2.2 s
    bag = write_synthetic(tmp_path / "b", seconds=4.0, goals=[(0.0, reach[0], reach[1])])
    out = import_bags([bag], tmp_path / "ds", ImportOptions(split_every=1.0))
    assert validate(out) == []
    ds = load(out)
    causes = [int(ds.episode(i).cause[-1]) for i in range(len(ds))]
    assert causes == [3, 3, 1]  # [0, 1], [1, 2] truncated by the split, the goal reached in
    rep = json.loads((out / "meta/navdata.json").read_text())["bags"][0]  # [2, 3]; [3, 4]
    assert rep["dropped_frames"] >= 2  # dropped


def test_other_control_period(tmp_path, capsys):
    """--dt 0.25: frames every 0.25 s, fps 4 in info.json, sim.dt 0.25 in navdata.json."""
    from navdata.cli import main

    bag = write_synthetic(tmp_path / "b", seconds=2.0, goals=[(0.0, 5, 5)])
    out = import_bags([bag], tmp_path / "ds", ImportOptions(dt=0.25))
    assert validate(out) == []
    ds = load(out)
    ep = ds.episode(0)
    assert len(ep.action) == 8 and ds.info.fps == 4 and ds.sim_config().dt == 0.25
    np.testing.assert_allclose(ep.pose[3], arc_pose(0.75, V, W), atol=1e-12)
    info = json.loads((out / "meta/info.json").read_text())
    assert info["fps"] == 4
    assert main(["import-bag", str(bag), "--out", str(tmp_path / "x"), "--dt", "0.3"]) == 2
    assert "1 / dt must be a whole number" in capsys.readouterr().err
    # a dataset whose fps disagrees with its control period does not validate
    info["fps"] = 2
    (out / "meta/info.json").write_text(json.dumps(info))
    from navdata.dataset import format as fmt

    meta = json.loads((out / fmt.NAVDATA_PATH).read_text())
    meta["files"]["meta/info.json"] = {"sha256": fmt.sha256_file(out / "meta/info.json"),
                                       "bytes": (out / "meta/info.json").stat().st_size}
    (out / fmt.NAVDATA_PATH).write_text(fmt.canonical_json(fmt.seal_meta(meta)))
    assert any("fps 2 is not 1 / the control period" in p for p in validate(out))
