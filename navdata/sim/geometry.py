"""Worlds compiled into flat arrays for fast batched queries.

A `CompiledWorld` holds a world's segments (S, 4) and circles (C, 3) plus a uniform
acceleration grid over its bounds (cell size `GRID_CELL` [m]): for every cell, a CSR
list of the ids of the items that touch it (ids `< S` are segments, ids `>= S` are
circle `id - S`). An item is listed in every cell whose square it may touch (a
conservative test), so "every item within distance r of a point" is found by scanning
the cells that overlap the point's r-box.

A `WorldPack` packs many compiled worlds into one set of flat arrays with per-world
offsets (an arena with reference counts), so a single numba kernel serves N envs that
all drive in different worlds. Worlds are compiled once per content hash (`compile_world`
caches them).
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from dataclasses import dataclass

import numba
import numba.np.ufunc.parallel as _numba_parallel
import numpy as np

from navdata.worlds.world import World


def _prefer_workqueue_threads() -> None:
    """Use numba's `workqueue` threading layer unless the user chose one.

    Measured here (2 shared cores, load ~4): the default OpenMP layer spin-waits, and a
    parallel kernel on a loaded machine ran 2-5x slower than with `workqueue`
    (benchmarks/sim_throughput.py, docs/bench/sim.md); `workqueue` is also fork-safe,
    which GNU OpenMP is not. It does not allow concurrent parallel calls from several
    Python threads: set NUMBA_THREADING_LAYER=omp (or tbb) for that.
    """
    if "NUMBA_THREADING_LAYER" not in os.environ and not _numba_parallel._is_initialized:
        numba.config.THREADING_LAYER = "workqueue"


_prefer_workqueue_threads()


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

COMPACT_MIN_ROWS = 100_000
"""A `WorldPack` compacts once dead worlds hold more than this many rows and more than
the live ones (so compaction is amortised O(1) per added row)."""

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


def compile_world(world: World) -> CompiledWorld:
    """Compile `world` (cached by content hash)."""
    key = world.content_hash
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


class _Arena:
    """A growable flat array with append-and-return-offset."""

    def __init__(self, width: int, dtype: type) -> None:
        self.width = width
        self.data = np.zeros((64, width) if width else 64, dtype=dtype)
        self.size = 0

    def append(self, rows: np.ndarray) -> int:
        n = rows.shape[0]
        while self.size + n > self.data.shape[0]:
            grown = np.zeros((2 * self.data.shape[0],) + self.data.shape[1:], self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        off = self.size
        self.data[off : off + n] = rows
        self.size += n
        return off

    def view(self) -> np.ndarray:
        return self.data[: max(self.size, 1)]


class WorldPack:
    """Many compiled worlds in one flat structure (see module docstring).

    `acquire(world)` returns a slot index (reference-counted, one slot per content hash);
    `release(slot)` drops a reference. When dead slots hold more than half the arena,
    `compact()` rebuilds it and returns the old -> new slot mapping.

    With `list_range` [m], worlds of at least CULL_MIN_ITEMS items also get the per-cell
    visit lists of the culled lidar for scans of range <= list_range
    (`navdata.sim.visibility.visit_lists`; `vis_arrays()`).
    """

    def __init__(self, list_range: float | None = None) -> None:
        self.list_range = list_range
        self._reset_arenas()

    def _reset_arenas(self) -> None:
        self.seg = _Arena(4, np.float64)
        self.cir = _Arena(3, np.float64)
        self.cell_start = _Arena(0, np.int64)
        self.items = _Arena(0, np.int64)
        self.vis_start = _Arena(0, np.int64)
        self.vis_cells = _Arena(0, np.int32)
        self._meta: list[list[int]] = []
        self._origin: list[tuple[float, float]] = []
        self._worlds: list[CompiledWorld | None] = []
        self._refs: list[int] = []
        self._slot_of: dict[str, int] = {}
        self._dead_rows = 0
        self._live_rows = 0
        self._arrays: tuple[np.ndarray, ...] | None = None
        self._rows_of: list[int] = []

    def acquire(self, world: World) -> int:
        slot = self._slot_of.get(world.content_hash)
        if slot is None:
            slot = self._add(compile_world(world))
        self._refs[slot] += 1
        return slot

    def release(self, slot: int) -> None:
        self._refs[slot] -= 1
        if self._refs[slot] == 0:
            cw = self._worlds[slot]
            assert cw is not None
            del self._slot_of[cw.content_hash]
            self._worlds[slot] = None
            self._dead_rows += self._rows_of[slot]
            self._live_rows -= self._rows_of[slot]

    def _add(self, cw: CompiledWorld) -> int:
        meta = [
            self.seg.append(cw.segments), cw.segments.shape[0],
            self.cir.append(cw.circles), cw.circles.shape[0],
            cw.shape[0], cw.shape[1],
            self.cell_start.append(cw.cell_start), self.items.append(cw.items), -1, -1,
        ]
        rows = _rows(cw)
        if self.list_range is not None and \
                cw.segments.shape[0] + cw.circles.shape[0] >= CULL_MIN_ITEMS:
            from navdata.sim.visibility import visit_lists  # imports this module

            lists = visit_lists(cw, self.list_range)
            if lists is not None:
                meta[M_VIS_OFF] = self.vis_start.append(lists[0])
                meta[M_VCELL_OFF] = self.vis_cells.append(lists[1])
                rows += lists[0].shape[0] + lists[1].shape[0] // 2
        self._meta.append(meta)
        self._origin.append((float(cw.origin[0]), float(cw.origin[1])))
        self._worlds.append(cw)
        self._refs.append(0)
        self._rows_of.append(rows)
        self._slot_of[cw.content_hash] = len(self._worlds) - 1
        self._live_rows += rows
        self._arrays = None
        return len(self._worlds) - 1

    def needs_compaction(self) -> bool:
        return self._dead_rows > max(self._live_rows, COMPACT_MIN_ROWS)

    def compact(self) -> np.ndarray:
        """Drop dead slots; return int64 mapping old slot -> new slot (-1 for dead)."""
        old_worlds, old_refs = self._worlds, self._refs
        self._reset_arenas()
        mapping = np.full(len(old_worlds), -1, np.int64)
        for i, cw in enumerate(old_worlds):
            if cw is not None:
                mapping[i] = self._add(cw)
                self._refs[mapping[i]] = old_refs[i]
        return mapping

    @property
    def n_slots(self) -> int:
        """Slots in the arena, live or dead."""
        return len(self._worlds)

    def world(self, slot: int) -> CompiledWorld:
        cw = self._worlds[slot]
        if cw is None:
            raise KeyError(f"world slot {slot} is not live")
        return cw

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(segments, circles, cell_start, items, meta (W, 10) int64, origin (W, 2)) for
        kernels."""
        if self._arrays is None:
            meta = np.array(self._meta, np.int64).reshape(-1, 10)
            origin = np.array(self._origin, np.float64).reshape(-1, 2)
            self._arrays = (self.seg.view(), self.cir.view(), self.cell_start.view(),
                            self.items.view(), meta, origin)
        return self._arrays

    def vis_arrays(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(visit-list starts int64, visit-list cells int32, their range [m], 0.0 when the
        pack builds no lists) for `navdata.sim.lidar.scan_env_culled`."""
        return (self.vis_start.view(), self.vis_cells.view(),
                0.0 if self.list_range is None else float(self.list_range))


def _rows(cw: CompiledWorld) -> int:
    return cw.segments.shape[0] + cw.circles.shape[0] + cw.items.shape[0] + cw.cell_start.shape[0]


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
