"""Hand-made worlds for the simulator tests (independent of the generators)."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.worlds.world import World


def make_box_world(w: float = 10.0, h: float = 8.0, circles=()) -> World:
    segs = np.array([[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]], float)
    return World("custom", -1, "test", (0, 0, w, h), segs, np.array(circles, float).reshape(-1, 3))


def make_soup_world(seed: int, n_seg: int = 60, n_cir: int = 15) -> World:
    """A closed 12 x 9 m box with random segments and circles inside."""
    rng = np.random.default_rng(seed)
    w, h = 12.0, 9.0
    segs = [[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]]
    for _ in range(n_seg):
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        a, ln = rng.uniform(0, 2 * np.pi), rng.uniform(0.1, 4.0)
        segs.append([x, y, np.clip(x + ln * np.cos(a), 0, w), np.clip(y + ln * np.sin(a), 0, h)])
    cir = np.c_[rng.uniform(1, w - 1, n_cir), rng.uniform(1, h - 1, n_cir),
                rng.uniform(0.05, 0.6, n_cir)]
    return World("custom", -1, "test", (0, 0, w, h), np.array(segs), cir)


def sample_free_poses(world: World, n: int, seed: int, margin: float = 0.11) -> np.ndarray:
    """n random poses whose centre is at least `margin` from all geometry."""
    from navdata.sim.lidar import cast_scans

    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.bounds
    out = np.empty((0, 3))
    while len(out) < n:
        p = np.c_[rng.uniform(x0, x1, 4 * n), rng.uniform(y0, y1, 4 * n),
                  rng.uniform(-np.pi, np.pi, 4 * n)]
        _, clear = cast_scans([world], p, 8, 0.1, 6.5)
        out = np.concatenate([out, p[clear > margin]])
    return out[:n]


# Fixtures hand out the factories (a conftest module cannot be imported by name safely:
# other test areas have their own conftest.py).


@pytest.fixture
def box_world():
    return make_box_world


@pytest.fixture
def soup_world():
    return make_soup_world


@pytest.fixture
def free_poses():
    return sample_free_poses
