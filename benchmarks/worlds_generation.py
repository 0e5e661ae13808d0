"""World generation and grid derivation speed.

Prints, per family: ms per generated world (wall clock and process CPU time, which is
what to compare on a shared machine), segment / circle counts and world sizes;
then the cost of deriving the planning grid (occupancy at 0.05 m + inflation by the
robot radius) against a reference computed in the same run: brute-force
rasterisation (distance of every cell centre to every primitive, numpy) plus
scipy's exact Euclidean distance transform. The last line is JSON.

    .venv/bin/python benchmarks/worlds_generation.py [--worlds 50]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from navdata.sim.config import RobotConfig
from navdata.worlds import FAMILIES, generate, inflate, occupancy_grid, sample_tasks

RADIUS = RobotConfig.radius
"""The robot radius [m] the grids are inflated by."""


def _reference_grid(world, res: float, radius: float) -> np.ndarray:
    from scipy import ndimage

    xmin, ymin, xmax, ymax = world.bounds
    h, w = math.ceil((ymax - ymin) / res - 1e-9), math.ceil((xmax - xmin) / res - 1e-9)
    ys, xs = np.mgrid[0:h, 0:w]
    cx, cy = xmin + (xs + 0.5) * res, ymin + (ys + 0.5) * res
    reach = 0.5 * math.sqrt(2) * res + 1e-12
    occ = (cx > xmax) | (cy > ymax)
    for x0, y0, x1, y1 in world.segments:
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((cx - x0) * dx + (cy - y0) * dy) / (dx * dx + dy * dy), 0, 1)
        occ |= np.hypot(cx - (x0 + t * dx), cy - (y0 + t * dy)) <= reach
    for x, y, r in world.circles:
        occ |= np.hypot(cx - x, cy - y) - r <= reach
    return occ | (ndimage.distance_transform_edt(~occ) * res <= radius + 1e-9)


def _time(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=50, help="worlds per family")
    args = ap.parse_args()
    generate("house", 0)  # compile the numba kernels once
    inflate(occupancy_grid(generate("maze", 0)), 0.1)
    result: dict = {"worlds_per_family": args.worlds, "families": {}}
    for fam in FAMILIES:
        t0, c0 = time.perf_counter(), time.process_time()
        worlds = [generate(fam, s) for s in range(args.worlds)]
        ms = (time.perf_counter() - t0) / args.worlds * 1e3
        cpu_ms = (time.process_time() - c0) / args.worlds * 1e3
        seg = np.array([len(w.segments) for w in worlds])
        cir = np.array([len(w.circles) for w in worlds])
        size = np.array([w.size for w in worlds])
        t0 = time.perf_counter()
        for w in worlds[:10]:
            sample_tasks(w, 100, 0)
        task_ms = (time.perf_counter() - t0) / 10 * 1e3
        result["families"][fam] = {
            "ms_per_world": round(ms, 2),
            "cpu_ms_per_world": round(cpu_ms, 2),
            "segments": [int(seg.min()), int(np.median(seg)), int(seg.max())],
            "circles": [int(cir.min()), int(np.median(cir)), int(cir.max())],
            "size_m": [round(float(size.min()), 2), round(float(size.max()), 2)],
            "sample_tasks_100_ms": round(task_ms, 2),
        }
        print(f"{fam:9s} {ms:7.2f} ms/world ({cpu_ms:.2f} CPU)  segments min/med/max {seg.min()}/"
              f"{int(np.median(seg))}/{seg.max()}  circles {cir.min()}/{int(np.median(cir))}/"
              f"{cir.max()}  size {size.min():.1f}-{size.max():.1f} m  "
              f"sample_tasks(100) {task_ms:.1f} ms")
    w = generate("office", 1)
    ours = _time(lambda: inflate(occupancy_grid(w, 0.05), RADIUS), 5)
    try:
        ref = _time(lambda: _reference_grid(w, 0.05, RADIUS), 2)
        same = bool(np.array_equal(_reference_grid(w, 0.05, RADIUS),
                                   inflate(occupancy_grid(w, 0.05), RADIUS).occupied))
    except ImportError:
        ref, same = float("nan"), None
    print(f"grid+inflate office/1 at 0.05 m: navdata {ours * 1e3:.1f} ms, reference "
          f"(brute force + scipy EDT) {ref * 1e3:.1f} ms, x{ref / ours:.1f}, identical={same}")
    result["grid_inflate_ms"] = round(ours * 1e3, 2)
    result["reference"] = "brute-force rasterisation + scipy.ndimage.distance_transform_edt"
    result["reference_ms"] = round(ref * 1e3, 2)
    result["identical_to_reference"] = same
    print(json.dumps(result))


if __name__ == "__main__":
    main()
