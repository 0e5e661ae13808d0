"""The fast lidar against the brute-force reference, and its noise model."""

from __future__ import annotations

import numpy as np
import pytest

from navdata.sim.config import LidarConfig, SimConfig
from navdata.sim.core import BatchSim
from navdata.sim.lidar import cast_scans, scan_reference


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_soup_matches_reference_every_beam(seed, soup_world, free_poses):
    world = soup_world(seed)
    poses = free_poses(world, 300, seed)
    fast, _ = cast_scans([world], poses, 360, 0.1, 6.5)
    ref = scan_reference(world, poses, 360, 0.1, 6.5)
    assert np.abs(fast - ref).max() <= 0.01


def test_odd_beam_counts_and_ranges(soup_world, free_poses):
    world = soup_world(7)
    poses = free_poses(world, 100, 7)
    for beams, rmin, rmax in [(7, 0.1, 6.5), (1000, 0.3, 2.0), (64, 0.05, 30.0)]:
        fast, _ = cast_scans([world], poses, beams, rmin, rmax)
        ref = scan_reference(world, poses, beams, rmin, rmax)
        assert np.abs(fast - ref).max() <= 0.01
        assert fast.min() >= rmin and fast.max() <= rmax


def test_box_closed_form(box_world):
    world = box_world(10, 8)
    pose = np.array([[3.0, 2.0, 0.0]])
    scan, clear = cast_scans([world], pose, 4, 0.1, 20.0)
    # beams at 0, 90, 180, 270 degrees: walls at x=10, y=8, x=0, y=0
    np.testing.assert_allclose(scan[0], [7.0, 6.0, 3.0, 2.0], atol=1e-12)
    assert clear[0] == pytest.approx(2.0)
    scan, _ = cast_scans([world], np.array([[3.0, 2.0, np.pi / 2]]), 4, 0.1, 20.0)
    np.testing.assert_allclose(scan[0], [6.0, 3.0, 2.0, 7.0], atol=1e-12)


def test_no_hit_reads_range_max_and_near_hit_range_min(box_world):
    world = box_world(100, 100, circles=[[50.0, 50.15, 0.1]])
    scan, _ = cast_scans([world], np.array([[50.0, 50.0, 0.0]]), 360, 0.1, 6.5)
    assert scan[0, 0] == 6.5  # open space ahead
    assert scan[0, 90] == pytest.approx(0.1)  # the disc's surface is 0.05 m away: clipped up


def test_circle_closed_form(box_world):
    world = box_world(100, 100, circles=[[53.0, 50.0, 0.5]])
    scan, _ = cast_scans([world], np.array([[50.0, 50.0, 0.0]]), 360, 0.1, 6.5)
    assert scan[0, 0] == pytest.approx(2.5)
    ang = np.deg2rad(5.0)
    proj, perp = 3 * np.cos(ang), 3 * np.sin(ang)
    assert scan[0, 5] == pytest.approx(proj - np.sqrt(0.25 - perp**2))
    assert scan[0, 10] == 6.5  # sin(10°)·3 = 0.52 > 0.5: misses


def test_batch_of_different_worlds(soup_world, free_poses):
    worlds = [soup_world(s) for s in range(5)]
    poses = np.concatenate([free_poses(w, 20, s) for s, w in enumerate(worlds)])
    per_pose = [w for w in worlds for _ in range(20)]
    fast, _ = cast_scans(per_pose, poses, 360, 0.1, 6.5)
    for s, w in enumerate(worlds):
        ref = scan_reference(w, poses[20 * s : 20 * s + 20], 360, 0.1, 6.5)
        assert np.abs(fast[20 * s : 20 * s + 20] - ref).max() <= 0.01


def _noisy_sim(n, noise=0.05, dropout=0.1):
    return BatchSim(n, SimConfig(lidar=LidarConfig(noise_std=noise, dropout=dropout)))


def test_noise_deterministic_per_seed_and_independent_of_batch(box_world):
    world = box_world()
    starts = np.array([[2.0, 2.0, 0.3], [5.0, 4.0, 1.0], [7.0, 3.0, -2.0]])
    goals = np.array([[8.0, 6.0]] * 3)
    seeds = [11, 22, 33]
    big = _noisy_sim(3)
    obs = big.reset([0, 1, 2], world, starts, goals, seeds=seeds)
    one = _noisy_sim(1)
    obs1 = one.reset([0], world, starts[1:2], goals[1:2], seeds=[22])
    np.testing.assert_array_equal(obs["scan"][1], obs1["scan"][0])
    a = np.array([[0.2, 0.1]] * 3, np.float32)
    np.testing.assert_array_equal(big.step(a).obs["scan"][1], one.step(a[:1]).obs["scan"][0])
    again = _noisy_sim(3)
    np.testing.assert_array_equal(again.reset([0, 1, 2], world, starts, goals, seeds=seeds)["scan"],
                                  obs["scan"])


def test_noise_statistics_and_dropout(box_world):
    world = box_world(100, 100)
    sim = _noisy_sim(1, noise=0.02, dropout=0.25)
    exact, _ = cast_scans([world], np.array([[50.0, 97.0, 0.0]]), 360, 0.1, 6.5)
    obs = sim.reset([0], world, np.array([[50.0, 97.0, 0.0]]), np.array([[50.0, 50.0]]), seeds=[1])
    scan = obs["scan"][0].astype(np.float64)
    hit = exact[0] < 6.0  # beams that see the wall at y = 100
    dropped = hit & (scan == 6.5)
    assert 0.1 < dropped.sum() / hit.sum() < 0.4
    err = (scan - exact[0])[hit & ~dropped]
    assert abs(err.mean()) < 0.01 and 0.01 < err.std() < 0.03


@pytest.mark.parametrize("family", ["corridor", "house", "office", "maze"])
def test_every_family_matches_reference_every_beam(family, free_poses):
    from navdata.worlds import generate

    for seed in (0, 1):
        world = generate(family, seed)
        poses = free_poses(world, 150, seed)
        fast, _ = cast_scans([world], poses, 360, 0.1, 6.5)
        ref = scan_reference(world, poses, 360, 0.1, 6.5)
        assert np.abs(fast - ref).max() <= 0.01, (family, seed)


def test_fast_atan2_within_its_error_bound():
    from navdata.sim.lidar import _ATAN_ERR, fast_atan2

    ang = np.linspace(-np.pi, np.pi, 20001)
    for r in (1e-6, 1.0, 1e6):
        err = max(abs(fast_atan2(r * np.sin(a), r * np.cos(a)) - np.arctan2(np.sin(a), np.cos(a)))
                  for a in ang)
        assert err <= _ATAN_ERR / 2  # the sweep widens beam intervals by 2 x _ATAN_ERR
    assert fast_atan2(0.0, 0.0) == 0.0 and fast_atan2(0.0, -1.0) == pytest.approx(np.pi)


def test_rays_through_shared_corners_do_not_leak(box_world):
    world = box_world(10, 10)
    scan, _ = cast_scans([world], np.array([[5.0, 5.0, 0.0]]), 360, 0.1, 20.0)
    for k in (45, 135, 225, 315):  # each beam passes exactly through a corner
        assert scan[0, k] == pytest.approx(np.hypot(5, 5))
    # a robot turned so that beam 0 runs exactly along a wall's line, through its endpoint
    scan, _ = cast_scans([world], np.array([[5.0, 5.0, np.pi / 4]]), 8, 0.1, 20.0)
    np.testing.assert_allclose(scan[0, ::2], np.hypot(5, 5))


def _big_world():
    """A grid-born world well above the culling threshold: rooms, noisy walls, speckle,
    traced into segments (navdata.worlds.trace), plus discs inside the walls and free ones."""
    from navdata.worlds.trace import simplify_loops
    from navdata.worlds.world import World

    rng = np.random.default_rng(11)
    b = np.zeros((240, 300), bool)
    b[::40, :] = True
    b[:, ::50] = True
    b[(rng.random(b.shape) < 0.01)] = True
    for r in range(20, 240, 40):  # doors
        b[r - 3:r + 3, ::50] = False
    seg = simplify_loops(b) * 0.05
    cir = np.concatenate([
        np.stack([rng.uniform(0, 15, 40), np.full(40, 0.0), rng.uniform(0.05, 0.5, 40)], 1),
        np.stack([rng.uniform(0, 15, 20), rng.uniform(0, 12, 20), np.full(20, 0.08)], 1)])
    return World("custom", -1, "test", (-0.6, -0.6, 15.6, 12.6), seg, cir)


def test_culled_scan_is_bit_identical_to_every_item():
    from navdata.sim.lidar import CULL_MIN_ITEMS

    world = _big_world()
    assert len(world.segments) + len(world.circles) >= CULL_MIN_ITEMS
    rng = np.random.default_rng(3)
    poses = np.concatenate([rng.uniform([-1, -1.5], [16, 13], (400, 2)),
                            rng.uniform(-4, 4, (400, 1))], axis=1)  # anywhere, even outside
    for beams, rmin, rmax in [(360, 0.12, 6.5), (7, 0.1, 6.5), (36, 0.1, 2.0),
                              (1000, 0.05, 6.5), (100, 0.1, 30.0), (9, 0.1, 1.0)]:
        fast, cf = cast_scans([world], poses, beams, rmin, rmax, culled=True)
        ref, cr = cast_scans([world], poses, beams, rmin, rmax)
        np.testing.assert_array_equal(fast, ref)
        np.testing.assert_array_equal(cf, cr)
    assert np.abs(ref[:50] - scan_reference(world, poses[:50], 9, 0.1, 1.0)).max() <= 0.01


def test_culled_scan_from_grid_lines_and_corners_is_bit_identical():
    """Lidar poses exactly on acceleration-grid cell edges and corners (level with a cell's
    row or column: the silhouette-corner cases of the occlusion test), headings along the
    grid and along beams, and long walls next to short pieces (both sweep paths)."""
    from navdata.sim.geometry import GRID_CELL, compile_world
    from navdata.worlds.world import World

    world = _big_world()
    long_walls = np.array([[1.0, 3.0, 14.0, 3.0], [2.0, 1.0, 2.0, 11.0], [3.0, 10.5, 13.0, 4.5]])
    world = World("custom", -1, "test", world.bounds,
                  np.concatenate([world.segments, long_walls]), world.circles)
    ox, oy = compile_world(world).origin
    rng = np.random.default_rng(4)
    ix, iy = rng.integers(2, 30, 300), rng.integers(2, 26, 300)
    xy = np.stack([ox + ix * GRID_CELL, oy + iy * GRID_CELL], axis=1)
    xy[100:200, 0] += rng.uniform(0, GRID_CELL, 100)  # on a horizontal grid line only
    xy[200:, 1] += rng.uniform(0, GRID_CELL, 100)  # on a vertical grid line only
    th = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2, np.pi / 4, 2 * np.pi / 360 * 17], 300)
    poses = np.concatenate([xy, th[:, None]], axis=1)
    for beams in (360, 36, 7):
        fast, cf = cast_scans([world], poses, beams, 0.12, 6.5, culled=True)
        ref, cr = cast_scans([world], poses, beams, 0.12, 6.5)
        np.testing.assert_array_equal(fast, ref)
        np.testing.assert_array_equal(cf, cr)


def _jittered_world():
    """Rooms behind walls 3 px thick whose faces jitter by a pixel in runs (chains of short
    segments: the chord blockers of `navdata.sim.visibility`), speckle and discs."""
    from navdata.worlds.trace import simplify_loops
    from navdata.worlds.world import World

    rng = np.random.default_rng(21)
    b = np.zeros((260, 320), bool)
    for r in range(0, 260, 50):
        b[r:r + 3, :] = True
    for c in range(0, 320, 64):
        b[:, c:c + 3] = True
    for r in range(25, 260, 50):  # doors
        b[r - 9:r + 9, 64::128] = False
    edge = b & ~np.roll(b, 1, 0)
    run = np.repeat(rng.random(b.size // 6 + 1) < 0.3, 6)[: b.size].reshape(b.shape)
    b[np.roll(edge, -1, 0) & run] = True  # faces pushed out by a pixel in runs
    b[edge & np.roll(run, 2) & (rng.random(b.shape) < 0.5)] = False  # and in
    b[rng.random(b.shape) < 0.002] = True
    seg = simplify_loops(b) * 0.05
    cir = np.stack([rng.uniform(0, 16, 30), rng.uniform(0, 13, 30), np.full(30, 0.1)], 1)
    return World("custom", -1, "test", (-0.6, -0.6, 16.6, 13.6), seg, cir)


def _ring_order(cs, nx, ny, ix, iy, reach):
    """Non-empty cells within reach [m] of cell (ix, iy) (squares' gap), in the ring walk's
    order (an independent reading of `navdata.sim.visibility`'s rule)."""
    from navdata.sim.geometry import GRID_CELL

    out, n = [], int(np.ceil(reach / GRID_CELL)) + 1
    for ring in range(n + 1):
        for jx in range(max(ix - ring, 0), min(ix + ring, nx - 1) + 1):
            ys = range(iy - ring, iy + ring + 1) if abs(jx - ix) == ring else \
                (iy - ring, iy + ring) if ring else (iy,)
            for jy in ys:
                gap = np.hypot(max(abs(jx - ix) - 1, 0), max(abs(jy - iy) - 1, 0)) * GRID_CELL
                if 0 <= jy < ny and cs[jx * ny + jy + 1] > cs[jx * ny + jy] and \
                        gap <= reach + 1e-9:
                    out.append(jx * ny + jy)
    return out


def _all_cross(world, p, q):
    """Whether every segment p[i]-q[i] properly crosses some segment of the world."""
    s = world.segments
    a, b = s[None, :, :2], s[None, :, 2:]
    p, q = p[:, None], q[:, None]

    def orient(u, v, w):
        return np.sign((v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1])
                       - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))

    hit = (orient(p, q, a) * orient(p, q, b) < 0) & (orient(a, b, p) * orient(a, b, q) < 0)
    return bool(hit.any(axis=1).all())


@pytest.mark.parametrize("make", [_big_world, _jittered_world])
def test_visit_lists_follow_the_rings_and_drop_only_hidden_cells(make):
    from navdata.sim.geometry import GRID_CELL, compile_world
    from navdata.sim.visibility import _chords, successors, visit_lists

    world = make()
    cw = compile_world(world)
    nx, ny = cw.shape
    start, cells = visit_lists(cw, 6.5)
    assert start.shape == (nx * ny + 1,) and cells.dtype == np.int32
    rng = np.random.default_rng(0)
    dropped_total = 0
    for r in rng.choice(nx * ny, 40, replace=False):
        ix, iy = divmod(int(r), ny)
        full = _ring_order(cw.cell_start, nx, ny, ix, iy, 6.5)
        got = cells[start[r]:start[r + 1]].tolist()
        it = iter(full)
        assert all(c in it for c in got)  # an ordered subsequence of the ring walk
        for c in sorted(set(full) - set(got))[:6]:
            cx, cy = divmod(c, ny)
            assert max(abs(cx - ix), abs(cy - iy)) >= 2
            o = cw.origin
            p = o + (np.array([ix, iy]) + rng.uniform(0, 1, (200, 2))) * GRID_CELL
            q = o + (np.array([cx, cy]) + rng.uniform(0, 1, (200, 2))) * GRID_CELL
            p[:4] = o + (np.array([ix, iy]) + [[0, 0], [1, 0], [0, 1], [1, 1]]) * GRID_CELL
            q[:4] = o + (np.array([cx, cy]) + [[1, 1], [0, 1], [1, 0], [0, 0]]) * GRID_CELL
            assert _all_cross(world, p, q)
            dropped_total += 1
    assert dropped_total > 20
    if make is _jittered_world:  # chords of >= 1 m across the faces' jitter are blockers
        ch = _chords(cw.segments, successors(cw.segments), 0.1, 64)[len(cw.segments):]
        long = np.hypot(ch[:, 2] - ch[:, 0], ch[:, 3] - ch[:, 1]) >= 1.0
        assert (long & (ch[:, 4] >= 0.04)).sum() > 20 and ch[:, 4].max() <= 0.1


def test_scans_with_visit_lists_are_bit_identical_on_cell_edges_and_corners():
    """The jittered rooms (chord blockers), lidar poses anywhere, on grid lines and corners
    and near the walls, at 360, 36 and 7 beams: the culled scan with the visit lists, the
    ring walk without them and the loop over every item agree to the bit."""
    from navdata.sim.geometry import GRID_CELL, compile_world
    from navdata.sim.lidar import beam_table, scan_batch_culled_serial
    from navdata.sim.pack import WorldPack

    world = _jittered_world()
    ox, oy = compile_world(world).origin
    rng = np.random.default_rng(5)
    xy = rng.uniform([-1, -1], [17.5, 14.5], (600, 2))
    ix, iy = rng.integers(1, 33, 300), rng.integers(1, 27, 300)
    xy[:300] = np.stack([ox + ix * GRID_CELL, oy + iy * GRID_CELL], axis=1)
    xy[100:200, 0] += rng.uniform(0, GRID_CELL, 100)
    xy[200:300, 1] += rng.uniform(0, GRID_CELL, 100)
    xy[300:400, 1] = rng.choice(np.arange(0, 260, 50), 100) * 0.05 + rng.choice(
        [-0.11, -0.05, 0.2, 0.25], 100)  # beside the horizontal walls
    th = rng.choice([0.0, np.pi / 2, np.pi, np.pi / 4, 2 * np.pi / 360 * 17, 1.0], 600)
    poses = np.ascontiguousarray(np.concatenate([xy, th[:, None]], axis=1))
    listed, plain = WorldPack(6.5), WorldPack()
    slots = np.zeros(len(poses), np.int64)
    listed.acquire(world), plain.acquire(world)
    assert listed.vis_cells.size > 0 and plain.vis_cells.size == 0
    for beams in (360, 36, 7):
        ref, cr = cast_scans([world], poses, beams, 0.12, 6.5)
        for pack in (listed, plain):
            out, clear = np.empty((len(poses), beams)), np.empty(len(poses))
            scan_batch_culled_serial(*pack.arrays(), *pack.vis_arrays(), slots, poses,
                                      beam_table(beams), 0.12, 6.5, out, clear)
            np.testing.assert_array_equal(out, ref)
            np.testing.assert_array_equal(clear, cr)
    # a range beyond the lists' falls back to the ring walk, still exact
    out, clear = np.empty((len(poses), 36)), np.empty(len(poses))
    scan_batch_culled_serial(*listed.arrays(), *listed.vis_arrays(), slots, poses,
                              beam_table(36), 0.12, 9.0, out, clear)
    np.testing.assert_array_equal(out, cast_scans([world], poses, 36, 0.12, 9.0)[0])


def test_pack_with_visit_lists_compacts_and_falls_back_when_too_large(monkeypatch):
    """Visit lists survive `WorldPack.compact` (their offsets move with the slots), and a
    world whose lists would exceed VIS_MAX_ENTRIES gets none (ring walk, same scans)."""
    from collections import OrderedDict

    from navdata.sim import geometry, visibility
    from navdata.sim import pack as packing
    from navdata.sim.lidar import beam_table, scan_batch_culled_serial

    big, jit = _big_world(), _jittered_world()
    rng = np.random.default_rng(8)
    poses = np.concatenate([rng.uniform([0, 0], [15, 12], (60, 2)),
                            rng.uniform(-3, 3, (60, 1))], axis=1)
    ref, cref = cast_scans([jit], poses, 36, 0.1, 6.5)

    def scan(pack, slot):
        out, clear = np.empty((60, 36)), np.empty(60)
        scan_batch_culled_serial(*pack.arrays(), *pack.vis_arrays(),
                                  np.full(60, slot, np.int64), poses, beam_table(36), 0.1, 6.5,
                                  out, clear)
        return out, clear

    monkeypatch.setattr(packing, "COMPACT_MIN_ROWS", 10)
    pack = packing.WorldPack(6.5)
    a, b = pack.acquire(big), pack.acquire(jit)
    assert pack._meta[b][geometry.M_VIS_OFF] > 0  # the second world's lists sit after the first's
    pack.release(a)
    assert pack.needs_compaction()
    slot = int(pack.compact()[b])
    assert slot == 0 and pack._meta[0][geometry.M_VIS_OFF] == 0
    np.testing.assert_array_equal(scan(pack, slot)[0], ref)
    np.testing.assert_array_equal(scan(pack, slot)[1], cref)

    monkeypatch.setattr(visibility, "_CACHE", OrderedDict())
    monkeypatch.setattr(visibility, "VIS_MAX_ENTRIES", 1000)
    small = packing.WorldPack(6.5)
    slot = small.acquire(jit)
    assert small._meta[slot][geometry.M_VIS_OFF] == -1 and small.vis_cells.size == 0
    np.testing.assert_array_equal(scan(small, slot)[0], ref)
