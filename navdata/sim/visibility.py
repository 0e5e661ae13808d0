"""Per-robot-cell visit lists for the culled lidar of large worlds.

For every cell R of a compiled world's acceleration grid (`GRID_CELL` [m] squares), the
list of the non-empty cells a scan from a lidar inside R visits, in the order the ring
walk of `navdata.sim.lidar.scan_env_culled` would visit them (Chebyshev rings around R,
nearest first), without the empty cells, the cells farther than the list's range from
every point of R, and the cells whose whole square is hidden from every point of R by a
single segment of the world (below). A scan then reads its cell's list instead of walking
every cell in range.

Static culling (exact): a cell C (two or more rings from R) is dropped when one blocker
w of length >= `BLOCKER_MIN_LEN` has R and C strictly on opposite sides of its line, at
least `VIS_EPS` from it, and the line meets the convex hull of R ∪ C only inside w, at
least `VIS_EPS` from its ends. The hull is the union of the segments from points of R to
points of C, so then every ray from any point of R to any point of C crosses w's interior
(the ray is not parallel to w, the crossing is well inside w and well before C: the
margins dwarf the rounding of the beam/segment formula). A blocker is a segment of the
world, or a chord of a chain of segments that share their end points exactly (an
imported map's wall faces, jittered by a pixel: `_chords`) whose vertices all lie
within a deviation d <= `CHORD_MAX_DEV` of it; R and C must then keep d + VIS_EPS off
the chord's line. The chain and the chord close a curve inside the chord's d-capsule,
which R and C lie outside of, so a segment from R to C that crosses the chord crosses the
curve twice: it crosses the chain too, before C. Either way some segment's reading on
that beam is smaller than that of anything in C. The scan's minimum over the items it
sweeps is then the minimum over all items: the nearest item on a beam is never dropped,
since the cell holding its hit point is listed (the grid lists an item in every cell it
touches), or else some nearer item's reading would be smaller. The clearance is exact by
the same argument (the segment from the lidar to the nearest point crosses a segment).
A ray through a chain's shared vertex hits one of its two segments (the lidar's
segment-parameter tolerance, `navdata.sim.lidar._S_EPS`), as everywhere in the lidar.

Cost: one int32 per listed (R, C) pair plus an int64 per cell: 1.46 M entries (5.9 MB,
115 per list instead of 225 non-empty cells in range) for the benchmark's noisy 50 m x
60 m building at 6.5 m range, 4.6 MB for the clean one; built once per world and range
in 1-2.5 s (one core, the shared machine), when a `WorldPack` with a list range (the
simulator's) first takes the world in. Worlds of fewer than CULL_MIN_ITEMS items get no
lists (they never take the culled path); worlds whose lists would exceed
`VIS_MAX_ENTRIES` (64 MB) get none either (the lidar walks the rings, as without lists).
`VIS_CACHE_SIZE` worlds' lists are kept in memory besides the packs' copies.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numba
import numpy as np

from navdata.sim.geometry import (
    GRID_CELL,
    CompiledWorld,
    drop_stale_numba_cache,
    point_segment_distance,
    ring_cells,
)
from navdata.sim.threads import parallel_guard

drop_stale_numba_cache(__file__, "geometry.py")

VIS_EPS = 1e-6
"""Margin [m] of the static culling test (the lidar's rounding is ~1e-14 m)."""

BLOCKER_MIN_LEN = 0.5
"""Shortest segment [m] tried as a blocker (one GRID_CELL: shorter ones hide no cell)."""

BLOCKERS_PER_CELL = 64
"""Blockers tried per robot cell, nearest first (more changed nothing on the benchmark's
building)."""

CHORD_MAX_DEV = 0.1
"""Largest distance [m] of a chain's vertices from a chord tried as a blocker."""

CHORD_MAX_LINKS = 64
"""Most segments a chord spans."""

VIS_MAX_ENTRIES = 16_000_000
"""Largest list size (int32 entries, 64 MB) built for one world."""

VIS_CACHE_SIZE = 8
"""Worlds whose lists are kept in memory (least recently used evicted)."""


@numba.njit(cache=True, inline="always")
def _in_reach(dx, dy, reach2):
    """Whether cells dx, dy cells apart (|dx|, |dy| in cells) can be within reach: the
    squared gap between the two squares [cells²] against reach2 [cells²]."""
    gx = max(abs(dx) - 1, 0)
    gy = max(abs(dy) - 1, 0)
    return gx * gx + gy * gy <= reach2


@numba.njit(cache=True)
def _upper_counts(cs, nx, ny, reach):
    """Non-empty cells within reach [m] of each cell (the lists before culling)."""
    r = int(math.ceil(reach / GRID_CELL)) + 1
    reach2 = (reach / GRID_CELL) ** 2 * (1.0 + 1e-12) + 1e-9
    cnt = np.zeros(nx * ny + 1, np.int64)
    for ix in range(nx):
        for iy in range(ny):
            m = 0
            for jx in range(max(ix - r, 0), min(ix + r, nx - 1) + 1):
                for jy in range(max(iy - r, 0), min(iy + r, ny - 1) + 1):
                    c = jx * ny + jy
                    if cs[c + 1] > cs[c] and _in_reach(jx - ix, jy - iy, reach2):
                        m += 1
            cnt[ix * ny + iy + 1] = m
    return cnt


@numba.njit(cache=True, inline="always")
def _blocks(bl, rx, ry, cx, cy, g):
    """Whether blocker bl = (x0, y0, x1, y1, nx, ny, off, len) hides the square
    [cx, cx + g] x [cy, cy + g] from every point of [rx, rx + g] x [ry, ry + g]
    (see the module docstring)."""
    x0, y0, ex, ey = bl[0], bl[1], bl[2] - bl[0], bl[3] - bl[1]
    nx, ny, off, ll = bl[4], bl[5], bl[6], bl[7]
    h = 0.5 * g * (abs(nx) + abs(ny)) + bl[8] + VIS_EPS  # both squares off the capsule
    sr = nx * (rx + 0.5 * g) + ny * (ry + 0.5 * g) - off
    sc = nx * (cx + 0.5 * g) + ny * (cy + 0.5 * g) - off
    if not ((sr >= h and sc <= -h) or (sr <= -h and sc >= h)):
        return False
    lo, hi = VIS_EPS / ll, 1.0 - VIS_EPS / ll
    for i in range(4):
        px, py = rx + g * (i & 1), ry + g * (i >> 1)
        sp = nx * px + ny * py - off
        for j in range(4):
            qx, qy = cx + g * (j & 1), cy + g * (j >> 1)
            lam = sp / (sp - (nx * qx + ny * qy - off))
            mx, my = px + lam * (qx - px), py + lam * (qy - py)
            u = ((mx - x0) * ex + (my - y0) * ey) / (ll * ll)
            if u < lo or u > hi:
                return False
    return True


@numba.njit(cache=True)
def _chords(seg, succ, max_dev, max_links):
    """(K, 5) x0, y0, x1, y1, deviation [m] of the longest chords of the chains of
    segments (segment i is followed by succ[i], whose start is i's end; -1 ends a chain):
    from each segment's start to the end of the farthest segment, at most max_links on,
    with every vertex between within max_dev of the chord (a chord whose span ends
    within the last kept one's is left out), after the segments themselves (deviation 0).
    """
    n = seg.shape[0]
    out = np.empty((n, 5))
    m = 0
    prev_end = -1
    for i in range(n):
        best, best_dev, j, hops = i, 0.0, i, 0
        while hops < max_links and succ[j] >= 0 and succ[j] != i:
            j = succ[j]
            hops += 1
            dev, q = 0.0, i
            for _ in range(hops):  # the vertices between: the ends of i .. the one before j
                dev = max(dev, point_segment_distance(seg[q, 2], seg[q, 3], seg[i, 0],
                                                      seg[i, 1], seg[j, 2], seg[j, 3]))
                q = succ[q]
            if dev > max_dev:
                break
            best, best_dev = j, dev
        span_end = i + hops if best != i else i
        if best != i and span_end > prev_end:
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = seg[i, 0], seg[i, 1], seg[best, 2], \
                seg[best, 3]
            out[m, 4] = best_dev
            m += 1
            prev_end = span_end
    res = np.empty((n + m, 5))  # the segments themselves, then the chords
    res[:n, :4] = seg[:, :4]
    res[:n, 4] = 0.0
    res[n:] = out[:m]
    return res


@numba.njit(cache=True)
def _blocker_table(ch):
    """(K, 9) x0, y0, x1, y1, unit normal, line offset, length, deviation of the chords
    long enough to block."""
    keep = 0
    out = np.empty((ch.shape[0], 9))
    for j in range(ch.shape[0]):
        ex, ey = ch[j, 2] - ch[j, 0], ch[j, 3] - ch[j, 1]
        ll = math.sqrt(ex * ex + ey * ey)
        if ll < BLOCKER_MIN_LEN:
            continue
        nx, ny = -ey / ll, ex / ll
        out[keep, :4] = ch[j, :4]
        out[keep, 4], out[keep, 5] = nx, ny
        out[keep, 6], out[keep, 7] = nx * ch[j, 0] + ny * ch[j, 1], ll
        out[keep, 8] = ch[j, 4]
        keep += 1
    return out[:keep]


@numba.njit(cache=True)
def _fill_cell(r, cs, bt, nx, ny, ox, oy, reach, out, base):
    """Write robot cell r's list into out[base:]; return its length."""
    g = GRID_CELL
    ix, iy = r // ny, r % ny
    rx, ry = ox + ix * g, oy + iy * g
    rings = int(math.ceil(reach / g)) + 1
    reach2 = (reach / g) ** 2 * (1.0 + 1e-12) + 1e-9
    near = np.empty(bt.shape[0], np.int64)  # blockers within reach, nearest first
    dist = np.empty(bt.shape[0])
    k = 0
    for b in range(bt.shape[0]):
        d = point_segment_distance(rx + 0.5 * g, ry + 0.5 * g, bt[b, 0], bt[b, 1], bt[b, 2],
                                   bt[b, 3])
        if d <= reach + g:
            near[k], dist[k] = b, d
            k += 1
    order = near[:k][np.argsort(dist[:k])]
    nb = min(k, BLOCKERS_PER_CELL)
    m = 0
    # the lidar's own ring walk (so the list order is the scan's by construction)
    for c in ring_cells(cs, 0, ny, ix, iy, max(ix - rings, 0), min(ix + rings, nx - 1),
                         max(iy - rings, 0), min(iy + rings, ny - 1)):
        jx = c // ny
        jy = c - jx * ny
        if not _in_reach(jx - ix, jy - iy, reach2):
            continue
        if max(abs(jx - ix), abs(jy - iy)) >= 2:
            bx, by = ox + jx * g, oy + jy * g
            hidden = False
            for q in range(nb):
                if _blocks(bt[order[q]], rx, ry, bx, by, g):
                    hidden = True
                    break
            if hidden:
                continue
        out[base + m] = c
        m += 1
    return m


@numba.njit(cache=True, parallel=True)
def _build(cs, seg, succ, nx, ny, ox, oy, reach, ub):
    bt = _blocker_table(_chords(seg, succ, CHORD_MAX_DEV, CHORD_MAX_LINKS))
    out = np.empty(ub[-1], np.int32)
    cnt = np.zeros(nx * ny + 1, np.int64)
    for r in numba.prange(nx * ny):
        cnt[r + 1] = _fill_cell(r, cs, bt, nx, ny, ox, oy, reach, out, ub[r])
    start = np.cumsum(cnt)
    cells = np.empty(start[-1], np.int32)
    for r in range(nx * ny):
        cells[start[r]:start[r + 1]] = out[ub[r]:ub[r] + cnt[r + 1]]
    return start, cells


def successors(seg: np.ndarray) -> np.ndarray:
    """(S,) int64: for each segment, a segment that starts exactly where it ends (the
    next one of its chain, preferring the next row), or -1."""
    start: dict[tuple[float, float], list[int]] = {}
    for i, (x, y) in enumerate(seg[:, :2].tolist()):
        start.setdefault((x, y), []).append(i)
    succ = np.full(len(seg), -1, np.int64)
    for i, (x, y) in enumerate(seg[:, 2:].tolist()):
        nxt = start.get((x, y), [])
        if nxt:
            succ[i] = i + 1 if i + 1 in nxt else nxt[0]
    return succ


_CACHE: OrderedDict[tuple[str, float], tuple[np.ndarray, np.ndarray] | None] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def visit_lists(cw: CompiledWorld, reach: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The per-cell visit lists of `cw` for scans of range <= reach [m] (cached).

    Returns (start (nx·ny + 1,) int64, cells (L,) int32): robot cell ix·ny + iy visits
    cells[start[r]:start[r + 1]] (grid cell ids, ring order), or None when the lists
    would hold more than VIS_MAX_ENTRIES entries.
    """
    key = (cw.content_hash, float(reach))
    with _CACHE_LOCK:  # several threads may share the cache (navdata.sim.threads)
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    nx, ny = cw.shape
    ub = np.cumsum(_upper_counts(cw.cell_start, nx, ny, float(reach)))
    lists = None
    if ub[-1] <= VIS_MAX_ENTRIES:
        with parallel_guard():
            lists = _build(cw.cell_start, cw.segments, successors(cw.segments), nx, ny,
                           float(cw.origin[0]), float(cw.origin[1]), float(reach), ub)
    with _CACHE_LOCK:
        _CACHE[key] = lists
        if len(_CACHE) > VIS_CACHE_SIZE:
            _CACHE.popitem(last=False)
    return lists
