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


@numba.njit(cache=True)
def _mark_segments(occ, segments, ox, oy, res, reach):
    # Walk each segment in steps of res/2: any cell whose centre is within `reach`
    # (<= 0.71 res) of the segment is then within one cell of a sample's cell.
    h, w = occ.shape
    for i in range(segments.shape[0]):
        x0, y0, x1, y1 = segments[i, 0], segments[i, 1], segments[i, 2], segments[i, 3]
        dx, dy = x1 - x0, y1 - y0
        dd = dx * dx + dy * dy
        n = int(math.ceil(math.sqrt(dd) / (0.5 * res))) + 1
        for k in range(n):
            t = k / (n - 1) if n > 1 else 0.0
            col = int(math.floor((x0 + t * dx - ox) / res))
            row = int(math.floor((y0 + t * dy - oy) / res))
            for r in range(max(row - 1, 0), min(row + 2, h)):
                for c in range(max(col - 1, 0), min(col + 2, w)):
                    if occ[r, c]:
                        continue
                    cx, cy = ox + (c + 0.5) * res, oy + (r + 0.5) * res
                    u = 0.0 if dd <= 0 else ((cx - x0) * dx + (cy - y0) * dy) / dd
                    u = min(max(u, 0.0), 1.0)
                    ex, ey = x0 + u * dx - cx, y0 + u * dy - cy
                    if math.sqrt(ex * ex + ey * ey) <= reach:
                        occ[r, c] = True


@numba.njit(cache=True)
def _mark_circles(occ, circles, ox, oy, res, reach):
    h, w = occ.shape
    for i in range(circles.shape[0]):
        x, y, rad = circles[i, 0], circles[i, 1], circles[i, 2]
        ext = rad + reach
        r0 = max(int(math.floor((y - ext - oy) / res)), 0)
        r1 = min(int(math.floor((y + ext - oy) / res)) + 1, h)
        c0 = max(int(math.floor((x - ext - ox) / res)), 0)
        c1 = min(int(math.floor((x + ext - ox) / res)) + 1, w)
        for r in range(r0, r1):
            for c in range(c0, c1):
                cx, cy = ox + (c + 0.5) * res, oy + (r + 0.5) * res
                if math.sqrt((cx - x) ** 2 + (cy - y) ** 2) - rad <= reach:
                    occ[r, c] = True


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
    _mark_segments(occ, world.segments, xmin, ymin, res, reach)
    _mark_circles(occ, world.circles, xmin, ymin, res, reach)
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
def label_components(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(labels, sizes) of the 4-connected components of a (H, W) bool mask (see
    `free_components`)."""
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
    return label_components(grid.free)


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
