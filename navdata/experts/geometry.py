"""Exact distances between points / segments and a world's geometry (numba kernels).

The planner checks its grid and its post-processed paths against the exact
geometry of the `World` (zero-thickness segments, solid discs), not against the
grid, so a path it hands out is collision-free for the robot's disc up to float
precision. Distances are in metres; a point inside a disc has negative clearance.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navdata.worlds.world import World


@njit(cache=True, inline="always")
def point_segment_dist(px, py, x0, y0, x1, y1):  # type: ignore[no-untyped-def]
    dx = x1 - x0
    dy = y1 - y0
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - x0) * dx + (py - y0) * dy) / ll
        t = min(1.0, max(0.0, t))
    ex = x0 + t * dx - px
    ey = y0 + t * dy - py
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def points_clearance_kernel(points, segments, circles, bounds):  # type: ignore[no-untyped-def]
    """(P, 2) points -> (P,) distance to the nearest segment/disc [m]; -1 outside bounds."""
    n = points.shape[0]
    out = np.empty(n)
    for i in range(n):
        px = points[i, 0]
        py = points[i, 1]
        if px < bounds[0] or py < bounds[1] or px > bounds[2] or py > bounds[3]:
            out[i] = -1.0
            continue
        best = np.inf
        for s in range(segments.shape[0]):
            d = point_segment_dist(
                px, py, segments[s, 0], segments[s, 1], segments[s, 2], segments[s, 3]
            )
            if d < best:
                best = d
        for c in range(circles.shape[0]):
            d = math.hypot(px - circles[c, 0], py - circles[c, 1]) - circles[c, 2]
            if d < best:
                best = d
        out[i] = best
    return out


@njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):  # type: ignore[no-untyped-def]
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True, inline="always")
def seg_seg_dist(ax, ay, bx, by, cx, cy, dx, dy):  # type: ignore[no-untyped-def]
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
        (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)
    ):
        return 0.0
    d = point_segment_dist(ax, ay, cx, cy, dx, dy)
    d = min(d, point_segment_dist(bx, by, cx, cy, dx, dy))
    d = min(d, point_segment_dist(cx, cy, ax, ay, bx, by))
    d = min(d, point_segment_dist(dx, dy, ax, ay, bx, by))
    return d


@njit(cache=True)
def segments_clearance_kernel(segs, segments, circles, bounds):  # type: ignore[no-untyped-def]
    """(Q, 4) query segments -> (Q,) exact distance to the geometry [m]; -1 if leaving bounds."""
    n = segs.shape[0]
    out = np.empty(n)
    for i in range(n):
        ax, ay, bx, by = segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3]
        if (
            min(ax, bx) < bounds[0]
            or min(ay, by) < bounds[1]
            or max(ax, bx) > bounds[2]
            or max(ay, by) > bounds[3]
        ):
            out[i] = -1.0
            continue
        best = np.inf
        for s in range(segments.shape[0]):
            d = seg_seg_dist(
                ax, ay, bx, by, segments[s, 0], segments[s, 1], segments[s, 2], segments[s, 3]
            )
            if d < best:
                best = d
        for c in range(circles.shape[0]):
            d = point_segment_dist(circles[c, 0], circles[c, 1], ax, ay, bx, by) - circles[c, 2]
            if d < best:
                best = d
        out[i] = best
    return out


def points_clearance(world: World, points: np.ndarray) -> np.ndarray:
    """Exact clearance (P,) [m] of (P, 2) points [m]; -1 for points outside the bounds."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    return points_clearance_kernel(pts, world.segments, world.circles, np.asarray(world.bounds))


def segments_clearance(world: World, segs: np.ndarray) -> np.ndarray:
    """Exact clearance (Q,) [m] of (Q, 4) segments (x0, y0, x1, y1) [m]; -1 if out of bounds."""
    s = np.ascontiguousarray(np.asarray(segs, dtype=np.float64).reshape(-1, 4))
    return segments_clearance_kernel(s, world.segments, world.circles, np.asarray(world.bounds))
