"""Write the example ROS map_server map ``worlds/examples/office-map.{pgm,yaml}``.

A small office floor (8 m x 6 m at 0.05 m/cell, 160 x 120 px) drawn the way a SLAM map
stores it: occupied 0 (black), free 254, unknown 205 (map_server's trinary convention),
an unknown border outside the building, two rooms off a corridor with door gaps, a
table and a pillar. Deterministic and dependency-free (binary PGM, ``P5``), so the
committed files are reproducible: ``python scripts/make_example_map.py [OUT_DIR]``
(default ``worlds/examples``); tests/worlds/test_worlds_examples.py checks the bytes.
"""

from __future__ import annotations

import sys
from pathlib import Path

WIDTH, HEIGHT = 160, 120
RESOLUTION = 0.05  # m/cell
OCCUPIED, FREE, UNKNOWN = 0, 254, 205
NAME = "office-map"

YAML = f"""\
# ROS map_server map (made by scripts/make_example_map.py): 8 m x 6 m office floor
image: {NAME}.pgm
resolution: {RESOLUTION}
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
"""


def draw() -> list[list[int]]:
    """The map's pixels, row 0 at the top (as the PGM stores them)."""
    img = [[UNKNOWN] * WIDTH for _ in range(HEIGHT)]

    def fill(x0: int, y0: int, x1: int, y1: int, v: int) -> None:  # y from the bottom
        for y in range(y0, y1):
            for x in range(x0, x1):
                img[HEIGHT - 1 - y][x] = v

    fill(4, 4, 156, 116, OCCUPIED)  # the building's outer wall (3 px thick)
    fill(7, 7, 153, 113, FREE)
    fill(7, 70, 153, 73, OCCUPIED)  # corridor wall: rooms above, corridor below
    fill(80, 73, 83, 113, OCCUPIED)  # wall between the two rooms
    fill(30, 70, 48, 73, FREE)  # door of the left room (0.9 m)
    fill(110, 70, 128, 73, FREE)  # door of the right room
    fill(100, 20, 153, 23, OCCUPIED)  # a half wall into the corridor
    fill(20, 88, 50, 100, OCCUPIED)  # a table (1.5 m x 0.6 m)
    fill(118, 90, 124, 96, OCCUPIED)  # a pillar
    fill(60, 35, 61, 36, OCCUPIED)  # a one-cell speck of SLAM noise
    return img


def write(out_dir: Path) -> tuple[Path, Path]:
    """Write ``office-map.pgm`` and ``office-map.yaml`` into `out_dir`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    pgm = out_dir / f"{NAME}.pgm"
    header = f"P5\n# navdata example map\n{WIDTH} {HEIGHT}\n255\n".encode("ascii")
    pgm.write_bytes(header + bytes(v for row in draw() for v in row))
    yaml = out_dir / f"{NAME}.yaml"
    yaml.write_text(YAML)
    return yaml, pgm


if __name__ == "__main__":
    root = Path(__file__).resolve().parents[1]
    for p in write(Path(sys.argv[1]) if len(sys.argv) > 1 else root / "worlds" / "examples"):
        print(p)
