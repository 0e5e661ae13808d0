"""Sample a benchmark suite on any world file: `navdata suite sample WORLD --tasks N`.

The tasks follow the standard suites' rules (`navdata.eval.standard`): starts and
goals drawn by `navdata.worlds.sample_tasks` (exact clearance, separation, both in
the largest component reachable by the robot's disc), each kept only if
`shortest_path_length` reaches it, with the same step limit
``clip(ceil(time_factor · shortest / v_max / dt), min_steps, max_steps)``. Each task
references the world by path (relative to the suite file) and content hash, so the
suite is checked against the world on every load.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from pathlib import Path

from navdata.eval.standard import SuiteBuildConfig, world_tasks
from navdata.eval.suite import SUITE_FORMAT, Suite, SuiteError, SuiteTask

log = logging.getLogger(__name__)


def sample_suite(world_path: str | Path, n_tasks: int, seed: int, *,
                 out: str | Path | None = None, name: str | None = None,
                 config: SuiteBuildConfig | None = None) -> Suite:
    """Draw `n_tasks` reachable tasks in the world file `world_path` (any kind
    `navdata.worlds.worldfile.load_world_file` reads) with task seed `seed`; write the
    suite to `out` if given. Raises SuiteError with a one-line message."""
    from navdata.worlds.tasks import check_seed
    from navdata.worlds.worldfile import load_world_file

    if isinstance(n_tasks, bool) or not isinstance(n_tasks, int) or n_tasks < 1:
        raise SuiteError(f"--tasks must be a positive integer, got {n_tasks!r}")
    seed = check_seed(seed, "--seed")
    world_path = Path(world_path)
    world = load_world_file(world_path)
    base = dataclasses.replace(config or SuiteBuildConfig(), worlds_per_family=1,
                               tasks_per_world=n_tasks)
    cfg = dataclasses.replace(base, oversample=max(base.oversample, n_tasks // 2))
    fam = world.family
    try:
        drawn = world_tasks(world, fam, seed, world.generator_version, cfg)
    except ValueError as e:  # SuiteError or sample_tasks' ValueError
        raise SuiteError(f"{world_path.name}: {e}") from None
    suite_dir = Path(out).parent if out is not None else Path.cwd()
    ref = {"path": os.path.relpath(world_path.resolve(), suite_dir.resolve()),
           "content_hash": world.content_hash}
    label = world.name or world_path.stem
    tasks = tuple(SuiteTask(f"{label}-{seed}-{i}", fam, ref, t.start, t.goal, t.max_steps,
                            t.shortest_path) for i, t in enumerate(drawn))
    build = {"sampled": {"world": world_path.name, "world_hash": world.content_hash,
                         "tasks": n_tasks, "seed": seed, "format": SUITE_FORMAT},
             "config": dataclasses.asdict(cfg)}
    desc = (f"{n_tasks} tasks sampled with seed {seed} in {world_path.name} "
            f"({fam}, {world.content_hash[:12]})")
    suite = Suite(name or f"{label}-s{seed}-{n_tasks}", "1", desc, cfg.robot_radius, tasks,
                  tuple(world for _ in tasks), build)
    if out is not None:
        suite.save(out)
        log.info("wrote %s (%d tasks)", out, len(tasks))
    return suite
