"""`house`: rooms joined by doors, furniture against and away from the walls.

Layout: the house rectangle is split recursively (binary space partition) into
rooms no smaller than `room_min` and no larger than `room_max` [m] a side. Doors
(`door_width` wide, never at a corner) are cut into shared walls along a random
spanning tree of the room adjacency graph, plus extra doors with probability
`extra_doors` (more than one way round). Furniture: wall-backed boxes
(cupboards, beds, sofas) flush against walls, free-standing boxes and tables
drawn as four legs (circles; the lidar plane passes under the top), all keeping
`min_gap` to other geometry and clear of the doorways.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from navdata.worlds.layout import edges_from_labels, segments_from_edges
from navdata.worlds.obstacles import (
    ObstacleSpec,
    Placed,
    finish_world,
    nearest_wall,
    place_obstacles,
)
from navdata.worlds.params import MIN_PASSAGE, check_int, check_number, check_range
from navdata.worlds.rooms import add_tables, bsp_rooms, cut_doors
from navdata.worlds.world import World

VERSION = "house/1"
CELL = 0.25
"""Layout cell [m]; room sizes and doors are rounded to it."""


@dataclass(frozen=True)
class HouseParams:
    """Parameters of the house generator."""

    width_min: float = 11.0
    """Smallest house extent along x [m]."""
    width_max: float = 18.0
    """Largest house extent along x [m]."""
    height_min: float = 9.0
    """Smallest house extent along y [m]."""
    height_max: float = 15.0
    """Largest house extent along y [m]."""
    room_min: float = 3.0
    """Smallest room side [m]."""
    room_max: float = 6.5
    """Rooms with a side above this are split further [m]."""
    door_width: float = 1.0
    """Door opening [m]; >= 0.8 (MIN_PASSAGE)."""
    extra_doors: float = 0.3
    """Probability [-] of a door on each shared wall beyond the spanning tree."""
    wall_furniture_min: int = 1
    """Fewest wall-backed pieces attempted per room."""
    wall_furniture_max: int = 3
    """Most wall-backed pieces attempted per room."""
    free_furniture_max: int = 1
    """Most free-standing boxes attempted per room."""
    table_prob: float = 0.4
    """Probability [-] that a room gets a table (4 legs)."""
    min_gap: float = 0.8
    """Smallest gap [m] furniture leaves to other geometry (>= MIN_PASSAGE)."""

    def __post_init__(self) -> None:
        check_range(self, "width_min", "width_max", lo=3.0, hi=60.0)
        check_range(self, "height_min", "height_max", lo=3.0, hi=60.0)
        check_range(self, "room_min", "room_max", lo=1.5, hi=30.0)
        check_number(self, "door_width", lo=MIN_PASSAGE, hi=self.room_min - 2 * CELL,
                     why="robot must pass; door must fit in the smallest wall")
        check_number(self, "extra_doors", lo=0.0, hi=1.0)
        check_range(self, "wall_furniture_min", "wall_furniture_max", lo=0, hi=20)
        check_int(self, "free_furniture_max", lo=0, hi=20)
        check_number(self, "table_prob", lo=0.0, hi=1.0)
        check_number(self, "min_gap", lo=MIN_PASSAGE, hi=10.0, why="so furniture leaves a passage")


def generate_house(seed: int, params: HouseParams | None = None) -> World:
    """A house world for `seed` (see module docstring); pure and deterministic."""
    p = params or HouseParams()
    rng = np.random.default_rng([seed, 0x484F5553])  # keyed by family ("HOUS")
    cols = int(round(rng.uniform(p.width_min, p.width_max) / CELL))
    rows = int(round(rng.uniform(p.height_min, p.height_max) / CELL))
    labels = bsp_rooms(rng, rows, cols, int(p.room_min / CELL), int(p.room_max / CELL))
    wall_h, wall_v = edges_from_labels(labels)
    doors = cut_doors(rng, labels, wall_h, wall_v, int(round(p.door_width / CELL)),
                      p.extra_doors, CELL)
    walls = segments_from_edges(wall_h, wall_v, CELL)
    placed = Placed(walls, np.zeros((0, 3)))
    keep_out = np.column_stack([doors, np.full(len(doors), p.door_width)])
    rr, cc = np.nonzero(labels >= 0)
    probes = np.column_stack([(cc + 0.5) * CELL, (rr + 0.5) * CELL])
    probe_dist = nearest_wall(probes, walls)
    room_of = labels[rr, cc]
    for room in range(int(labels.max()) + 1):
        sel = room_of == room
        cand, dist = probes[sel], probe_dist[sel]
        spec = ObstacleSpec(
            n_boxes=int(rng.integers(p.wall_furniture_min, p.wall_furniture_max + 1)),
            box_half=(0.2, 0.5), wall_backed=1.0, min_gap=p.min_gap,
        )
        place_obstacles(rng, placed, cand, spec, keep_out=keep_out, wall_dist=dist)
        spec = ObstacleSpec(
            n_boxes=int(rng.integers(0, p.free_furniture_max + 1)),
            box_half=(0.2, 0.45), rotate=True, min_gap=p.min_gap,
        )
        place_obstacles(rng, placed, cand, spec, keep_out=keep_out, wall_dist=dist)
        if rng.random() < p.table_prob:
            add_tables(rng, placed, cand, 1, p.min_gap, keep_out)
    return finish_world("house", VERSION, seed, asdict(p), placed, (cols * CELL, rows * CELL),
                        probes, len(walls))
