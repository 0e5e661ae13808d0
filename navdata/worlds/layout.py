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

import numpy as np

from navdata.worlds.grid import free_components, inflate, occupancy_grid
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
    local = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    pts = local @ np.array([[c, s], [-s, c]]) + (cx, cy)
    return np.column_stack([pts, np.roll(pts, -1, axis=0)])


def _point_seg_dist(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(P, 2) points × (S, 4) segments → (P, S) distances."""
    a = seg[None, :, :2]
    d = seg[None, :, 2:] - a
    dd = (d**2).sum(-1)
    ap = p[:, None, :] - a
    t = np.clip((ap * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.sqrt(((ap - t[..., None] * d) ** 2).sum(-1))


def obstacle_gap(
    obs_segments: np.ndarray,
    obs_circle: np.ndarray | None,
    segments: np.ndarray,
    circles: np.ndarray,
    ignore_touching: bool = False,
) -> float:
    """Exact distance [m] between one obstacle (box sides (4, 4) or a circle (3,)) and
    the other geometry (segments (S, 4), circles (C, 3)); inf if there is none.

    With `ignore_touching`, segments at distance < 1 mm (the wall a piece of furniture
    stands against) are left out. Segment–segment distance between non-crossing
    segments is attained at an endpoint, so endpoint distances give it exactly; a
    crossing makes the obstacle overlap, reported as 0.
    """
    seg = segments.reshape(-1, 4)
    cir = circles.reshape(-1, 3)
    if obs_circle is not None:
        c = np.asarray(obs_circle, dtype=np.float64)
        d_seg = _point_seg_dist(c[None, :2], seg)[0] - c[2] if len(seg) else np.empty(0)
        d_cir = np.hypot(cir[:, 0] - c[0], cir[:, 1] - c[1]) - cir[:, 2] - c[2]
    else:
        box = obs_segments.reshape(-1, 4)
        corners = box[:, :2]
        if len(seg):
            ends = np.concatenate([seg[:, :2], seg[:, 2:]])
            d1 = _point_seg_dist(corners, seg).min(axis=0)
            d2 = _point_seg_dist(ends, box).min(axis=1).reshape(2, -1).min(axis=0)
            d_seg = np.minimum(d1, d2)
            inside = _inside_box(ends, box).reshape(2, -1).any(axis=0)
            d_seg = np.where(inside, 0.0, d_seg)
        else:
            d_seg = np.empty(0)
        d_cir = (
            _point_seg_dist(cir[:, :2], box).min(axis=1) - cir[:, 2] if len(cir) else np.empty(0)
        )
        if len(cir):
            d_cir = np.where(_inside_box(cir[:, :2], box), 0.0, d_cir)
    if ignore_touching and len(d_seg):
        d_seg = d_seg[d_seg >= 1e-3]
    vals = np.concatenate([np.atleast_1d(d_seg), np.atleast_1d(d_cir)])
    return float(max(vals.min(), 0.0)) if len(vals) else math.inf


def _inside_box(p: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Whether points (P, 2) lie inside the convex quad given by its 4 sides (4, 4)."""
    a = box[:, :2]
    d = box[:, 2:] - a
    cross = d[None, :, 0] * (p[:, None, 1] - a[None, :, 1]) - d[None, :, 1] * (
        p[:, None, 0] - a[None, :, 0]
    )
    return (cross > 0).all(axis=1) | (cross < 0).all(axis=1)


def connectivity_ok(
    world: World,
    probe_xy: np.ndarray,
    robot_radius: float = 0.105,
    resolution: float = 0.1,
    min_fraction: float = 0.97,
) -> bool:
    """Whether the free space the layout meant to be usable is connected for the robot.

    `probe_xy` (P, 2) [m] are points that should be reachable (e.g. centres of the
    layout's free cells). On the grid inflated by robot_radius + half a cell diagonal,
    the probes that fall on free cells must lie in one 4-connected component, up to
    a fraction 1 - `min_fraction` of them (pockets behind furniture), and at least
    half of all probes must be free at all.
    """
    grid = occupancy_grid(world, resolution)
    inf = inflate(grid, robot_radius + 0.5 * math.sqrt(2) * resolution)
    labels, sizes = free_components(inf)
    rc = grid.world_to_cell(np.asarray(probe_xy, dtype=np.float64).reshape(-1, 2))
    rc = rc[grid.in_bounds(rc)]
    lab = labels[rc[:, 0], rc[:, 1]]
    lab = lab[lab >= 0]
    if len(lab) < 0.5 * len(probe_xy) or len(lab) == 0:
        return False
    counts = np.bincount(lab)
    main = int(np.argmax(counts))
    return bool(counts[main] >= min_fraction * len(lab) and sizes[main] == sizes.max())
