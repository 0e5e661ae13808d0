"""Procedural worlds: four seeded, versioned families of closed 2D floor plans.

    >>> from navdata.worlds import generate, sample_tasks
    >>> world = generate("house", seed=3)
    >>> tasks = sample_tasks(world, n=4, seed=0)

Same family + seed + params + generator version → the same `World`, bit for bit
(its `content_hash` and JSON bytes). World seeds are split into disjoint ranges
(`SEED_SPLITS`): datasets use train seeds, benchmark suites val/test seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from navdata.worlds import corridor, house, maze, office
from navdata.worlds.grid import (
    OccupancyGrid,
    distance_field,
    free_components,
    inflate,
    occupancy_grid,
    reachable,
)
from navdata.worlds.params import make_params
from navdata.worlds.tasks import Tasks, check_seed, exact_clearance, sample_tasks
from navdata.worlds.world import WORLD_FORMAT_VERSION, World, WorldFileError

__all__ = [
    "FAMILIES",
    "GENERATOR_VERSIONS",
    "SEED_SPLITS",
    "World",
    "WorldFileError",
    "WORLD_FORMAT_VERSION",
    "OccupancyGrid",
    "Tasks",
    "generate",
    "family_params",
    "split_of",
    "occupancy_grid",
    "inflate",
    "distance_field",
    "reachable",
    "free_components",
    "sample_tasks",
    "exact_clearance",
]

FAMILIES = ("corridor", "house", "office", "maze")

_GENERATORS: dict[str, tuple[type, Callable[..., World], str]] = {
    "corridor": (corridor.CorridorParams, corridor.generate_corridor, corridor.VERSION),
    "house": (house.HouseParams, house.generate_house, house.VERSION),
    "office": (office.OfficeParams, office.generate_office, office.VERSION),
    "maze": (maze.MazeParams, maze.generate_maze, maze.VERSION),
}

GENERATOR_VERSIONS = {name: _GENERATORS[name][2] for name in FAMILIES}
"""family → generator version string ("corridor/1", ...); bumped when output changes."""

SEED_SPLITS = {
    "train": (0, 1_000_000),
    "val": (1_000_000, 2_000_000),
    "test": (2_000_000, 3_000_000),
}
"""Disjoint half-open ranges [lo, hi) of world seeds per split."""


def _check_family(family: object) -> str:
    if family not in _GENERATORS:
        raise ValueError(f"unknown world family {family!r} (known: {', '.join(FAMILIES)})")
    return str(family)


def family_params(family: str) -> type:
    """The frozen params dataclass type of a family (e.g. `HouseParams`)."""
    return _GENERATORS[_check_family(family)][0]


def generate(family: str, seed: int, params: dict[str, Any] | Any | None = None) -> World:
    """Generate the world of `family` for `seed`.

    Args:
        family: one of `FAMILIES`.
        seed: non-negative integer (any value; see `SEED_SPLITS` for the conventions).
        params: None for defaults, a dict of overrides of the family's params
            dataclass fields, or an instance of it.

    Raises ValueError naming the problem (unknown family, bad seed, bad params).
    """
    cls, gen, _ = _GENERATORS[_check_family(family)]
    seed = check_seed(seed)
    return gen(seed, make_params(cls, params))


def split_of(seed: int) -> str:
    """Which split ("train", "val", "test") a world seed belongs to; ValueError if none."""
    seed = check_seed(seed)
    for name, (lo, hi) in SEED_SPLITS.items():
        if lo <= seed < hi:
            return name
    raise ValueError(f"seed {seed} is in no split (splits cover [0, 3000000))")
