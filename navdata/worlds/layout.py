"""Shared building blocks of the generators: coarse cell layouts → wall segments, obstacles.

A layout is a grid of square cells of side `cell` [m] (row = y, col = x, cell (0, 0)
at `origin`). Walls run along cell edges; an edge mask marks which edges carry a
wall, and collinear runs of wall edges are merged into single segments so that
segment counts stay modest.

Edge masks:
    ``wall_h`` bool (R + 1, C): horizontal edge at y = oy + i·cell between rows i-1 and i,
    spanning column j.
    ``wall_v`` bool (R, C + 1): vertical edge at x = ox + j·cell between columns j-1 and j,
    spanning row i.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navdata.exactmath import fma
from navdata.worlds.grid import free_components, inflate, occupancy_grid
from navdata.worlds.params import ROBOT_RADIUS
from navdata.worlds.world import World

__all__ = [
    "edges_from_labels",
    "segments_from_edges",
    "box_segments",
    "obstacle_gap",
    "connectivity_ok",
]


def edges_from_labels(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wall edge masks between cells of different labels (-1 = solid, >= 0 = a region).

    Edges between a region and the outside of the layout are walls too, so a layout
    is always closed. Returns ``(wall_h (R+1, C), wall_v (R, C+1))``.
    """
    lab = np.pad(np.asarray(labels), 1, constant_values=-1)
    wall_h = lab[:-1, 1:-1] != lab[1:, 1:-1]
    wall_v = lab[1:-1, :-1] != lab[1:-1, 1:]
    return wall_h, wall_v


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True along axis 1 of a (K, M) mask → (line, start, end) with end exclusive."""
    k, m = mask.shape
    padded = np.zeros((k, m + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    d = np.diff(padded, axis=1)
    line_s, start = np.nonzero(d == 1)
    _, end = np.nonzero(d == -1)
    return line_s, start, end


def segments_from_edges(
    wall_h: np.ndarray, wall_v: np.ndarray, cell: float, origin: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Merge wall edge masks into segments (S, 4) [m] (horizontal runs first, then
    vertical; each row ordered, so the output is deterministic)."""
    ox, oy = origin
    i, s, e = _runs(np.asarray(wall_h, dtype=bool))
    hor = np.column_stack([ox + s * cell, oy + i * cell, ox + e * cell, oy + i * cell])
    j, s, e = _runs(np.asarray(wall_v, dtype=bool).T)
    ver = np.column_stack([ox + j * cell, oy + s * cell, ox + j * cell, oy + e * cell])
    return np.concatenate([hor, ver]).astype(np.float64).reshape(-1, 4)


def box_segments(cx: float, cy: float, hx: float, hy: float, yaw: float = 0.0) -> np.ndarray:
    """The 4 sides (4, 4) [m] of a box centred at (cx, cy) with half sizes (hx, hy) [m],
    rotated by yaw [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    # (x, y) @ [[c, s], [-s, c]] as fma(y, ·, x·c): the bits of the FMA BLAS kernels these
    # worlds were pinned with (a matmul's bits depend on the kernel the CPU selects: e.g.
    # OpenBLAS's non-FMA kernels give other world hashes), now without BLAS.
    rot = np.array([(fma(float(y), -s, float(x) * c), fma(float(y), c, float(x) * s))
                    for x, y in local])
    pts = rot + (cx, cy)
    return np.column_stack([pts, np.roll(pts, -1, axis=0)])


def point_seg_dist(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(P, 2) points × (S, 4) segments → (P, S) distances."""
    a = seg[None, :, :2]
    d = seg[None, :, 2:] - a
    dd = (d**2).sum(-1)
    ap = p[:, None, :] - a
    t = np.clip((ap * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.sqrt(((ap - t[..., None] * d) ** 2).sum(-1))


@numba.njit(cache=True)
def nearest_segment(px: float, py: float, seg: np.ndarray) -> tuple[int, float]:
    """Index of, and distance [m] to, the segment (S, 4) nearest to point (px, py)
    (first one on ties; (-1, inf) if there are none). Same arithmetic as
    `point_seg_dist`, so both agree bit for bit."""
    best, k = np.inf, -1
    for i in range(seg.shape[0]):
        dx, dy = seg[i, 2] - seg[i, 0], seg[i, 3] - seg[i, 1]
        dd = dx * dx + dy * dy
        ax, ay = px - seg[i, 0], py - seg[i, 1]
        t = (ax * dx + ay * dy) / (dd if dd > 0 else 1.0)
        t = min(max(t, 0.0), 1.0)
        ex, ey = ax - t * dx, ay - t * dy
        d = math.sqrt(ex * ex + ey * ey)
        if d < best:
            best, k = d, i
    return k, best


def obstacle_gap(
    obs_segments: np.ndarray,
    obs_circle: np.ndarray | None,
    segments: np.ndarray,
    circles: np.ndarray,
    ignore_touching: bool = False,
) -> float:
    """Exact distance [m] between one obstacle (box sides (4, 4) or a circle (3,)) and
    the other geometry (segments (S, 4), circles (C, 3)); 0 if they overlap, inf if
    there is no other geometry.

    With `ignore_touching`, segments that touch (closer than 1 mm) without crossing or
    entering the box (the wall a piece of furniture stands against) are left out.
    (A new obstacle lying wholly inside an existing box is not detected; with gaps
    >= 0.8 m and boxes <= 1.6 m it cannot happen.)
    """
    seg = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
    cir = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    if obs_circle is not None:
        c = np.asarray(obs_circle, dtype=np.float64)
        return float(_circle_gap(c[0], c[1], c[2], seg, cir))
    box = np.ascontiguousarray(obs_segments, dtype=np.float64).reshape(-1, 4)
    return float(_box_gap(box, seg, cir, ignore_touching))


@numba.njit(cache=True)
def _pt_seg(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    t = 0.0 if dd <= 0 else ((px - ax) * dx + (py - ay) * dy) / dd
    t = min(max(t, 0.0), 1.0)
    qx, qy = ax + t * dx - px, ay + t * dy - py
    return math.sqrt(qx * qx + qy * qy)


@numba.njit(cache=True)
def _seg_seg(a, b):
    """Distance between segments a, b (4,) each; -1 if they properly cross."""
    def orient(px, py, qx, qy, rx, ry):
        return (qx - px) * (ry - py) - (qy - py) * (rx - px)

    o1 = orient(a[0], a[1], a[2], a[3], b[0], b[1])
    o2 = orient(a[0], a[1], a[2], a[3], b[2], b[3])
    o3 = orient(b[0], b[1], b[2], b[3], a[0], a[1])
    o4 = orient(b[0], b[1], b[2], b[3], a[2], a[3])
    if o1 * o2 < 0 and o3 * o4 < 0:
        return -1.0
    return min(
        _pt_seg(a[0], a[1], b[0], b[1], b[2], b[3]),
        _pt_seg(a[2], a[3], b[0], b[1], b[2], b[3]),
        _pt_seg(b[0], b[1], a[0], a[1], a[2], a[3]),
        _pt_seg(b[2], b[3], a[0], a[1], a[2], a[3]),
    )


@numba.njit(cache=True)
def _in_box(px, py, box):
    pos = 0
    neg = 0
    for k in range(box.shape[0]):
        cr = (box[k, 2] - box[k, 0]) * (py - box[k, 1]) - (box[k, 3] - box[k, 1]) * (px - box[k, 0])
        if cr > 0:
            pos += 1
        elif cr < 0:
            neg += 1
    return pos == box.shape[0] or neg == box.shape[0]


@numba.njit(cache=True)
def _box_gap(box, seg, cir, ignore_touching):
    best = np.inf
    for i in range(seg.shape[0]):
        d = np.inf
        for k in range(box.shape[0]):
            d = min(d, _seg_seg(box[k], seg[i]))
        if _in_box(seg[i, 0], seg[i, 1], box) or _in_box(seg[i, 2], seg[i, 3], box):
            d = -1.0
        # Overlaps (crossing, inside: -1) always count; mere contact may be ignored.
        if ignore_touching and 0.0 <= d < 1e-3:
            continue
        best = min(best, d)
    for i in range(cir.shape[0]):
        d = np.inf
        for k in range(box.shape[0]):
            d = min(d, _pt_seg(cir[i, 0], cir[i, 1], box[k, 0], box[k, 1], box[k, 2], box[k, 3]))
        d = 0.0 if _in_box(cir[i, 0], cir[i, 1], box) else d - cir[i, 2]
        best = min(best, d)
    return max(best, 0.0)


@numba.njit(cache=True)
def _circle_gap(cx, cy, r, seg, cir):
    best = np.inf
    for i in range(seg.shape[0]):
        best = min(best, _pt_seg(cx, cy, seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3]) - r)
    for i in range(cir.shape[0]):
        best = min(best, math.hypot(cx - cir[i, 0], cy - cir[i, 1]) - r - cir[i, 2])
    return max(best, 0.0)


def connectivity_ok(
    world: World,
    probe_xy: np.ndarray,
    robot_radius: float = ROBOT_RADIUS,
    resolution: float = 0.1,
    max_pocket: float = 2.0,
) -> bool:
    """Whether the free space the layout meant to be usable is connected for the robot.

    `probe_xy` (P, 2) [m] are points that should be usable (e.g. centres of the
    layout's free cells). On the grid inflated by robot_radius + half a cell diagonal
    (4-connected), the component holding most probes must be the largest component
    of the whole grid, and every other component holding a probe must be a pocket
    of at most `max_pocket` [m²] (a box interior, a nook behind furniture), never a
    cut-off room or corridor.
    """
    grid = occupancy_grid(world, resolution)
    inf = inflate(grid, robot_radius + 0.5 * math.sqrt(2) * resolution)
    labels, sizes = free_components(inf)
    rc = grid.world_to_cell(np.asarray(probe_xy, dtype=np.float64).reshape(-1, 2))
    rc = rc[grid.in_bounds(rc)]
    lab = labels[rc[:, 0], rc[:, 1]]
    lab = lab[lab >= 0]
    if len(lab) == 0:
        return False
    counts = np.bincount(lab)
    main = int(np.argmax(counts))
    if sizes[main] != sizes.max():
        return False
    others = np.flatnonzero(counts > 0)
    others = others[others != main]
    return bool((sizes[others] * resolution**2 <= max_pocket).all())
