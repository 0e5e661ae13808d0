"""Helpers for the world tests: maps they make themselves (known rooms, doors, corridors)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def mh():
    """These helpers (importlib import mode: tests cannot import a sibling module)."""
    return sys.modules[__name__]


def two_rooms(scale: int = 1) -> np.ndarray:
    """bool (H, W) blocked grid, row 0 = bottom: two rooms joined by a door, a corridor
    along the top, a pillar and a 1-cell speck; 60 x 40 cells at scale 1."""
    h, w = 40 * scale, 60 * scale
    b = np.zeros((h, w), bool)
    t = 2 * scale
    b[:t], b[-t:], b[:, :t], b[:, -t:] = True, True, True, True
    b[: 28 * scale, 30 * scale: 30 * scale + t] = True  # wall between the rooms
    b[10 * scale: 18 * scale, 30 * scale: 30 * scale + t] = False  # door
    b[28 * scale: 28 * scale + t, : 24 * scale] = True  # corridor wall, open at the right
    b[28 * scale: 28 * scale + t, 36 * scale:] = True
    b[12 * scale: 16 * scale, 44 * scale: 48 * scale] = True  # a pillar
    b[6 * scale, 10 * scale] = True  # a speck
    return b


def encode(blocked: np.ndarray, mode: str, negate: bool = False,
           unknown: np.ndarray | None = None) -> tuple[np.ndarray, str]:
    """Pixels (first row = top) and PIL mode that map_server reads back as `blocked`
    (and `unknown` cells as unknown)."""
    b = blocked[::-1]
    unk = np.zeros_like(b) if unknown is None else unknown[::-1]
    if mode == "raw":
        val = np.where(b, 100, 0).astype(np.uint8)
        val[unk] = 255
        if negate:
            val = 255 - val
        return val, "L"
    grey = np.where(b, 0, 254).astype(np.uint8)
    grey[unk] = 205
    if negate:
        grey = 255 - grey
    if mode == "scale":  # RGBA: colour mean; alpha 0 on an in-between grey = unknown
        rgba = np.stack([grey, grey, grey, np.full_like(grey, 255)], axis=-1)
        rgba[unk, :3] = 128
        rgba[unk, 3] = 0
        return rgba, "RGBA"
    return grey, "L"


def write_map(tmp: Path, pixels: np.ndarray, pil_mode: str, *, mode: str = "trinary",
              resolution: float = 0.05, origin=(0.0, 0.0, 0.0), negate: bool = False,
              name: str = "map", ext: str = "pgm", extra: str = "") -> Path:
    from PIL import Image

    tmp.mkdir(parents=True, exist_ok=True)
    assert Image.fromarray(pixels).mode == pil_mode
    Image.fromarray(pixels).save(tmp / f"{name}.{ext}")
    y = tmp / f"{name}.yaml"
    y.write_text(f"image: {name}.{ext}\nresolution: {resolution}\n"
                 f"origin: [{origin[0]}, {origin[1]}, {origin[2]}]\nnegate: {int(negate)}\n"
                 f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n{extra}")
    return y


def to_map_frame(xy: np.ndarray, resolution: float, origin) -> np.ndarray:
    """World points (..., 2) [m] → map cell coordinates (x = column, y = row) [cells]."""
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = xy[..., 0] - ox, xy[..., 1] - oy
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1) / resolution


def inside_mask(seg_cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Independent even-odd test (numpy, every cell centre against every segment): True
    where the segment loops enclose the centre, the map's outside counting as enclosed."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    px, py = xx.ravel()[:, None], yy.ravel()[:, None]
    x0, y0, x1, y1 = (seg_cells[:, k][None] for k in range(4))
    straddle = (y0 <= py) != (y1 <= py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    crossings = (straddle & (xc > px)).sum(axis=1)  # rightwards; the right outside is blocked
    return (crossings % 2 == 0).reshape(h, w)


def boundary_edges(blocked: np.ndarray) -> np.ndarray:
    """(E, 4) unit cell edges (x0, y0, x1, y1) [cells] between a free and a blocked cell
    (outside the grid blocked)."""
    p = np.pad(blocked, 1, constant_values=True)
    edges = []
    h, w = blocked.shape
    for r in range(h + 2):
        for c in range(w + 2):
            if c + 1 < w + 2 and p[r, c] != p[r, c + 1]:
                edges.append((c, r - 1, c, r))  # vertical edge at x = c (unpadded), rows r-1
            if r + 1 < h + 2 and p[r, c] != p[r + 1, c]:
                edges.append((c - 1, r, c, r))
    return np.array(edges, float)


def segment_distance(points: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance (P,) of points (P, 2) to the nearest of segments (S, 4) (numpy, brute)."""
    out = []
    for chunk in np.array_split(points, max(1, len(points) // 2000)):
        a, d = seg[None, :, :2], seg[None, :, 2:] - seg[None, :, :2]
        ap = chunk[:, None, :] - a
        ll = (d * d).sum(-1)
        t = np.clip((ap * d).sum(-1) / np.where(ll > 0, ll, 1.0), 0, 1)
        out.append(np.hypot(*(ap - t[..., None] * d).transpose(2, 0, 1)).min(axis=1))
    return np.concatenate(out)


def boundary_distance(points: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """Distance [cells] of points (P, 2) to the nearest free/blocked cell edge (outside
    the grid blocked)."""
    return segment_distance(points, boundary_edges(blocked))


def along(seg: np.ndarray, step: float = 0.05) -> np.ndarray:
    """Points (P, 2) every <= `step` cells along segments (S, 4), ends included."""
    n = np.maximum(np.ceil(np.hypot(*(seg[:, 2:] - seg[:, :2]).T) / step), 1).astype(int)
    return np.concatenate([seg[i, :2] + np.linspace(0, 1, k + 1)[:, None] * (seg[i, 2:] -
                           seg[i, :2]) for i, k in enumerate(n)])


def check_half_cell(seg: np.ndarray, blocked: np.ndarray) -> None:
    """The issue's guarantee, checked independently of the importer: no point of the cell
    boundary is more than half a cell from the segments and no point of a segment more
    than half a cell from the cell boundary; every cell centre farther than half a cell
    from the boundary (not touching it) stays on its side."""
    edges = boundary_edges(blocked)
    assert segment_distance(along(edges), seg).max() <= 0.5 + 1e-9
    assert segment_distance(along(seg), edges).max() <= 0.5 + 1e-9
    h, w = blocked.shape
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    centres = np.stack([xx.ravel(), yy.ravel()], axis=1)
    far = (segment_distance(centres, edges) > 0.5 + 1e-9).reshape(h, w)
    np.testing.assert_array_equal(inside_mask(seg, blocked.shape)[far], blocked[far])
