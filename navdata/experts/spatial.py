"""Exact clearance queries through the simulator's acceleration grid (same values, fewer items).

`navdata.experts.geometry` measures every query against every segment and circle of
the world, which is fine for a generated house (about a hundred items) and far too
slow for an imported building (thousands of segments, a million planning cells).
These kernels give **bit-identical** results: each candidate item's distance is
computed by the very same function, and the minimum of a set of floats does not
depend on the order or on repeats, so visiting only the items that can be nearest
changes nothing but the time.

* `points_clearance_fast`: exact nearest distance by rings of grid cells around the
  point, stopping once the nearest item found is closer than anything outside the
  rings can be (or, given a `cap`, once everything unvisited is at least cap away).
* `segments_clearance_capped`: exact when below `cap`, otherwise some value >= cap,
  which is all that comparisons against a threshold <= cap need.

Worlds with few items use the plain kernels (faster there, and the same numbers).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navdata.experts.geometry import (
    point_segment_dist,
    points_clearance_kernel,
    seg_seg_dist,
    segments_clearance_kernel,
)
from navdata.sim.geometry import GRID_CELL, compile_world
from navdata.worlds.world import World

GRID_MIN_ITEMS = 512
"""Worlds with fewer segments + circles are measured against every item."""


@njit(cache=True, inline="always")
def _item_dist_point(seg, cir, k, px, py):  # type: ignore[no-untyped-def]
    n = seg.shape[0]
    if k < n:
        return point_segment_dist(px, py, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3])
    c = k - n
    return math.hypot(px - cir[c, 0], py - cir[c, 1]) - cir[c, 2]


@njit(cache=True)
def _nearest(px, py, seg, cir, cs, items, ox, oy, nx, ny, cap):  # type: ignore[no-untyped-def]
    """Nearest item distance from (px, py) by rings of grid cells (exact; or `cap` once
    everything unvisited is at least cap away)."""
    cx = min(max(int(math.floor((px - ox) / GRID_CELL)), 0), nx - 1)
    cy = min(max(int(math.floor((py - oy) / GRID_CELL)), 0), ny - 1)
    best = np.inf
    ring = 0
    while True:
        for ix in range(max(cx - ring, 0), min(cx + ring, nx - 1) + 1):
            edge = ix == cx - ring or ix == cx + ring
            step = 1 if (edge or ring == 0) else 2 * ring
            iy = cy - ring
            while iy <= cy + ring:
                if 0 <= iy < ny:
                    cell = ix * ny + iy
                    for j in range(cs[cell], cs[cell + 1]):
                        d = _item_dist_point(seg, cir, items[j], px, py)
                        if d < best:
                            best = d
                iy += step
        # anything not yet visited lies outside the block of rings 0..ring
        lo_x, hi_x = ox + (cx - ring) * GRID_CELL, ox + (cx + ring + 1) * GRID_CELL
        lo_y, hi_y = oy + (cy - ring) * GRID_CELL, oy + (cy + ring + 1) * GRID_CELL
        bound = min(px - lo_x, hi_x - px, py - lo_y, hi_y - py)
        whole = cx - ring <= 0 and cy - ring <= 0 and cx + ring >= nx - 1 and \
            cy + ring >= ny - 1
        if best <= bound or whole:
            return best
        if bound >= cap:  # nearest item is >= cap away: that is all the caller needs
            return cap
        ring += 1


@njit(cache=True)
def _points_kernel(points, seg, cir, bounds, cs, items, ox, oy, nx, ny, cap):  # type: ignore[no-untyped-def]
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        if px < bounds[0] or py < bounds[1] or px > bounds[2] or py > bounds[3]:
            out[i] = -1.0
            continue
        out[i] = _nearest(px, py, seg, cir, cs, items, ox, oy, nx, ny, cap)
    return out


LATTICE_BLOCK = 10
"""Lattice points per block side in `lattice_clearance` (0.5 m at 0.05 m)."""


@njit(cache=True)
def _block_candidates(qx, qy, reach, seg, cir, cs, items, ox, oy, nx, ny, stamp, tag,
                      cand):  # type: ignore[no-untyped-def]
    """Items within `reach` of (qx, qy) (each once, via stamp == tag) into cand; count."""
    m = 0
    ix0 = max(int(math.floor((qx - reach - ox) / GRID_CELL)), 0)
    ix1 = min(int(math.floor((qx + reach - ox) / GRID_CELL)), nx - 1)
    iy0 = max(int(math.floor((qy - reach - oy) / GRID_CELL)), 0)
    iy1 = min(int(math.floor((qy + reach - oy) / GRID_CELL)), ny - 1)
    for ix in range(ix0, ix1 + 1):
        for iy in range(iy0, iy1 + 1):
            cell = ix * ny + iy
            for j in range(cs[cell], cs[cell + 1]):
                k = items[j]
                if stamp[k] == tag:
                    continue
                stamp[k] = tag
                if _item_dist_point(seg, cir, k, qx, qy) <= reach:
                    cand[m] = k
                    m += 1
    return m


@njit(cache=True)
def _lattice_kernel(x0, y0, res, h, w, seg, cir, bounds, cs, items, ox, oy, nx, ny, cap):  # type: ignore[no-untyped-def]
    out = np.empty((h, w))
    n_items = seg.shape[0] + cir.shape[0]
    stamp = np.full(n_items, -1, np.int64)
    cand = np.empty(n_items, np.int64)
    xs = x0 + (np.arange(w) + 0.5) * res  # the very coordinates planning_grid uses
    ys = y0 + (np.arange(h) + 0.5) * res
    tag = 0
    for r0 in range(0, h, LATTICE_BLOCK):
        r1 = min(r0 + LATTICE_BLOCK, h)
        for c0 in range(0, w, LATTICE_BLOCK):
            c1 = min(c0 + LATTICE_BLOCK, w)
            # the block's points lie within `half` of its centre q (triangle inequality:
            # every point's nearest item is within d(q) + half of q, and any item nearer
            # than cap to a point lies within cap + half of q)
            qx, qy = 0.5 * (xs[c0] + xs[c1 - 1]), 0.5 * (ys[r0] + ys[r1 - 1])
            half = 0.5 * math.hypot(xs[c1 - 1] - xs[c0], ys[r1 - 1] - ys[r0]) + 1e-9
            dq = _nearest(qx, qy, seg, cir, cs, items, ox, oy, nx, ny, cap + 2.0 * half)
            reach = min(min(dq + half, cap) + half + 1e-9, 1e12)  # finite: cells by index
            m = _block_candidates(qx, qy, reach, seg, cir, cs, items, ox, oy, nx, ny, stamp,
                                  tag, cand)
            tag += 1
            for r in range(r0, r1):
                py = ys[r]
                for c in range(c0, c1):
                    px = xs[c]
                    if px < bounds[0] or py < bounds[1] or px > bounds[2] or py > bounds[3]:
                        out[r, c] = -1.0
                        continue
                    best = np.inf
                    for i in range(m):
                        d = _item_dist_point(seg, cir, cand[i], px, py)
                        if d < best:
                            best = d
                    out[r, c] = best if best < cap else cap
    return out


@njit(cache=True)
def _segments_kernel(segs, seg, cir, bounds, cs, items, ox, oy, nx, ny, cap):  # type: ignore[no-untyped-def]
    out = np.empty(segs.shape[0])
    n_seg = seg.shape[0]
    reach = cap + GRID_CELL * 0.7071067811865476 + 1e-9
    for i in range(segs.shape[0]):
        ax, ay, bx, by = segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3]
        if min(ax, bx) < bounds[0] or min(ay, by) < bounds[1] or max(ax, bx) > bounds[2] or \
                max(ay, by) > bounds[3]:
            out[i] = -1.0
            continue
        ix0 = max(int(math.floor((min(ax, bx) - cap - ox) / GRID_CELL)), 0)
        ix1 = min(int(math.floor((max(ax, bx) + cap - ox) / GRID_CELL)), nx - 1)
        iy0 = max(int(math.floor((min(ay, by) - cap - oy) / GRID_CELL)), 0)
        iy1 = min(int(math.floor((max(ay, by) + cap - oy) / GRID_CELL)), ny - 1)
        best = np.inf
        for ix in range(ix0, ix1 + 1):
            for iy in range(iy0, iy1 + 1):
                ccx = ox + (ix + 0.5) * GRID_CELL
                ccy = oy + (iy + 0.5) * GRID_CELL
                if point_segment_dist(ccx, ccy, ax, ay, bx, by) > reach:
                    continue  # no point of this cell is within cap of the query
                cell = ix * ny + iy
                for j in range(cs[cell], cs[cell + 1]):
                    k = items[j]
                    if k < n_seg:
                        d = seg_seg_dist(ax, ay, bx, by, seg[k, 0], seg[k, 1], seg[k, 2],
                                          seg[k, 3])
                    else:
                        c = k - n_seg
                        d = point_segment_dist(cir[c, 0], cir[c, 1], ax, ay, bx, by) - cir[c, 2]
                    if d < best:
                        best = d
        out[i] = best
    return out


def _grid_args(world: World) -> tuple:
    cw = compile_world(world)
    return (cw.cell_start, cw.items, float(cw.origin[0]), float(cw.origin[1]), cw.shape[0],
            cw.shape[1])


def _few(world: World) -> bool:
    return len(world.segments) + len(world.circles) < GRID_MIN_ITEMS


def points_clearance_fast(world: World, points: np.ndarray, cap: float = math.inf
                          ) -> np.ndarray:
    """Exactly `navdata.experts.geometry.points_clearance` (P,) [m] of (P, 2) points [m]
    (-1 outside the bounds), searching only the grid cells that can hold the nearest item;
    on the grid path a clearance >= `cap` [m] may be reported as `cap` itself."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    bounds = np.asarray(world.bounds)
    if _few(world):
        return points_clearance_kernel(pts, world.segments, world.circles, bounds)
    return _points_kernel(pts, world.segments, world.circles, bounds, *_grid_args(world),
                          float(cap))


def lattice_clearance(world: World, origin: tuple[float, float], resolution: float, h: int,
                      w: int, cap: float = math.inf) -> np.ndarray:
    """`points_clearance_fast` (H, W) [m] of the lattice of cell centres x = origin[0] +
    (col + 0.5)·resolution, y = origin[1] + (row + 0.5)·resolution (the planning grid's),
    -1 outside the bounds. Worlds with many items are measured block by block
    (LATTICE_BLOCK² points against the items that can be nearest to any of them): equal
    to the nearest-item distance where that is < `cap` [m], `cap` itself elsewhere."""
    if _few(world):
        x = origin[0] + (np.arange(w) + 0.5) * resolution
        y = origin[1] + (np.arange(h) + 0.5) * resolution
        pts = np.stack([np.tile(x, h), np.repeat(y, w)], axis=1)
        return points_clearance_fast(world, pts, cap).reshape(h, w)
    return _lattice_kernel(float(origin[0]), float(origin[1]), float(resolution), int(h), int(w),
                           world.segments, world.circles, np.asarray(world.bounds),
                           *_grid_args(world), float(cap))


def segments_clearance_capped(world: World, segs: np.ndarray, cap: float) -> np.ndarray:
    """Clearance (Q,) [m] of (Q, 4) query segments [m] (-1 if one leaves the bounds):
    equal to `navdata.experts.geometry.segments_clearance` where that is < `cap` [m],
    otherwise some value >= cap (so ``value >= need`` and ``min(value, cap)`` agree with
    the exact clearance for any need <= cap)."""
    s = np.ascontiguousarray(np.asarray(segs, dtype=np.float64).reshape(-1, 4))
    bounds = np.asarray(world.bounds)
    if _few(world):
        return segments_clearance_kernel(s, world.segments, world.circles, bounds)
    return _segments_kernel(s, world.segments, world.circles, bounds, *_grid_args(world),
                            float(cap))
