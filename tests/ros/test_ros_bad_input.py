"""Every bad input of issue 25 is one `navdata: error:` line naming topic, time and reason,
exit status 2, and leaves nothing under --out (nor a temporary directory beside it)."""

from __future__ import annotations

import math

import pytest
from ros_bags import write_synthetic

from navdata.cli import main


def run(capsys, tmp_path, bag, *extra):
    out = tmp_path / "out"
    rc = main(["import-bag", str(bag), "--out", str(out), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1 and err[0].startswith("navdata: error: "), err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    return err[0]


def test_no_scan_topic(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b")
    line = run(capsys, tmp_path, bag, "--scan", "/base_scan")
    assert "topic /base_scan (scan) at t=0.000 s: not in the bag" in line


def test_unexpected_message_type(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b", scan_type="geometry_msgs/msg/Twist")
    line = run(capsys, tmp_path, bag)
    assert "topic /scan (scan)" in line and "message type geometry_msgs/msg/Twist" in line
    assert "sensor_msgs/msg/LaserScan" in line


@pytest.mark.parametrize("storage,name,suffix", [("ros1", "b.bag", ""),
                                                 ("mcap", "b", ".mcap"),
                                                 ("sqlite3", "b", ".db3")])
def test_truncated_or_corrupt_bag(capsys, tmp_path, storage, name, suffix):
    bag = write_synthetic(tmp_path / name, storage, seconds=2.0)
    f = bag if bag.is_file() else next(bag.glob(f"*{suffix}"))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    line = run(capsys, tmp_path, bag)
    assert "unreadable bag, truncated or corrupt" in line and "topic " in line and "t=" in line


def test_garbage_file(capsys, tmp_path):
    bag = tmp_path / "junk.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 8)
    line = run(capsys, tmp_path, bag)
    assert "junk.bag" in line and "unreadable bag" in line


def test_zero_beams(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b", beams=0, scan_angle_max=0.0)
    line = run(capsys, tmp_path, bag)
    assert "topic /scan at t=0.000 s: scan has zero beams" in line


def test_negative_increment(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b", increment=-2 * math.pi / 360, scan_angle_max=6.2)
    line = run(capsys, tmp_path, bag)
    assert "topic /scan at t=0.000 s" in line and "negative angle_increment" in line


def test_odometry_jump(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b", odom_jump=1.5)
    line = run(capsys, tmp_path, bag)
    assert "topic /odom at t=1.550 s: odometry jumps 5." in line and "--max-jump" in line


def test_goal_frame_without_tf(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b", goals=[(0.5, 1.0, 1.0)], goal_frame="map")
    line = run(capsys, tmp_path, bag)
    assert "topic /goal_pose at t=0.500 s: goal in frame 'map'" in line
    assert "odometry frame 'odom'" in line


def test_empty_after_splitting(capsys, tmp_path):
    # the only goal comes after the scans and the odometry end
    bag = write_synthetic(tmp_path / "b", seconds=2.0, goals=[(2.0, 5.0, 5.0)])
    line = run(capsys, tmp_path, bag)
    assert "topic /scan" in line and "no episode of at least one frame" in line


def test_existing_out_is_refused(capsys, tmp_path):
    bag = write_synthetic(tmp_path / "b")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep").write_text("x")
    rc = main(["import-bag", str(bag), "--out", str(tmp_path / "out")])
    assert rc == 2 and "exists" in capsys.readouterr().err
    assert (tmp_path / "out" / "keep").read_text() == "x"


def test_header_clock_far_from_the_recording_clock(capsys, tmp_path):
    """Header stamps an hour off (sim time against wall time): the headerless Twist
    commands cannot be aligned with them; --clock bag imports the bag."""
    bag = write_synthetic(tmp_path / "b", stamp_shift=3600.0, goals=[])
    line = run(capsys, tmp_path, bag, "--goal-from", "final-pose")
    assert "topic /scan at t=0.000 s: header stamps are 3600.0 s from the recording time" in line
    assert "--clock bag" in line
    assert main(["import-bag", str(bag), "--out", str(tmp_path / "ok"), "--clock", "bag",
                 "--goal-from", "final-pose"]) == 0


def test_missing_rosbags_names_the_extra(capsys, tmp_path, monkeypatch):
    import sys

    bag = write_synthetic(tmp_path / "b")
    monkeypatch.setitem(sys.modules, "rosbags", None)
    line = run(capsys, tmp_path, bag)
    assert "pip install 'navdata[ros]'" in line
