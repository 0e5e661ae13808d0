"""Import ROS map_server maps (YAML + PGM/PNG) as `World`s of family ``rosmap``.

    >>> from navdata.worlds.rosmap import import_map
    >>> world = import_map("maps/office.yaml")          # doctest: +SKIP

Reading follows ROS 1 map_server's image loader (``map_server/src/image_loader.cpp``):

* ``image`` is relative to the YAML file; ``resolution`` [m/cell]; ``origin`` is the
  pose (x [m], y [m], yaw [rad]) of the lower-left pixel's lower-left corner; the
  image's first row is the top of the map.
* A pixel's value is the mean of its colour channels (an alpha channel is left out
  of the mean, except in ``trinary`` mode where map_server averages it in);
  ``negate`` flips it (``255 - mean``); ``occ = (255 - mean) / 255``.
* ``trinary`` / ``scale``: occupied if ``occ > occupied_thresh``, free if
  ``occ < free_thresh``, else unknown; in ``scale`` mode an in-between pixel is
  unknown when fully transparent (alpha 0), else a value 1..99 (the thresholds come
  first, as in map_server). (map_server reads the last channel as "alpha" even for
  RGB images without one; that quirk is not reproduced.) ``scale``'s in-between
  values (1..99) are not free space for a robot, so they count as unknown here.
* ``raw``: the (negated) mean, truncated to an integer, is the cell value: 0..100
  an occupancy percentage classified with the same thresholds (``v / 100``), any
  other value (255 = -1) unknown.

Unknown cells are obstacles by default (``ImportConfig.unknown``); everything
outside the image is an obstacle.

Geometry: the boundary between free and blocked cells is traced into closed
loops (free space on the left, 4-connected free space, so two free cells that
touch only at a corner stay apart), and each loop is cut into maximal straight
segments that stay within ``tolerance`` cells of the traced cell boundary (never
more than half a cell, so every cell centre keeps its side). Free pockets too
small to hold the robot's disc are filled first (``fill_pockets``); the inside of
blocked regions deeper than the robot's radius is covered with discs (`solid_cover`)
so that task sampling and planning never mistake it for free space. See
docs/maps.md for why this keeps a building to a few thousand segments.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from navdata.worlds.world import World

log = logging.getLogger(__name__)

__all__ = [
    "VERSION",
    "MODES",
    "ImportConfig",
    "MapMeta",
    "MapImportError",
    "read_map_yaml",
    "load_occupancy",
    "blocked_cells",
    "trace_loops",
    "simplify_loops",
    "cells_to_segments",
    "cells_to_world",
    "solid_cover",
    "import_map",
]

VERSION = "rosmap/1"
MODES = ("trinary", "scale", "raw")
OCCUPIED, FREE, UNKNOWN = 100, 0, -1


class MapImportError(ValueError):
    """A map that cannot be imported (one-line message)."""


@dataclass(frozen=True)
class ImportConfig:
    """How a map becomes geometry."""

    unknown: str = "obstacle"
    """What unknown cells are: ``obstacle`` (default; the outside of a SLAM map is
    unknown) or ``free``."""
    tolerance: float = 0.5
    """Largest distance a segment may lie from the traced cell boundary [cells];
    0 < tolerance <= 0.5 (never more than half a cell)."""
    fill_pockets: bool = True
    """Fill free components smaller than the robot's footprint (π·robot_radius²):
    they cannot hold the robot, and SLAM speckle would cost 4 segments each."""
    robot_radius: float = 0.105
    """Robot disc radius [m] used by `fill_pockets`."""
    max_cells: int = 50_000_000
    """Largest image accepted [pixels] (memory: about 25 bytes per pixel at the peak of an
    import, so 1.2 GB at this limit)."""

    def __post_init__(self) -> None:
        if self.unknown not in ("obstacle", "free"):
            raise MapImportError(
                f"unknown cells must be 'obstacle' or 'free', got {self.unknown!r}")
        if not (0.0 < float(self.tolerance) <= 0.5):
            raise MapImportError(f"tolerance must be in (0, 0.5] cells, got {self.tolerance!r}")
        if not (math.isfinite(self.robot_radius) and self.robot_radius > 0):
            raise MapImportError(f"robot_radius must be positive, got {self.robot_radius!r}")
        if int(self.max_cells) < 1:
            raise MapImportError(f"max_cells must be >= 1, got {self.max_cells!r}")


@dataclass(frozen=True)
class MapMeta:
    """The map_server YAML, validated.

    Attributes:
        yaml_path: the YAML file.
        image: the image file (resolved against the YAML's directory).
        resolution: cell size [m].
        origin: (x [m], y [m], yaw [rad]) of the lower-left pixel's corner.
        negate: whether white means occupied.
        occupied_thresh, free_thresh: occupancy probability thresholds [0, 1].
        mode: ``trinary``, ``scale`` or ``raw``.
    """

    yaml_path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def _num(doc: dict, key: str, path: Path, default: Any = None) -> float:
    val = doc.get(key, default)
    if val is None:
        raise MapImportError(f"{path.name}: missing field {key!r}")
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise MapImportError(f"{path.name}: {key} must be a finite number, got {val!r}")
    return float(val)


def read_map_yaml(path: str | Path) -> MapMeta:
    """Read and validate a map_server YAML file (see module docstring)."""
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise MapImportError(f"map file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MapImportError(f"cannot read map file {path}: {e}") from None
    except yaml.YAMLError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise MapImportError(f"{path.name} is not valid YAML ({first})") from None
    if not isinstance(doc, dict):
        raise MapImportError(f"{path.name}: a map YAML must be a mapping with an 'image' field")
    image = doc.get("image")
    if not isinstance(image, str) or not image:
        raise MapImportError(f"{path.name}: missing field 'image' (the PGM/PNG file)")
    res = _num(doc, "resolution", path)
    if res <= 0:
        raise MapImportError(f"{path.name}: resolution must be positive, got {res}")
    origin = doc.get("origin")
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapImportError(f"{path.name}: origin must be [x, y, yaw], got {origin!r}")
    org = tuple(_num({"origin": v}, "origin", path) for v in origin)
    occ = _num(doc, "occupied_thresh", path, 0.65)
    free = _num(doc, "free_thresh", path, 0.196)
    if not (0.0 <= free <= 1.0 and 0.0 <= occ <= 1.0):
        raise MapImportError(f"{path.name}: thresholds must lie in [0, 1], got "
                             f"free_thresh={free}, occupied_thresh={occ}")
    if free >= occ:
        raise MapImportError(f"{path.name}: free_thresh ({free}) must be below "
                             f"occupied_thresh ({occ})")
    negate = doc.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapImportError(f"{path.name}: negate must be 0 or 1, got {negate!r}")
    mode = str(doc.get("mode", "trinary")).lower()
    if mode not in MODES:
        raise MapImportError(f"{path.name}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    img = Path(image).expanduser()
    img = img if img.is_absolute() else path.parent / img
    return MapMeta(path, img, res, org, bool(negate), occ, free, mode)  # type: ignore[arg-type]


def _read_pixels(meta: MapMeta, max_cells: int) -> tuple[np.ndarray, bool]:
    """(H, W, C) uint8 pixels (first row = top) and whether the last channel is alpha."""
    from PIL import Image, UnidentifiedImageError

    if not meta.image.is_file():
        raise MapImportError(f"{meta.yaml_path.name}: image file not found: {meta.image}")
    try:
        with Image.open(meta.image) as im:
            w, h = im.size
            if w * h > max_cells:
                raise MapImportError(
                    f"{meta.image.name}: {w}x{h} pixels exceed the import limit of "
                    f"{max_cells} cells (raise max_cells if you have the memory)")
            alpha = im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info
            if im.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
                raise MapImportError(f"{meta.image.name}: {im.mode} images are not supported "
                                     "(save the map as 8-bit PGM or PNG)")
            if im.mode not in ("L", "RGB", "RGBA", "LA"):
                im = im.convert("RGBA" if alpha else "RGB")
            px = np.asarray(im, dtype=np.uint8)
    except MapImportError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as e:
        raise MapImportError(f"{meta.image.name} is not a readable image ({e})") from None
    except Image.DecompressionBombError as e:
        raise MapImportError(f"{meta.image.name}: {e}") from None
    if px.ndim == 2:
        px = px[:, :, None]
    return px, alpha


def load_occupancy(meta: MapMeta, max_cells: int = 50_000_000) -> np.ndarray:
    """int8 (H, W) cell values as map_server publishes them: 100 occupied, 0 free,
    -1 unknown (``scale``: 1..99 in between; ``raw``: the value itself). Row 0 is the
    bottom of the map (the image's last row)."""
    px, alpha = _read_pixels(meta, max_cells)
    n = px.shape[2]
    avg = n if (meta.mode == "trinary" or not alpha) else n - 1
    mean = px[:, :, :avg].astype(np.float64).sum(axis=2) / avg
    if meta.negate:
        mean = 255.0 - mean
    if meta.mode == "raw":
        val = mean.astype(np.uint8).astype(np.int16)  # map_server: unsigned char cast
        out = np.where(val <= 100, val, UNKNOWN)
        return np.ascontiguousarray(out[::-1].astype(np.int8))
    occ = (255.0 - mean) / 255.0
    out = np.full(occ.shape, UNKNOWN, np.int8)
    if meta.mode == "scale":
        ratio = (occ - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh)
        out = (1 + 98 * np.clip(ratio, 0.0, 1.0)).astype(np.int8)
        if alpha:
            out[px[:, :, n - 1] == 0] = UNKNOWN
    out[occ > meta.occupied_thresh] = OCCUPIED
    out[occ < meta.free_thresh] = FREE
    return np.ascontiguousarray(out[::-1])


def blocked_cells(values: np.ndarray, meta: MapMeta, config: ImportConfig) -> np.ndarray:
    """bool (H, W): cells the robot cannot enter (row 0 = bottom)."""
    v = np.asarray(values).astype(np.int16)
    if meta.mode == "raw":
        p = v / 100.0
        free = (v >= 0) & (p < meta.free_thresh)
        known = (v >= 0) & ((p < meta.free_thresh) | (p > meta.occupied_thresh))
    else:
        free = v == FREE
        known = (v == FREE) | (v == OCCUPIED)
    blocked = ~free
    if config.unknown == "free":
        blocked &= known
    return blocked


# --- boundary tracing --------------------------------------------------------------------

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


def cells_to_world(points: np.ndarray, resolution: float,
                   origin: tuple[float, float, float]) -> np.ndarray:
    """Cell-unit points (..., 2) (x = column, y = row) → world points [m]: scaled by
    `resolution` and placed at `origin` (x, y, yaw), the pose of the map's lower-left
    corner."""
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(points, dtype=np.float64)
    u = p.reshape(-1, 2) * resolution
    if yaw == 0.0:
        out = np.stack([ox + u[:, 0], oy + u[:, 1]], axis=1)
    else:
        out = np.stack([ox + c * u[:, 0] - s * u[:, 1], oy + s * u[:, 0] + c * u[:, 1]], axis=1)
    return out.reshape(p.shape)


def cells_to_segments(seg_cells: np.ndarray, resolution: float,
                      origin: tuple[float, float, float]) -> np.ndarray:
    """Cell-unit segments (S, 4) → world segments [m] (see `cells_to_world`)."""
    seg = np.asarray(seg_cells, dtype=np.float64).reshape(-1, 4)
    return cells_to_world(seg.reshape(-1, 2), resolution, origin).reshape(-1, 4)


def fill_small_pockets(blocked: np.ndarray, min_cells: float) -> tuple[np.ndarray, int]:
    """Fill 4-connected free components of fewer than `min_cells` cells; returns the new
    grid and how many components were filled."""
    from navdata.worlds.grid import _label

    labels, sizes = _label(~blocked)
    small = np.flatnonzero(sizes < min_cells)
    if small.size == 0:
        return blocked, 0
    fill = np.zeros(len(sizes) + 1, bool)
    fill[small] = True
    out = blocked | fill[labels]  # labels -1 (blocked) index the last, False, entry
    return out, int(small.size)


@numba.njit(cache=True)
def _cover(dist, order, res, inset):
    """Greedy disc cover of the cells in `order` (largest disc first): each
    disc is centred on an uncovered cell and stays `inset` [m] inside the blocked cells'
    edge (so behind walls that moved into the region by less than inset - res/sqrt(2))."""
    h, w = dist.shape
    covered = np.zeros((h, w), np.bool_)
    out = []
    for idx in order:
        r0, c0 = idx // w, idx % w
        if covered[r0, c0]:
            continue
        edge = min(c0 + 0.5, w - c0 - 0.5, r0 + 0.5, h - r0 - 0.5) * res  # map border
        rad = min(dist[r0, c0] - inset, edge)  # the region's edge: >= dist - res/sqrt(2)
        if rad <= 0.0:
            continue
        out.append((c0 + 0.5, r0 + 0.5, rad / res))
        k = int(rad / res) + 1
        for r in range(max(r0 - k, 0), min(r0 + k + 1, h)):
            for c in range(max(c0 - k, 0), min(c0 + k + 1, w)):
                if (r - r0) ** 2 + (c - c0) ** 2 <= (rad / res) ** 2:
                    covered[r, c] = True
    return out


def solid_cover(blocked: np.ndarray, resolution: float, robot_radius: float,
                tolerance: float = 0.5) -> np.ndarray:
    """Discs (K, 3) (x, y, r) [cells] inside the blocked region covering its deep core
    (blocked cells about two robot radii [m] from free space), each more than `tolerance`
    cells (the walls' largest displacement) inside the blocked cells' edge.

    Zero-thickness walls make the inside of a large blocked region (the unknown outside
    of a SLAM map) look like free space to `sample_tasks` and the planner; the discs mark
    it occupied. They lie strictly inside, behind the boundary segments, so no lidar ray
    or robot reaches them first.
    """
    from navdata.worlds.grid import OccupancyGrid, distance_field

    if blocked.all() or not blocked.any():
        return np.zeros((0, 3))
    # distance of each blocked cell centre to the nearest free cell centre [m]
    dist = distance_field(OccupancyGrid(~blocked, (0.0, 0.0), resolution))
    h, w = blocked.shape
    # Task sampling drops cells within robot_radius + res/sqrt(2) of an occupied one, so
    # cells shallower than `need` (or that near the border) go with the walls or with a
    # covered deeper neighbour: only the deep core needs discs.
    need = robot_radius + 0.8 * (robot_radius + 0.5 * math.sqrt(2.0) * resolution)
    deep = np.flatnonzero(((dist >= need) & blocked).ravel())
    rr, cc = deep // w, deep % w
    edge = np.minimum(np.minimum(cc + 0.5, w - cc - 0.5),
                      np.minimum(rr + 0.5, h - rr - 0.5)) * resolution  # to the map border
    keep = edge >= need
    deep, edge = deep[keep], edge[keep]
    inset = (0.5 * math.sqrt(2.0) + tolerance + 0.05) * resolution
    reach = np.minimum(dist.ravel()[deep] - inset, edge)  # each candidate's disc radius
    order = deep[np.argsort(-reach, kind="stable")]  # largest discs first
    discs = _cover(dist, order, float(resolution), inset)
    return np.array(discs, np.float64).reshape(-1, 3)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _bounds(world_size: tuple[float, float], origin: tuple[float, float, float],
            segments: np.ndarray, circles: np.ndarray) -> tuple[float, float, float, float]:
    from navdata.worlds.world import geometry_bounds

    w, h = world_size
    corners = cells_to_world(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]), 1.0, origin)
    frame = np.concatenate([corners, np.roll(corners, -1, axis=0)], axis=1)
    b = geometry_bounds(np.concatenate([frame, segments]), circles)  # rounding-safe
    return b


def import_map(path: str | Path, config: ImportConfig | None = None) -> World:
    """Import a map_server map (YAML path) as a `World` of family ``rosmap``.

    The world's params record the map's YAML fields, the import config, the sha256 of
    the YAML and image files and cell statistics; its name is the YAML file's stem.
    Raises `MapImportError` (a ValueError) with a one-line message on bad input.
    """
    cfg = config or ImportConfig()
    meta = read_map_yaml(path)
    values = load_occupancy(meta, int(cfg.max_cells))
    blocked = blocked_cells(values, meta, cfg)
    if blocked.all():
        raise MapImportError(f"{meta.yaml_path.name}: the map has no free cells "
                             f"(mode {meta.mode}, unknown cells as {cfg.unknown})")
    pockets = 0
    if cfg.fill_pockets:
        min_cells = math.pi * cfg.robot_radius ** 2 / meta.resolution ** 2
        blocked, pockets = fill_small_pockets(blocked, min_cells)
        if blocked.all():
            raise MapImportError(f"{meta.yaml_path.name}: no free region of the map is large "
                                 f"enough for a robot of radius {cfg.robot_radius} m")
    seg_cells = geometry_of(blocked, cfg.tolerance)
    segments = cells_to_segments(seg_cells, meta.resolution, meta.origin)
    discs = solid_cover(blocked, meta.resolution, cfg.robot_radius, cfg.tolerance)
    circles = np.concatenate([cells_to_world(discs[:, :2], meta.resolution, meta.origin),
                              discs[:, 2:] * meta.resolution], axis=1)
    h, w = blocked.shape
    size = (w * meta.resolution, h * meta.resolution)
    counts = {"width": int(w), "height": int(h), "free": int((values == FREE).sum()),
              "occupied": int((values == OCCUPIED).sum()), "blocked": int(blocked.sum()),
              "pockets_filled": pockets, "solid_discs": len(circles)}
    params = {
        "source": {"yaml": meta.yaml_path.name, "yaml_sha256": _sha256(meta.yaml_path),
                   "image": meta.image.name, "image_sha256": _sha256(meta.image)},
        "map": {"resolution": meta.resolution, "origin": list(meta.origin),
                "negate": meta.negate, "occupied_thresh": meta.occupied_thresh,
                "free_thresh": meta.free_thresh, "mode": meta.mode},
        "import": asdict(cfg),
        "cells": counts,
    }
    log.info("%s: %dx%d cells -> %d segments", meta.yaml_path.name, w, h, len(segments))
    return World(family="rosmap", seed=-1, generator_version=VERSION,
                 bounds=_bounds(size, meta.origin, segments, circles), segments=segments,
                 circles=circles, params=params, name=meta.yaml_path.stem)
