"""`corridor`: the reference training world: long corridors with turns and junctions.

Layout: a rectangle crossed by a lattice of corridors (an outer ring plus
`blocks_x + 1` vertical and `blocks_y + 1` horizontal lanes) that leaves solid
rectangular blocks between them. Random lane pieces between two neighbouring
blocks are walled off (the blocks merge), which turns the regular lattice into
long corridors with turns, T-junctions and crossings; merges follow a
union-find forest over the blocks, so no corridor piece is ever enclosed. Boxes
(some stacked against the walls) and cylinders are scattered in the corridors,
each keeping at least `min_gap` to everything else, and the result is verified
connected for the robot on the inflated grid.

Block interiors are enclosed free space the robot can never reach;
`sample_tasks` samples in the largest reachable component only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from navdata.worlds.layout import edges_from_labels, segments_from_edges
from navdata.worlds.obstacles import ObstacleSpec, Placed, finish_world, place_obstacles
from navdata.worlds.params import MIN_PASSAGE, ROBOT_RADIUS, check_number, check_range
from navdata.worlds.world import World

VERSION = "corridor/1"
CELL = 0.25
"""Layout cell [m]; all corridor and block sizes are rounded to it."""


@dataclass(frozen=True)
class CorridorParams:
    """Parameters of the corridor generator."""

    corridor_width_min: float = 1.6
    """Narrowest corridor [m] (each lane draws its width); >= 0.8 (MIN_PASSAGE) so the
    robot fits with margin."""
    corridor_width_max: float = 2.4
    """Widest corridor [m]."""
    blocks_x_min: int = 2
    """Fewest solid blocks across x."""
    blocks_x_max: int = 4
    """Most solid blocks across x."""
    blocks_y_min: int = 2
    """Fewest solid blocks across y."""
    blocks_y_max: int = 4
    """Most solid blocks across y."""
    block_min: float = 1.5
    """Smallest block side [m]."""
    block_max: float = 3.5
    """Largest block side [m]."""
    merge_fraction: float = 0.5
    """Probability [-] that a lane piece between two blocks, or between a block and the
    outer wall, is walled off (turns corridors into bends, T-junctions, dead ends)."""
    max_island: float = 0.2
    """Largest share [-] of the world's area one walled-off island (merged blocks) may
    take, so the corridors always stay the largest free region."""
    boxes_min: int = 4
    """Fewest boxes attempted."""
    boxes_max: int = 10
    """Most boxes attempted."""
    cylinders_min: int = 2
    """Fewest cylinders attempted."""
    cylinders_max: int = 7
    """Most cylinders attempted."""
    box_half_min: float = 0.15
    """Smallest box half-size [m]."""
    box_half_max: float = 0.3
    """Largest box half-size [m]."""
    cylinder_radius_min: float = 0.08
    """Smallest cylinder radius [m]."""
    cylinder_radius_max: float = 0.2
    """Largest cylinder radius [m]."""
    wall_backed: float = 0.4
    """Probability [-] that a box stands against a corridor wall."""
    min_gap: float = 0.8
    """Smallest gap [m] any obstacle leaves to other geometry (>= MIN_PASSAGE)."""

    def __post_init__(self) -> None:
        check_range(self, "corridor_width_min", "corridor_width_max", lo=MIN_PASSAGE, hi=6.0)
        check_number(self, "corridor_width_min", lo=MIN_PASSAGE, hi=6.0,
                     why=f"2 x robot radius {ROBOT_RADIUS} m + margin")
        check_range(self, "blocks_x_min", "blocks_x_max", lo=1, hi=10)
        check_range(self, "blocks_y_min", "blocks_y_max", lo=1, hi=10)
        check_range(self, "block_min", "block_max", lo=CELL, hi=20.0)
        check_number(self, "merge_fraction", lo=0.0, hi=1.0)
        check_number(self, "max_island", lo=0.0, hi=0.45)
        check_range(self, "boxes_min", "boxes_max", lo=0, hi=200)
        check_range(self, "cylinders_min", "cylinders_max", lo=0, hi=200)
        check_range(self, "box_half_min", "box_half_max", lo=0.02, hi=2.0)
        check_range(self, "cylinder_radius_min", "cylinder_radius_max", lo=0.02, hi=2.0)
        check_number(self, "wall_backed", lo=0.0, hi=1.0)
        check_number(self, "min_gap", lo=MIN_PASSAGE, hi=10.0, why="so obstacles leave a passage")


def _lanes(rng: np.random.Generator, n_blocks: int, p: CorridorParams) -> np.ndarray:
    """Cell widths of alternating lanes: corridor, block, corridor, ..., corridor."""
    c_lo, c_hi = _cells(p.corridor_width_min), _cells(p.corridor_width_max)
    b_lo, b_hi = _cells(p.block_min), _cells(p.block_max)
    widths = rng.integers(c_lo, c_hi + 1, size=2 * n_blocks + 1)
    widths[1::2] = rng.integers(b_lo, b_hi + 1, size=n_blocks)
    return widths


def _cells(x: float) -> int:
    return max(1, int(round(x / CELL)))


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def corridor_labels(rng: np.random.Generator, p: CorridorParams) -> np.ndarray:
    """Layout labels (R, C): 0 = corridor, -1 = solid (blocks and walled-off lanes).

    Lane pieces are walled off along a union-find forest over the blocks plus one
    "outside" node, so the corridor network stays connected; an island (merged
    blocks, or blocks merged with the outside) never exceeds `max_island` of the area.
    """
    nbx = int(rng.integers(p.blocks_x_min, p.blocks_x_max + 1))
    nby = int(rng.integers(p.blocks_y_min, p.blocks_y_max + 1))
    xe = np.concatenate([[0], np.cumsum(_lanes(rng, nbx, p))])  # lane edges (cells)
    ye = np.concatenate([[0], np.cumsum(_lanes(rng, nby, p))])
    labels = np.zeros((ye[-1], xe[-1]), dtype=np.int32)
    outside = nbx * nby
    area = [0] * (outside + 1)

    def xs(b: int) -> slice:  # columns of block column b (b = -1 / nbx: none)
        return slice(xe[2 * b + 1], xe[2 * b + 2])

    def ys(a: int) -> slice:
        return slice(ye[2 * a + 1], ye[2 * a + 2])

    for a in range(nby):
        for b in range(nbx):
            labels[ys(a), xs(b)] = -1
            area[a * nbx + b] = (ys(a).stop - ys(a).start) * (xs(b).stop - xs(b).start)
    # Lane pieces next to block (a, b): to the right (kind 0) and above (kind 1); at the
    # border the neighbour is the outside.
    pieces = [(a, b, 0) for a in range(nby) for b in range(-1, nbx)]
    pieces += [(a, b, 1) for a in range(-1, nby) for b in range(nbx)]
    parent = list(range(outside + 1))
    limit = p.max_island * labels.size
    for k in rng.permutation(len(pieces)):
        a, b, kind = pieces[k]
        if rng.random() >= p.merge_fraction:
            continue
        if kind == 0:
            u = a * nbx + b if b >= 0 else outside
            v = a * nbx + b + 1 if b + 1 < nbx else outside
            rs, cs = ys(a), slice(xe[2 * b + 2], xe[2 * b + 3])
        else:
            u = a * nbx + b if a >= 0 else outside
            v = (a + 1) * nbx + b if a + 1 < nby else outside
            rs, cs = slice(ye[2 * a + 2], ye[2 * a + 3]), xs(b)
        ru, rv = _find(parent, u), _find(parent, v)
        piece = (rs.stop - rs.start) * (cs.stop - cs.start)
        if ru == rv or area[ru] + area[rv] + piece > limit:
            continue
        parent[ru] = rv
        area[rv] += area[ru] + piece
        labels[rs, cs] = -1
    return labels


def generate_corridor(seed: int, params: CorridorParams | None = None) -> World:
    """A corridor world for `seed` (see module docstring); pure and deterministic."""
    p = params or CorridorParams()
    rng = np.random.default_rng([seed, 0x434F5252])  # keyed by family ("CORR")
    labels = corridor_labels(rng, p)
    rows, cols = labels.shape
    walls = segments_from_edges(*edges_from_labels(labels), CELL)
    rr, cc = np.nonzero(labels == 0)
    free_xy = np.column_stack([(cc + 0.5) * CELL, (rr + 0.5) * CELL])
    spec = ObstacleSpec(
        n_boxes=int(rng.integers(p.boxes_min, p.boxes_max + 1)),
        n_cylinders=int(rng.integers(p.cylinders_min, p.cylinders_max + 1)),
        box_half=(p.box_half_min, p.box_half_max),
        cylinder_radius=(p.cylinder_radius_min, p.cylinder_radius_max),
        wall_backed=p.wall_backed,
        rotate=True,
        min_gap=p.min_gap,
    )
    placed = Placed(walls, np.zeros((0, 3)))
    place_obstacles(rng, placed, free_xy, spec, jitter=0.5 * CELL)
    return finish_world("corridor", VERSION, seed, asdict(p), placed, (cols * CELL, rows * CELL),
                        free_xy, len(walls))
