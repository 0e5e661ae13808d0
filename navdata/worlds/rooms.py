"""Room layouts shared by `house` and `office`: BSP rooms, doors, tables.

All sizes here are in layout cells unless marked [m]; labels are (R, C) int32 with
-1 = solid / outside and k >= 0 = room or hallway k.
"""

from __future__ import annotations

import numpy as np

from navdata.worlds.layout import box_segments, obstacle_gap
from navdata.worlds.obstacles import Placed, keep_out_ok

__all__ = ["bsp_rooms", "cut_doors", "add_tables", "shared_runs"]


def bsp_rooms(
    rng: np.random.Generator,
    rows: int,
    cols: int,
    min_cells: int,
    max_cells: int,
    labels: np.ndarray | None = None,
    region: tuple[int, int, int, int] | None = None,
    first_label: int = 0,
) -> np.ndarray:
    """Split a rectangle (r0, c0, r1, c1) (default: the whole grid) recursively into rooms:
    a rectangle with a side above `max_cells` is cut across that side at a uniform
    position keeping both parts >= `min_cells`. Writes labels first_label.. into
    `labels` (a new (rows, cols) array of -1 if None) and returns it."""
    out = np.full((rows, cols), -1, dtype=np.int32) if labels is None else labels
    stack = [region or (0, 0, rows, cols)]
    n = first_label
    while stack:
        r0, c0, r1, c1 = stack.pop()
        h, w = r1 - r0, c1 - c0
        can_h, can_w = h >= 2 * min_cells, w >= 2 * min_cells
        split_rows = (h > max_cells and can_h) and not (w > h and w > max_cells and can_w)
        split_cols = w > max_cells and can_w and not split_rows
        if split_rows:
            k = int(rng.integers(r0 + min_cells, r1 - min_cells + 1))
            stack += [(r0, c0, k, c1), (k, c0, r1, c1)]
        elif split_cols:
            k = int(rng.integers(c0 + min_cells, c1 - min_cells + 1))
            stack += [(r0, c0, r1, k), (r0, k, r1, c1)]
        else:
            out[r0:r1, c0:c1] = n
            n += 1
    return out


def shared_runs(labels: np.ndarray) -> dict[tuple[int, int], list[tuple[int, int, int, int]]]:
    """Runs of wall edges between two different rooms.

    Returns {(a, b) with a < b: [(axis, line, start, end), ...]}; axis 0 = horizontal
    edge row `line` (wall_h index) spanning columns [start, end); axis 1 = vertical
    edge column `line` (wall_v index) spanning rows [start, end). Deterministic order.
    """
    runs: dict[tuple[int, int], list[tuple[int, int, int, int]]] = {}
    for axis, lab in ((0, labels), (1, labels.T)):
        a, b = lab[:-1], lab[1:]
        pair_lo, pair_hi = np.minimum(a, b), np.maximum(a, b)
        valid = (a != b) & (a >= 0) & (b >= 0)
        for i in range(valid.shape[0]):
            j = 0
            m = valid.shape[1]
            while j < m:
                if not valid[i, j]:
                    j += 1
                    continue
                key = (int(pair_lo[i, j]), int(pair_hi[i, j]))
                s = j
                while j < m and valid[i, j] and (pair_lo[i, j], pair_hi[i, j]) == key:
                    j += 1
                runs.setdefault(key, []).append((axis, i + 1, s, j))
    return runs


def _find(parent: dict[int, int], i: int) -> int:
    while parent.setdefault(i, i) != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _open(wall_h, wall_v, axis: int, line: int, s: int, e: int) -> None:
    if axis == 0:
        wall_h[line, s:e] = False
    else:
        wall_v[s:e, line] = False


def cut_doors(
    rng: np.random.Generator,
    labels: np.ndarray,
    wall_h: np.ndarray,
    wall_v: np.ndarray,
    door_cells: int,
    extra_prob: float,
    cell: float,
    allowed: set[tuple[int, int]] | None = None,
    parent: dict[int, int] | None = None,
) -> np.ndarray:
    """Cut doors `door_cells` wide (never touching a corner) into shared walls along a
    random spanning tree of the room graph, plus extra doors with `extra_prob` per
    pair; `allowed` restricts the room pairs that may get a door. Mutates the wall
    masks; returns door centres (D, 2) [m]. Pairs whose walls are too short for a
    door with corner margins get one without margins, or else their whole shared
    wall opened (an archway), so every room is always reachable. `parent` (a union-find
    dict, updated) carries connectivity over from an earlier call."""
    runs = shared_runs(labels)
    pairs = sorted(k for k in runs if allowed is None or k in allowed)
    parent = {} if parent is None else parent
    centres: list[tuple[float, float]] = []

    def door(pair: tuple[int, int], margin: int) -> bool:
        ok = [r for r in runs[pair] if r[3] - r[2] >= door_cells + 2 * margin]
        if not ok:
            return False
        axis, line, s, e = ok[int(rng.integers(len(ok)))]
        d = int(rng.integers(s + margin, e - margin - door_cells + 1))
        _open(wall_h, wall_v, axis, line, d, d + door_cells)
        mid = (d + 0.5 * door_cells) * cell
        centres.append((mid, line * cell) if axis == 0 else (line * cell, mid))
        return True

    order = [pairs[k] for k in rng.permutation(len(pairs))]
    for margin in (1, 0, -1):
        for pair in order:
            a, b = pair
            if _find(parent, a) == _find(parent, b):
                continue
            if margin >= 0 and not door(pair, margin):
                continue
            if margin < 0:  # archway: open the longest shared run
                axis, line, s, e = max(runs[pair], key=lambda r: r[3] - r[2])
                _open(wall_h, wall_v, axis, line, s, e)
                mid = 0.5 * (s + e) * cell
                centres.append((mid, line * cell) if axis == 0 else (line * cell, mid))
            parent[_find(parent, a)] = _find(parent, b)
    for pair in pairs:
        if rng.random() < extra_prob:
            door(pair, 1)
    return np.array(centres, dtype=np.float64).reshape(-1, 2)


def add_tables(
    rng: np.random.Generator,
    placed: Placed,
    candidates: np.ndarray,
    n: int,
    min_gap: float,
    keep_out: np.ndarray,
    half: tuple[float, float] = (0.35, 0.7),
    leg_radius: float = 0.025,
    tries: int = 20,
) -> int:
    """Tables as four legs (circles, radius `leg_radius` [m]) at the corners of an
    axis-aligned top with half sizes in `half` [m]; the whole top keeps `min_gap`
    [m] to other geometry. Returns how many were placed."""
    done = 0
    for _ in range(n):
        for _t in range(tries):
            xy = candidates[rng.integers(len(candidates))]
            hx, hy = rng.uniform(*half, size=2)
            if not keep_out_ok(xy, float(np.hypot(hx, hy)), keep_out):
                continue
            top = box_segments(xy[0], xy[1], hx, hy)
            if obstacle_gap(top, None, placed.segments, placed.circles) < min_gap:
                continue
            inset = 0.05
            for sx in (-1, 1):
                for sy in (-1, 1):
                    lx, ly = xy[0] + sx * (hx - inset), xy[1] + sy * (hy - inset)
                    placed.add_circle(np.array([lx, ly, leg_radius]))
            done += 1
            break
    return done
