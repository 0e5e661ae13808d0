"""sample_tasks guarantees (checked independently of the sampler) and exact_clearance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from navdata.worlds import FAMILIES, Tasks, World, exact_clearance, generate, sample_tasks


def _brute_clearance(world: World, xy: np.ndarray) -> np.ndarray:
    """Distance to geometry by dense sampling of every segment and circle boundary."""
    pts = []
    for x0, y0, x1, y1 in world.segments:
        n = max(2, int(np.hypot(x1 - x0, y1 - y0) / 0.002) + 1)
        t = np.linspace(0, 1, n)
        pts.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
    for x, y, r in world.circles:
        a = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
        pts.append(np.column_stack([x + r * np.cos(a), y + r * np.sin(a)]))
    p = np.concatenate(pts)
    d = np.sqrt(((xy[:, None, :] - p[None]) ** 2).sum(-1)).min(1)
    inside = np.zeros(len(xy), bool)
    for x, y, r in world.circles:
        inside |= np.hypot(xy[:, 0] - x, xy[:, 1] - y) < r
    return np.where(inside, 0.0, d)


def _box_room(w=6.0, h=4.0, circles=()):
    s = [[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]]
    return World("custom", -1, "test/1", (0, 0, w, h), np.array(s, float),
                 np.array(circles, float).reshape(-1, 3))


def test_exact_clearance_matches_dense_sampling():
    w = generate("house", 2)
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(0, w.size[0], 60), rng.uniform(0, w.size[1], 60)])
    np.testing.assert_allclose(exact_clearance(w, xy), _brute_clearance(w, xy), atol=2e-3)
    room = _box_room(circles=[[3.0, 2.0, 0.5]])
    np.testing.assert_allclose(exact_clearance(room, np.array([[3.0, 2.0], [1.0, 2.0]])),
                               [0.0, 1.0])
    empty = World("custom", -1, "t", (0, 0, 1, 1), np.zeros((0, 4)), np.zeros((0, 3)))
    assert np.isinf(exact_clearance(empty, np.array([[0.5, 0.5]]))).all()


@pytest.mark.parametrize("family", FAMILIES)
def test_sample_tasks_guarantees(family):
    w = generate(family, 1_000_005)
    clearance, sep, radius = 0.3, 2.0, 0.105
    t = sample_tasks(w, 40, 9, robot_radius=radius, clearance=clearance, min_separation=sep)
    assert isinstance(t, Tasks) and len(t) == 40
    assert t.starts.shape == (40, 3) and t.goals.shape == (40, 2)
    assert repr(t) == "Tasks(starts=(40, 3), goals=(40, 2))"
    # clearance against the exact geometry (independent dense-sampling check)
    assert (_brute_clearance(w, t.starts[:, :2]) >= clearance - 2e-3).all()
    assert (_brute_clearance(w, t.goals) >= clearance - 2e-3).all()
    assert (np.hypot(*(t.starts[:, :2] - t.goals).T) >= sep).all()
    th = t.starts[:, 2]
    assert (th > -np.pi).all() and (th <= np.pi).all() and th.std() > 1.0
    # reachability: scipy EDT + label on a finer grid, robot radius plus a margin
    fine = 0.04
    xmin, ymin, xmax, ymax = w.bounds
    h, wd = int(np.ceil((ymax - ymin) / fine)), int(np.ceil((xmax - xmin) / fine))
    ys, xs = np.mgrid[0:h, 0:wd]
    centres = np.column_stack([xmin + (xs.ravel() + 0.5) * fine, ymin + (ys.ravel() + 0.5) * fine])
    free = (exact_clearance(w, centres) > radius).reshape(xs.shape)
    lab, _ = ndimage.label(free)
    cs = ((t.starts[:, :2] - (xmin, ymin)) // fine).astype(int)
    cg = ((t.goals - (xmin, ymin)) // fine).astype(int)
    ls, lg = lab[cs[:, 1], cs[:, 0]], lab[cg[:, 1], cg[:, 0]]
    assert (ls > 0).all() and (ls == lg).all()


def test_sample_tasks_deterministic_and_seeded():
    w = generate("office", 4)
    a, b = sample_tasks(w, 10, 5), sample_tasks(w, 10, 5)
    assert a.starts.tobytes() == b.starts.tobytes() and a.goals.tobytes() == b.goals.tobytes()
    c = sample_tasks(w, 10, 6)
    assert not np.array_equal(a.starts, c.starts)
    assert not a.starts.flags.writeable


def test_sample_tasks_never_uses_cut_off_pockets():
    # Two rooms without a door: the larger one is the sampling region.
    s = [[0, 0, 9, 0], [9, 0, 9, 4], [9, 4, 0, 4], [0, 4, 0, 0], [3, 0, 3, 4]]
    w = World("custom", -1, "t", (0, 0, 9, 4), np.array(s, float), np.zeros((0, 3)))
    t = sample_tasks(w, 30, 0)
    assert (t.starts[:, 0] > 3).all() and (t.goals[:, 0] > 3).all()


def test_sample_tasks_bad_input():
    w = _box_room()
    with pytest.raises(ValueError, match="n must be a positive integer"):
        sample_tasks(w, 0, 0)
    with pytest.raises(ValueError, match="seed"):
        sample_tasks(w, 1, -2)
    with pytest.raises(ValueError, match="seed"):
        sample_tasks(w, 1, 1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="clearance"):
        sample_tasks(w, 1, 0, clearance=-1.0)
    with pytest.raises(ValueError, match="robot_radius"):
        sample_tasks(w, 1, 0, robot_radius=float("nan"))
    with pytest.raises(ValueError, match="max_rounds"):
        sample_tasks(w, 1, 0, max_rounds=0)
    with pytest.raises(ValueError, match="resolution"):
        sample_tasks(w, 1, 0, resolution=0.0)


def test_sample_tasks_impossible_constraints_fail_fast():
    tiny = _box_room(0.3, 0.3)
    with pytest.raises(ValueError, match="no free space"):
        sample_tasks(tiny, 1, 0)
    with pytest.raises(ValueError, match="found only 0 of 3 tasks"):
        sample_tasks(_box_room(), 3, 0, min_separation=50.0, max_rounds=5)
    with pytest.raises(ValueError, match="found only"):
        sample_tasks(_box_room(), 3, 0, clearance=2.5, max_rounds=5)
