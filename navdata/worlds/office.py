"""`office`: hallways with offices off them, desks and cubicle rows.

Layout: a main hallway runs across the building, optionally crossed by a second
one (T or + junction). The blocks on either side are split (BSP) into offices;
every office next to a hallway gets a door onto it, inner offices get a door to
a neighbour. One block may instead be an open-plan area with rows of cubicles
(partition walls with desks flush on both sides, aisles >= `aisle_width`).
Offices get a desk against a wall, a chair (cylinder) and sometimes a cabinet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from navdata.worlds.layout import (
    box_segments,
    edges_from_labels,
    segments_from_edges,
)
from navdata.worlds.obstacles import (
    ObstacleSpec,
    Placed,
    finish_world,
    nearest_wall,
    place_obstacles,
)
from navdata.worlds.params import MIN_PASSAGE, check_number, check_range
from navdata.worlds.rooms import bsp_rooms, cut_doors, shared_runs
from navdata.worlds.world import World

VERSION = "office/1"
CELL = 0.25
"""Layout cell [m]."""


@dataclass(frozen=True)
class OfficeParams:
    """Parameters of the office generator."""

    width_min: float = 14.0
    """Smallest building extent along x [m]."""
    width_max: float = 24.0
    """Largest building extent along x [m]."""
    office_depth_min: float = 4.0
    """Smallest depth of the office blocks on either side of the main hallway [m]
    (4 m leaves room for one cubicle row with aisles in an open-plan block)."""
    office_depth_max: float = 6.0
    """Largest such depth [m]."""
    office_min: float = 2.5
    """Smallest office side [m]."""
    office_max: float = 4.5
    """Offices with a side above this are split further [m]."""
    hallway_width: float = 2.0
    """Hallway width [m]; >= 0.8 (MIN_PASSAGE)."""
    cross_hallway: float = 0.5
    """Probability [-] of a second hallway crossing the main one."""
    door_width: float = 1.0
    """Door opening [m]; >= 0.8 (MIN_PASSAGE)."""
    open_plan: float = 0.5
    """Probability [-] that one block is an open-plan area with cubicle rows."""
    aisle_width: float = 1.2
    """Aisle between cubicle rows and around them [m]; >= 0.8 (MIN_PASSAGE)."""
    desk_depth: float = 0.7
    """Cubicle desk depth [m]."""
    desk_width: float = 1.4
    """Cubicle desk width along the row [m]."""
    min_gap: float = 0.8
    """Smallest gap [m] furniture leaves to other geometry (>= MIN_PASSAGE)."""

    def __post_init__(self) -> None:
        check_range(self, "width_min", "width_max", lo=6.0, hi=60.0)
        check_range(self, "office_depth_min", "office_depth_max", lo=2.0, hi=20.0)
        check_range(self, "office_min", "office_max", lo=1.5, hi=20.0)
        check_number(self, "hallway_width", lo=MIN_PASSAGE, hi=8.0, why="robot must pass")
        check_number(self, "cross_hallway", lo=0.0, hi=1.0)
        check_number(self, "door_width", lo=MIN_PASSAGE, hi=self.office_min - 2 * CELL,
                     why="robot must pass; door must fit in the smallest wall")
        check_number(self, "open_plan", lo=0.0, hi=1.0)
        check_number(self, "aisle_width", lo=MIN_PASSAGE, hi=5.0, why="robot must pass")
        check_number(self, "desk_depth", lo=0.2, hi=2.0)
        check_number(self, "desk_width", lo=0.3, hi=4.0)
        check_number(self, "min_gap", lo=MIN_PASSAGE, hi=10.0, why="so furniture leaves a passage")


def _cells(x: float) -> int:
    return max(1, int(round(x / CELL)))


def office_layout(rng: np.random.Generator, p: OfficeParams):
    """Labels (R, C) (0 = hallways, 1.. offices/open areas) and the open-plan block
    (r0, c0, r1, c1) in cells, or None."""
    cols = _cells(rng.uniform(p.width_min, p.width_max))
    hw = _cells(p.hallway_width)
    d_lo, d_hi = _cells(p.office_depth_min), _cells(p.office_depth_max)
    below, above = (int(x) for x in rng.integers(d_lo, d_hi + 1, size=2))
    rows = below + hw + above
    labels = np.full((rows, cols), -1, dtype=np.int32)
    labels[below : below + hw, :] = 0
    blocks = [(0, 0, below, cols), (below + hw, 0, rows, cols)]
    if rng.random() < p.cross_hallway and cols >= 2 * _cells(p.office_min) + hw + 2:
        lo = _cells(p.office_min)
        vc = int(rng.integers(lo, cols - lo - hw + 1))
        labels[:, vc : vc + hw] = 0
        blocks = [
            (r0, c0, r1, c1) for (r0, _, r1, _) in blocks
            for (c0, c1) in ((0, vc), (vc + hw, cols))
        ]
    open_block = None
    if rng.random() < p.open_plan:
        open_block = blocks[int(rng.integers(len(blocks)))]
    n = 1
    for blk in blocks:
        r0, c0, r1, c1 = blk
        if blk == open_block:
            labels[r0:r1, c0:c1] = n
            n += 1
        else:
            bsp_rooms(rng, rows, cols, _cells(p.office_min), _cells(p.office_max),
                      labels=labels, region=blk, first_label=n)
            n = int(labels.max()) + 1
    return labels, open_block


def _cubicles(rng, placed: Placed, block, p: OfficeParams) -> None:
    """Rows of cubicles in an open-plan block: a partition segment along x with desks
    flush on both sides; aisles of `aisle_width` between rows and around them."""
    r0, c0, r1, c1 = block
    x0, y0, x1, y1 = c0 * CELL, r0 * CELL, c1 * CELL, r1 * CELL
    row_depth = 2 * p.desk_depth
    pitch = row_depth + p.aisle_width
    n_rows = int((y1 - y0 - p.aisle_width) // pitch)
    n_desks = int((x1 - x0 - 2 * p.aisle_width) // p.desk_width)
    if n_rows < 1 or n_desks < 1:
        return
    n_desks = int(rng.integers(max(1, n_desks // 2), n_desks + 1))
    length = n_desks * p.desk_width
    xs = x0 + p.aisle_width + rng.uniform(0, x1 - x0 - 2 * p.aisle_width - length)
    spare = y1 - y0 - p.aisle_width - n_rows * pitch
    for k in range(n_rows):
        ym = y0 + p.aisle_width + spare / 2 + k * pitch + p.desk_depth
        placed.add_box(np.array([[xs, ym, xs + length, ym]]))
        for d in range(n_desks):
            cx = xs + (d + 0.5) * p.desk_width
            for side in (-1, 1):
                if rng.random() < 0.85:
                    hx, hy = 0.5 * p.desk_width - 0.05, 0.5 * p.desk_depth - 0.05
                    placed.add_box(box_segments(cx, ym + side * (hy + 1e-3), hx, hy))


def generate_office(seed: int, params: OfficeParams | None = None) -> World:
    """An office world for `seed` (see module docstring); pure and deterministic."""
    p = params or OfficeParams()
    rng = np.random.default_rng([seed, 0x4F464643])  # keyed by family ("OFFC")
    labels, open_block = office_layout(rng, p)
    rows, cols = labels.shape
    wall_h, wall_v = edges_from_labels(labels)
    door_cells = _cells(p.door_width)
    parent: dict[int, int] = {}
    hall = {k for k in shared_runs(labels) if k[0] == 0}
    doors = [cut_doors(rng, labels, wall_h, wall_v, door_cells, 0.0, CELL, hall, parent)]
    doors.append(cut_doors(rng, labels, wall_h, wall_v, door_cells, 0.0, CELL, None, parent))
    door_xy = np.concatenate(doors)
    placed = Placed(segments_from_edges(wall_h, wall_v, CELL), np.zeros((0, 3)))
    n_fixed = len(placed.segments)
    if open_block is not None:
        _cubicles(rng, placed, open_block, p)
    n_fixed_seg = len(placed.segments)
    keep_out = np.column_stack([door_xy, np.full(len(door_xy), p.door_width)])
    open_label = -2 if open_block is None else int(labels[open_block[0], open_block[1]])
    rr, cc = np.nonzero(labels >= 0)
    probes = np.column_stack([(cc + 0.5) * CELL, (rr + 0.5) * CELL])
    walls = placed.segments[:n_fixed]
    room_of = labels[rr, cc]
    for room in range(1, int(labels.max()) + 1):
        if room == open_label:
            continue
        sel = room_of == room
        cand = probes[sel]
        dist = nearest_wall(cand, walls)
        desk = ObstacleSpec(n_boxes=int(rng.integers(1, 3)), box_half=(0.3, 0.6),
                            wall_backed=1.0, min_gap=p.min_gap)
        place_obstacles(rng, placed, cand, desk, keep_out=keep_out, wall_dist=dist)
        chair = ObstacleSpec(n_cylinders=1, cylinder_radius=(0.2, 0.28), min_gap=p.min_gap)
        place_obstacles(rng, placed, cand, chair, keep_out=keep_out, wall_dist=dist)
    return finish_world("office", VERSION, seed, asdict(p), placed, (cols * CELL, rows * CELL),
                        probes, n_fixed_seg)
