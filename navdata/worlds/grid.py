"""Occupancy grids derived from a `World`: rasterisation, distance field, inflation, flood fill.

Conventions (shared with the experts and eval):

* ``occupied`` is a bool array ``(H, W)``; **row index = y, column index = x**.
* ``origin`` is the (x, y) [m] of the lower-left corner of cell (0, 0); cell
  ``(r, c)`` covers ``[ox + c·res, ox + (c+1)·res) × [oy + r·res, oy + (r+1)·res)``.
* Connectivity (`reachable`, `free_components`) is **4-connected**, so a path never
  squeezes diagonally between two occupied cells.

A grid is always derived from the geometry, never the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navdata.worlds.world import World

__all__ = [
    "OccupancyGrid",
    "occupancy_grid",
    "distance_field",
    "inflate",
    "reachable",
    "free_components",
    "segment_distance",
]


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A boolean occupancy grid.

    Attributes:
        occupied: bool (H, W); row index = y, column index = x; True = blocked.
        origin: (x, y) [m] of the lower-left corner of cell (0, 0).
        resolution: cell side [m].
    """

    occupied: np.ndarray
    origin: tuple[float, float]
    resolution: float

    def __post_init__(self) -> None:
        occ = np.ascontiguousarray(np.asarray(self.occupied, dtype=bool))
        if occ.ndim != 2 or occ.shape[0] == 0 or occ.shape[1] == 0:
            raise ValueError(f"occupancy grid must be a non-empty 2D array, got {occ.shape}")
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"grid resolution must be positive, got {self.resolution!r}")
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "resolution", res)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) = (rows along y, columns along x)."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def free(self) -> np.ndarray:
        """bool (H, W), the complement of `occupied`."""
        return ~self.occupied

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Points (..., 2) (x, y) [m] → int64 (..., 2) (row, col); may be out of bounds."""
        xy = np.asarray(xy, dtype=np.float64)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """Cells (..., 2) (row, col) → float64 (..., 2) (x, y) [m] of the cell centres."""
        rc = np.asarray(rc, dtype=np.float64)
        x = self.origin[0] + (rc[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (rc[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def in_bounds(self, rc: np.ndarray) -> np.ndarray:
        """bool (...): whether cells (..., 2) (row, col) lie inside the grid."""
        rc = np.asarray(rc)
        h, w = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)

    def __repr__(self) -> str:
        return (
            f"OccupancyGrid(shape={self.shape}, origin={self.origin}, "
            f"resolution={self.resolution}, occupied={int(self.occupied.sum())})"
        )


# --- rasterisation ------------------------------------------------------------------------


def segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance [m] from points (M, 2) to segments (M, 4), row by row → (M,)."""
    p = np.asarray(points, dtype=np.float64)
    s = np.asarray(segments, dtype=np.float64)
    a = s[:, :2]
    d = s[:, 2:] - a
    dd = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", p - a, d) / np.where(dd > 0, dd, 1.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[:, None] * d
    return np.hypot(p[:, 0] - q[:, 0], p[:, 1] - q[:, 1])


_NEIGH = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)], dtype=np.int64)


def _mark_segments(occ: np.ndarray, segments: np.ndarray, origin, res: float, reach: float):
    if len(segments) == 0:
        return
    h, w = occ.shape
    step = res / 4.0
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    n_pts = np.ceil(lengths / step).astype(np.int64) + 1
    seg_idx = np.repeat(np.arange(len(segments)), n_pts)
    starts = np.cumsum(n_pts) - n_pts
    k = np.arange(seg_idx.size) - np.repeat(starts, n_pts)
    t = k / np.maximum(np.repeat(n_pts, n_pts) - 1, 1)
    s = segments[seg_idx]
    px = s[:, 0] + t * (s[:, 2] - s[:, 0])
    py = s[:, 1] + t * (s[:, 3] - s[:, 1])
    col = np.floor((px - origin[0]) / res).astype(np.int64)
    row = np.floor((py - origin[1]) / res).astype(np.int64)
    # Any cell whose centre is within `reach` (≤ 1 cell) of the segment is a neighbour of
    # a cell holding a sample point, because samples are res/4 apart.
    rows = (row[:, None] + _NEIGH[None, :, 0]).ravel()
    cols = (col[:, None] + _NEIGH[None, :, 1]).ravel()
    sidx = np.repeat(seg_idx, len(_NEIGH))
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    rows, cols, sidx = rows[ok], cols[ok], sidx[ok]
    flat = np.unique(rows * w * len(segments) + cols * len(segments) + sidx)
    sidx = flat % len(segments)
    cell = flat // len(segments)
    rows, cols = cell // w, cell % w
    centres = np.stack(
        [origin[0] + (cols + 0.5) * res, origin[1] + (rows + 0.5) * res], axis=1
    )
    hit = segment_distance(centres, segments[sidx]) <= reach
    occ[rows[hit], cols[hit]] = True


def _mark_circles(occ: np.ndarray, circles: np.ndarray, origin, res: float, reach: float):
    if len(circles) == 0:
        return
    h, w = occ.shape
    k = int(np.ceil((circles[:, 2].max() + reach) / res)) + 1
    off = np.arange(-k, k + 1)
    dr, dc = np.meshgrid(off, off, indexing="ij")
    crow = np.floor((circles[:, 1] - origin[1]) / res).astype(np.int64)
    ccol = np.floor((circles[:, 0] - origin[0]) / res).astype(np.int64)
    rows = crow[:, None] + dr.ravel()[None, :]
    cols = ccol[:, None] + dc.ravel()[None, :]
    cx = origin[0] + (cols + 0.5) * res
    cy = origin[1] + (rows + 0.5) * res
    dist = np.hypot(cx - circles[:, 0:1], cy - circles[:, 1:2]) - circles[:, 2:3]
    hit = (dist <= reach) & (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    occ[rows[hit], cols[hit]] = True


def occupancy_grid(world: World, resolution: float = 0.05) -> OccupancyGrid:
    """Rasterise a world: a cell is occupied if any segment or circle comes within half a
    cell diagonal of its centre, or if its centre lies outside the world's bounds.

    The grid's origin is the lower-left corner of the bounds; it has
    ``ceil(height / resolution)`` rows and ``ceil(width / resolution)`` columns.
    """
    res = float(resolution)
    if not (math.isfinite(res) and res > 0):
        raise ValueError(f"grid resolution must be positive, got {resolution!r}")
    xmin, ymin, xmax, ymax = world.bounds
    w = int(math.ceil((xmax - xmin) / res - 1e-9))
    h = int(math.ceil((ymax - ymin) / res - 1e-9))
    if h * w > 50_000_000:
        raise ValueError(f"grid of {h}x{w} cells is too large; use a coarser resolution")
    origin = (xmin, ymin)
    occ = np.zeros((h, w), dtype=bool)
    reach = 0.5 * math.sqrt(2.0) * res + 1e-12
    _mark_segments(occ, world.segments, origin, res, reach)
    _mark_circles(occ, world.circles, origin, res, reach)
    cx = xmin + (np.arange(w) + 0.5) * res
    cy = ymin + (np.arange(h) + 0.5) * res
    occ[:, cx > xmax] = True
    occ[cy > ymax, :] = True
    return OccupancyGrid(occ, origin, res)


# --- distance transform -------------------------------------------------------------------


@numba.njit(cache=True)
def _dt_1d(f: np.ndarray, out: np.ndarray, v: np.ndarray, z: np.ndarray) -> None:
    # Felzenszwalb & Huttenlocher (2012): lower envelope of parabolas, squared distances.
    n = f.shape[0]
    k = -1
    for q in range(n):
        if not np.isfinite(f[q]):
            continue
        if k < 0:
            k = 0
            v[0] = q
            z[0] = -np.inf
            z[1] = np.inf
            continue
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        while s <= z[k]:
            k -= 1
            if k < 0:
                break
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        k += 1
        v[k] = q
        z[k] = s if k > 0 else -np.inf
        z[k + 1] = np.inf
    if k < 0:
        for q in range(n):
            out[q] = np.inf
        return
    j = 0
    for q in range(n):
        while z[j + 1] < q:
            j += 1
        out[q] = (q - v[j]) * (q - v[j]) + f[v[j]]


@numba.njit(cache=True)
def _edt_sq(occupied: np.ndarray) -> np.ndarray:
    h, w = occupied.shape
    n = max(h, w)
    f = np.empty(n)
    out = np.empty(n)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    g = np.empty((h, w))
    for c in range(w):
        for r in range(h):
            f[r] = 0.0 if occupied[r, c] else np.inf
        _dt_1d(f[:h], out[:h], v, z)
        for r in range(h):
            g[r, c] = out[r]
    for r in range(h):
        for c in range(w):
            f[c] = g[r, c]
        _dt_1d(f[:w], out[:w], v, z)
        for c in range(w):
            g[r, c] = out[c]
    return g


def distance_field(grid: OccupancyGrid) -> np.ndarray:
    """float64 (H, W) [m]: exact Euclidean distance from each cell centre to the nearest
    occupied cell centre (0 on occupied cells, inf if nothing is occupied)."""
    return np.sqrt(_edt_sq(grid.occupied)) * grid.resolution


def inflate(grid: OccupancyGrid, radius: float) -> OccupancyGrid:
    """Grow obstacles by `radius` [m]: a cell becomes occupied if its centre is within
    `radius` of an occupied cell's centre (Euclidean distance transform)."""
    radius = float(radius)
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"inflation radius must be finite and >= 0, got {radius!r}")
    occ = grid.occupied | (distance_field(grid) <= radius + 1e-9)
    return OccupancyGrid(occ, grid.origin, grid.resolution)


# --- connectivity -------------------------------------------------------------------------


@numba.njit(cache=True)
def _label(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h, w = free.shape
    labels = np.full((h, w), -1, dtype=np.int32)
    queue = np.empty(h * w, dtype=np.int64)
    sizes = np.zeros(h * w, dtype=np.int64)
    n = 0
    for start in range(h * w):
        r0, c0 = start // w, start % w
        if not free[r0, c0] or labels[r0, c0] >= 0:
            continue
        labels[r0, c0] = n
        head, tail = 0, 1
        queue[0] = start
        while head < tail:
            cur = queue[head]
            head += 1
            r, c = cur // w, cur % w
            for k in range(4):
                rr = r + (1 if k == 0 else (-1 if k == 1 else 0))
                cc = c + (1 if k == 2 else (-1 if k == 3 else 0))
                if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and labels[rr, cc] < 0:
                    labels[rr, cc] = n
                    queue[tail] = rr * w + cc
                    tail += 1
        sizes[n] = tail
        n += 1
    return labels, sizes[:n].copy()


def free_components(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray]:
    """4-connected components of the free cells.

    Returns ``(labels, sizes)``: labels int32 (H, W), -1 on occupied cells, else the
    component id (0.., in row-major order of first cell); sizes int64 (K,) cell counts.
    """
    return _label(grid.free)


def reachable(grid: OccupancyGrid, rc) -> np.ndarray:
    """bool (H, W): the free cells 4-connected to cell `rc` = (row, col) (all False if that
    cell is occupied). Raises ValueError if `rc` is outside the grid."""
    r, c = (int(x) for x in np.asarray(rc).reshape(2))
    h, w = grid.shape
    if not (0 <= r < h and 0 <= c < w):
        raise ValueError(f"cell {(r, c)} is outside the grid of shape {(h, w)}")
    if grid.occupied[r, c]:
        return np.zeros((h, w), dtype=bool)
    labels, _ = free_components(grid)
    return labels == labels[r, c]
