"""The standard suites ``navdata-v1-val`` and ``navdata-v1-test``, built deterministically.

For each family, `SuiteBuildConfig.worlds_per_family` worlds are generated from
the first seeds of the family's ``val`` / ``test`` range in
`navdata.worlds.SEED_SPLITS` (never ``train``), and
`SuiteBuildConfig.tasks_per_world` start/goal pairs are drawn in each with
`navdata.worlds.sample_tasks` (task seed = world seed). Each task's shortest
collision-free path comes from `navdata.experts.astar.shortest_path_length`;
its step limit is ``clip(ceil(time_factor · shortest / v_max / dt), min_steps,
max_steps)``.

A frozen suite never changes: `build_standard_suites` writes a file only when it
is missing and fails, naming the first differing task, when what the current
generators produce differs from the file on disk. A changed generator means a
new suite version (``navdata-v2-*``), not a silently different benchmark.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.suite import REPO_SUITES_DIR, Suite, SuiteError, SuiteTask, load_suite
from navdata.sim.config import RobotConfig, SimConfig

log = logging.getLogger(__name__)

SUITE_VERSION = "1"
STANDARD_SPLITS = ("val", "test")


@dataclass(frozen=True)
class SuiteBuildConfig:
    """How a standard suite is drawn (recorded in the suite's ``build`` field)."""

    worlds_per_family: int = 25
    """Worlds per family [count], the first seeds of the split's range."""
    tasks_per_world: int = 4
    """Start/goal tasks per world [count] (100 tasks per family with the default 25)."""
    robot_radius: float = RobotConfig.radius
    """Robot disc radius [m] for task sampling, clearance checks and shortest paths."""
    clearance: float = 0.3
    """Minimum exact clearance of starts and goals to the geometry [m]."""
    min_separation: float = 2.0
    """Minimum straight-line start-goal distance [m]."""
    v_max: float = RobotConfig.v_max
    """Top speed [m/s] used for the step limit (t_opt = shortest / v_max)."""
    dt: float = SimConfig.dt
    """Control period [s] used for the step limit."""
    time_factor: float = 4.0
    """Step limit = time_factor · t_opt / dt, clipped to [min_steps, max_steps]."""
    min_steps: int = 100
    """Smallest step limit [steps]."""
    max_steps: int = 1000
    """Largest step limit [steps]."""
    oversample: int = 4
    """Extra tasks drawn per world to replace ones A* finds unreachable [count]."""


def standard_name(split: str) -> str:
    return f"navdata-v{SUITE_VERSION}-{split}"


def build_standard_suite(split: str, config: SuiteBuildConfig | None = None) -> Suite:
    """Build the standard suite of `split` (``val`` or ``test``) in memory."""
    from navdata.worlds import FAMILIES, SEED_SPLITS

    if split not in STANDARD_SPLITS:
        raise SuiteError(f"standard suites exist for {STANDARD_SPLITS}, not {split!r}")
    cfg = config or SuiteBuildConfig()
    seeds = {}
    for fam in FAMILIES:
        lo, hi = _seed_range(SEED_SPLITS, fam, split)
        if hi - lo < cfg.worlds_per_family:
            raise SuiteError(f"{fam} {split} seed range [{lo}, {hi}) has too few seeds")
        seeds[fam] = range(lo, lo + cfg.worlds_per_family)
    build = {"split": split, "config": dataclasses.asdict(cfg)}
    desc = (f"navdata standard {split} suite v{SUITE_VERSION}: {cfg.worlds_per_family} worlds x "
            f"{cfg.tasks_per_world} tasks per family from the {split} seed ranges")
    return build_suite(standard_name(split), seeds, cfg, build, desc)


def build_suite(name: str, seeds: dict[str, Any], cfg: SuiteBuildConfig, build: dict[str, Any],
                 desc: str) -> Suite:
    from navdata.worlds import GENERATOR_VERSIONS, generate

    tasks: list[SuiteTask] = []
    worlds = []
    for fam, fam_seeds in seeds.items():
        for seed in fam_seeds:
            world = generate(fam, seed)
            for t in world_tasks(world, fam, seed, str(GENERATOR_VERSIONS[fam]), cfg):
                tasks.append(t)
                worlds.append(world)
        log.info("suite %s: %s done (%d tasks)", name, fam, len(tasks))
    return Suite(name, SUITE_VERSION, desc, cfg.robot_radius, tuple(tasks), tuple(worlds), build)


def _seed_range(splits: Any, family: str, split: str) -> tuple[int, int]:
    rng = splits[split]
    if isinstance(rng, dict):  # per-family ranges
        rng = rng[family]
    if isinstance(rng, range):
        return rng.start, rng.stop
    lo, hi = rng
    return int(lo), int(hi)


def world_tasks(world: Any, fam: str, seed: int, version: str,
                 cfg: SuiteBuildConfig) -> list[SuiteTask]:
    from navdata.experts.astar import shortest_path_length
    from navdata.worlds import sample_tasks

    drawn = sample_tasks(world, cfg.tasks_per_world + cfg.oversample, seed,
                         robot_radius=cfg.robot_radius, clearance=cfg.clearance,
                         min_separation=cfg.min_separation)
    ref = {"family": fam, "seed": seed, "generator_version": version,
           "content_hash": world.content_hash}
    out: list[SuiteTask] = []
    for s, g in zip(drawn.starts, drawn.goals, strict=True):
        sp = shortest_path_length(world, s[:2], g, cfg.robot_radius)
        if not math.isfinite(sp):
            continue
        t_opt = sp / cfg.v_max
        steps = int(np.clip(math.ceil(cfg.time_factor * t_opt / cfg.dt), cfg.min_steps,
                            cfg.max_steps))
        out.append(SuiteTask(f"{fam}-{seed}-{len(out)}", fam, ref,
                             (float(s[0]), float(s[1]), float(s[2])), (float(g[0]), float(g[1])),
                             steps, round(float(sp), 6)))
        if len(out) == cfg.tasks_per_world:
            return out
    raise SuiteError(f"world {fam}/{seed}: only {len(out)} reachable tasks of "
                     f"{cfg.tasks_per_world}")


def first_difference(a: Suite, b: Suite) -> str | None:
    """A one-line description of the first difference between two suites, or None."""
    for key in ("name", "version", "robot_radius"):
        if getattr(a, key) != getattr(b, key):
            return f"{key} differs ({getattr(a, key)!r} vs {getattr(b, key)!r})"
    for ta, tb in zip(a.tasks, b.tasks, strict=False):
        da, db = ta.to_dict(), tb.to_dict()
        if da != db:
            field = next(k for k in da if da[k] != db.get(k))
            return f"task {ta.id!r} differs in {field!r}"
    if len(a.tasks) != len(b.tasks):
        return f"task count differs ({len(a.tasks)} vs {len(b.tasks)})"
    if a.content_hash != b.content_hash:
        return "suite metadata differs"
    return None


def build_standard_suites(out_dir: str | Path | None = None, *, check: bool = False,
                          config: SuiteBuildConfig | None = None,
                          splits: tuple[str, ...] = STANDARD_SPLITS) -> list[Path]:
    """Build (or with `check`, only verify) the standard suites in `out_dir` (default:
    `STANDARD_SUITES_DIR`, the top-level ``worlds/`` or its copy in an installed wheel).
    Writes only missing files; a frozen file that the current generators would change
    raises `SuiteError` naming the first differing task."""
    out = Path(out_dir) if out_dir is not None else REPO_SUITES_DIR
    paths = []
    for split in splits:
        path = out / f"{standard_name(split)}.json"
        if check and not path.exists():
            raise SuiteError(f"suite file {path} does not exist (run `navdata suite build`)")
        built = build_standard_suite(split, config)
        if path.exists():
            frozen = load_suite(path, resolve=False)
            diff = first_difference(frozen, built)
            if diff is not None:
                raise SuiteError(
                    f"frozen suite {path.name} would change: {diff} (a generator changed; "
                    f"bump the suite version instead of overwriting it)"
                )
            log.info("%s: unchanged (%s)", path, built.content_hash[:12])
        else:
            built.save(path)
            log.info("%s: written (%d tasks, %s)", path, len(built.tasks), built.content_hash[:12])
        paths.append(path)
    return paths
