"""Hand-written world files, and `load_world_file`: one loader for every kind of world file.

A hand-written world is YAML or JSON (docs/maps.md has the full reference)::

    format: navdata.worldfile/1        # optional
    name: lab                          # optional
    bounds: [0, 0, 12, 8]              # optional [xmin, ymin, xmax, ymax] m; default: the
                                       # geometry's extent grown by `margin` (default 0)
    walls:                             # polylines [m]: consecutive points joined
      - [[0, 0], [12, 0], [12, 8], [0, 8], [0, 0]]
    boxes:                             # solid rectangles: centre [m], size [m], yaw [rad]
      - {center: [4, 3], size: [1.2, 0.6], yaw: 0.3}
    polygons:                          # closed polygons [m] (>= 3 points)
      - [[8, 5], [9, 5], [8.5, 6]]
    circles:                           # solid discs: centre [m], radius [m]
      - {center: [6, 6], radius: 0.15}

It becomes a `World` of family ``custom`` (seed -1, generator ``worldfile/1``) whose
params record the source file's name and sha256. Every problem is a one-line
`WorldFileError` naming the field (``boxes[2].size: ...``).

`load_world_file(path)` reads any world file: a navdata world (``navdata.world/1``
JSON, hash-checked), a hand-written world (YAML/JSON as above) or a ROS map_server
map (a YAML with an ``image`` field, imported with `navdata.worlds.rosmap`).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navdata.worlds.world import (
    WORLD_FORMAT_VERSION,
    World,
    WorldFileError,
    geometry_bounds,
    read_world_text,
)

__all__ = ["WORLDFILE_FORMAT", "VERSION", "world_from_spec", "read_world_file",
           "load_world_file"]

WORLDFILE_FORMAT = "navdata.worldfile/1"
VERSION = "worldfile/1"
_KEYS = ("format", "name", "bounds", "margin", "walls", "boxes", "polygons", "circles")


def _fail(where: str, msg: str) -> WorldFileError:
    return WorldFileError(f"{where}: {msg}")


def _number(v: Any, where: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(where, f"must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise _fail(where, f"must be positive, got {v!r}")
    return float(v)


def _point(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise _fail(where, f"must be a point [x, y], got {v!r}")
    return _number(v[0], where), _number(v[1], where)


def _points(v: Any, where: str, least: int) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) < least:
        raise _fail(where, f"must be a list of at least {least} points [x, y]")
    return np.array([_point(p, f"{where}[{i}]") for i, p in enumerate(v)], np.float64)


def _record(v: Any, where: str, keys: tuple[str, ...], required: tuple[str, ...]) -> dict:
    if not isinstance(v, Mapping):
        raise _fail(where, f"must be a mapping with {', '.join(required)}")
    extra = sorted(set(v) - set(keys))
    if extra:
        raise _fail(where, f"unknown field {extra[0]!r} (known: {', '.join(keys)})")
    for k in required:
        if k not in v:
            raise _fail(where, f"missing field {k!r}")
    return dict(v)


def _list(spec: Mapping, key: str) -> list:
    v = spec.get(key, [])
    if v is None:
        return []
    if not isinstance(v, list):
        raise _fail(key, "must be a list")
    return v


def _closed(pts: np.ndarray) -> np.ndarray:
    return np.concatenate([pts, np.roll(pts, -1, axis=0)], axis=1)


def _box(v: Any, where: str) -> np.ndarray:
    rec = _record(v, where, ("center", "size", "yaw"), ("center", "size"))
    cx, cy = _point(rec["center"], f"{where}.center")
    size = rec["size"]
    if not isinstance(size, (list, tuple)) or len(size) != 2:
        raise _fail(f"{where}.size", f"must be [width, height], got {size!r}")
    w = _number(size[0], f"{where}.size", positive=True)
    h = _number(size[1], f"{where}.size", positive=True)
    yaw = _number(rec.get("yaw", 0.0), f"{where}.yaw")
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) * 0.5
    pts = np.stack([cx + c * local[:, 0] - s * local[:, 1],
                    cy + s * local[:, 0] + c * local[:, 1]], axis=1)
    return _closed(pts)


def world_from_spec(spec: Any, *, name: str = "", source: dict[str, Any] | None = None
                    ) -> World:
    """Build a `World` from a parsed hand-written world document (see module docstring)."""
    if not isinstance(spec, Mapping):
        raise WorldFileError("a world file must be a mapping (walls, boxes, polygons, circles)")
    extra = sorted(set(spec) - set(_KEYS))
    if extra:
        raise WorldFileError(f"unknown field {extra[0]!r} (known: {', '.join(_KEYS)})")
    fmt = spec.get("format", WORLDFILE_FORMAT)
    if fmt != WORLDFILE_FORMAT:
        raise WorldFileError(f"unsupported world file format {fmt!r} (expected "
                             f"{WORLDFILE_FORMAT})")
    segs: list[np.ndarray] = []
    for i, w in enumerate(_list(spec, "walls")):
        pts = _points(w, f"walls[{i}]", 2)
        segs.append(np.concatenate([pts[:-1], pts[1:]], axis=1))
    for i, b in enumerate(_list(spec, "boxes")):
        segs.append(_box(b, f"boxes[{i}]"))
    for i, p in enumerate(_list(spec, "polygons")):
        segs.append(_closed(_points(p, f"polygons[{i}]", 3)))
    circles = []
    for i, c in enumerate(_list(spec, "circles")):
        rec = _record(c, f"circles[{i}]", ("center", "radius"), ("center", "radius"))
        x, y = _point(rec["center"], f"circles[{i}].center")
        circles.append((x, y, _number(rec["radius"], f"circles[{i}].radius", positive=True)))
    seg = np.concatenate(segs) if segs else np.zeros((0, 4))
    seg = seg[np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) > 0]  # repeated points
    cir = np.array(circles, np.float64).reshape(-1, 3)
    margin = _number(spec.get("margin", 0.0), "margin")
    if margin < 0:
        raise _fail("margin", f"must be >= 0, got {margin}")
    if spec.get("bounds") is not None:
        bounds = spec["bounds"]
        if not isinstance(bounds, (list, tuple)) or len(bounds) != 4:
            raise _fail("bounds", f"must be [xmin, ymin, xmax, ymax], got {bounds!r}")
        b = tuple(_number(v, "bounds") for v in bounds)
        if b[2] <= b[0] or b[3] <= b[1]:
            raise _fail("bounds", f"need xmin < xmax and ymin < ymax, got {list(b)}")
    else:
        try:
            b = geometry_bounds(seg, cir, margin)
        except ValueError as e:
            raise WorldFileError(str(e)) from None
    params = {"source": dict(source or {})}
    try:
        return World(family="custom", seed=-1, generator_version=VERSION, bounds=b,
                     segments=seg, circles=cir, params=params,
                     name=str(spec.get("name", name) or name))
    except ValueError as e:
        raise WorldFileError(str(e)) from None


def _parse(path: Path) -> Any:
    text = read_world_text(path)
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as e:
            raise WorldFileError(f"{path.name} is not valid JSON ({e.msg} at line {e.lineno})"
                                 ) from None
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise WorldFileError(f"{path.name} is not valid YAML ({first})") from None


def read_world_file(path: str | Path) -> World:
    """Read a hand-written world file (YAML or JSON, see module docstring)."""
    path = Path(path)
    doc = _parse(path)
    source = {"file": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    try:
        return world_from_spec(doc, name=path.stem, source=source)
    except WorldFileError as e:
        raise WorldFileError(f"{path.name}: {e}") from None


def load_world_file(path: str | Path, *, map_config: Any = None) -> World:
    """Any world file → `World`: a ``navdata.world/1`` JSON world (hash-checked), a
    hand-written world file, or a ROS map_server YAML (imported with `map_config`, an
    `navdata.worlds.rosmap.ImportConfig`). Raises `WorldFileError` / `MapImportError`
    (both ValueError) with one-line messages."""
    path = Path(path)
    doc = _parse(path)
    if isinstance(doc, Mapping) and doc.get("format") == WORLD_FORMAT_VERSION:
        return World.load(path)
    if isinstance(doc, Mapping) and "image" in doc:
        from navdata.worlds.rosmap import import_map

        return import_map(path, map_config)
    return read_world_file(path)
