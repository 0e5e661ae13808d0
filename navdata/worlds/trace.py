"""Boundary tracing of a blocked-cell grid into few straight wall segments (numba kernels).

The free/blocked boundary of a bool grid (row 0 = bottom, the outside blocked) is
traced into closed loops with free space on the left (`trace_loops`); each loop is cut
into maximal straight chords that keep every traced corner and run midpoint within a
tolerance (<= 0.5 cell) and every boundary cell centre on its side (`simplify_loops`);
`geometry_of` checks the result cell by cell (`classify_cells`) and falls back to a
stricter tolerance if a cell would change side. Used by `navdata.worlds.rosmap`;
docs/maps.md explains the method. Coordinates are cells: x = column, y = row.
"""

from __future__ import annotations

import logging
import math

import numba
import numpy as np

log = logging.getLogger(__name__)

__all__ = ["trace_loops", "simplify_loops", "classify_cells", "geometry_of"]

_SIDE_EPS = 1e-9
"""Cell centres must lie this far [cells] on their side of a chord."""
_DX = np.array([1, 0, -1, 0], np.int64)  # E, N, W, S
_DY = np.array([0, 1, 0, -1], np.int64)


@numba.njit(cache=True, inline="always")
def _blocked(b, r, c):
    return r < 0 or c < 0 or r >= b.shape[0] or c >= b.shape[1] or b[r, c]


@numba.njit(cache=True, inline="always")
def _cell_ahead(b, r, c, d, sign):
    """Blocked-ness of the cell ahead-left (sign 1) or ahead-right (-1) of vertex (r, c)
    when moving along direction d (doubled coordinates keep it in integers)."""
    dx, dy = _DX[d], _DY[d]
    col = (2 * c + dx - sign * dy - 1) // 2
    row = (2 * r + dy + sign * dx - 1) // 2
    return _blocked(b, row, col)


@numba.njit(cache=True)
def _trace(b):
    """Corners of every free/blocked boundary loop, free space on the left.

    Vertex (r, c) is the corner point x = c, y = r [cells]. Returns corner columns,
    rows (K,) int64 and loop starts (L + 1,): loop i is corners [starts[i], starts[i+1]).
    """
    h, w = b.shape
    seen = np.zeros((4, h + 1, w + 1), np.bool_)
    xs = np.empty(1024, np.int64)
    ys = np.empty(1024, np.int64)
    starts = [0]
    m = 0
    for vr in range(h + 1):
        for vc in range(w + 1):
            for d0 in range(4):
                if seen[d0, vr, vc] or _cell_ahead(b, vr, vc, d0, 1) or \
                        not _cell_ahead(b, vr, vc, d0, -1):
                    continue
                r, c, d = vr, vc, d0
                xs, ys = _push(xs, ys, m, c, r)
                m += 1
                while True:
                    seen[d, r, c] = True
                    r += _DY[d]
                    c += _DX[d]
                    if _cell_ahead(b, r, c, d, 1):
                        nd = (d + 1) % 4  # blocked ahead-left: turn left
                    elif _cell_ahead(b, r, c, d, -1):
                        nd = d
                    else:
                        nd = (d + 3) % 4
                    if r == vr and c == vc and nd == d0:
                        break
                    if nd != d:
                        xs, ys = _push(xs, ys, m, c, r)
                        m += 1
                    d = nd
                starts.append(m)
    return xs[:m].copy(), ys[:m].copy(), np.array(starts, np.int64)


@numba.njit(cache=True)
def _push(xs, ys, m, x, y):
    if m == xs.shape[0]:
        xs = np.concatenate((xs, np.empty(m, np.int64)))
        ys = np.concatenate((ys, np.empty(m, np.int64)))
    xs[m] = x
    ys[m] = y
    return xs, ys


@numba.njit(cache=True)
def _dist_to_chord(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = min(max(((px - ax) * ex + (py - ay) * ey) / ll, 0.0), 1.0)
    dx, dy = px - ax - t * ex, py - ay - t * ey
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def _chord_ok(qx, qy, tx, ty, i, j, tol):
    """Chord q[i] -> q[j]: every point strictly between within `tol`, and every test
    cell centre of the half-runs i..j-1 on its side (free left, blocked right)."""
    ax, ay, bx, by = qx[i], qy[i], qx[j], qy[j]
    ex, ey = bx - ax, by - ay
    norm = math.sqrt(ex * ex + ey * ey)
    for k in range(i + 1, j):
        if _dist_to_chord(qx[k], qy[k], ax, ay, bx, by) > tol:
            return False
    for e in range(i, j):
        for t in range(4):  # 0, 1 free; 2, 3 blocked
            cross = (ex * (ty[e, t] - ay) - ey * (tx[e, t] - ax)) / norm
            if (t < 2 and cross <= _SIDE_EPS) or (t >= 2 and cross >= -_SIDE_EPS):
                return False
    return True


@numba.njit(cache=True)
def _loop_points(xs, ys, a, n):
    """Corners and run midpoints (2n + 1, closed) of loop [a, a + n), and for each
    half-run the centres of the free and blocked cells at its two ends (2n, 4)."""
    qx = np.empty(2 * n + 1)
    qy = np.empty(2 * n + 1)
    tx = np.empty((2 * n, 4))
    ty = np.empty((2 * n, 4))
    for i in range(n):
        j = a + (i + 1) % n
        x0, y0, x1, y1 = xs[a + i], ys[a + i], xs[j], ys[j]
        length = abs(x1 - x0) + abs(y1 - y0)
        dx, dy = (x1 - x0) / length, (y1 - y0) / length
        lx, ly = -dy, dx
        qx[2 * i], qy[2 * i] = x0, y0
        qx[2 * i + 1], qy[2 * i + 1] = x0 + 0.5 * length * dx, y0 + 0.5 * length * dy
        for half in range(2):
            e = 2 * i + half
            s0 = 0.5 if half == 0 else 0.5 * length
            s1 = 0.5 * length if half == 0 else length - 0.5
            for t in range(4):
                pos = s0 if t % 2 == 0 else s1
                side = 0.5 if t < 2 else -0.5
                tx[e, t] = x0 + pos * dx + side * lx
                ty[e, t] = y0 + pos * dy + side * ly
    qx[2 * n], qy[2 * n] = xs[a], ys[a]
    return qx, qy, tx, ty


@numba.njit(cache=True)
def _reach(qx, qy, tx, ty, i, end, tol, lookahead, midpoint_only):
    """Farthest j in (i, end] with a valid chord i -> j (scanning `lookahead` points past
    the last valid one); only odd j (run midpoints) if `midpoint_only`; i if none."""
    best = i
    last = i + 1
    j = i + 1
    while j <= end and j - last <= lookahead:
        if (not midpoint_only or j % 2 == 1) and (j == i + 1 or
                                                   _chord_ok(qx, qy, tx, ty, i, j, tol)):
            best = j
            last = j
        j += 1
    return best


@numba.njit(cache=True)
def _simplify(xs, ys, starts, tol, lookahead):
    """Greedy maximal chords with one step of lookahead over each loop's corners and run
    midpoints (see `simplify_loops`); returns (S, 4) float64 segments in cell units."""
    out = np.empty((max(xs.shape[0], 1), 4))
    m = 0
    for li in range(starts.shape[0] - 1):
        a, n = starts[li], starts[li + 1] - starts[li]
        qx, qy, tx, ty = _loop_points(xs, ys, a, n)
        end = 2 * n
        i = 0
        while i < end:
            far = _reach(qx, qy, tx, ty, i, end, tol, lookahead, False)
            mid = _reach(qx, qy, tx, ty, i, end, tol, lookahead, True)
            best = far
            if mid != far and mid > i and far < end:
                # land where the next chord reaches farther (a corner off a slanted wall's
                # midline would cut every following chord short)
                if _reach(qx, qy, tx, ty, mid, end, tol, lookahead, False) > \
                        _reach(qx, qy, tx, ty, far, end, tol, lookahead, False):
                    best = mid
            if m == out.shape[0]:
                grown = np.empty((2 * m, 4))
                grown[:m] = out[:m]
                out = grown
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = qx[i], qy[i], qx[best], qy[best]
            m += 1
            i = best
    return out[:m].copy()


def trace_loops(blocked: np.ndarray) -> list[np.ndarray]:
    """The free/blocked boundary of a bool (H, W) grid (row 0 = bottom; outside = blocked)
    as closed loops of corner points, each (K, 2) int64 (x = column, y = row) [cells],
    free space on the left (counter-clockwise around free regions)."""
    xs, ys, starts = _trace(np.ascontiguousarray(blocked, dtype=np.bool_))
    return [np.stack([xs[a:b], ys[a:b]], axis=1) for a, b in zip(starts[:-1], starts[1:],
                                                                strict=True)]


def simplify_loops(blocked: np.ndarray, tolerance: float = 0.5, lookahead: int = 16
                   ) -> np.ndarray:
    """Trace `blocked` (see `trace_loops`) and cut every loop into maximal straight
    segments: from each breakpoint the farthest point (a corner or the midpoint of a
    boundary run, scanning `lookahead` points past the last that fits) whose chord keeps
    every corner and run midpoint in between within `tolerance` [cells] of it.

    Returns (S, 4) float64 segments (x0, y0, x1, y1) in cell units (x = column, y = row).
    """
    xs, ys, starts = _trace(np.ascontiguousarray(blocked, dtype=np.bool_))
    if xs.shape[0] == 0:
        return np.zeros((0, 4))
    return _simplify(xs.astype(np.float64), ys.astype(np.float64), starts, float(tolerance),
                     int(lookahead))


@numba.njit(cache=True)
def _classify(seg, h, w):
    """bool (h, w): cell centres inside the segment loops (even-odd, scanline per row;
    the outside of the map counts as inside, i.e. blocked)."""
    out = np.empty((h, w), np.bool_)
    xs = np.empty(seg.shape[0])
    for r in range(h):
        y = r + 0.5
        k = 0
        for i in range(seg.shape[0]):
            y0, y1 = seg[i, 1], seg[i, 3]
            if (y0 <= y < y1) or (y1 <= y < y0):
                x0, x1 = seg[i, 0], seg[i, 2]
                xs[k] = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                k += 1
        cr = np.sort(xs[:k])
        j = 0
        for c in range(w):
            x = c + 0.5
            while j < k and cr[j] < x:
                j += 1
            out[r, c] = j % 2 == 0
    return out


def classify_cells(seg_cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """bool (H, W): which cell centres the cell-unit segments (S, 4) enclose as blocked
    (even-odd rule, outside the map blocked): equal to the traced grid when the geometry
    reproduces it."""
    seg = np.ascontiguousarray(np.asarray(seg_cells, dtype=np.float64).reshape(-1, 4))
    return _classify(seg, int(shape[0]), int(shape[1]))


def geometry_of(blocked: np.ndarray, tolerance: float = 0.5) -> np.ndarray:
    """Cell-unit segments reproducing `blocked` (see `simplify_loops`), verified cell by
    cell with `classify_cells`; a stricter tolerance is used if a cell would change side
    (0 = the exact traced boundary, which always reproduces the grid)."""
    for tol in (tolerance, 0.5 * tolerance, 0.0):
        seg = simplify_loops(blocked, tol)
        if np.array_equal(classify_cells(seg, blocked.shape), blocked):
            return seg
        log.warning("map geometry at tolerance %.3f cells changes a cell; retrying", tol)
    raise AssertionError("traced boundary does not reproduce the grid")  # pragma: no cover
