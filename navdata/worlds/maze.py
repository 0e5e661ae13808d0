"""`maze`: a grid maze (random spanning tree of cells) with some loops.

Cells are at least 1 m wide so the robot (`RobotConfig.radius`) can turn in every cell; walls are
zero-thickness segments on the cell edges, collinear runs merged. A fraction of
the walls left by the spanning tree is removed to add loops (more than one way
round), as zero-shot evaluation mazes usually have.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from navdata.worlds.layout import segments_from_edges
from navdata.worlds.params import check_number, check_range
from navdata.worlds.world import World

VERSION = "maze/1"


@dataclass(frozen=True)
class MazeParams:
    """Parameters of the maze generator."""

    cell_size: float = 1.5
    """Side of one maze cell [m]; >= 1.0 so the robot can turn around in a cell."""
    rows_min: int = 7
    """Fewest cell rows (along y)."""
    rows_max: int = 12
    """Most cell rows (along y)."""
    cols_min: int = 7
    """Fewest cell columns (along x)."""
    cols_max: int = 12
    """Most cell columns (along x)."""
    loop_fraction: float = 0.12
    """Probability [-] that each wall left by the spanning tree is removed (adds loops)."""

    def __post_init__(self) -> None:
        check_number(self, "cell_size", lo=1.0, hi=5.0, why="so the robot can turn in a cell")
        check_range(self, "rows_min", "rows_max", lo=2, hi=40)
        check_range(self, "cols_min", "cols_max", lo=2, hi=40)
        check_number(self, "loop_fraction", lo=0.0, hi=1.0)
        side = max(self.rows_max, self.cols_max) * self.cell_size
        if side > 60.0:
            raise ValueError(f"MazeParams: maze side up to {side} m exceeds 60 m")


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def maze_walls(rows: int, cols: int, loop_fraction: float, rng: np.random.Generator):
    """Edge masks (wall_h (R+1, C), wall_v (R, C+1)) of a Kruskal maze with extra loops."""
    wall_h = np.ones((rows + 1, cols), dtype=bool)
    wall_v = np.ones((rows, cols + 1), dtype=bool)
    # Internal edges: kind 0 = vertical wall between (i, j) and (i, j+1); 1 = horizontal
    # wall between (i, j) and (i+1, j).
    edges = [(0, i, j) for i in range(rows) for j in range(cols - 1)]
    edges += [(1, i, j) for i in range(rows - 1) for j in range(cols)]
    order = rng.permutation(len(edges))
    parent = list(range(rows * cols))
    kept = []
    for e in order:
        kind, i, j = edges[e]
        a = i * cols + j
        b = a + 1 if kind == 0 else a + cols
        ra, rb = _find(parent, a), _find(parent, b)
        if ra != rb:
            parent[ra] = rb
            _open(wall_h, wall_v, kind, i, j)
        else:
            kept.append(e)
    extra = rng.random(len(kept)) < loop_fraction
    for e, drop in zip(kept, extra, strict=True):
        if drop:
            _open(wall_h, wall_v, *edges[e])
    return wall_h, wall_v


def _open(wall_h: np.ndarray, wall_v: np.ndarray, kind: int, i: int, j: int) -> None:
    if kind == 0:
        wall_v[i, j + 1] = False
    else:
        wall_h[i + 1, j] = False


def generate_maze(seed: int, params: MazeParams | None = None) -> World:
    """A maze world for `seed` (see module docstring); pure and deterministic."""
    p = params or MazeParams()
    rng = np.random.default_rng([seed, 0x4D415A45])  # keyed by family ("MAZE")
    rows = int(rng.integers(p.rows_min, p.rows_max + 1))
    cols = int(rng.integers(p.cols_min, p.cols_max + 1))
    wall_h, wall_v = maze_walls(rows, cols, p.loop_fraction, rng)
    segments = segments_from_edges(wall_h, wall_v, p.cell_size)
    return World(
        family="maze",
        seed=seed,
        generator_version=VERSION,
        params=asdict(p),
        bounds=(0.0, 0.0, cols * p.cell_size, rows * p.cell_size),
        segments=segments,
        circles=np.zeros((0, 3)),
        name=f"maze-{seed}",
    )
