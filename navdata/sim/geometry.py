"""Worlds compiled into flat arrays for fast batched queries.

A `CompiledWorld` holds a world's segments (S, 4) and circles (C, 3) plus a uniform
acceleration grid over its bounds (cell size `GRID_CELL` [m]): for every cell, a CSR
list of the ids of the items that touch it (ids `< S` are segments, ids `>= S` are
circle `id - S`). An item is listed in every cell whose square it may touch (a
conservative test), so "every item within distance r of a point" is found by scanning
the cells that overlap the point's r-box.

`navdata.sim.pack.WorldPack` packs many compiled worlds into one set of flat arrays with
per-world offsets, laid out as the `M_*` columns here say. Worlds are compiled once per
content hash (`compile_world` caches them).
"""

from __future__ import annotations

import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numba
import numpy as np

from navdata.worlds.world import World


def drop_stale_numba_cache(module_file: str, *deps: str) -> None:
    """Delete `module_file`'s numba cache index if a module its kernels inline changed later.

    numba invalidates a cached kernel only when its own source file changes, not when a
    function it calls from another module does, so an edit to lidar.py would otherwise
    leave core.py's cached step kernel running the old lidar. Called at import, before
    any kernel is dispatched; a no-op for installed packages and NUMBA_CACHE_DIR caches.
    """
    here = os.path.dirname(os.path.abspath(module_file))
    stem = os.path.splitext(os.path.basename(module_file))[0]
    try:
        newest = max(os.path.getmtime(os.path.join(here, d)) for d in deps)
        cache = os.path.join(here, "__pycache__")
        for name in os.listdir(cache):
            path = os.path.join(cache, name)
            if name.startswith(stem + ".") and name.endswith(".nbi") and \
                    os.path.getmtime(path) < newest:
                os.remove(path)
    except OSError:  # no cache yet, read-only install, a concurrent removal: nothing to do
        pass

GRID_CELL = 0.5
"""Acceleration-grid cell size [m]: about 2.5 robot radii, so a collision query reads
at most 2 x 2 cells."""

COMPILE_CACHE_SIZE = 4096
"""Compiled worlds kept in memory (least recently used evicted)."""

CULL_MIN_ITEMS = 256
"""Worlds with at least this many items are scanned through the acceleration grid
(`navdata.sim.lidar.scan_env_culled`); below it the plain loop over every item is faster."""

# Columns of WorldPack.meta (int64 (W, 10)); M_VIS_OFF is -1 for a world without visit
# lists (`navdata.sim.visibility`).
M_SEG_OFF, M_SEG_CNT, M_CIR_OFF, M_CIR_CNT, M_NX, M_NY, M_CELL_OFF, M_ITEM_OFF, M_VIS_OFF, \
    M_VCELL_OFF = range(10)


@dataclass(frozen=True, eq=False)
class CompiledWorld:
    """A world as arrays: geometry plus its acceleration grid.

    Attributes:
        content_hash: the source world's content hash.
        segments: (S, 4) float64 (x0, y0, x1, y1) [m].
        circles: (C, 3) float64 (cx, cy, r) [m].
        origin: (2,) float64, lower-left corner of the grid [m].
        shape: (nx, ny) grid cells.
        cell_start: (nx·ny + 1,) int64 CSR row starts into `items`; cell (ix, iy) is
            row ix·ny + iy.
        items: (K,) int64 item ids (segment id, or S + circle id).
    """

    content_hash: str
    segments: np.ndarray
    circles: np.ndarray
    origin: np.ndarray
    shape: tuple[int, int]
    cell_start: np.ndarray
    items: np.ndarray

    def __repr__(self) -> str:
        return (
            f"CompiledWorld(hash={self.content_hash[:12]}, segments={self.segments.shape}, "
            f"circles={self.circles.shape}, grid={self.shape}, items={self.items.shape})"
        )


_CACHE: OrderedDict[str, CompiledWorld] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def compile_world(world: World) -> CompiledWorld:
    """Compile `world` (cached by content hash)."""
    key = world.content_hash
    with _CACHE_LOCK:  # several threads may share the cache (navdata.sim.threads)
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit
    seg = np.ascontiguousarray(world.segments, dtype=np.float64)
    cir = np.ascontiguousarray(world.circles, dtype=np.float64)
    xmin, ymin, xmax, ymax = world.bounds
    if len(seg) or len(cir):  # World keeps geometry inside its bounds; stay safe regardless
        ext = np.concatenate([seg[:, [0, 2]].ravel(), cir[:, 0] - cir[:, 2], cir[:, 0] + cir[:, 2]])
        eyt = np.concatenate([seg[:, [1, 3]].ravel(), cir[:, 1] - cir[:, 2], cir[:, 1] + cir[:, 2]])
        xmin, xmax = min(xmin, float(ext.min())), max(xmax, float(ext.max()))
        ymin, ymax = min(ymin, float(eyt.min())), max(ymax, float(eyt.max()))
    # One cell of margin so geometry on the bounds is strictly inside the grid.
    origin = np.array([xmin - GRID_CELL, ymin - GRID_CELL])
    nx = int(math.ceil((xmax - xmin) / GRID_CELL)) + 2
    ny = int(math.ceil((ymax - ymin) / GRID_CELL)) + 2
    cell_start, items = _build_grid(seg, cir, origin, nx, ny, GRID_CELL)
    cw = CompiledWorld(key, seg, cir, origin, (nx, ny), cell_start, items)
    with _CACHE_LOCK:
        _CACHE[key] = cw
        if len(_CACHE) > COMPILE_CACHE_SIZE:
            _CACHE.popitem(last=False)
    return cw


@numba.njit(cache=True)
def _seg_touches_cell(x0, y0, x1, y1, cx, cy, half):
    # Conservative: the segment's distance to the cell centre is at most the half-diagonal.
    return point_segment_distance(cx, cy, x0, y0, x1, y1) <= half * 1.4142135623730951 + 1e-9


@numba.njit(cache=True)
def _circle_touches_cell(px, py, r, bx0, by0, cell):
    qx = min(max(px, bx0), bx0 + cell)
    qy = min(max(py, by0), by0 + cell)
    return (qx - px) ** 2 + (qy - py) ** 2 <= r * r + 1e-9


@numba.njit(cache=True)
def _item_cells(seg, cir, k, ox, oy, nx, ny, cell, out):
    """Write the cells item k may touch into out; return their count."""
    n_seg = seg.shape[0]
    if k < n_seg:
        x0, y0, x1, y1 = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        lox, hix, loy, hiy = min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1)
    else:
        px, py, r = cir[k - n_seg, 0], cir[k - n_seg, 1], cir[k - n_seg, 2]
        lox, hix, loy, hiy = px - r, px + r, py - r, py + r
    ix0 = max(int(math.floor((lox - ox) / cell)), 0)
    ix1 = min(int(math.floor((hix - ox) / cell)), nx - 1)
    iy0 = max(int(math.floor((loy - oy) / cell)), 0)
    iy1 = min(int(math.floor((hiy - oy) / cell)), ny - 1)
    m = 0
    for ix in range(ix0, ix1 + 1):
        for iy in range(iy0, iy1 + 1):
            bx0, by0 = ox + ix * cell, oy + iy * cell
            if k < n_seg:
                hit = _seg_touches_cell(x0, y0, x1, y1, bx0 + 0.5 * cell, by0 + 0.5 * cell,
                                        0.5 * cell)
            else:
                hit = _circle_touches_cell(px, py, r, bx0, by0, cell)
            if hit:
                if m < out.shape[0]:
                    out[m] = ix * ny + iy
                m += 1
    return m


@numba.njit(cache=True)
def _build_grid(seg, cir, origin, nx, ny, cell):
    n_items = seg.shape[0] + cir.shape[0]
    counts = np.zeros(nx * ny + 1, np.int64)
    buf = np.empty(nx * ny, np.int64)
    for k in range(n_items):
        m = _item_cells(seg, cir, k, origin[0], origin[1], nx, ny, cell, buf)
        for j in range(m):
            counts[buf[j] + 1] += 1
    cell_start = np.cumsum(counts)
    fill = cell_start[:-1].copy()
    items = np.empty(cell_start[-1], np.int64)
    for k in range(n_items):
        m = _item_cells(seg, cir, k, origin[0], origin[1], nx, ny, cell, buf)
        for j in range(m):
            items[fill[buf[j]]] = k
            fill[buf[j]] += 1
    return cell_start, items


@numba.njit(cache=True, inline="always")
def point_segment_distance(px, py, x0, y0, x1, y1):
    """Exact distance from point (px, py) to segment (x0, y0)-(x1, y1) [m]."""
    ex, ey = x1 - x0, y1 - y0
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = ((px - x0) * ex + (py - y0) * ey) / ll
        t = min(max(t, 0.0), 1.0)
    dx, dy = px - (x0 + t * ex), py - (y0 + t * ey)
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def ring_cells(cs, c0, ny, cx, cy, ix0, ix1, iy0, iy1):
    """The non-empty cells of [ix0, ix1] x [iy0, iy1] (ids ix·ny + iy) in Chebyshev rings
    around (cx, cy), nearest ring first (the order of `navdata.sim.visibility`'s lists)."""
    out = np.empty((ix1 - ix0 + 1) * (iy1 - iy0 + 1), np.int32)
    m = 0
    rings = max(cx - ix0, ix1 - cx, cy - iy0, iy1 - cy)
    for ring in range(rings + 1):
        for ix in range(max(cx - ring, ix0), min(cx + ring, ix1) + 1):
            step = 1 if (ix == cx - ring or ix == cx + ring) else 2 * ring
            iy = cy - ring
            while iy <= cy + ring:
                cell = ix * ny + iy
                if iy0 <= iy <= iy1 and cs[c0 + cell + 1] > cs[c0 + cell]:
                    out[m] = cell
                    m += 1
                iy += max(step, 1)
    return out[:m]


@numba.njit(cache=True)
def item_distance(seg, cir, meta_row, k, px, py):
    """Distance from (px, py) to item k of a packed world (surface distance for circles) [m]."""
    n_seg = meta_row[M_SEG_CNT]
    if k < n_seg:
        j = meta_row[M_SEG_OFF] + k
        return point_segment_distance(px, py, seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3])
    j = meta_row[M_CIR_OFF] + k - n_seg
    dx, dy = px - cir[j, 0], py - cir[j, 1]
    return math.sqrt(dx * dx + dy * dy) - cir[j, 2]


@numba.njit(cache=True)
def grid_min_distance(seg, cir, cell_start, items, meta_row, ox, oy, px, py, reach):
    """Min distance from (px, py) to the items listed in the cells overlapping the box of
    half-width `reach` around it [m]; inf if none. Exact for every item within `reach`."""
    nx, ny = meta_row[M_NX], meta_row[M_NY]
    ix0 = max(int(math.floor((px - reach - ox) / GRID_CELL)), 0)
    ix1 = min(int(math.floor((px + reach - ox) / GRID_CELL)), nx - 1)
    iy0 = max(int(math.floor((py - reach - oy) / GRID_CELL)), 0)
    iy1 = min(int(math.floor((py + reach - oy) / GRID_CELL)), ny - 1)
    c0, i0 = meta_row[M_CELL_OFF], meta_row[M_ITEM_OFF]
    best = np.inf
    for ix in range(ix0, ix1 + 1):
        for iy in range(iy0, iy1 + 1):
            c = c0 + ix * ny + iy
            for j in range(cell_start[c], cell_start[c + 1]):
                d = item_distance(seg, cir, meta_row, items[i0 + j], px, py)
                best = min(best, d)
    return best
