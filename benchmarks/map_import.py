"""Imported building maps against a generated house, in the same run.

The Willow Garage map is not available offline, so the benchmark synthesises a
comparable SLAM-style building deterministically from a seed (`synth_building`):
a 50 m x 60 m floor at 0.05 m (1000 x 1200 px, PGM, map_server trinary values 0 /
205 / 254) with corridors, rooms off them with doors, furniture blobs with unknown
shadows behind them, walls whose edge pixels are jittered one pixel in or out and
speckle in free space and walls, like a gmapping / slam_toolbox map. It reports:

* import: wall time of `navdata world import`'s library call, the segment count (the
  issue's target: a few thousand at most) and the largest distance between the
  segments and the cell boundary both ways (`boundary_deviation`, target <= 0.5 cell),
  against the plain run-merged boundary conversion and the rosmap/1 rule
  (``keep_cells``: every cell centre on its side), for the noisy building and the same
  building without SLAM noise (clean);
* visit lists: the lidar's per-cell lists of cells to visit (`navdata.sim.visibility`):
  build time, entries per cell before and after the static culling, memory;
* scan: CPU time per 360-beam scan on one thread (the simulator's kernel, best of
  interleaved rounds over 1,000 task starts) and the house's over it (load-robust);
* sim: BatchSim env-steps/s at N = 64 (random actions, 360 beams, resets included)
  in both imported buildings and in a generated house, interleaved in rounds in the
  same process (best round each, so a burst of load elsewhere hits all alike), and the
  ratio to the house; also the process CPU time per env-step (both threads, least
  over the rounds);
* shortest path: `shortest_path_length` between two far apart free points, first call
  (builds the planning grid; numba kernels already loaded by a query on a small map)
  and a second pair (grid cached), against the house;
* suite sample: `sample_suite(world, 50 tasks)` wall time;
* with --brute-reference, the first building query with the grid search off (minutes).

With --ab REV it only times the scan, the lidar committed at git revision REV against
the working tree's, in one process over the same poses (interleaved rounds, the same
bytes asserted): the load-robust way to compare two versions of the lidar.

With --threads-probe it also steps the house and the noisy building at one numba thread
and at all of them, interleaved: how much the second core gives the simulator right now
(on the shared build machine that varies from hour to hour).

Usage: python benchmarks/map_import.py [--seconds 3] [--rounds 3] [--seed 0]
       [--resolution 0.05] [--brute-reference] [--ab REV] [--threads-probe]
The last printed line is JSON.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

FREE_PX, UNKNOWN_PX, OCC_PX = 254, 205, 0


def _wall(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> None:
    img[y0:y1, x0:x1] = OCC_PX


def synth_building(seed: int = 0, size: tuple[float, float] = (50.0, 60.0),
                   resolution: float = 0.05, noise: bool = True) -> np.ndarray:
    """uint8 (H, W) trinary map image (first row = top) of an office building, with SLAM
    noise unless `noise` is False."""
    rng = np.random.default_rng(seed)
    px = 1.0 / resolution
    w, h = int(round(size[0] * px)), int(round(size[1] * px))
    img = np.full((h, w), UNKNOWN_PX, np.uint8)
    m = int(1.0 * px)  # unknown margin around the building
    t_out, t_in = max(2, int(0.2 * px)), max(2, int(0.12 * px))
    img[m:h - m, m:w - m] = FREE_PX
    for x0, y0, x1, y1 in ((m, m, w - m, m + t_out), (m, h - m - t_out, w - m, h - m),
                           (m, m, m + t_out, h - m), (w - m - t_out, m, w - m, h - m)):
        _wall(img, x0, y0, x1, y1)
    corridor, door = int(2.0 * px), int(0.9 * px)
    # horizontal corridors every ~14 m; rooms between them on both sides
    bands = np.arange(m + int(6 * px), h - m - int(4 * px), int(14 * px))
    edges = [m + t_out]
    for b in bands:
        edges += [b, b + corridor]
    edges.append(h - m - t_out)
    for k in range(0, len(edges) - 1, 2):
        lo, hi = edges[k], edges[k + 1]  # a strip of rooms between corridor walls
        if k > 0:
            _wall(img, m, lo - t_in, w - m, lo)
        if k + 1 < len(edges) - 1:
            _wall(img, m, hi, w - m, hi + t_in)
        x = m + t_out
        while x < w - m - int(3 * px):
            rw = int(rng.uniform(3.0, 6.0) * px)
            xe = min(x + rw, w - m - t_out)
            _wall(img, xe, lo, xe + t_in, hi)  # partition
            for y_wall, up in ((lo - t_in, True), (hi, False)):  # doors to the corridors
                if (up and k > 0) or (not up and k + 1 < len(edges) - 1):
                    dx = int(rng.integers(x + int(0.3 * px), max(x + int(0.4 * px), xe - door)))
                    img[y_wall:y_wall + t_in, dx:dx + door] = FREE_PX
            _furnish(img, rng, x + t_in, lo, xe, hi, px)
            x = xe + t_in
    if noise:
        _slam_noise(img, rng)
    return img


def _furnish(img, rng, x0, y0, x1, y1, px) -> None:
    for _ in range(int(rng.integers(1, 4))):
        fw, fh = (rng.uniform(0.4, 1.6, 2) * px).astype(int)
        fx = int(rng.integers(x0 + int(0.6 * px), max(x0 + int(0.7 * px), x1 - fw - int(0.6 * px))))
        fy = int(rng.integers(y0 + int(0.6 * px), max(y0 + int(0.7 * px), y1 - fh - int(0.6 * px))))
        img[fy:fy + fh, fx:fx + fw] = OCC_PX
        img[fy + 2:fy + fh - 2, fx + 2:fx + fw - 2] = UNKNOWN_PX  # not seen inside
    for _ in range(int(rng.integers(0, 6))):  # chair / table legs
        lx, ly = int(rng.integers(x0 + 4, x1 - 4)), int(rng.integers(y0 + 4, y1 - 4))
        img[ly:ly + 2, lx:lx + 2] = OCC_PX


def _slam_noise(img: np.ndarray, rng: np.random.Generator) -> None:
    occ = img == OCC_PX
    free = img == FREE_PX
    edge_occ = occ & (np.roll(free, 1, 0) | np.roll(free, -1, 0) | np.roll(free, 1, 1) |
                      np.roll(free, -1, 1))
    edge_free = free & (np.roll(occ, 1, 0) | np.roll(occ, -1, 0) | np.roll(occ, 1, 1) |
                        np.roll(occ, -1, 1))
    # wall edges jitter by a pixel, in runs (scan-matching wobble), not pixel by pixel
    run = np.repeat(rng.random(img.size // 8 + 1) < 0.08, 8)[: img.size].reshape(img.shape)
    img[edge_occ & run & (rng.random(img.shape) < 0.7)] = FREE_PX
    img[edge_free & np.roll(run, 3) & (rng.random(img.shape) < 0.7)] = OCC_PX
    speck = rng.random(img.shape)
    img[free & (speck < 2e-4)] = OCC_PX  # isolated hits in free space
    img[free & (speck > 1 - 3e-4)] = UNKNOWN_PX  # unobserved pixels


def write_map(out_dir: Path, img: np.ndarray, resolution: float, name: str = "building") -> Path:
    """Write ``name.pgm`` + ``name.yaml`` (trinary, origin 0) and return the YAML path."""
    from PIL import Image

    out_dir.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(out_dir / f"{name}.pgm")
    y = out_dir / f"{name}.yaml"
    y.write_text(f"image: {name}.pgm\nresolution: {resolution}\norigin: [-2.0, -3.0, 0.0]\n"
                 "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return y


def _blocked_grid(yaml_path: Path) -> tuple[np.ndarray, object]:
    """The import's blocked-cell grid (pockets filled, as `import_map` does) and the map
    YAML."""
    from navdata.worlds.rosmap import (
        ImportConfig,
        blocked_cells,
        fill_small_pockets,
        load_occupancy,
        read_map_yaml,
    )

    meta, cfg = read_map_yaml(yaml_path), ImportConfig()
    b = blocked_cells(load_occupancy(meta), meta, cfg)
    b, _ = fill_small_pockets(b, np.pi * cfg.robot_radius ** 2 / meta.resolution ** 2)
    return b, meta


def _run_merged(yaml_path: Path) -> int:
    """Segments of the plain boundary conversion (every straight run of cell edges one
    segment: the issue's reference method), for comparison."""
    from navdata.worlds.rosmap import simplify_loops

    return len(simplify_loops(_blocked_grid(yaml_path)[0], 0.0))


def _deviation(yaml_path: Path, world) -> list[float]:
    """Largest distance [cells] from the cell boundary to the world's segments and back
    (`boundary_deviation`, points every 0.05 cell)."""
    from navdata.worlds.rosmap import boundary_deviation

    b, meta = _blocked_grid(yaml_path)
    seg = (world.segments - np.tile(meta.origin[:2], 2)) / meta.resolution  # yaw 0 here
    return [round(v, 4) for v in boundary_deviation(b, seg, 0.05)]


def _far_pair(world, seed: int) -> tuple[np.ndarray, np.ndarray]:
    from navdata.worlds import sample_tasks

    t = sample_tasks(world, 64, seed)
    d = np.hypot(*(t.starts[:, :2] - t.goals).T)
    i = int(np.argmax(d))
    return t.starts[i, :2], t.goals[i]


def _brute_query(world) -> float:
    """The first building query with the grid search switched off (every planning cell
    and pruning query against every item, as before), same pair as `bench_paths`."""
    from navdata.experts import astar, spatial

    s, g = _far_pair(world, 0)
    old, spatial.GRID_MIN_ITEMS = spatial.GRID_MIN_ITEMS, 1 << 62
    astar.planning_grid.cache_clear()
    try:
        t0 = time.perf_counter()
        astar.shortest_path_length(world, s, g)
        return round(time.perf_counter() - t0, 1)
    finally:
        spatial.GRID_MIN_ITEMS = old
        astar.planning_grid.cache_clear()


def _warm_paths(house) -> None:
    """Load every numba kernel a shortest-path query uses (both the plain ones and the
    acceleration-grid ones of large worlds) on two small worlds, so the timed first
    query measures the planning grid and the search, not compilation or cache loading."""
    from navdata.experts import spatial
    from navdata.experts.astar import planning_grid, shortest_path_length
    from navdata.worlds.world import World

    s, g = _far_pair(house, 7)
    shortest_path_length(house, s, g)
    rng = np.random.default_rng(0)  # the house plus a few hundred specks: the grid path
    lo, hi = np.array(house.bounds[:2]) + 0.1, np.array(house.bounds[2:]) - 0.1
    pts = rng.uniform(lo, hi, (spatial.GRID_MIN_ITEMS, 2))
    specks = np.concatenate([pts, pts + 0.01], axis=1)
    big = World("custom", -1, "warm-up", house.bounds,
                np.concatenate([house.segments, specks]), house.circles)
    shortest_path_length(big, s, g)
    planning_grid.cache_clear()


def bench_paths(world) -> dict:
    from navdata.experts.astar import shortest_path_length

    out = {}
    for k, seed in (("first", 0), ("second", 1)):
        s, g = _far_pair(world, seed)
        t0 = time.perf_counter()
        length = shortest_path_length(world, s, g)
        out[f"{k}_s"] = round(time.perf_counter() - t0, 3)
        out[f"{k}_length_m"] = round(float(length), 2)
        out[f"{k}_straight_m"] = round(float(np.hypot(*(s - g))), 2)
    return out


class _SimRun:
    """A BatchSim of n envs in one world, stepped with random actions and reset from a
    pool of 256 sampled tasks whenever envs end."""

    def __init__(self, world, n: int) -> None:
        from navdata.sim.config import SimConfig
        from navdata.sim.core import BatchSim
        from navdata.worlds import sample_tasks

        self.world, self.n = world, n
        self.rng = np.random.default_rng(n)
        self.pool = sample_tasks(world, 256, 0)
        self.sim = BatchSim(n, SimConfig())
        self.actions = self.rng.uniform(-1, 1, (64, n, 2)).astype(np.float32)
        self._reset(np.arange(n))
        self.sim.step(self.actions[0])  # warm-up
        self._reset(np.arange(n))
        self.steps = 0

    def _reset(self, ids: np.ndarray) -> None:
        k = self.rng.integers(len(self.pool), size=len(ids))
        self.sim.reset(ids, self.world, self.pool.starts[k], self.pool.goals[k])

    def rate(self, seconds: float) -> tuple[float, float]:
        """env-steps/s over about `seconds` of stepping, and the process CPU time per
        env-step [us] (all threads; less sensitive to other processes than the rate)."""
        steps, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            out = self.sim.step(self.actions[self.steps % 64])
            steps += 1
            self.steps += 1
            ended = np.flatnonzero(out.terminated | out.truncated)
            if ended.size:
                self._reset(ended)
        cpu = (time.process_time() - c0) / (self.n * steps) * 1e6
        return self.n * steps / (time.perf_counter() - t0), cpu


def bench_lists(worlds: dict, list_range: float) -> dict:
    """The lidar's per-cell visit lists (`navdata.sim.visibility`) of each world: build
    wall time (kernels already loaded), entries against the non-empty cells in range
    before the static culling, and memory."""
    from navdata.sim import visibility
    from navdata.sim.geometry import compile_world

    out = {}
    for name, w in worlds.items():
        cw = compile_world(w)
        visibility.visit_lists(cw, list_range)  # numba compile / cache load, not timed
        visibility._CACHE.clear()
        t0 = time.perf_counter()
        start, cells = visibility.visit_lists(cw, list_range)
        seconds = time.perf_counter() - t0
        upper = int(visibility._upper_counts(cw.cell_start, *cw.shape, list_range).sum())
        n = cw.shape[0] * cw.shape[1]
        out[name] = {"build_s": round(seconds, 2), "entries": int(cells.size),
                     "per_cell": round(cells.size / n, 1), "before_culling_per_cell":
                     round(upper / n, 1), "mb": round((cells.nbytes + start.nbytes) / 1e6, 1)}
    return out


def _scan_runs(worlds: dict, poses: int, list_range: float) -> dict:
    """Per world: (pack, slots, task starts) for the scan timings."""
    from navdata.sim.pack import WorldPack
    from navdata.worlds import sample_tasks

    runs = {}
    for name, w in worlds.items():
        pack = WorldPack(list_range)
        slots = np.full(poses, pack.acquire(w), np.int64)
        runs[name] = (pack, slots, np.ascontiguousarray(sample_tasks(w, poses, 1).starts))
    return runs


def _scan_call(kernel, pack, slots, starts, dirs, lid, out, clear) -> float:
    """Process CPU seconds of one serial batch scan; a kernel from before the visit lists
    (13 arguments) is called without them."""
    extra = pack.vis_arrays() if kernel.py_func.__code__.co_argcount > 13 else ()
    t0 = time.process_time()
    kernel(*pack.arrays(), *extra, slots, starts, dirs, lid.range_min, lid.range_max, out,
           clear)
    return time.process_time() - t0


def bench_scans(worlds: dict, rounds: int, poses: int = 1000) -> dict:
    """CPU microseconds per 360-beam scan on one thread (best of `rounds` interleaved
    rounds over `poses` task starts), the simulator's own kernel (`scan_env_culled`,
    with the visit lists the simulator builds): less sensitive to other processes than
    env-steps/s."""
    from navdata.sim.config import LidarConfig
    from navdata.sim.lidar import beam_table, scan_batch_culled_serial

    lid = LidarConfig()
    dirs = beam_table(lid.beams)
    runs = _scan_runs(worlds, poses, lid.range_max)
    out, clear = np.empty((poses, lid.beams)), np.empty(poses)
    best = dict.fromkeys(runs, np.inf)
    for r in range(rounds + 1):
        for name, (pack, slots, starts) in runs.items():
            t = _scan_call(scan_batch_culled_serial, pack, slots, starts, dirs, lid, out, clear)
            if r:  # round 0 compiles / warms up
                best[name] = min(best[name], t)
    return {name: round(t / poses * 1e6, 2) for name, t in best.items()}


def _module_at(rev: str, name: str):
    """navdata/sim/<name>.py as committed at git revision `rev`, imported as a separate
    module (its kernels compiled apart from the working tree's), or None if it has none."""
    import importlib.util
    import subprocess

    root = Path(__file__).resolve().parent.parent
    got = subprocess.run(["git", "show", f"{rev}:navdata/sim/{name}.py"], cwd=root,
                         capture_output=True, text=True)
    if got.returncode:
        return None
    path = Path(tempfile.mkdtemp(prefix="lidar_ab_")) / f"{name}_at_rev.py"
    path.write_text(got.stdout)
    spec = importlib.util.spec_from_file_location(f"{name}_at_rev", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _packs_at(rev: str, worlds: dict, poses: int, list_range: float) -> dict:
    """`_scan_runs` with the visit lists of navdata/sim/visibility.py at `rev` (none
    before it existed)."""
    from navdata.sim import pack

    old = _module_at(rev, "visibility")
    keep = pack.visit_lists  # the name the packs build their lists with
    pack.visit_lists = old.visit_lists if old else (lambda cw, reach: None)
    try:
        return _scan_runs(worlds, poses, list_range)
    finally:
        pack.visit_lists = keep


def bench_scan_ab(worlds: dict, rev: str, rounds: int, poses: int = 1000) -> dict:
    """Per-scan CPU [us] of the lidar (lidar.py and its visit lists, visibility.py)
    committed at `rev` against the working tree's, in one process over the same task
    starts, best of `rounds` rounds, the order of the two swapped every round; asserts
    both give the same bytes."""
    from navdata.sim import lidar as new
    from navdata.sim.config import LidarConfig

    old = _module_at(rev, "lidar")
    lid = LidarConfig()
    dirs = new.beam_table(lid.beams)
    both = {"old": (old, _packs_at(rev, worlds, poses, lid.range_max)),
            "new": (new, _scan_runs(worlds, poses, lid.range_max))}
    res: dict = {name: {} for name in worlds}
    for r in range(rounds + 1):
        for name in worlds:
            got = {}
            for tag in ("old", "new") if r % 2 else ("new", "old"):
                mod, runs = both[tag]
                pack, slots, starts = runs[name]
                out, clear = np.empty((poses, lid.beams)), np.empty(poses)
                kernel = getattr(mod, "scan_batch_culled_serial", None) or \
                    mod._scan_batch_culled_serial  # its name before it was public
                t = _scan_call(kernel, pack, slots, starts, dirs, lid, out, clear)
                got[tag] = (out, clear)
                if r:
                    key = f"{tag}_us"
                    res[name][key] = min(res[name].get(key, np.inf), round(t / poses * 1e6, 2))
            if not (np.array_equal(got["old"][0], got["new"][0]) and
                    np.array_equal(got["old"][1], got["new"][1])):
                raise AssertionError(f"{name}: the two lidars differ")
    for v in res.values():
        v["ratio"] = round(v["new_us"] / v["old_us"], 3)
    return res


def bench_sim(worlds: dict, n: int, seconds: float, rounds: int) -> tuple[dict, dict]:
    """Best env-steps/s of each world over `rounds` interleaved rounds of seconds/rounds,
    and the least process CPU per env-step [us] over the same rounds."""
    runs = {name: _SimRun(w, n) for name, w in worlds.items()}
    best, cpu = dict.fromkeys(runs, 0.0), dict.fromkeys(runs, np.inf)
    for _ in range(rounds):
        for name, run in runs.items():
            sps, us = run.rate(seconds / rounds)
            best[name], cpu[name] = max(best[name], sps), min(cpu[name], us)
    return best, cpu


def bench_threads(worlds: dict, n: int, seconds: float, rounds: int) -> dict:
    """BatchSim env-steps/s at 1 numba thread and at all of them (best of `rounds`
    interleaved rounds of seconds/rounds each) and their ratio: how much of a second core
    the simulator gets on this machine now."""
    import numba

    top = numba.config.NUMBA_NUM_THREADS
    runs = {name: _SimRun(w, n) for name, w in worlds.items()}
    best = {name: {1: 0.0, top: 0.0} for name in runs}
    try:
        for _ in range(rounds):
            for th in (1, top):
                numba.set_num_threads(th)
                for name, run in runs.items():
                    best[name][th] = max(best[name][th], run.rate(seconds / rounds)[0])
    finally:
        numba.set_num_threads(top)
    return {name: {"threads": top, "one_thread": round(b[1]), "all_threads": round(b[top]),
                   "gain": round(b[top] / b[1], 3)} for name, b in best.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0,
                    help="stepping time per world, split over --rounds [s]")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=0.05)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--ab", metavar="REV",
                    help="only compare the per-scan CPU of the lidar committed at git REV "
                    "with the working tree's (same process, same poses) and exit")
    ap.add_argument("--threads-probe", action="store_true",
                    help="also step the house and the noisy building at 1 numba thread and "
                    "at all of them (does the second core deliver?)")
    ap.add_argument("--brute-reference", action="store_true",
                    help="also time one building query with every item measured (the code "
                    "before the grid search; minutes)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    from navdata.eval.sample import sample_suite
    from navdata.worlds import generate
    from navdata.worlds.rosmap import ImportConfig, import_map

    house = generate("house", 1_000_000)
    res: dict = {"machine": f"{platform.machine()}, {os.cpu_count()} cores",
                 "load_avg_1m_at_start": round(os.getloadavg()[0], 2),
                 "map": {"size_m": [50.0, 60.0], "resolution_m": args.resolution},
                 "house": {"segments": len(house.segments)}, "import": {}}
    worlds = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, noise in (("building", True), ("clean", False)):
            img = synth_building(args.seed, resolution=args.resolution, noise=noise)
            yaml_path = write_map(Path(tmp), img, args.resolution, name)
            import_map(yaml_path)  # numba compile / cache load, not timed
            t0 = time.perf_counter()
            worlds[name] = import_map(yaml_path)
            seconds = round(time.perf_counter() - t0, 2)
            kept = import_map(yaml_path, ImportConfig(keep_cells=True))
            res["import"][name] = {"seconds": seconds,
                                   "segments": len(worlds[name].segments),
                                   "deviation_cells": _deviation(yaml_path, worlds[name]),
                                   "keep_cells_segments": len(kept.segments),
                                   "run_merged_segments": _run_merged(yaml_path),
                                   "circles": len(worlds[name].circles),
                                   "pixels": list(img.shape[::-1])}
            print(f"import {name}: {img.shape[1]}x{img.shape[0]} px -> {res['import'][name]}",
                  flush=True)
    world = worlds["building"]
    from navdata.sim.config import LidarConfig

    res["visit_lists"] = bench_lists({"building": world, "clean": worlds["clean"]},
                                     LidarConfig().range_max)
    print(f"visit lists: {res['visit_lists']}", flush=True)
    if args.ab:
        res["scan_ab"] = bench_scan_ab({"house": house, "building": world,
                                        "clean": worlds["clean"]}, args.ab,
                                       max(args.rounds, 3))
        for name, v in res["scan_ab"].items():
            print(f"scan A/B {name}: {v}", flush=True)
        print(json.dumps(res))
        return
    rates, cpu = bench_sim({"house": house, "building": world, "clean": worlds["clean"]},
                           args.envs, args.seconds, args.rounds)
    for name, sps in rates.items():
        res.setdefault("sim_steps_per_s", {})[name] = round(sps)
        res.setdefault("sim_cpu_us_per_env_step", {})[name] = round(cpu[name], 2)
        print(f"sim N={args.envs} {name}: {sps:,.0f} env-steps/s, {cpu[name]:.2f} us CPU "
              "per env-step", flush=True)
    res["scan_cpu_us"] = bench_scans({"house": house, "building": world,
                                      "clean": worlds["clean"]}, max(args.rounds, 3))
    print(f"scan CPU per 360-beam scan [us]: {res['scan_cpu_us']}", flush=True)
    for name in ("building", "clean"):
        res.setdefault("scan_ratio_over_house", {})[name] = round(
            res["scan_cpu_us"]["house"] / res["scan_cpu_us"][name], 3)
    for name in ("building", "clean"):
        res.setdefault("sim_ratio_over_house", {})[name] = round(
            res["sim_steps_per_s"][name] / res["sim_steps_per_s"]["house"], 3)
    if args.threads_probe:
        res["sim_threads"] = bench_threads({"house": house, "building": world}, args.envs,
                                           args.seconds, args.rounds)
        print(f"sim threads: {res['sim_threads']}", flush=True)
    _warm_paths(house)
    for name, w in (("house", house), ("building", world)):
        res.setdefault("shortest_path", {})[name] = bench_paths(w)
        print(f"shortest path {name}: {res['shortest_path'][name]}", flush=True)
    if args.brute_reference:
        res["shortest_path"]["building_brute_first_s"] = _brute_query(world)
        print(f"brute-force reference, first query: "
              f"{res['shortest_path']['building_brute_first_s']} s", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        wpath = world.save(Path(tmp) / "building.json")
        t0 = time.perf_counter()
        suite = sample_suite(wpath, 50, 0)
        res["suite_sample"] = {"tasks": len(suite.tasks),
                               "seconds": round(time.perf_counter() - t0, 2)}
    print(f"suite sample 50 tasks: {res['suite_sample']['seconds']} s", flush=True)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
