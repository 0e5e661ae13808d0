"""Suite format: determinism, hash check, frozen suites, custom world files, bad input."""

from __future__ import annotations

import dataclasses
import json

import pytest

from navdata.eval.standard import (
    SuiteBuildConfig,
    build_standard_suite,
    build_standard_suites,
)
from navdata.eval.suite import SuiteError, load_suite, seal_suite_file
from navdata.worlds import SEED_SPLITS, World

ONE = SuiteBuildConfig(worlds_per_family=1, tasks_per_world=1)


def test_standard_build_is_deterministic_and_uses_split_seeds(tiny_suite):
    again = build_standard_suite("test", dataclasses.replace(tiny_suite_cfg()))
    assert again.to_json() == tiny_suite.to_json()
    lo, hi = SEED_SPLITS["test"]
    assert all(lo <= t.world["seed"] < hi for t in tiny_suite.tasks)
    assert {t.family for t in tiny_suite.tasks} == {"corridor", "house", "office", "maze"}
    assert all(t.shortest_path > 0 for t in tiny_suite.tasks)
    val = build_standard_suite("val", ONE)
    assert all(SEED_SPLITS["val"][0] <= t.world["seed"] < SEED_SPLITS["val"][1]
               for t in val.tasks)


def tiny_suite_cfg():
    from navdata.eval import standard

    cfg = SuiteBuildConfig(worlds_per_family=1, tasks_per_world=2, time_factor=3.0,
                           min_steps=40, max_steps=250)
    assert isinstance(cfg, standard.SuiteBuildConfig)
    return cfg


def test_round_trip_and_hash_check(tiny_suite, tiny_suite_file, tmp_path):
    loaded = load_suite(tiny_suite_file)
    assert loaded.content_hash == tiny_suite.content_hash
    assert [w.content_hash for w in loaded.worlds] == [w.content_hash for w in tiny_suite.worlds]
    doc = json.loads(tiny_suite_file.read_text())
    doc["tasks"][0]["max_steps"] += 1
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(SuiteError, match="content_hash mismatch"):
        load_suite(bad)


def _resealed(tmp_path, doc, name="s.json"):
    doc.pop("content_hash", None)
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_unknown_family_and_start_in_wall(tiny_suite_file, tmp_path):
    doc = json.loads(tiny_suite_file.read_text())
    doc["tasks"][1]["world"]["family"] = "castle"
    with pytest.raises(SuiteError, match=r"task '.*-1': unknown world family 'castle'"):
        seal_suite_file(_resealed(tmp_path, doc))
    doc = json.loads(tiny_suite_file.read_text())
    t = doc["tasks"][2]
    world = load_suite(tiny_suite_file).worlds[2]
    x0, y0, x1, y1 = world.segments[0]
    t["start"] = [(x0 + x1) / 2, (y0 + y1) / 2, 0.0]
    with pytest.raises(SuiteError, match=rf"task '{t['id']}': start .* is inside a wall") as e:
        seal_suite_file(_resealed(tmp_path, doc))
    assert "\n" not in str(e.value)


def test_generator_change_is_detected(tiny_suite_file, tmp_path):
    doc = json.loads(tiny_suite_file.read_text())
    doc["tasks"][0]["world"]["content_hash"] = "0" * 64
    with pytest.raises(SuiteError, match="the suite expects 000000000000"):
        seal_suite_file(_resealed(tmp_path, doc))


def test_frozen_suite_is_never_overwritten(tmp_path, monkeypatch):
    import navdata.worlds

    (path,) = build_standard_suites(tmp_path, config=ONE, splits=("test",))
    before = path.read_bytes()
    build_standard_suites(tmp_path, config=ONE, splits=("test",), check=True)
    original = navdata.worlds.generate

    def changed_generator(family, seed, params=None):  # same version, different output
        w = original(family, seed, params)
        if family != "house":
            return w
        return World(w.family, w.seed, w.generator_version, w.bounds, w.segments[:-1],
                     w.circles, w.params, w.name)

    monkeypatch.setattr(navdata.worlds, "generate", changed_generator)
    for check in (False, True):
        with pytest.raises(SuiteError, match=r"would change: task 'house-2000000-0' differs"):
            build_standard_suites(tmp_path, config=ONE, splits=("test",), check=check)
    assert path.read_bytes() == before
    with pytest.raises(SuiteError, match="does not exist"):
        build_standard_suites(tmp_path / "empty", config=ONE, splits=("test",), check=True)


def test_custom_world_file_suite(tmp_path):
    w = World("custom", -1, "hand/1", (0.0, 0.0, 6.0, 4.0),
              [[0, 0, 6, 0], [6, 0, 6, 4], [6, 4, 0, 4], [0, 4, 0, 0], [3, 0, 3, 2.5]], [])
    w.save(tmp_path / "maps" / "room.json")
    doc = {"name": "mine", "version": "1", "description": "one wall",
           "tasks": [{"id": "around", "family": "custom", "world": {"path": "maps/room.json"},
                      "start": [1.0, 1.0, 0.0], "goal": [5.0, 1.0], "max_steps": 200}]}
    p = _resealed(tmp_path, doc, "mine.json")
    sealed = seal_suite_file(p)
    assert sealed.tasks[0].shortest_path > 4.0  # must go around the wall
    again = load_suite(p)
    assert again.content_hash == sealed.content_hash and again.worlds[0] == w
    (tmp_path / "maps" / "room.json").write_text(
        (tmp_path / "maps" / "room.json").read_text().replace("hand/1", "hand/2"))
    with pytest.raises(SuiteError, match="task 'around'.*content_hash mismatch"):
        load_suite(p)


def test_lookup_by_name(monkeypatch, tiny_suite_file):
    monkeypatch.setenv("NAVDATA_SUITES", str(tiny_suite_file.parent))
    assert load_suite("tiny").name == "navdata-v1-test"
    with pytest.raises(SuiteError, match="unknown suite 'nope'"):
        load_suite("nope")
    with pytest.raises(SuiteError, match="suite file not found"):
        load_suite("missing/suite.json")


def test_shipped_standard_suites_load():
    for split in ("val", "test"):
        s = load_suite(f"navdata-v1-{split}", check_clearance=False)
        assert len(s.tasks) == 400
        assert [sum(t.family == f for t in s.tasks) for f in s.families] == [100] * 4
