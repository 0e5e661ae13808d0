"""The import graph read from the source (`tests/imports_graph.py`, nothing imported): no
import runs up a floor, no circle of files, no private name taken across modules, and
docs/architecture.md shows the floors as they are."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "imports_graph", Path(__file__).with_name("imports_graph.py"))
assert _spec is not None and _spec.loader is not None
ig = importlib.util.module_from_spec(_spec)
sys.modules["imports_graph"] = ig  # dataclasses look their module up
_spec.loader.exec_module(ig)


@pytest.fixture(scope="module")
def mods():
    return ig.read_modules(ig.PACKAGES)


def test_every_module_is_on_a_floor(mods):
    for name in mods:
        ig.floor_of(name)  # KeyError names the module to place


def test_no_import_runs_up_a_floor(mods):
    up = ig.back_arrows(ig.file_edges(mods))
    assert up == [], "imports that run up a floor:\n" + "\n".join(
        f"  {a} (floor {ig.floor_of(a)}) -> {b} (floor {ig.floor_of(b)})" for a, b in up)


def test_no_circle_of_files(mods):
    assert ig.cycles(ig.file_edges(mods)) == []


def test_no_private_name_across_modules(mods):
    assert ig.private_imports(mods) == []
    for (mod, name), why in ig.ALLOWED_PRIVATE.items():  # an allowance ends with its cause
        assert (mod in mods and any(n == name for _, n in mods[mod].private)), \
            f"{mod} no longer imports {name}: drop it from ALLOWED_PRIVATE ({why})"


def test_architecture_doc_shows_the_floors_as_they_are(mods):
    text = ig.DOC.read_text()
    assert ig.render_doc(text, ig.floors_markdown(mods)) == text, \
        "docs/architecture.md is stale: run `python tests/imports_graph.py --write`"


def test_the_checks_fail_on_a_back_arrow_a_circle_and_a_private_import(tmp_path):
    """The reader on a made-up tree: every kind of breach is found, lazy imports too."""
    pkg = tmp_path / "navdata"
    (pkg / "worlds").mkdir(parents=True)
    (pkg / "sim").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "worlds" / "__init__.py").write_text("")
    (pkg / "sim" / "__init__.py").write_text("")
    (pkg / "worlds" / "a.py").write_text("def f():\n    from navdata.sim.core import step\n")
    (pkg / "sim" / "core.py").write_text("from navdata.sim import geo\n\ndef step(): ...\n")
    (pkg / "worlds" / "b.py").write_text("def _hidden(): ...\n")
    (pkg / "sim" / "geo.py").write_text("from navdata.sim.core import step\n"
                                        "from navdata.worlds.b import _hidden\n")
    mods = ig.read_modules(("navdata",), tmp_path)
    edges = ig.file_edges(mods)
    assert ig.back_arrows(edges) == [("navdata.worlds.a", "navdata.sim.core")]
    assert ig.cycles(edges) == [["navdata.sim.core", "navdata.sim.geo"]]
    assert ig.private_imports(mods) == [("navdata.sim.geo", 2, "navdata.worlds.b._hidden")]
