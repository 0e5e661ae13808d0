"""The four generators: determinism, exact JSON round trip, closed and connected worlds,
passages wide enough, bad input. Connectivity is checked with scipy.ndimage (not the
package's own numba flood fill), so the checks are independent of the code under test."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy import ndimage

from navdata.worlds import (
    FAMILIES,
    GENERATOR_VERSIONS,
    SEED_SPLITS,
    World,
    WorldFileError,
    family_params,
    generate,
    occupancy_grid,
    sample_tasks,
    split_of,
)

SEEDS = range(1_000_000, 1_000_020)  # 20 validation seeds per family
RES = 0.05
MARGIN = 0.5 * np.sqrt(2) * RES


@pytest.fixture(scope="module", params=FAMILIES)
def family_worlds(request):
    return request.param, [generate(request.param, s) for s in SEEDS]


def _components(world: World, radius: float):
    g = occupancy_grid(world, RES)
    free = ndimage.distance_transform_edt(~g.occupied) * RES > radius
    lab, _ = ndimage.label(free)  # 4-connected
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return g, lab, sizes


@pytest.mark.parametrize("family", FAMILIES)
def test_deterministic_bytes_and_seed_sensitivity(family):
    a, b = generate(family, 7), generate(family, 7)
    assert a.content_hash == b.content_hash
    assert a.to_json().encode() == b.to_json().encode()
    assert generate(family, 8).content_hash != a.content_hash
    assert a.generator_version == GENERATOR_VERSIONS[family]
    assert a.family == family and a.seed == 7
    # params are recorded in full, so the world can be regenerated from its metadata
    assert generate(family, 7, a.params).content_hash == a.content_hash


@pytest.mark.parametrize("family", FAMILIES)
def test_json_round_trip_exact(family, tmp_path):
    w = generate(family, 11)
    back = World.from_json(w.to_json())
    np.testing.assert_array_equal(back.segments, w.segments)
    np.testing.assert_array_equal(back.circles, w.circles)
    assert back.content_hash == w.content_hash and back.params == w.params
    path = w.save(tmp_path / "w.json")
    assert World.load(path).to_json() == w.to_json()


def test_hash_mismatch_detected(tmp_path):
    d = json.loads(generate("maze", 1).to_json())
    d["segments"][0][0] += 0.5
    with pytest.raises(WorldFileError, match="content_hash mismatch"):
        World.from_dict(d)
    p = tmp_path / "w.json"
    p.write_text(generate("maze", 1).to_json()[:200])
    with pytest.raises(WorldFileError, match="not valid JSON"):
        World.load(p)


def test_geometry_inside_bounds_and_sizes(family_worlds):
    family, worlds = family_worlds
    for w in worlds:
        xmin, ymin, xmax, ymax = w.bounds
        s = w.segments
        assert (s[:, [0, 2]] >= xmin - 1e-9).all() and (s[:, [0, 2]] <= xmax + 1e-9).all()
        assert (s[:, [1, 3]] >= ymin - 1e-9).all() and (s[:, [1, 3]] <= ymax + 1e-9).all()
        assert 8.0 <= min(w.size) and max(w.size) <= 26.0, (family, w.seed, w.size)
        assert 20 <= len(s) <= 400, (family, w.seed, len(s))
        lengths = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
        assert (lengths > 1e-9).all()
    if family != "maze":
        assert sum(len(w.circles) for w in worlds) > 0


def test_closed(family_worlds):
    """From any sampled start, flood fill on the plain grid never reaches the border."""
    _, worlds = family_worlds
    for w in worlds:
        g = occupancy_grid(w, RES)
        lab, _ = ndimage.label(~g.occupied)
        start = sample_tasks(w, 1, 0).starts[0, :2]
        r, c = g.world_to_cell(start)
        region = lab == lab[r, c]
        border = np.concatenate([region[0], region[-1], region[:, 0], region[:, -1]])
        assert not border.any(), (w.family, w.seed)


def test_connected_for_robot(family_worlds):
    """The largest component of the robot's free space holds the usable area: all of it
    but box interiors and nooks (house/office/maze: >= 90 % of the free cells). In a
    corridor world the rest are walled-off blocks: each of them is at most 20 % of the
    world's area (`max_island`), so the corridors are by far the largest region."""
    family, worlds = family_worlds
    for w in worlds:
        g, _, sizes = _components(w, 0.105 + MARGIN)
        frac = sizes.max() / sizes.sum()
        if family == "corridor":
            second = np.sort(sizes)[-2] if len(sizes) > 2 else 0
            assert second <= 0.2 * g.occupied.size and sizes.max() > 1.5 * second, w.seed
            assert frac >= 0.4, (w.seed, frac)
        else:
            assert frac >= 0.9, (family, w.seed, frac)


def test_passages_at_least_0_8_m(family_worlds):
    """Doors, gaps beside obstacles and corridors are >= 0.8 m: a robot of radius 0.39 m
    still reaches every place of the main component where it fits (up to furniture
    nooks), i.e. nothing is reachable only through a passage narrower than 0.8 m."""
    family, worlds = family_worlds
    for w in worlds:
        _, lab, sizes = _components(w, 0.105 + MARGIN)
        main = lab == np.argmax(sizes)
        _, lab_w, sizes_w = _components(w, 0.39)
        fits = main & (lab_w > 0)
        frac = (lab_w[fits] == np.argmax(sizes_w)).mean()
        assert frac >= 0.97, (family, w.seed, frac)


def test_tasks_reachable_in_every_world(family_worlds):
    _, worlds = family_worlds
    for w in worlds:
        t = sample_tasks(w, 5, 3)
        g, lab, _ = _components(w, 0.105 + MARGIN)
        rs, cs = g.world_to_cell(t.starts[:, :2]).T
        rg, cg = g.world_to_cell(t.goals).T
        assert (lab[rs, cs] > 0).all() and (lab[rs, cs] == lab[rg, cg]).all()


def test_params_override_and_validation():
    w = generate("maze", 3, {"cell_size": 2.0, "rows_min": 5, "rows_max": 5})
    assert w.size[1] == pytest.approx(10.0)
    assert w.params["cell_size"] == 2.0
    cls = family_params("maze")
    assert dataclasses.is_dataclass(cls) and cls().cell_size == 1.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        cls().cell_size = 3.0  # type: ignore[misc]
    assert generate("maze", 3, cls(cell_size=2.0, rows_min=5, rows_max=5)) == w


@pytest.mark.parametrize(
    "family, params, match",
    [
        ("corridor", {"corridor_width_min": 0.3}, "corridor_width_min"),
        ("corridor", {"min_gap": 0.2}, "min_gap"),
        ("corridor", {"blocks_x_min": 5, "blocks_x_max": 2}, "blocks_x_min"),
        ("house", {"door_width": 0.5}, "door_width"),
        ("office", {"hallway_width": 0.4}, "hallway_width"),
        ("office", {"aisle_width": "wide"}, "aisle_width"),
        ("maze", {"cell_size": 0.5}, "cell_size"),
        ("maze", {"rows_min": 2.5}, "rows_min"),
        ("maze", {"colour": 1}, "unknown parameter"),
        ("maze", [1, 2], "params must be a dict"),
    ],
)
def test_impossible_params_name_the_field(family, params, match):
    with pytest.raises(ValueError, match=match):
        generate(family, 0, params)


@pytest.mark.parametrize("seed", [-1, 1.0, 2.5, True, "3", None])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed"):
        generate("house", seed)  # type: ignore[arg-type]


def test_unknown_family_lists_families():
    with pytest.raises(ValueError, match="corridor, house, office, maze"):
        generate("castle", 0)
    with pytest.raises(ValueError, match="unknown world family"):
        family_params("castle")


def test_seed_splits():
    assert split_of(0) == "train" and split_of(999_999) == "train"
    assert split_of(1_000_000) == "val" and split_of(2_999_999) == "test"
    with pytest.raises(ValueError, match="no split"):
        split_of(3_000_000)
    spans = sorted(SEED_SPLITS.values())
    assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:], strict=False))
    assert np.int64(5) == generate("maze", np.int64(5)).seed


# Pinned outputs of the current generator versions. If one of these fails, the
# generator's output changed: bump its VERSION (GENERATOR_VERSIONS), update the pins,
# and tell the eval owner to rebuild the frozen suites under worlds/.
PINNED = {
    "corridor": ("corridor/1", "926262db38311f98", "2b287d18ae148b1d"),
    "house": ("house/1", "5d2df8a98ec0fcff", "20114e70247fee2a"),
    "office": ("office/1", "c5cf17b5c5986b8e", "779945ba0a59ab08"),
    "maze": ("maze/1", "88aa8855abcc495c", "7e75abe4cc1b73f1"),
}


@pytest.mark.parametrize("family", FAMILIES)
def test_generator_output_pinned_per_version(family):
    version, h0, h1 = PINNED[family]
    assert GENERATOR_VERSIONS[family] == version
    assert generate(family, 0).content_hash[:16] == h0
    assert generate(family, 123456).content_hash[:16] == h1


def test_same_bytes_in_a_fresh_process_with_other_hash_seed():
    import os
    import subprocess
    import sys

    code = ("from navdata.worlds import generate, FAMILIES;"
            "print(' '.join(generate(f, 42).content_hash for f in FAMILIES))")
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == [generate(f, 42).content_hash for f in FAMILIES]
