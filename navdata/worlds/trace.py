"""Boundary tracing of a blocked-cell grid into few straight wall segments (numba kernels).

The free/blocked boundary of a bool grid (row 0 = bottom, the outside blocked) is
traced into closed loops with free space on the left (`trace_loops`); each loop is cut
into maximal straight chords that keep every traced corner and run midpoint within a
tolerance (<= 0.5 cell), and optionally every boundary cell centre on its side
(`simplify_loops`), so that the cell boundary and the segments lie within the tolerance
of each other both ways. `geometry_of` checks that (`boundary_deviation`; cell by cell
with `classify_cells` when cells must keep their side) and falls back to a stricter
tolerance if a check fails. Used by `navdata.worlds.rosmap`; docs/maps.md explains the
method. Coordinates are cells: x = column, y = row.
"""

from __future__ import annotations

import logging
import math

import numba
import numpy as np

log = logging.getLogger(__name__)

__all__ = ["trace_loops", "simplify_loops", "classify_cells", "boundary_deviation",
           "geometry_of"]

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
def _chord_ok(qx, qy, tx, ty, i, j, tol, cells):
    """Chord q[i] -> q[j]: every point strictly between within `tol`, and (if `cells`)
    every test cell centre of the half-runs i..j-1 on its side (free left, blocked right)."""
    ax, ay, bx, by = qx[i], qy[i], qx[j], qy[j]
    ex, ey = bx - ax, by - ay
    norm = math.sqrt(ex * ex + ey * ey)
    for k in range(i + 1, j):
        if _dist_to_chord(qx[k], qy[k], ax, ay, bx, by) > tol:
            return False
    if not cells:
        return True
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
def _reach(qx, qy, tx, ty, i, end, tol, lookahead, mid_parity, cells):
    """Farthest j in (i, end] with a valid chord i -> j (scanning `lookahead` points past
    the last valid one); only j of parity `mid_parity` (run midpoints) if that is >= 0;
    i if none."""
    best = i
    last = i + 1
    j = i + 1
    while j <= end and j - last <= lookahead:
        if (mid_parity < 0 or j % 2 == mid_parity) and (
                j == i + 1 or _chord_ok(qx, qy, tx, ty, i, j, tol, cells)):
            best = j
            last = j
        j += 1
    return best


@numba.njit(cache=True)
def _chain(qx, qy, tx, ty, tol, lookahead, cells, mid_parity):
    """Breakpoints (K + 1,) of the greedy chords over closed points q[0..end] (q[end] =
    q[0]): from each breakpoint the farthest valid chord, or the farthest one ending on a
    run midpoint (points of parity `mid_parity`) when the chord after it reaches farther
    (a corner off a slanted wall's midline would cut every following chord short)."""
    end = qx.shape[0] - 1
    out = [0]
    i = 0
    while i < end:
        far = _reach(qx, qy, tx, ty, i, end, tol, lookahead, -1, cells)
        mid = _reach(qx, qy, tx, ty, i, end, tol, lookahead, mid_parity, cells)
        best = far
        if mid != far and mid > i and far < end:
            if _reach(qx, qy, tx, ty, mid, end, tol, lookahead, -1, cells) > \
                    _reach(qx, qy, tx, ty, far, end, tol, lookahead, -1, cells):
                best = mid
        out.append(best)
        i = best
    return np.array(out, np.int64)


@numba.njit(cache=True)
def _rotated(qx, qy, tx, ty, k):
    """The closed point sequence (and half-run cell tests) started at point k."""
    m = qx.shape[0] - 1
    rx, ry = np.empty(m + 1), np.empty(m + 1)
    sx, sy = np.empty_like(tx), np.empty_like(ty)
    for i in range(m):
        rx[i], ry[i] = qx[(i + k) % m], qy[(i + k) % m]
        sx[i], sy[i] = tx[(i + k) % m], ty[(i + k) % m]
    rx[m], ry[m] = rx[0], ry[0]
    return rx, ry, sx, sy


@numba.njit(cache=True)
def _simplify(xs, ys, starts, tol, lookahead, cells, small):
    """Greedy maximal chords over each loop's corners and run midpoints (see
    `simplify_loops`); loops of at most `small` corners are tried from every start point
    and keep the fewest chords (the first start on a tie). Returns (S, 4) float64
    segments in cell units."""
    out = np.empty((max(xs.shape[0], 1), 4))
    m = 0
    for li in range(starts.shape[0] - 1):
        a, n = starts[li], starts[li + 1] - starts[li]
        qx, qy, tx, ty = _loop_points(xs, ys, a, n)
        bx, by = qx, qy
        brk = _chain(qx, qy, tx, ty, tol, lookahead, cells, 1)
        if n <= small:
            for k in range(1, 2 * n):
                rx, ry, sx, sy = _rotated(qx, qy, tx, ty, k)
                cand = _chain(rx, ry, sx, sy, tol, lookahead, cells, (k + 1) % 2)
                if cand.shape[0] < brk.shape[0]:
                    brk, bx, by = cand, rx, ry
        if m + brk.shape[0] > out.shape[0]:
            grown = np.empty((2 * (m + brk.shape[0]), 4))
            grown[:m] = out[:m]
            out = grown
        for c in range(brk.shape[0] - 1):
            i, j = brk[c], brk[c + 1]
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = bx[i], by[i], bx[j], by[j]
            m += 1
    return out[:m].copy()


def trace_loops(blocked: np.ndarray) -> list[np.ndarray]:
    """The free/blocked boundary of a bool (H, W) grid (row 0 = bottom; outside = blocked)
    as closed loops of corner points, each (K, 2) int64 (x = column, y = row) [cells],
    free space on the left (counter-clockwise around free regions)."""
    xs, ys, starts = _trace(np.ascontiguousarray(blocked, dtype=np.bool_))
    return [np.stack([xs[a:b], ys[a:b]], axis=1) for a, b in zip(starts[:-1], starts[1:],
                                                                strict=True)]


def simplify_loops(blocked: np.ndarray, tolerance: float = 0.5, lookahead: int = 16,
                   keep_cells: bool = False, small: int = 8) -> np.ndarray:
    """Trace `blocked` (see `trace_loops`) and cut every loop into maximal straight
    segments: from each breakpoint the farthest point (a corner or the midpoint of a
    boundary run, scanning `lookahead` points past the last that fits) whose chord keeps
    every corner and run midpoint in between within `tolerance` [cells] of it. With
    `keep_cells`, a chord must also keep the centres of the cells along the boundary
    strictly on their side.

    Returns (S, 4) float64 segments (x0, y0, x1, y1) in cell units (x = column, y = row).
    """
    xs, ys, starts = _trace(np.ascontiguousarray(blocked, dtype=np.bool_))
    if xs.shape[0] == 0:
        return np.zeros((0, 4))
    return _simplify(xs.astype(np.float64), ys.astype(np.float64), starts, float(tolerance),
                     int(lookahead), bool(keep_cells), int(small))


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


@numba.njit(cache=True)
def _point_seg(px, py, seg, k):
    return _dist_to_chord(px, py, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3])


@numba.njit(cache=True)
def _to_segments(b, seg, tol, step):
    """Largest distance [cells] from points every `step` along the free/blocked cell edges
    of `b` to the nearest segment, exact up to `tol` (farther reads > tol)."""
    h, w = b.shape
    size = 4.0
    nbx, nby = int(w / size) + 2, int(h / size) + 2
    count = np.zeros(nbx * nby + 1, np.int64)
    grow = tol + 0.01  # margin: a point exactly tol away still finds its segment
    for pass_ in range(2):  # bucket the segments (bounding box grown by tol)
        if pass_ == 1:
            for i in range(nbx * nby):
                count[i + 1] += count[i]
            fill = count[:-1].copy()
            idx = np.empty(count[-1], np.int64)
        for k in range(seg.shape[0]):
            x0 = max(int((min(seg[k, 0], seg[k, 2]) - grow) / size), 0)
            x1 = min(int((max(seg[k, 0], seg[k, 2]) + grow) / size), nbx - 1)
            y0 = max(int((min(seg[k, 1], seg[k, 3]) - grow) / size), 0)
            y1 = min(int((max(seg[k, 1], seg[k, 3]) + grow) / size), nby - 1)
            for bx in range(x0, x1 + 1):
                for by in range(y0, y1 + 1):
                    if pass_ == 0:
                        count[by * nbx + bx + 1] += 1
                    else:
                        idx[fill[by * nbx + bx]] = k
                        fill[by * nbx + bx] += 1
    worst = 0.0
    n = int(round(1.0 / step))
    for r in range(-1, h + 1):
        for c in range(-1, w + 1):
            here = _blocked(b, r, c)
            for d in range(2):  # the edge to the right (d 0) and above (d 1) of the cell
                if here == (_blocked(b, r, c + 1) if d == 0 else _blocked(b, r + 1, c)):
                    continue
                for t in range(n + 1):
                    px = c + 1.0 if d == 0 else c + t / n
                    py = r + t / n if d == 0 else r + 1.0
                    bk = min(max(int(py / size), 0), nby - 1) * nbx + \
                        min(max(int(px / size), 0), nbx - 1)
                    best = np.inf
                    for j in range(count[bk], count[bk + 1]):
                        best = min(best, _point_seg(px, py, seg, idx[j]))
                    worst = max(worst, best)
    return worst


@numba.njit(cache=True)
def _to_boundary(b, seg, step):
    """Largest distance [cells] from points every `step` along the segments to the
    nearest free/blocked cell edge of `b`, exact up to 1 cell (farther reads >= 1)."""
    worst = 0.0
    for k in range(seg.shape[0]):
        length = math.hypot(seg[k, 2] - seg[k, 0], seg[k, 3] - seg[k, 1])
        n = max(int(math.ceil(length / step)), 1)
        for t in range(n + 1):
            px = seg[k, 0] + (seg[k, 2] - seg[k, 0]) * t / n
            py = seg[k, 1] + (seg[k, 3] - seg[k, 1]) * t / n
            pc, pr = int(math.floor(px)), int(math.floor(py))
            best = 1.0
            for r in range(pr - 1, pr + 2):
                for c in range(pc - 1, pc + 2):
                    here = _blocked(b, r, c)
                    if here != _blocked(b, r, c + 1):  # edge x = c + 1, y in [r, r + 1]
                        best = min(best, _dist_to_chord(px, py, c + 1.0, r, c + 1.0, r + 1.0))
                    if here != _blocked(b, r + 1, c):  # edge y = r + 1, x in [c, c + 1]
                        best = min(best, _dist_to_chord(px, py, c, r + 1.0, c + 1.0, r + 1.0))
            worst = max(worst, best)
    return worst


def boundary_deviation(blocked: np.ndarray, seg_cells: np.ndarray, step: float = 0.1
                       ) -> tuple[float, float]:
    """How far the cell-unit segments (S, 4) lie from the free/blocked cell boundary of
    `blocked` (outside the map blocked), both ways [cells]: the largest distance from a
    point of the boundary to the nearest segment, and from a point of a segment to the
    nearest boundary edge, over points every `step` cells (so each is exact to within
    step / 2). Values above 0.5 cell read as "more than 0.5" (up to 1 or inf)."""
    b = np.ascontiguousarray(blocked, dtype=np.bool_)
    seg = np.ascontiguousarray(np.asarray(seg_cells, dtype=np.float64).reshape(-1, 4))
    if not (0.0 < step <= 0.5):
        raise ValueError(f"step must be in (0, 0.5] cells, got {step!r}")
    return float(_to_segments(b, seg, 0.5, step)), float(_to_boundary(b, seg, step))


def geometry_of(blocked: np.ndarray, tolerance: float = 0.5, keep_cells: bool = False
                ) -> np.ndarray:
    """Cell-unit segments (S, 4) for `blocked` (see `simplify_loops`), verified: every
    point of the cell boundary within `tolerance` of a segment and every point of a
    segment within `tolerance` of the cell boundary (`boundary_deviation`, 1e-9 cell of
    rounding allowed). With `keep_cells` every cell centre must also keep its side
    (`classify_cells`). A stricter tolerance is used if a check fails (0 = the exact
    traced boundary, which passes both)."""
    for tol in (tolerance, 0.5 * tolerance, 0.0):
        seg = simplify_loops(blocked, tol, keep_cells=keep_cells)
        fwd, back = boundary_deviation(blocked, seg, 0.25)
        ok = max(fwd, back) <= tol + 1e-9
        if ok and keep_cells:
            ok = np.array_equal(classify_cells(seg, blocked.shape), blocked)
        if ok:
            return seg
        log.warning("map geometry at tolerance %.3f cells fails its check; retrying", tol)
    raise AssertionError("traced boundary does not reproduce the grid")  # pragma: no cover
