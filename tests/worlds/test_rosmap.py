"""ROS map_server import: modes, negate, origin and yaw, exact cells, round trip, expert, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navdata.cli import main
from navdata.worlds.rosmap import (
    ImportConfig,
    MapImportError,
    boundary_deviation,
    classify_cells,
    import_map,
    load_occupancy,
    read_map_yaml,
    simplify_loops,
)
from navdata.worlds.world import World
from navdata.worlds.worldfile import load_world_file

RES = 0.05


def _check_world_matches(mh, world: World, blocked: np.ndarray, res: float, origin,
                         keep_cells: bool = False) -> None:
    seg = mh.to_map_frame(world.segments.reshape(-1, 2), res, origin).reshape(-1, 4)
    # no wall moved by more than half a cell, both ways; cells off the boundary keep their side
    mh.check_half_cell(seg, blocked)
    if keep_cells:  # every cell centre on its side (an even-odd test independent of the importer's)
        np.testing.assert_array_equal(mh.inside_mask(seg, blocked.shape), blocked)
    b = world.bounds
    corners = np.array([[0, 0], [blocked.shape[1], 0], [0, blocked.shape[0]],
                        blocked.shape[::-1]], float) * res
    c, s = math.cos(origin[2]), math.sin(origin[2])
    xy = np.stack([origin[0] + c * corners[:, 0] - s * corners[:, 1],
                   origin[1] + s * corners[:, 0] + c * corners[:, 1]], axis=1)
    np.testing.assert_allclose([xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(),
                                xy[:, 1].max()], b, atol=1e-9)


@pytest.mark.parametrize("mode,negate", [("trinary", False), ("trinary", True),
                                         ("scale", False), ("scale", True), ("raw", False),
                                         ("raw", True)])
def test_modes_reproduce_the_cells(tmp_path, mode, negate, mh):
    blocked = mh.two_rooms()
    unknown = np.zeros_like(blocked)
    unknown[30:34, 3:8] = True  # an unobserved patch: an obstacle by default
    px, pil = mh.encode(blocked, mode, negate, unknown)
    origin = (-1.5, 2.25, 0.0)
    world = import_map(mh.write_map(tmp_path, px, pil, mode=mode, negate=negate, origin=origin,
                                 ext="png"))
    assert world.family == "rosmap" and world.params["map"]["mode"] == mode
    _check_world_matches(mh, world, blocked | unknown, RES, origin)
    if mode == "scale":  # transparent in-between pixels are unknown (-1), opaque ones 1..99
        meta = read_map_yaml(tmp_path / "map.yaml")
        vals = load_occupancy(meta)
        assert (vals[unknown] == -1).all() and set(np.unique(vals[~unknown])) <= {0, 100}
    free = import_map(tmp_path / "map.yaml", ImportConfig(unknown="free"))
    _check_world_matches(mh, free, blocked, RES, origin)
    exact = import_map(tmp_path / "map.yaml", ImportConfig(keep_cells=True))
    _check_world_matches(mh, exact, blocked | unknown, RES, origin, keep_cells=True)


def test_yaw_and_origin_place_the_map(tmp_path, mh):
    blocked = mh.two_rooms()
    px, pil = mh.encode(blocked, "trinary")
    origin = (3.0, -2.0, 0.4)
    world = import_map(mh.write_map(tmp_path, px, pil, origin=origin))
    _check_world_matches(mh, world, blocked, RES, origin)
    # the room's lower-left corner, cell (2, 2) of the map, is 0.1 m along both rotated axes
    c, s = math.cos(0.4), math.sin(0.4)
    corner = np.array([3.0 + 0.1 * (c - s), -2.0 + 0.1 * (s + c)])
    assert np.min(np.hypot(*(world.segments[:, :2] - corner).T)) < 1e-9


def test_geometry_is_small_and_exact_on_noisy_grids(mh):
    rng = np.random.default_rng(0)
    for _ in range(40):
        b = rng.random(rng.integers(3, 25, 2)) < rng.uniform(0.1, 0.6)
        seg = simplify_loops(b, 0.5, keep_cells=True)
        np.testing.assert_array_equal(classify_cells(seg, b.shape), b)
        np.testing.assert_array_equal(mh.inside_mask(seg, b.shape), b)
        seg = simplify_loops(b, 0.5)
        mh.check_half_cell(seg, b)
        assert boundary_deviation(b, seg, 0.05) <= (0.5, 0.5)
        np.testing.assert_array_equal(simplify_loops(b.copy(), 0.5), seg)  # deterministic
    # a rectangle room is four walls; a 45-degree wall is one segment, not a staircase
    room = np.ones((30, 40), bool)
    room[5:25, 5:35] = False
    assert len(simplify_loops(room)) == 4
    yy, xx = np.mgrid[0:60, 0:60]
    diamond = np.abs(xx - 30) + np.abs(yy - 30) > 20
    seg = simplify_loops(diamond)
    assert len(seg) <= 12  # 4 slanted sides (+ the map border and their corners)
    np.testing.assert_array_equal(mh.inside_mask(seg, diamond.shape), diamond)


def test_round_trip_import_save_reload_is_exact(tmp_path, mh):
    px, pil = mh.encode(mh.two_rooms(), "trinary")
    y = mh.write_map(tmp_path, px, pil, origin=(0.1, 0.2, 0.3))
    world = import_map(y)
    path = world.save(tmp_path / "w.json")
    again = World.load(path)
    assert again == world and again.content_hash == world.content_hash
    np.testing.assert_array_equal(again.segments, world.segments)
    assert again.bounds == world.bounds and again.params == world.params
    assert load_world_file(path) == world and load_world_file(y) == world  # import is deterministic
    assert world.params["source"]["image"] == "map.pgm"
    assert len(world.params["source"]["image_sha256"]) == 64


def test_solid_regions_are_marked_but_invisible(tmp_path, mh):
    """Discs fill the unknown outside of the building (so sampling never lands there) but
    lie behind the walls: scans and clearances are those of the walls alone."""
    from navdata.sim.lidar import cast_scans
    from navdata.worlds import sample_tasks

    blocked = np.ones((80, 90), bool)
    blocked[20:60, 25:70] = False  # a building much smaller than the unknown around it
    blocked[35:40, 40:50] = True
    unknown = np.ones_like(blocked)
    unknown[18:62, 23:72] = False
    px, pil = mh.encode(np.where(unknown, False, blocked), "trinary", unknown=unknown)
    world = import_map(mh.write_map(tmp_path, px, pil, origin=(1.0, 2.0, 0.25)))
    assert len(world.circles) > 0 and world.params["cells"]["solid_discs"] == len(world.circles)
    tasks = sample_tasks(world, 40, 0, min_separation=0.5)
    pts = mh.to_map_frame(np.concatenate([tasks.starts[:, :2], tasks.goals]), RES,
                          (1.0, 2.0, 0.25))
    assert ((pts >= [25, 20]) & (pts <= [70, 60])).all()  # all inside the building
    walls = World("rosmap", -1, "t", world.bounds, world.segments, np.zeros((0, 3)))
    a, ca = cast_scans([world], tasks.starts, 360, 0.1, 6.5)
    b, cb = cast_scans([walls], tasks.starts, 360, 0.1, 6.5)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ca, cb)


def test_pockets_too_small_for_the_robot_are_filled(tmp_path, mh):
    blocked = mh.two_rooms()
    blocked[20:24, 10:14] = True
    blocked[21:23, 11:13] = False  # a 2x2-cell hole inside a block: no robot fits
    px, pil = mh.encode(blocked, "trinary")
    y = mh.write_map(tmp_path, px, pil)
    world = import_map(y)
    assert world.params["cells"]["pockets_filled"] == 1
    filled = blocked.copy()
    filled[21:23, 11:13] = True
    _check_world_matches(mh, world, filled, RES, (0, 0, 0))
    kept = import_map(y, ImportConfig(fill_pockets=False))
    _check_world_matches(mh, kept, blocked, RES, (0, 0, 0))


def test_expert_reaches_goals_in_an_imported_map(tmp_path, mh):
    from navdata.experts.rollout import Episode, run_episodes
    from navdata.worlds import sample_tasks

    px, pil = mh.encode(mh.two_rooms(2), "trinary")
    world = import_map(mh.write_map(tmp_path, px, pil, resolution=0.05, origin=(-2.0, 1.0, 0.2)))
    # one start in each room so the path goes through the door
    rooms = world.bounds
    tasks = sample_tasks(world, 3, 0, min_separation=2.5)
    eps = [Episode(world, s, g) for s, g in zip(tasks.starts, tasks.goals, strict=True)]
    out = run_episodes(eps, n_envs=3)
    assert [o.cause_name for o in out] == ["success"] * 3, rooms


def _cli_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err and match in err, err


def test_bad_maps_are_one_line_errors(tmp_path, capsys, mh):
    px, pil = mh.encode(mh.two_rooms(), "trinary")
    good = mh.write_map(tmp_path / "ok", px, pil)
    out = str(tmp_path / "w.json")

    missing = tmp_path / "missing.yaml"
    missing.write_text("image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    _cli_error(capsys, ["world", "import", str(missing), "--out", out], "image file not found")

    (tmp_path / "junk.pgm").write_text("this is not an image\n")
    junk = tmp_path / "junk.yaml"
    junk.write_text("image: junk.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    _cli_error(capsys, ["world", "import", str(junk), "--out", out], "not a readable image")

    for extra, msg in (("free_thresh: 1.5\n", "thresholds must lie in [0, 1]"),
                       ("free_thresh: 0.7\n", "must be below occupied_thresh"),
                       ("resolution: -1\n", "resolution must be positive")):
        bad = tmp_path / "ok" / "bad.yaml"
        lines = [ln for ln in good.read_text().splitlines()
                 if not ln.startswith(extra.split(":")[0] + ":")]
        bad.write_text("\n".join(lines) + "\n" + extra)
        _cli_error(capsys, ["world", "import", str(bad), "--out", out], msg)

    solid = mh.write_map(tmp_path / "solid", *mh.encode(np.ones((20, 20), bool), "trinary"))
    _cli_error(capsys, ["world", "import", str(solid), "--out", out], "no free cells")
    tiny = np.ones((20, 20), bool)
    tiny[5:7, 5:7] = False
    tiny_y = mh.write_map(tmp_path / "tiny", *mh.encode(tiny, "trinary"))
    _cli_error(capsys, ["world", "import", str(tiny_y), "--out", out], "large enough")

    _cli_error(capsys, ["world", "import", str(good), "--out", out, "--max-cells", "100"],
               "exceed the import limit")
    _cli_error(capsys, ["world", "import", str(tmp_path / "nope.yaml"), "--out", out],
               "map file not found")
    assert not (tmp_path / "w.json").exists()
    with pytest.raises(MapImportError, match="tolerance"):
        ImportConfig(tolerance=0.8)


def test_no_reachable_pair_is_a_one_line_error(tmp_path, capsys, mh):
    # free cells, but every room is too narrow for two tasks 2 m apart
    b = np.ones((40, 40), bool)
    b[5:12, 5:12] = False
    b[25:32, 25:32] = False
    y = mh.write_map(tmp_path, *mh.encode(b, "trinary"))
    assert main(["world", "import", str(y), "--out", str(tmp_path / "w.json")]) == 0
    capsys.readouterr()
    _cli_error(capsys, ["suite", "sample", str(tmp_path / "w.json"), "--tasks", "5",
                        "--out", str(tmp_path / "s.json")], "found only 0 of")


def _jittered(mh, seed: int = 3) -> np.ndarray:
    """two_rooms(3) with SLAM-like wall faces: edge cells flipped by one cell in runs,
    both into the wall and out of it, and speckle."""
    rng = np.random.default_rng(seed)
    b = mh.two_rooms(3)
    free = ~b
    near_free = np.roll(free, 1, 0) | np.roll(free, -1, 0) | np.roll(free, 1, 1) | \
        np.roll(free, -1, 1)
    near_wall = np.roll(b, 1, 0) | np.roll(b, -1, 0) | np.roll(b, 1, 1) | np.roll(b, -1, 1)
    run = np.repeat(rng.random(b.size // 6 + 1) < 0.15, 6)[: b.size].reshape(b.shape)
    out = b.copy()
    out[b & near_free & run & (rng.random(b.shape) < 0.7)] = False
    out[free & near_wall & np.roll(run, 3) & (rng.random(b.shape) < 0.7)] = True
    out[free & (rng.random(b.shape) < 0.002)] = True
    out[[0, -1]], out[:, [0, -1]] = True, True
    return out


def test_jittered_wall_face_is_straightened_along_its_midline(mh):
    room = np.ones((30, 60), bool)
    room[5:25, 5:55] = False
    room[24, 10:50:2] = True  # the top face alternates between y = 24 and y = 25
    seg = simplify_loops(room)
    mh.check_half_cell(seg, room)
    top = seg[(np.abs(seg[:, 1] - 24.5) < 1e-12) & (np.abs(seg[:, 3] - 24.5) < 1e-12)]
    assert len(top) == 1 and abs(top[0, 0] - top[0, 2]) >= 38  # one midline segment
    assert len(seg) <= 8
    assert len(simplify_loops(room, keep_cells=True)) > 40  # every bump kept when cells must
    # a one-cell speck becomes a closed pair of segments through its middle
    speck = np.zeros((9, 9), bool)
    speck[[0, -1]], speck[:, [0, -1]], speck[4, 4] = True, True, True
    s = simplify_loops(speck)
    assert len(s) == 6
    mh.check_half_cell(s, speck)


def test_noisy_map_half_cell_guarantee_fewer_segments_and_exact_round_trip(tmp_path, mh):
    blocked = _jittered(mh)
    px, pil = mh.encode(blocked, "trinary")
    y = mh.write_map(tmp_path, px, pil, origin=(-0.7, 0.3, 0.2))
    world = import_map(y, ImportConfig(fill_pockets=False))
    _check_world_matches(mh, world, blocked, RES, (-0.7, 0.3, 0.2))
    exact = import_map(y, ImportConfig(fill_pockets=False, keep_cells=True))
    _check_world_matches(mh, exact, blocked, RES, (-0.7, 0.3, 0.2), keep_cells=True)
    traced = len(simplify_loops(blocked, 0.0))
    assert len(world.segments) < 0.75 * len(exact.segments) < 0.75 * traced
    # deterministic, and import -> world file -> reload is exact (bit for bit)
    again = World.load(world.save(tmp_path / "w.json"))
    assert again == world and again.content_hash == world.content_hash
    np.testing.assert_array_equal(again.segments, world.segments)
    np.testing.assert_array_equal(again.circles, world.circles)
    assert import_map(y, ImportConfig(fill_pockets=False)).content_hash == world.content_hash
    assert world.content_hash != exact.content_hash
    assert world.params["import"]["keep_cells"] is False
