"""The top-level ``worlds/`` folder: its example world files of every kind, and the resolver.

Every example loads through `load_world_file`; the ROS map is reproducible from
``scripts/make_example_map.py`` and imports to the committed navdata world; the example
suite loads (hashes checked); `resource_dir` finds the checkout's folders.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from navdata.eval.suite import STANDARD_SUITES_DIR, load_suite
from navdata.resources import RESOURCES, checkout_root, resource_dir
from navdata.worlds import sample_tasks
from navdata.worlds.worldfile import load_world_file

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "worlds" / "examples"


def test_resources_resolve_to_the_checkout_top_level():
    assert checkout_root() == REPO
    for name in RESOURCES:
        assert resource_dir(name) == REPO / name and (REPO / name).is_dir()
    assert STANDARD_SUITES_DIR == REPO / "worlds"
    assert not (REPO / "navdata" / "suites").exists() and not (REPO / "navdata" / "cards").exists()
    with pytest.raises(ValueError, match="unknown resource folder"):
        resource_dir("results")


def test_the_example_map_is_reproducible(tmp_path):
    spec = importlib.util.spec_from_file_location("make_example_map",
                                                  REPO / "scripts" / "make_example_map.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for made in mod.write(tmp_path):
        assert made.read_bytes() == (EXAMPLES / made.name).read_bytes(), made.name


def test_every_kind_of_example_world_loads():
    lab = load_world_file(EXAMPLES / "lab.yaml")
    assert (lab.family, lab.name, lab.generator_version) == ("custom", "lab", "worldfile/1")
    imported = load_world_file(EXAMPLES / "office-map.yaml")
    world = load_world_file(EXAMPLES / "office-map.json")
    assert imported.family == world.family == "rosmap"
    assert imported.content_hash == world.content_hash, (
        "worlds/examples/office-map.json is stale: re-run `navdata world import "
        "office-map.yaml --out office-map.json --force` there (and re-sample the suite)")
    for w in (lab, world):
        assert len(sample_tasks(w, 3, 0)) == 3


def test_the_example_suite_loads():
    suite = load_suite(EXAMPLES / "example-office.json")
    assert suite.name == "example-office" and len(suite.tasks) == 8
    assert {t.family for t in suite.tasks} == {"rosmap"}
