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
segments such that every point of the traced cell boundary lies within
``tolerance`` cells of them and every point of them within ``tolerance`` of the
boundary (never more than half a cell; checked by `boundary_deviation`; with
``keep_cells`` every cell centre also keeps its side). Free pockets too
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

from navdata.worlds.params import ROBOT_RADIUS
from navdata.worlds.trace import (
    boundary_deviation,
    classify_cells,
    geometry_of,
    simplify_loops,
    trace_loops,
)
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
    "classify_cells",
    "boundary_deviation",
    "cells_to_segments",
    "cells_to_world",
    "solid_cover",
    "import_map",
]

VERSION = "rosmap/2"
"""rosmap/2: walls within half a cell of the cell boundary both ways (cells on a jittered
wall face may change side; rosmap/1 kept every cell centre on its side, now `keep_cells`)."""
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
    """Largest distance a segment may lie from the traced cell boundary, and the boundary
    from the segments [cells]; 0 < tolerance <= 0.5 (never more than half a cell)."""
    keep_cells: bool = False
    """Also keep every cell centre strictly on its side (more segments on noisy maps: a
    wall face jittered by a pixel then cannot be straightened along its midline)."""
    fill_pockets: bool = True
    """Fill free components smaller than the robot's footprint (π·robot_radius²):
    they cannot hold the robot, and SLAM speckle would cost 4 segments each."""
    robot_radius: float = ROBOT_RADIUS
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
            # only a real alpha channel counts (map_server: the surface's alpha mask); a
            # palette or tRNS transparency key does not
            alpha = im.mode in ("RGBA", "LA", "PA")
            if im.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
                raise MapImportError(f"{meta.image.name}: {im.mode} images are not supported "
                                     "(save the map as 8-bit PGM or PNG)")
            if im.mode not in ("L", "RGB", "RGBA", "LA"):
                im = im.convert("RGBA" if alpha else "RGB")
            im.info.pop("transparency", None)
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
    from navdata.worlds.grid import label_components

    labels, sizes = label_components(~blocked)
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
    seg_cells = geometry_of(blocked, cfg.tolerance, cfg.keep_cells)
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
