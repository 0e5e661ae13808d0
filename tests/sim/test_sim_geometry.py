"""Compiled worlds: the acceleration grid finds every item near a point; packs compact."""

from __future__ import annotations

import numpy as np
import pytest

import navdata.sim.geometry as geo
import navdata.sim.pack as packing
from navdata.sim.config import SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.lidar import scan_reference
from navdata.sim.pack import WorldPack


def _brute_distance(world, p):
    seg = world.segments
    e = seg[:, 2:] - seg[:, :2]
    t = np.clip(((p - seg[:, :2]) * e).sum(1) / (e * e).sum(1), 0, 1)
    d_seg = np.hypot(*(p - (seg[:, :2] + t[:, None] * e)).T)
    d_cir = np.hypot(*(p - world.circles[:, :2]).T) - world.circles[:, 2]
    return min(d_seg.min(), d_cir.min() if len(d_cir) else np.inf)


@pytest.mark.parametrize("seed", [0, 1])
def test_grid_query_is_exact_within_reach(soup_world, seed):
    world = soup_world(seed, n_seg=80, n_cir=20)
    pack = WorldPack()
    slot = pack.acquire(world)
    seg, cir, cs, items, meta, origin = pack.arrays()
    rng = np.random.default_rng(seed)
    checked = 0
    for p in rng.uniform([-0.5, -0.5], [12.5, 9.5], (3000, 2)):
        for reach in (0.105, 0.3, 0.7):
            got = geo.grid_min_distance(seg, cir, cs, items, meta[slot], origin[slot, 0],
                                        origin[slot, 1], p[0], p[1], reach)
            exact = _brute_distance(world, p)
            if exact <= reach:
                assert got == pytest.approx(exact, abs=1e-12)
                checked += 1
            else:
                assert got > reach or got == pytest.approx(exact)
    assert checked > 500


def test_compiled_world_cached_by_content_hash(soup_world):
    a, b = soup_world(3), soup_world(3)
    assert a is not b and geo.compile_world(a) is geo.compile_world(b)


def test_pack_compaction_keeps_scans_exact(soup_world, free_poses, monkeypatch):
    monkeypatch.setattr(packing, "COMPACT_MIN_ROWS", 2000)
    sim = BatchSim(2, SimConfig(max_steps=2))
    worlds = [soup_world(100 + k, n_seg=20, n_cir=5) for k in range(30)]
    poses = [free_poses(w, 2, k) for k, w in enumerate(worlds)]
    for k, w in enumerate(worlds):
        obs = sim.reset([0, 1], [w, worlds[0]], np.stack([poses[k][0], poses[0][1]]),
                        np.zeros((2, 2)) + 5.0)
        ref = scan_reference(w, poses[k][:1], 360, 0.1, 6.5)
        np.testing.assert_allclose(obs["scan"][0], ref[0], atol=0.01)
        out = sim.step(np.zeros((2, 2)))
        ref1 = scan_reference(worlds[0], out.pose[1:], 360, 0.1, 6.5)
        np.testing.assert_allclose(out.obs["scan"][1], ref1[0], atol=0.01)
    assert sim._pack.n_slots < 30  # dead worlds were dropped
