"""Occupancy grid, distance field, inflation and connectivity against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navdata.worlds import (
    OccupancyGrid,
    World,
    distance_field,
    free_components,
    inflate,
    occupancy_grid,
    reachable,
)


def _world(segments=(), circles=(), bounds=(0.0, 0.0, 4.0, 3.0)) -> World:
    return World("custom", -1, "test/1", bounds, np.array(segments, float).reshape(-1, 4),
                 np.array(circles, float).reshape(-1, 3))


def _brute_occupancy(world: World, res: float) -> np.ndarray:
    xmin, ymin, xmax, ymax = world.bounds
    h, w = math.ceil((ymax - ymin) / res - 1e-9), math.ceil((xmax - xmin) / res - 1e-9)
    ys, xs = np.mgrid[0:h, 0:w]
    cx, cy = xmin + (xs + 0.5) * res, ymin + (ys + 0.5) * res
    reach = 0.5 * math.sqrt(2) * res
    occ = (cx > xmax) | (cy > ymax)
    for x0, y0, x1, y1 in world.segments:
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((cx - x0) * dx + (cy - y0) * dy) / max(dx * dx + dy * dy, 1e-300), 0, 1)
        occ |= np.hypot(cx - (x0 + t * dx), cy - (y0 + t * dy)) <= reach + 1e-12
    for x, y, r in world.circles:
        occ |= np.hypot(cx - x, cy - y) - r <= reach + 1e-12
    return occ


def test_grid_conventions_row_is_y_col_is_x():
    g = OccupancyGrid(np.zeros((3, 5), bool), origin=(1.0, 2.0), resolution=0.5)
    assert g.shape == (3, 5)
    rc = g.world_to_cell(np.array([[1.0 + 0.5 * 4 + 0.1, 2.0 + 0.5 * 2 + 0.1]]))
    assert rc.tolist() == [[2, 4]]
    np.testing.assert_allclose(g.cell_to_world(np.array([2, 4])), [1.0 + 2.25, 2.0 + 1.25])
    assert g.in_bounds(np.array([[2, 4], [3, 0], [0, -1]])).tolist() == [True, False, False]
    # world_to_cell ∘ cell_to_world is the identity on cells
    cells = np.array([[r, c] for r in range(3) for c in range(5)])
    assert (g.world_to_cell(g.cell_to_world(cells)) == cells).all()


def test_occupancy_matches_brute_force():
    rng = np.random.default_rng(0)
    seg = np.column_stack([rng.uniform(0, 4, 12), rng.uniform(0, 3, 12),
                           rng.uniform(0, 4, 12), rng.uniform(0, 3, 12)])
    cir = np.column_stack([rng.uniform(0, 4, 5), rng.uniform(0, 3, 5), rng.uniform(0.05, 0.4, 5)])
    w = _world(seg, cir, bounds=(0.0, 0.0, 4.03, 3.0))
    for res in (0.05, 0.1, 0.37):
        g = occupancy_grid(w, res)
        np.testing.assert_array_equal(g.occupied, _brute_occupancy(w, res))
        assert g.origin == (0.0, 0.0)


def test_occupancy_marks_outside_bounds_and_segment_cells():
    w = _world([[0.0, 1.0, 4.0, 1.0]], bounds=(0.0, 0.0, 4.0, 2.05))
    g = occupancy_grid(w, 0.1)
    assert g.shape == (21, 40)
    assert g.occupied[20].all()  # row centred at y = 2.05 > ymax
    assert g.occupied[9].all() and g.occupied[10].all()  # y = 0.95, 1.05 touch y = 1
    assert not g.occupied[8].any() and not g.occupied[11].any()


def test_distance_field_matches_brute_force():
    rng = np.random.default_rng(1)
    occ = rng.random((37, 23)) < 0.03
    g = OccupancyGrid(occ, (0.0, 0.0), 0.2)
    d = distance_field(g)
    occ_rc = np.argwhere(occ)
    all_rc = np.argwhere(np.ones_like(occ))
    brute = np.sqrt(((all_rc[:, None, :] - occ_rc[None]) ** 2).sum(-1)).min(1).reshape(occ.shape)
    np.testing.assert_allclose(d, brute * 0.2, atol=1e-12)
    assert (d[occ] == 0).all()
    assert np.isinf(distance_field(OccupancyGrid(np.zeros((4, 4), bool), (0, 0), 1.0))).all()


def test_inflate_is_disc_dilation():
    occ = np.zeros((21, 21), bool)
    occ[10, 10] = True
    g = inflate(OccupancyGrid(occ, (0.0, 0.0), 0.1), 0.3)
    ys, xs = np.mgrid[0:21, 0:21]
    expect = np.hypot(ys - 10, xs - 10) * 0.1 <= 0.3 + 1e-9
    np.testing.assert_array_equal(g.occupied, expect)
    with pytest.raises(ValueError, match="radius"):
        inflate(g, -1.0)


def test_reachable_is_four_connected():
    free = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], bool)  # only diagonal contacts
    g = OccupancyGrid(~free, (0.0, 0.0), 1.0)
    r = reachable(g, (0, 0))
    assert r.sum() == 1 and r[0, 0]
    labels, sizes = free_components(g)
    assert sorted(sizes.tolist()) == [1, 1, 1]
    assert (labels[~free] == -1).all()
    assert not reachable(g, (0, 1)).any()  # occupied start
    with pytest.raises(ValueError, match="outside the grid"):
        reachable(g, (5, 0))


def test_free_components_split_by_wall():
    w = _world([[2.0, 0.0, 2.0, 3.0]], bounds=(0.0, 0.0, 4.0, 3.0))
    labels, sizes = free_components(occupancy_grid(w, 0.1))
    assert len(sizes) == 2
    assert labels[5, 5] != labels[5, 35] and labels[5, 5] >= 0 and labels[5, 35] >= 0


def test_bad_resolution():
    with pytest.raises(ValueError, match="resolution"):
        occupancy_grid(_world(), 0.0)
    with pytest.raises(ValueError, match="resolution"):
        occupancy_grid(_world(), float("nan"))


def test_obstacle_gap_exact_cases():
    from navdata.worlds.layout import box_segments, obstacle_gap

    wall = np.array([[0.0, 0.0, 4.0, 0.0]])
    none = np.zeros((0, 3))
    box = box_segments(2.0, 0.5, 0.3, 0.2)  # bottom side at y = 0.3
    assert obstacle_gap(box, None, wall, none) == pytest.approx(0.3)
    flush = box_segments(2.0, 0.2, 0.3, 0.2)  # standing on the wall
    assert obstacle_gap(flush, None, wall, none) == pytest.approx(0.0, abs=1e-12)
    assert obstacle_gap(flush, None, wall, none, ignore_touching=True) == np.inf
    crossing = np.array([[2.0, -1.0, 2.0, 1.0]])  # a wall through the box
    assert obstacle_gap(flush, None, crossing, none, ignore_touching=True) == 0.0
    inner = box_segments(2.0, 0.1, 0.1, 0.1)  # a small box inside the new one
    assert obstacle_gap(box_segments(2.0, 0.2, 0.4, 0.2), None, inner, none, True) == 0.0
    circ = np.array([[2.0, 2.0, 0.5]])
    assert obstacle_gap(box, None, np.zeros((0, 4)), circ) == pytest.approx(2.0 - 0.7 - 0.5)
    assert obstacle_gap(np.zeros((0, 4)), np.array([2.0, 1.0, 0.25]), wall, circ) == (
        pytest.approx(0.25)
    )
    rot = box_segments(1.0, 1.0, 0.5, 0.5, np.pi / 4)  # corner at distance 1 - 0.5√2
    assert obstacle_gap(rot, None, wall, none) == pytest.approx(1.0 - 0.5 * np.sqrt(2))
