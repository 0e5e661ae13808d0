"""Batched exact 2D lidar: numba ray casting over packed worlds, and a brute-force reference.

Beam k of a B-beam scan points at angle k·2π/B counter-clockwise from the robot's
heading and returns the distance to the first segment or circle it hits, clipped to
[range_min, range_max]; a beam that hits nothing within range_max reads range_max.

The fast caster is a per-env angular sweep: for every item of the env's world within
range_max it computes the (small) interval of beam angles the item subtends and
intersects only those beams with it, exactly (the same ray/segment and ray/circle
formulas as the reference, evaluated in the robot frame). A world with S segments
costs O(S + B·depth) per scan, where depth is the number of items a beam crosses.
It also returns the exact clearance (distance from the lidar centre to the nearest
item), which the simulator reports. `scan_reference` is pure numpy: every ray against
every item, no culling, used by the tests.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from navdata import exactmath
from navdata.sim.geometry import (
    CULL_MIN_ITEMS,
    GRID_CELL,
    M_CELL_OFF,
    M_CIR_CNT,
    M_CIR_OFF,
    M_ITEM_OFF,
    M_NX,
    M_NY,
    M_SEG_CNT,
    M_SEG_OFF,
    M_VCELL_OFF,
    M_VIS_OFF,
    drop_stale_numba_cache,
    point_segment_distance,
    ring_cells,
)
from navdata.sim.pack import WorldPack
from navdata.sim.threads import parallel_guard
from navdata.worlds.world import World

drop_stale_numba_cache(__file__, "geometry.py")

_S_EPS = 1e-9
"""Tolerance on the segment parameter, so a ray through a shared corner hits one of the
two segments despite rounding (both the fast and the reference caster use it)."""


def beam_table(beams: int) -> np.ndarray:
    """(2, beams) float64 beam directions in the robot frame: row 0 cos, row 1 sin (rows
    contiguous so the per-segment beam loop vectorises); a fresh copy of a cached table.
    The C library's cos/sin (`navdata.exactmath`), not numpy's per-CPU SIMD ones."""
    return _beam_table(int(beams)).copy()


@functools.lru_cache(maxsize=16)
def _beam_table(beams: int) -> np.ndarray:
    ang = np.arange(beams) * (2.0 * np.pi / beams)
    return np.ascontiguousarray(np.stack([exactmath.cos(ang), exactmath.sin(ang)]))


_ATAN_ERR = 5e-4
"""Bound on |fast_atan2 − atan2| [rad] (the polynomial's measured max error is 2.1e-4);
beam intervals are widened by twice it so no beam an item subtends is skipped."""


@numba.njit(cache=True, inline="always")
def fast_atan2(y, x):
    """atan2 to within _ATAN_ERR, used only to pick candidate beams (never for ranges)."""
    ax, ay = abs(x), abs(y)
    mx, mn = max(ax, ay), min(ax, ay)
    if mx == 0.0:
        return 0.0
    a = mn / mx
    s = a * a
    r = ((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s * a + a
    if ay > ax:
        r = 1.5707963267948966 - r
    if x < 0.0:
        r = 3.141592653589793 - r
    if y < 0.0:
        r = -r
    return r


@numba.njit(cache=True, inline="always")
def _wrap_index(k, beams):
    # Candidate indices come from angles in [-3π/2 - ε, 2π + ε]: one add or subtract wraps
    # them (cheaper than an integer modulo in the innermost loop); the loops are for safety.
    while k < 0:
        k += beams
    while k >= beams:
        k -= beams
    return k


@numba.njit(cache=True, error_model="numpy")
def _segment_run(ax, ay, ex, ey, nt, cosb, sinb, out):
    """Every beam of the (sliced) tables against the robot-frame segment a + s·e.

    Ray k hits where t·u = a + s·e: t = nt / den, s = ns / den with den = u × e,
    nt = a × e (the same for every beam), ns = a × u. The s test is done multiplied by
    den² so only t needs a division; a parallel beam (den = 0) gives t = ±inf or NaN,
    which fails the tests. Written without early exits so LLVM vectorises it.
    """
    for k in range(out.shape[0]):
        ux, uy = cosb[k], sinb[k]
        den = ux * ey - uy * ex
        ns_den = (ax * uy - ay * ux) * den
        d2 = den * den
        t = nt / den
        ok = (t > 0.0) and (ns_den >= -_S_EPS * d2) and (ns_den <= (1.0 + _S_EPS) * d2) \
            and (t < out[k])
        out[k] = t if ok else out[k]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _segment_run_wrapped(ax, ay, ex, ey, nt, cosb, sinb, out, k0, n):
    """`_segment_run` over beams k0..k0+n-1 modulo the beam count (0 <= k0 < beams,
    n <= beams): the slice up to the last beam, then the wrapped rest from beam 0."""
    beams = out.shape[0]
    hi = min(k0 + n, beams)
    _segment_run(ax, ay, ex, ey, nt, cosb[k0:hi], sinb[k0:hi], out[k0:hi])
    if k0 + n > beams:
        hi = k0 + n - beams
        _segment_run(ax, ay, ex, ey, nt, cosb[:hi], sinb[:hi], out[:hi])


@numba.njit(cache=True, error_model="numpy", inline="always")
def _segment_beams(ax, ay, bx, by, beams):
    """(first beam, count) of the beams the robot-frame segment a-b may subtend."""
    step = 2.0 * math.pi / beams
    a0 = fast_atan2(ay, ax)
    span = fast_atan2(ax * by - ay * bx, ax * bx + ay * by)  # signed angle a -> b
    lo = a0 if span >= 0.0 else a0 + span
    if lo < 0.0:
        lo += 2.0 * math.pi
    k0 = int(math.ceil((lo - 2.0 * _ATAN_ERR) / step))
    k1 = int(math.floor((lo + abs(span) + 2.0 * _ATAN_ERR) / step))
    return _wrap_index(k0, beams), min(k1 - k0 + 1, beams)


@numba.njit(cache=True, inline="always")
def _all_below(out, k0, k1, below):
    """Whether every beam k0..k1-1 (indices taken modulo the beam count; at most one
    wrap, k1 - k0 <= beams + 2) reads less than `below`."""
    beams = out.shape[0]
    while k0 < 0:
        k0 += beams
        k1 += beams
    for kk in range(k0, k1):
        k = kk - beams if kk >= beams else kk
        if k >= beams:
            k -= beams
        if out[k] >= below:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _sweep_segment(ax, ay, bx, by, cosb, sinb, out, dist=-1.0):
    """Intersect the beams the robot-frame segment a-b subtends with it (min into out).
    With `dist` (the segment's distance from the lidar) >= 0, a segment whose beams all
    already read less than dist is skipped: it can shorten none of them. Returns the
    beams swept, k0..k1-1 (modulo the beam count; empty if skipped)."""
    beams = out.shape[0]
    k0, n = _segment_beams(ax, ay, bx, by, beams)
    if dist >= 0.0:
        # a hit is never nearer than dist; the margin covers t's rounding, so a skip never
        # changes a reading
        below = dist - 1e-9 * (1.0 + dist)
        if _all_below(out, k0, k0 + n, below):
            return 0, 0
    ex, ey = bx - ax, by - ay
    _segment_run_wrapped(ax, ay, ex, ey, ax * ey - ay * ex, cosb, sinb, out, k0, n)
    return k0, k0 + n


_SCALAR_MAX = 16
"""Segments subtending more beams than this are swept by the vectorised `_segment_run`."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def _sweep_segment_scalar(ax, ay, bx, by, cosb, sinb, out):
    """`_sweep_segment` without the skip test, one beam at a time: the same formula for
    every beam (so the same readings), cheaper than the sliced, vectorised run for the
    few beams a wall piece of a culled scan usually subtends."""
    beams = out.shape[0]
    k, n = _segment_beams(ax, ay, bx, by, beams)
    ex, ey = bx - ax, by - ay
    nt = ax * ey - ay * ex
    if n > _SCALAR_MAX:
        _segment_run_wrapped(ax, ay, ex, ey, nt, cosb, sinb, out, k, n)
        return
    for _ in range(n):
        ux, uy = cosb[k], sinb[k]
        den = ux * ey - uy * ex
        ns_den = (ax * uy - ay * ux) * den
        d2 = den * den
        t = nt / den
        v = out[k]
        ok = (t > 0.0) & (ns_den >= -_S_EPS * d2) & (ns_den <= (1.0 + _S_EPS) * d2) & (t < v)
        out[k] = t if ok else v  # branch-free: the beam's outcome is hard to predict
        k = k + 1 if k + 1 < beams else 0


@numba.njit(cache=True, error_model="numpy")
def _sweep_circle(px, py, r, dirs, out, dist=-1.0):
    """Intersect the beams the robot-frame circle subtends with it (min into out); with
    `dist` >= 0 (its surface distance) skipped when all those beams read nearer (as in
    `_sweep_segment`). Returns the beams swept, k0..k1-1 (modulo the beam count)."""
    beams = dirs.shape[1]
    dd = px * px + py * py
    if dd <= r * r:  # lidar inside the disc: every beam is blocked at once
        for k in range(beams):
            out[k] = 0.0
        return 0, beams
    step = 2.0 * math.pi / beams
    half = math.asin(r / math.sqrt(dd))
    phi = fast_atan2(py, px)
    k0 = int(math.ceil((phi - half - _ATAN_ERR) / step)) - 1
    k1 = int(math.floor((phi + half + _ATAN_ERR) / step)) + 1
    if dist >= 0.0:
        below = dist - 1e-9 * (1.0 + dist)
        if _all_below(out, k0, k1 + 1, below):
            return 0, 0
    for kk in range(k0, k1 + 1):
        k = _wrap_index(kk, beams)
        proj = px * dirs[0, k] + py * dirs[1, k]
        disc = r * r - dd + proj * proj
        if proj > 0.0 and disc >= 0.0:
            t = proj - math.sqrt(disc)
            if t < out[k]:
                out[k] = t
    return k0, k1 + 1


@numba.njit(cache=True, error_model="numpy")
def scan_env(seg, cir, meta_row, x, y, th, dirs, range_min, range_max, out):
    """Exact scan of one env into out (B,); return the lidar centre's clearance [m]."""
    c, s = math.cos(th), math.sin(th)
    out[:] = np.inf
    clear = np.inf
    for j in range(meta_row[M_SEG_OFF], meta_row[M_SEG_OFF] + meta_row[M_SEG_CNT]):
        d = point_segment_distance(x, y, seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3])
        clear = min(clear, d)
        if d >= range_max:
            continue
        dx0, dy0, dx1, dy1 = seg[j, 0] - x, seg[j, 1] - y, seg[j, 2] - x, seg[j, 3] - y
        _sweep_segment(c * dx0 + s * dy0, -s * dx0 + c * dy0,
                       c * dx1 + s * dy1, -s * dx1 + c * dy1, dirs[0], dirs[1], out)
    for j in range(meta_row[M_CIR_OFF], meta_row[M_CIR_OFF] + meta_row[M_CIR_CNT]):
        dx, dy, r = cir[j, 0] - x, cir[j, 1] - y, cir[j, 2]
        d = math.sqrt(dx * dx + dy * dy) - r
        clear = min(clear, d)
        if d >= range_max:
            continue
        _sweep_circle(c * dx + s * dy, -s * dx + c * dy, r, dirs, out)
    for k in range(out.shape[0]):
        out[k] = min(max(out[k], range_min), range_max)
    return clear


_SECTOR = 8
"""Beams per sector of the culled scan's occlusion test (`_beams_below`)."""


@numba.njit(cache=True, inline="always")
def _beams_below(out, smax, k0, n, below):
    """Whether beams k0..k0+n-1 (modulo the beam count; 0 <= k0 < beams, n <= beams)
    all read less than `below`. smax[q] is an upper bound of the readings of sector q
    (beams q·_SECTOR ..): readings only decrease during a scan, so a bound stays valid
    without being updated after sweeps; a sector whose bound does not settle the
    question is tightened to its true maximum, then its beams in range are read."""
    beams = out.shape[0]
    kk, end = k0, k0 + n
    while kk < end:
        k = kk if kk < beams else kk - beams
        q = k // _SECTOR
        m = min(min(q * _SECTOR + _SECTOR, beams) - k, end - kk)
        if smax[q] >= below:
            mx = 0.0
            for j in range(q * _SECTOR, min(q * _SECTOR + _SECTOR, beams)):
                mx = max(mx, out[j])
            smax[q] = mx
            if mx >= below:
                for j in range(k, k + m):
                    if out[j] >= below:
                        return False
        kk += m
    return True


@numba.njit(cache=True, error_model="numpy", inline="always")
def _cell_hidden(x, y, c, s, bx, by, below, out, smax):
    """Whether every beam that can pass through the grid cell [bx, bx + GRID_CELL] x
    [by, by + GRID_CELL] from the lidar at (x, y) (heading cos c, sin s; the lidar
    outside the cell) already reads less than `below` (`_beams_below`): its items then
    change no reading through it. The beams are those between the cell's two silhouette
    corners (the corners that bound its angle as seen from the lidar), found as for a
    segment joining them (`_segment_beams`: widened by twice the atan error)."""
    g = GRID_CELL
    # silhouette corners: the near face's two corners when the lidar is level with the
    # cell, else the two corners off the line from the lidar to the cell
    if x < bx:
        x0, x1 = bx, bx + g
        if y < by:
            y0, y1 = by + g, by
        elif y > by + g:
            y0, y1 = by, by + g
        else:
            x1, y0, y1 = bx, by, by + g
    elif x > bx + g:
        x0, x1 = bx + g, bx
        if y < by:
            y0, y1 = by + g, by
        elif y > by + g:
            y0, y1 = by, by + g
        else:
            x1, y0, y1 = bx + g, by, by + g
    else:
        x0, x1 = bx, bx + g
        y0 = y1 = by if y < by else by + g
    dx0, dy0, dx1, dy1 = x0 - x, y0 - y, x1 - x, y1 - y
    k0, n = _segment_beams(c * dx0 + s * dy0, -s * dx0 + c * dy0,
                           c * dx1 + s * dy1, -s * dx1 + c * dy1, out.shape[0])
    return _beams_below(out, smax, k0, n, below)


@numba.njit(cache=True, error_model="numpy")
def scan_env_culled(seg, cir, cs, items, vs, vc, meta_row, ox, oy, list_range, x, y, th, dirs,
                    range_min, range_max, out):
    """`scan_env` with the same result, visiting only the items listed in acceleration-grid
    cells within range_max of the lidar (each once), in rings of cells nearest first so
    near walls fill the beams before far cells are tried, and a cell behind readings
    already nearer than it is skipped (`_cell_hidden`). The cells come from the lidar
    cell's visit list when the world has them (`navdata.sim.visibility`: vs/vc, built
    for ranges <= list_range [m]; empty cells and cells hidden from the whole lidar cell
    behind one wall left out), else from a ring walk (`ring_cells`). Segments are then
    swept without a per-item test (`_sweep_segment_scalar`: a test costs about as much as
    the few beams it would save), circles with one (`_sweep_circle`'s dist). The
    clearance is exact: when no item lies within range_max it falls back to every item.
    (One flat loop: the same logic split into a per-cell helper compiled to code twice
    as slow.)"""
    n_seg, n_cir = meta_row[M_SEG_CNT], meta_row[M_CIR_CNT]
    if n_seg + n_cir < CULL_MIN_ITEMS:
        return scan_env(seg, cir, meta_row, x, y, th, dirs, range_min, range_max, out)
    c, s = math.cos(th), math.sin(th)
    out[:] = np.inf
    clear = np.inf
    seen = np.zeros(n_seg + n_cir, np.bool_)
    smax = np.full((out.shape[0] + _SECTOR - 1) // _SECTOR, np.inf)  # bounds, see _beams_below
    nx, ny = meta_row[M_NX], meta_row[M_NY]
    ix0 = max(int(math.floor((x - range_max - ox) / GRID_CELL)), 0)
    ix1 = min(int(math.floor((x + range_max - ox) / GRID_CELL)), nx - 1)
    iy0 = max(int(math.floor((y - range_max - oy) / GRID_CELL)), 0)
    iy1 = min(int(math.floor((y + range_max - oy) / GRID_CELL)), ny - 1)
    c0, i0, s0, k0 = meta_row[M_CELL_OFF], meta_row[M_ITEM_OFF], meta_row[M_SEG_OFF], \
        meta_row[M_CIR_OFF]
    cx, cy = int(math.floor((x - ox) / GRID_CELL)), int(math.floor((y - oy) / GRID_CELL))
    if meta_row[M_VIS_OFF] >= 0 and range_max <= list_range and 0 <= cx < nx and 0 <= cy < ny:
        v = meta_row[M_VIS_OFF] + cx * ny + cy
        cells = vc[meta_row[M_VCELL_OFF] + vs[v]:meta_row[M_VCELL_OFF] + vs[v + 1]]
    else:
        cx, cy = min(max(cx, ix0), ix1), min(max(cy, iy0), iy1)
        cells = ring_cells(cs, c0, ny, cx, cy, ix0, ix1, iy0, iy1)
    for q in range(cells.shape[0]):
        cell = cells[q]
        ix = cell // ny
        iy = cell - ix * ny
        if ix < ix0 or ix > ix1 or iy < iy0 or iy > iy1:
            continue
        bx, by = ox + ix * GRID_CELL, oy + iy * GRID_CELL
        ex = max(bx - x, 0.0, x - bx - GRID_CELL)
        ey = max(by - y, 0.0, y - by - GRID_CELL)
        dd = ex * ex + ey * ey
        if dd > range_max * range_max:
            continue
        lo, hi = cs[c0 + cell], cs[c0 + cell + 1]
        if max(abs(ix - cx), abs(iy - cy)) >= 2:
            # skip a cell whose items were all swept already (a long wall, a large disc)
            # or that is farther than the nearest item so far (so it holds no nearer
            # point) and behind readings already nearer than it
            fresh = False
            for jj in range(lo, hi):
                if not seen[items[i0 + jj]]:
                    fresh = True
                    break
            if not fresh:
                continue
            dmin = math.sqrt(dd)
            below = dmin - 1e-9 * (1.0 + dmin)
            if below > clear and _cell_hidden(x, y, c, s, bx, by, below, out, smax):
                hi = lo
        for jj in range(lo, hi):
            k = items[i0 + jj]
            if seen[k]:
                continue
            seen[k] = True
            if k < n_seg:
                j = s0 + k
                d = point_segment_distance(x, y, seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3])
                clear = min(clear, d)
                if d >= range_max:
                    continue
                dx0, dy0 = seg[j, 0] - x, seg[j, 1] - y
                dx1, dy1 = seg[j, 2] - x, seg[j, 3] - y
                _sweep_segment_scalar(c * dx0 + s * dy0, -s * dx0 + c * dy0,
                                      c * dx1 + s * dy1, -s * dx1 + c * dy1, dirs[0],
                                      dirs[1], out)
            else:
                j = k0 + k - n_seg
                dx, dy, r = cir[j, 0] - x, cir[j, 1] - y, cir[j, 2]
                d = math.sqrt(dx * dx + dy * dy) - r
                clear = min(clear, d)
                if d >= range_max:
                    continue
                _sweep_circle(c * dx + s * dy, -s * dx + c * dy, r, dirs, out, d)
    if clear >= range_max:  # nothing in range: the nearest item may lie outside the cells
        for j in range(s0, s0 + n_seg):
            clear = min(clear, point_segment_distance(x, y, seg[j, 0], seg[j, 1], seg[j, 2],
                                                      seg[j, 3]))
        for j in range(k0, k0 + n_cir):
            clear = min(clear, math.sqrt((cir[j, 0] - x) ** 2 + (cir[j, 1] - y) ** 2) - cir[j, 2])
    for k in range(out.shape[0]):
        out[k] = min(max(out[k], range_min), range_max)
    return clear


@numba.njit(cache=True, parallel=True)
def _scan_batch(seg, cir, meta, env_slot, poses, dirs, range_min, range_max, out, clear):
    for i in numba.prange(poses.shape[0]):
        clear[i] = scan_env(seg, cir, meta[env_slot[i]], poses[i, 0], poses[i, 1], poses[i, 2],
                            dirs, range_min, range_max, out[i])


@numba.njit(cache=True, parallel=True)
def scan_batch_culled(seg, cir, cs, items, meta, origin, vs, vc, list_range, env_slot, poses,
                       dirs, range_min, range_max, out, clear):
    """`_scan_batch` through the acceleration grid (`scan_env_culled`; same results)."""
    for i in numba.prange(poses.shape[0]):
        k = env_slot[i]
        clear[i] = scan_env_culled(seg, cir, cs, items, vs, vc, meta[k], origin[k, 0],
                                   origin[k, 1], list_range, poses[i, 0], poses[i, 1],
                                   poses[i, 2], dirs, range_min, range_max, out[i])


@numba.njit(cache=True)
def scan_batch_culled_serial(seg, cir, cs, items, meta, origin, vs, vc, list_range, env_slot,
                              poses, dirs, range_min, range_max, out, clear):
    for i in range(poses.shape[0]):
        k = env_slot[i]
        clear[i] = scan_env_culled(seg, cir, cs, items, vs, vc, meta[k], origin[k, 0],
                                   origin[k, 1], list_range, poses[i, 0], poses[i, 1],
                                   poses[i, 2], dirs, range_min, range_max, out[i])


def cast_scans(
    worlds: list[World], poses: np.ndarray, beams: int, range_min: float, range_max: float,
    culled: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact scans of N poses, each in its own world.

    Args:
        worlds: N worlds (or one, shared by all poses).
        poses: (N, 3) x [m], y [m], θ [rad].
        culled: through the acceleration grid as the simulator scans (`scan_env_culled`,
            for worlds of >= CULL_MIN_ITEMS items); default every item (`scan_env`).
            Both give the same numbers.
    Returns:
        ranges (N, beams) float64 [m] and the lidar centre's clearance (N,) [m].
    """
    poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
    if len(worlds) == 1:
        worlds = list(worlds) * poses.shape[0]
    if len(worlds) != poses.shape[0]:
        raise ValueError(f"cast_scans: {len(worlds)} worlds for {poses.shape[0]} poses")
    pack = WorldPack(float(range_max) if culled else None)
    slots = np.array([pack.acquire(w) for w in worlds], np.int64)
    seg, cir, cs, items, meta, origin = pack.arrays()
    out = np.empty((poses.shape[0], beams))
    clear = np.empty(poses.shape[0])
    with parallel_guard():
        if culled:
            scan_batch_culled(seg, cir, cs, items, meta, origin, *pack.vis_arrays(), slots,
                              poses, beam_table(beams), float(range_min), float(range_max),
                              out, clear)
        else:
            _scan_batch(seg, cir, meta, slots, poses, beam_table(beams), float(range_min),
                        float(range_max), out, clear)
    return out, clear


def scan_reference(
    world: World, poses: np.ndarray, beams: int, range_min: float, range_max: float
) -> np.ndarray:
    """Brute-force exact scans (pure numpy): every ray against every segment and circle.

    Args:
        poses: (N, 3) x [m], y [m], θ [rad].
    Returns:
        (N, beams) float64 ranges [m].
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    items = max(len(world.segments) + len(world.circles), 1)
    chunk = max(1, 2_000_000 // (beams * items))
    if poses.shape[0] > chunk:
        return np.concatenate([
            scan_reference(world, poses[i : i + chunk], beams, range_min, range_max)
            for i in range(0, poses.shape[0], chunk)
        ])
    ang = poses[:, 2:3] + np.arange(beams) * (2.0 * np.pi / beams)  # (N, B)
    ux, uy = exactmath.cos(ang)[..., None], exactmath.sin(ang)[..., None]  # (N, B, 1)
    ox, oy = poses[:, 0, None, None], poses[:, 1, None, None]
    best = np.full(ang.shape, np.inf)
    seg = world.segments
    if len(seg):
        ax, ay = seg[:, 0] - ox, seg[:, 1] - oy  # (N, 1, S)
        ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = ux * ey - uy * ex
            t = (ax * ey - ay * ex) / den
            s = (ax * uy - ay * ux) / den
        ok = (den != 0) & (t > 0) & (s >= -_S_EPS) & (s <= 1 + _S_EPS)
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=2))
    cir = world.circles
    if len(cir):
        px, py, r = cir[:, 0] - ox, cir[:, 1] - oy, cir[:, 2]
        proj = px * ux + py * uy
        disc = r * r - (px * px + py * py) + proj * proj
        inside = (px * px + py * py) <= r * r
        with np.errstate(invalid="ignore"):
            t = np.where(inside, 0.0, proj - np.sqrt(disc))
        ok = inside | ((proj > 0) & (disc >= 0))
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=2))
    return np.clip(best, range_min, range_max)
