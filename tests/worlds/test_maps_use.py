"""Worlds from files everywhere: fast paths that change nothing, bounds, hand-written files, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navdata.cli import main
from navdata.worlds import generate, rosmap, sample_tasks
from navdata.worlds.rosmap import import_map
from navdata.worlds.world import World, WorldFileError
from navdata.worlds.worldfile import load_world_file, world_from_spec


@pytest.fixture
def building(tmp_path_factory, mh):
    """An imported map with several hundred segments (above every culling threshold)."""
    rng = np.random.default_rng(5)
    b = mh.two_rooms(3)
    b |= (rng.random(b.shape) < 0.02) & ~np.roll(b, 1, 0)  # speckle: many small loops
    d = tmp_path_factory.mktemp("building")
    return import_map(mh.write_map(d, *mh.encode(b, "trinary"), origin=(0.5, -1.0, 0.1)))


def test_culled_lidar_in_the_simulator_is_bit_identical(building):
    from navdata.sim.core import BatchSim
    from navdata.sim.lidar import CULL_MIN_ITEMS, cast_scans

    assert len(building.segments) + len(building.circles) >= CULL_MIN_ITEMS
    n = 32
    tasks = sample_tasks(building, n, 1, min_separation=0.5)
    sim = BatchSim(n)
    sim.reset(np.arange(n), building, tasks.starts, tasks.goals)
    rng = np.random.default_rng(0)
    for _ in range(3):
        out = sim.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32),
                       active=~np.asarray(sim.ended))
        ref, clear = cast_scans([building], out.pose, 360, 0.1, 6.5)  # every item, no grid
        np.testing.assert_array_equal(sim._scan64, ref)
        np.testing.assert_array_equal(out.clearance, clear - 0.105)


def test_grid_clearance_queries_are_bit_identical(building, monkeypatch):
    from navdata.experts import astar, spatial
    from navdata.experts.geometry import points_clearance, segments_clearance

    assert len(building.segments) >= spatial.GRID_MIN_ITEMS  # the grid path is the one tested
    rng = np.random.default_rng(0)
    lo, hi = np.array(building.bounds[:2]), np.array(building.bounds[2:])
    pts = lo + rng.random((2000, 2)) * (hi - lo)
    np.testing.assert_array_equal(spatial.points_clearance_fast(building, pts),
                                  points_clearance(building, pts))
    q = np.concatenate([pts[:1000], pts[1000:] * 0.1 + pts[:1000] * 0.9], axis=1)
    exact = segments_clearance(building, q)
    for cap in (0.105, 0.3, 1.5):
        got = spatial.segments_clearance_capped(building, q, cap)
        assert np.where(exact < cap, got == exact, got >= cap).all()
    # the planning grid's lattice, block by block: exact below the cap, the cap above it
    from navdata.experts.astar import SHORTEST_PATH_CONFIG

    x0, y0 = building.bounds[0] - 0.013, building.bounds[1] + 0.021  # off the grid's cells
    h, w = 97, 131
    xs, ys = x0 + (np.arange(w) + 0.5) * 0.05, y0 + (np.arange(h) + 0.5) * 0.05
    lat_pts = np.stack([np.tile(xs, h), np.repeat(ys, w)], axis=1)
    exact = points_clearance(building, lat_pts)
    for cap in (0.3, 1.1, np.inf):
        lat = spatial.lattice_clearance(building, (x0, y0), 0.05, h, w, cap).ravel()
        np.testing.assert_array_equal(lat, np.where(exact < cap, exact, cap))
    g = astar.planning_grid(building, 0.105, SHORTEST_PATH_CONFIG)
    hh, ww = g.shape
    gx = g.origin[0] + (np.arange(ww) + 0.5) * 0.05
    gy = g.origin[1] + (np.arange(hh) + 0.5) * 0.05
    ref = points_clearance(building, np.stack([np.tile(gx, hh), np.repeat(gy, ww)], axis=1))
    np.testing.assert_array_equal(g.free.ravel(), ref > 0.105)
    astar.planning_grid.cache_clear()
    # the planner through the grid gives the very same shortest paths on a generated world
    world = generate("house", 1_000_003)
    t = sample_tasks(world, 3, 0)
    plain = [astar.shortest_path_length(world, s[:2], g) for s, g in zip(t.starts, t.goals,
                                                                          strict=True)]
    astar.planning_grid.cache_clear()
    monkeypatch.setattr(spatial, "GRID_MIN_ITEMS", 0)
    fast = [astar.shortest_path_length(world, s[:2], g) for s, g in zip(t.starts, t.goals,
                                                                         strict=True)]
    astar.planning_grid.cache_clear()
    assert fast == plain


def test_geometry_outside_the_bounds_is_refused_and_derived_bounds_collide(tmp_path):
    from navdata.sim.core import CAUSE_NAMES, BatchSim

    box = [[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0]]
    beyond = [[6.0, -1.0, 6.0, 5.0]]  # a wall beyond the bounds: collision used to miss it
    with pytest.raises(ValueError, match="outside its bounds"):
        World("custom", -1, "t", (0, 0, 4, 4), np.array(box[:3] + beyond, float),
              np.zeros((0, 3)))
    with pytest.raises(ValueError, match="circle 0"):
        World("custom", -1, "t", (0, 0, 4, 4), np.array(box, float), np.array([[3.9, 2, 0.2]]))
    # a hand-written file without bounds gets them from its geometry, so the wall counts
    f = tmp_path / "open.yaml"
    f.write_text("walls:\n  - [[0, -1], [0, 5]]\n  - [[6, -1], [6, 5]]\n")
    world = load_world_file(f)
    assert world.bounds == (0.0, -1.0, 6.0, 5.0)
    sim = BatchSim(1)
    sim.reset(np.arange(1), world, np.array([[5.0, 2.0, 0.0]]), np.array([[1.0, 2.0]]))
    for _ in range(20):
        out = sim.step(np.array([[1.0, 0.0]], np.float32))
        if out.terminated[0]:
            break
    assert CAUSE_NAMES[out.cause[0]] == "collision"
    assert out.pose[0, 0] <= 6.0 - 0.105 + 1e-9


def test_hand_written_world_file_yaml_and_json(tmp_path):
    spec = {"name": "lab", "bounds": [0, 0, 10, 8],
            "walls": [[[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]]],
            "boxes": [{"center": [4, 3], "size": [1.0, 0.5], "yaw": 0.5}],
            "polygons": [[[7, 5], [8, 5], [7.5, 6]]],
            "circles": [{"center": [2, 6], "radius": 0.2}]}
    (tmp_path / "lab.json").write_text(json.dumps(spec))
    import yaml

    (tmp_path / "lab.yaml").write_text(yaml.safe_dump(spec))
    a, b = load_world_file(tmp_path / "lab.json"), load_world_file(tmp_path / "lab.yaml")
    assert a.family == "custom" and a.name == "lab" and len(a.segments) == 4 + 4 + 3
    np.testing.assert_array_equal(a.segments, b.segments)
    assert a.params["source"]["file"] == "lab.json" and len(a.params["source"]["sha256"]) == 64
    saved = a.save(tmp_path / "lab.world.json")
    assert load_world_file(saved) == a  # a navdata world file loads as itself
    tasks = sample_tasks(a, 4, 0)
    assert len(tasks) == 4


@pytest.mark.parametrize("spec,match", [
    ({"wals": []}, "unknown field 'wals'"),
    ({"walls": [[[0, 0]]]}, "walls[0]: must be a list of at least 2 points"),
    ({"walls": [[[0, 0], [1, "x"]]]}, "walls[0][1]: must be a finite number"),
    ({"boxes": [{"center": [0, 0], "size": [1, -1]}]}, "boxes[0].size: must be positive"),
    ({"boxes": [{"centre": [0, 0], "size": [1, 1]}]}, "boxes[0]: unknown field 'centre'"),
    ({"polygons": [[[0, 0], [1, 1]]]}, "polygons[0]: must be a list of at least 3 points"),
    ({"circles": [{"center": [0, 0], "radius": 0}]}, "circles[0].radius: must be positive"),
    ({"walls": [[[0, 0], [5, 0]]], "bounds": [0, 0, 1, 1]}, "outside its bounds"),
    ({"bounds": [0, 0, 1]}, "bounds: must be [xmin, ymin, xmax, ymax]"),
    ({}, "no geometry"),
    ({"format": "other/2", "walls": []}, "unsupported world file format"),
])
def test_world_file_errors_are_one_line(spec, match):
    with pytest.raises(WorldFileError) as e:
        world_from_spec(spec)
    assert match in str(e.value) and "\n" not in str(e.value)


def _err(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("navdata: error:") and "\n" not in err and match in err, err


def test_cli_import_sample_eval_and_world_file_options(tmp_path, capsys, mh):
    y = mh.write_map(tmp_path / "map", *mh.encode(mh.two_rooms(2), "trinary"))
    w = tmp_path / "w.json"
    assert main(["world", "import", str(y), "--out", str(w)]) == 0
    suite = tmp_path / "suites" / "s.json"
    suite.parent.mkdir()
    assert main(["suite", "sample", str(w), "--tasks", "6", "--seed", "0",
                 "--out", str(suite)]) == 0
    doc = json.loads(suite.read_text())
    assert len(doc["tasks"]) == 6 and doc["tasks"][0]["world"]["path"] == "../w.json"
    assert doc["tasks"][0]["world"]["content_hash"] == World.load(w).content_hash
    again = tmp_path / "suites" / "again.json"
    assert main(["suite", "sample", str(w), "--tasks", "6", "--out", str(again)]) == 0
    assert json.loads(again.read_text())["tasks"] == doc["tasks"]  # deterministic
    capsys.readouterr()
    assert main(["eval", "--policy", "goal-seeker", "--suite", str(suite), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["overall"]["episodes"] == 6
    # --world-file (and its old name --world) take any world file, map YAML included
    assert main(["sim", "run", "--world-file", str(y), "--envs", "2", "--max-steps", "5"]) == 0
    assert main(["expert", "run", "--world-file", str(w), "--max-steps", "300"]) == 0
    capsys.readouterr()
    _err(capsys, ["suite", "sample", str(w), "--out", str(suite)], "exists (use --force")
    _err(capsys, ["suite", "sample", str(tmp_path / "none.json"), "--out", str(suite),
                  "--force"], "world file not found")
    _err(capsys, ["suite", "sample", str(w), "--tasks", "0", "--out", str(suite), "--force"],
         "--tasks")
    _err(capsys, ["world", "import", str(y), "--out", str(w)], "exists (use --force")
    kept = tmp_path / "kept.json"
    assert main(["world", "import", str(y), "--out", str(kept), "--keep-cells"]) == 0
    assert World.load(kept).params["import"]["keep_cells"] is True
    assert World.load(w).params["import"]["keep_cells"] is False
    _err(capsys, ["expert", "run", "--world-file", str(tmp_path / "none.yaml")], "not found")


def test_generate_dataset_in_a_world_file(tmp_path, capsys, mh):
    from navdata.dataset.presets import get_preset
    from navdata.dataset.reader import load
    from navdata.dataset.validate import validate

    assert "world_file" not in get_preset("smoke-v1").to_dict()  # old presets' metadata as before
    y = mh.write_map(tmp_path / "map", *mh.encode(mh.two_rooms(2), "trinary"))
    out = tmp_path / "ds"
    assert main(["generate", "--preset", "smoke-v1", "--episodes", "4", "--out", str(out),
                 "--world-file", str(y), "--no-progress"]) == 0
    assert validate(out) == []
    ds = load(out)
    world = import_map(y)
    assert ds.meta["preset"]["families"] == ["rosmap"]
    assert ds.meta["preset"]["world_hash"] == world.content_hash
    assert ds.world(0) == world
    eps = ds.episodes_table.to_pydict()
    assert set(eps["navdata/world_generator_version"]) == {rosmap.VERSION}
    capsys.readouterr()
    _err(capsys, ["generate", "--preset", "smoke-v1", "--episodes", "2", "--out",
                  str(tmp_path / "x"), "--world-file", str(tmp_path / "nope.json")], "not found")
