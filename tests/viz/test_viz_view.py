"""`navdata view`: .rrd contents read back with Rerun's reader, PNGs, one-line errors."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import navdata.dataset as D
from navdata.cli import main
from navdata.dataset.format import REWARD_TERMS

MAP = ("map/world/walls", "map/world/obstacles", "map/goal", "map/start", "map/robot",
       "map/robot/heading", "map/trajectory", "map/scan")
PLOTS = ("plots/velocity/v", "plots/velocity/w", *(f"plots/reward/{t}" for t in REWARD_TERMS),
         "plots/reward/total", "plots/return", "plots/min_range")


def _one_line_error(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err, err
    assert needle in err, err


def test_view_logs_the_dataset_frames(smoke_ds, tmp_path, read_rrd, capsys):
    out = tmp_path / "one.rrd"
    assert main(["view", str(smoke_ds), "--episode", "1", "--save", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    ep = D.load(smoke_ds).episode(1)
    t = ep.length
    rrd = read_rrd(out)
    expected = {f"/{p}" for p in (*MAP, *PLOTS, "scan/points", "scan/robot", "info")}
    assert expected <= rrd.entities
    views = rrd.view_origins()  # the stored default blueprint: map, scan, plots, info
    assert views["/map"] == "2D" and views["/scan"] == "2D" and views["/info"] == "TextDocument"
    for name in ("velocity", "reward", "return", "min_range"):
        assert views[f"/plots/{name}"] == "TimeSeries"
    frames, pos = rrd.rows("/map/robot", "Points2D:positions")
    assert frames.tolist() == list(range(t + 1))
    poses = np.concatenate([ep.pose, ep.final_pose[None]])
    np.testing.assert_allclose(np.array([p[0] for p in pos]), poses[:, :2], atol=1e-5)
    # the logged scan of frame 10 is the dataset's frame 10, at its real ranges
    frames, scans = rrd.rows("/scan/points", "Points2D:positions")
    pts = np.asarray(scans[10])
    assert frames[10] == 10 and pts.shape == (ep.scan.shape[1], 2)
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), ep.scan[10], rtol=1e-5)
    beam = 2 * np.pi * np.arange(ep.scan.shape[1]) / ep.scan.shape[1]
    far = ep.scan[10] > 0.5
    np.testing.assert_allclose(np.arctan2(pts[far, 1], pts[far, 0]) % (2 * np.pi),
                               beam[far], atol=1e-4)
    # world-frame returns of frame 10 lie at pose + range along the beam
    _, hits = rrd.rows("/map/scan", "Points2D:positions")
    x, y, th = ep.pose[10]
    keep = ep.scan[10] < 6.5 - 1e-4
    world = np.stack([x + ep.scan[10] * np.cos(th + beam), y + ep.scan[10] * np.sin(th + beam)],
                     axis=-1)[keep]
    np.testing.assert_allclose(np.asarray(hits[10]), world, atol=1e-4)
    frames, ret = rrd.rows("/plots/return", "Scalars:scalars")
    assert frames.tolist() == list(range(t))
    np.testing.assert_allclose([r[0] for r in ret], np.cumsum(ep.reward), rtol=1e-9)
    _, dist = rrd.rows("/plots/reward/distance", "Scalars:scalars")
    np.testing.assert_allclose([r[0] for r in dist], ep.reward_terms["distance"])
    _, traj = rrd.rows("/map/trajectory", "LineStrips2D:strips")
    assert [len(s[0]) for s in traj] == list(range(1, t + 2))  # the path so far
    times = [b.column("sim_time").to_pylist() for b in rrd.temporal["/map/robot"]]
    assert times[0][2].total_seconds() == pytest.approx(1.0)  # frame 2 = 2 x 0.5 s


def test_view_layouts(smoke_ds, tmp_path, read_rrd):
    ds = D.load(smoke_ds)
    lengths = [ds.episode(i).length for i in (0, 2)]
    seq = tmp_path / "seq.rrd"
    assert main(["view", str(smoke_ds), "--episode", "0", "--episode", "2",
                 "--save", str(seq)]) == 0
    frames, _ = read_rrd(seq).rows("/map/robot", "Points2D:positions")
    assert frames.tolist() == list(range(lengths[0] + lengths[1] + 2))  # one after another
    frames, goals = read_rrd(seq).rows("/map/goal", "Points2D:positions")
    assert frames.tolist() == [0, lengths[0] + 1]
    np.testing.assert_allclose(goals[1][0], ds.episode(2).goal, atol=1e-5)
    side = tmp_path / "side.rrd"
    assert main(["view", str(smoke_ds), "--episode", "0", "--episode", "2",
                 "--layout", "side-by-side", "--save", str(side)]) == 0
    rrd = read_rrd(side)
    for k, n in enumerate(lengths):
        frames, _ = rrd.rows(f"/episode_{k}/map/robot", "Points2D:positions")
        assert frames.tolist() == list(range(n + 1))
    assert not any(e.startswith("/map") for e in rrd.entities)
    views = rrd.view_origins()
    assert views["/episode_0/map"] == views["/episode_1/map"] == "2D"
    assert views["/episode_1/plots/reward"] == "TimeSeries"


def test_rrd_verify_accepts_the_file(smoke_ds, tmp_path):
    out = tmp_path / "v.rrd"
    assert main(["view", str(smoke_ds), "--save", str(out)]) == 0
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("the rerun CLI is not installed beside this Python")
    res = subprocess.run([exe, "rrd", "verify", str(out)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


def test_view_png(smoke_ds, tmp_path):
    out = tmp_path / "ep.png"
    assert main(["view", str(smoke_ds), "--episode", "0", "--episode", "1", "--png", str(out),
                 "--frame", "10"]) == 0
    data = out.read_bytes()
    assert data[:4] == b"\x89PNG" and len(data) > 20_000
    svg = tmp_path / "ep.svg"  # the image formats of every navdata picture
    assert main(["view", str(smoke_ds), "--png", str(svg)]) == 0
    assert b"<svg" in svg.read_bytes()[:1000]
    assert not list(tmp_path.rglob("*.rrd"))  # --png alone writes no recording


def test_view_without_display_writes_rrd(smoke_ds, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(smoke_ds)]) == 0
    assert (tmp_path / "ds.rrd").stat().st_size > 1000
    assert "ds.rrd" in capsys.readouterr().out


@pytest.mark.parametrize(("extra", "needle"), [
    (["--episode", "3"], "--episode 3 out of range"),
    (["--episode", "-1"], "--episode must be a non-negative integer"),
    (["--save", "out.txt"], "--save must end in .rrd"),
    (["--png", "out.gif"], "--png must end in .png"),
    (["--frame", "x"], "--frame must be an integer"),
    (["--png", "{tmp}/p.png", "--frame", "999"], "--frame 999 out of range"),
    (["--save", "{tmp}/file/out.rrd"], "does not exist"),  # its "directory" is a file
    (["--save", "{tmp}/missing/out.rrd"], "does not exist"),  # nothing created above it
    (["--save", "{tmp}/dir.rrd"], "is a directory"),
    (["--save", "/proc/navdata-viz-test.rrd"], "cannot write"),  # exists, not writable
])
def test_view_bad_input(smoke_ds, tmp_path, capsys, extra, needle):
    (tmp_path / "file").write_text("not a directory")
    (tmp_path / "dir.rrd").mkdir()
    argv = ["view", str(smoke_ds), *[a.format(tmp=tmp_path) for a in extra]]
    _one_line_error(capsys, argv, needle)
    left = [q.name for q in tmp_path.iterdir()]
    assert sorted(left) == ["dir.rrd", "file"], left  # nothing written, no probe left


def test_view_not_a_dataset(tmp_path, capsys):
    _one_line_error(capsys, ["view", str(tmp_path)], "not a navdata dataset")
    _one_line_error(capsys, ["view", str(tmp_path / "missing")], "not a navdata dataset")


def test_missing_rerun_is_one_line(smoke_ds, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)
    _one_line_error(capsys, ["view", str(smoke_ds), "--save", str(tmp_path / "x.rrd")],
                    "pip install 'navdata[viz]'")


def test_png_of_a_recording_uses_the_logged_data(smoke_ds, tmp_path, capsys):
    from navdata.viz.render import latest_at

    rec = tmp_path / "r.rrd"
    assert main(["view", str(smoke_ds), "--episode", "0", "--episode", "1",
                 "--layout", "side-by-side", "--save", str(rec)]) == 0
    ep = D.load(smoke_ds).episode(1)
    data = latest_at(rec, 10, "episode_1/")
    np.testing.assert_allclose(data["/episode_1/map/robot"]["Points2D:positions"][0],
                               ep.pose[10, :2], atol=1e-5)
    assert data["/episode_1/map/robot"]["Points2D:radii"][0] == pytest.approx(0.105)
    assert len(data["/episode_1/map/trajectory"]["LineStrips2D:strips"][0]) == 11
    out = tmp_path / "frame.png"
    assert main(["view", str(rec), "--episode", "1", "--png", str(out), "--frame", "10",
                 "--around", "1.5"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not rerun")
    capsys.readouterr()
    _one_line_error(capsys, ["view", str(bad), "--png", str(out)], "not a readable .rrd")
    _one_line_error(capsys, ["view", str(rec), "--save", str(tmp_path / "x.rrd")],
                    "needs --png")
    _one_line_error(capsys, ["view", str(rec), "--png", str(out), "--around", "-1"],
                    "--around must be positive")


def test_view_opens_the_viewer_when_a_display_exists(smoke_ds, tmp_path, monkeypatch):
    import rerun as rr

    calls = []
    monkeypatch.setattr("navdata.viz.record.has_display", lambda: True)
    monkeypatch.setattr(rr.RecordingStream, "spawn",
                        lambda self, **kw: calls.append(kw.get("default_blueprint")))
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(smoke_ds)]) == 0
    assert len(calls) == 1 and calls[0] is not None  # spawned with the blueprint
    assert list(tmp_path.iterdir()) == []  # and no file written
