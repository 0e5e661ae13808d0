"""Benchmark suites: the one owner of the suite file format (``navdata.suite/1``).

A suite is a JSON file::

    {
      "format": "navdata.suite/1",
      "name": "navdata-v1-test",            # what `load_suite` looks up
      "version": "1",
      "description": "...",
      "robot_radius": 0.105,                 # [m] used for shortest paths and start checks
      "build": {...},                        # how a standard suite was built (provenance)
      "tasks": [
        {"id": "corridor-20000-0", "family": "corridor",
         "world": {"family": "corridor", "seed": 20000,
                   "generator_version": "1", "content_hash": "<sha256>"},
         "start": [x, y, theta], "goal": [x, y],        # [m], [m], [rad]
         "max_steps": 400,                              # control steps (dt each)
         "shortest_path": 12.3},                        # [m], robot_radius disc
        {"id": "my-map-0", "family": "custom",
         "world": {"path": "maps/my_map.json"},         # a World file, relative to the suite
         ...}
      ],
      "content_hash": "<sha256 of the canonical JSON of everything above>"
    }

Generated worlds are rebuilt from (family, seed) and must reproduce the stored
generator version and world content hash; world files are read with their own
hash check (plus the task's ``content_hash`` if given). On read every start and
goal must be at least ``robot_radius`` from the geometry (exact clearance).
Errors are one-line `SuiteError`s naming the task.

t_opt (for the BARN score) is not stored: it is ``shortest_path / v_max`` for the
evaluated robot. ``shortest_path`` may be omitted in hand-written suites; it is
then computed with `navdata.experts.astar.shortest_path_length` on load.

Suites are found by name in, in order, the directories of ``$NAVDATA_SUITES``
(``os.pathsep``-separated), then `STANDARD_SUITES_DIR`: the repository's top-level
``worlds/``, shipped inside the wheel (`navdata.resources`), so a checkout and an installed
wheel find the same files. Anything containing a path separator or ending in ``.json`` is
read as a path.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navdata.resources import resource_dir
from navdata.sim.config import RobotConfig
from navdata.worlds.world import World, WorldFileError

log = logging.getLogger(__name__)

SUITE_FORMAT = "navdata.suite/1"
STANDARD_SUITES_DIR = resource_dir("worlds")
"""``worlds/``: the frozen standard suites (a checkout's top-level folder, or its copy inside
an installed wheel; `navdata.resources.resource_dir`)."""
REPO_SUITES_DIR = STANDARD_SUITES_DIR  # old name, kept for callers


class SuiteError(ValueError):
    """A suite that cannot be used (one-line message naming the problem and task)."""


@dataclass(frozen=True, eq=False)
class SuiteTask:
    """One task: a world, a start pose and a goal.

    Attributes:
        id: unique id within the suite.
        family: the task's family label (metrics are grouped by it).
        world: the world reference as in the file (generated or path).
        start: (3,) x [m], y [m], θ [rad].
        goal: (2,) x [m], y [m].
        max_steps: step limit [control steps].
        shortest_path: shortest collision-free path length for the robot disc [m].
    """

    id: str
    family: str
    world: dict[str, Any]
    start: tuple[float, float, float]
    goal: tuple[float, float]
    max_steps: int
    shortest_path: float

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "family": self.family, "world": dict(self.world),
                "start": list(self.start), "goal": list(self.goal),
                "max_steps": self.max_steps, "shortest_path": self.shortest_path}


@dataclass(frozen=True, eq=False)
class Suite:
    """A loaded, verified suite; `worlds[i]` is the World of `tasks[i]`."""

    name: str
    version: str
    description: str
    robot_radius: float
    tasks: tuple[SuiteTask, ...]
    worlds: tuple[World, ...] = field(repr=False)
    build: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def content(self) -> dict[str, Any]:
        return {"format": SUITE_FORMAT, "name": self.name, "version": self.version,
                "description": self.description, "robot_radius": self.robot_radius,
                "build": self.build, "tasks": [t.to_dict() for t in self.tasks]}

    @property
    def content_hash(self) -> str:
        return _hash(self.content())

    @property
    def families(self) -> list[str]:
        """Family labels in first-appearance order."""
        return list(dict.fromkeys(t.family for t in self.tasks))

    def to_json(self) -> str:
        d = self.content()
        d["content_hash"] = self.content_hash
        return json.dumps(d, indent=1, sort_keys=True, allow_nan=False) + "\n"

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(self.to_json())
        tmp.replace(path)
        return path

    def subset(self, n: int) -> Suite:
        """The first `n` tasks of every family (for quick runs); a different suite, unless
        no task is dropped (then this suite: its results belong with the full suite's)."""
        keep = []
        seen: dict[str, int] = {}
        for i, t in enumerate(self.tasks):
            seen[t.family] = seen.get(t.family, 0) + 1
            if seen[t.family] <= n:
                keep.append(i)
        if len(keep) == len(self.tasks):
            return self
        return Suite(f"{self.name}[:{n}]", self.version, self.description, self.robot_radius,
                     tuple(self.tasks[i] for i in keep), tuple(self.worlds[i] for i in keep),
                     self.build, self.path)

    def __repr__(self) -> str:
        return (f"Suite({self.name!r}, version={self.version!r}, tasks={len(self.tasks)}, "
                f"families={self.families}, hash={self.content_hash[:12]})")


def _hash(content: Mapping[str, Any]) -> str:
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


# --- resolution --------------------------------------------------------------------------


def suite_dirs() -> list[Path]:
    """Where suite names are looked up (see module docstring)."""
    env = [Path(p) for p in os.environ.get("NAVDATA_SUITES", "").split(os.pathsep) if p]
    return [*env, STANDARD_SUITES_DIR]


def resolve_suite_path(name_or_path: str | Path) -> Path:
    """A suite name (``navdata-v1-test``) or a path → the suite file's path."""
    s = str(name_or_path)
    if isinstance(name_or_path, Path) or os.sep in s or "/" in s or s.endswith(".json"):
        p = Path(s)
        if not p.is_file():
            raise SuiteError(f"suite file not found: {p}")
        return p
    for d in suite_dirs():
        p = d / f"{s}.json"
        if p.is_file():
            return p
    raise SuiteError(
        f"unknown suite {s!r} (looked in {', '.join(str(d) for d in suite_dirs())}; "
        "run `navdata suite build` or pass a path)"
    )


def load_suite(name_or_path: str | Path, *, check_clearance: bool = True,
               resolve: bool = True) -> Suite:
    """Read, hash-check and resolve a suite by name or path (see module docstring).
    With ``resolve=False`` only the document is checked (no worlds: `Suite.worlds` is
    empty), which is how frozen suites are compared with a rebuild."""
    path = resolve_suite_path(name_or_path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise SuiteError(f"cannot read suite file {path}: {e}") from None
    except json.JSONDecodeError as e:
        raise SuiteError(
            f"suite file {path} is not valid JSON ({e.msg} at line {e.lineno})"
        ) from None
    try:
        return suite_from_dict(doc, base_dir=path.parent, path=path,
                               check_clearance=check_clearance, resolve=resolve)
    except SuiteError as e:
        raise SuiteError(f"{path.name}: {e}") from None


def suite_from_dict(doc: Any, *, base_dir: Path, path: Path | None = None,
                    check_clearance: bool = True, resolve: bool = True) -> Suite:
    """Parse and verify a suite document (see `load_suite`)."""
    if not isinstance(doc, dict):
        raise SuiteError("suite document is not a JSON object")
    if doc.get("format") != SUITE_FORMAT:
        raise SuiteError(
            f"unsupported suite format {doc.get('format')!r} (expected {SUITE_FORMAT})"
        )
    stored = doc.get("content_hash")
    content = {k: v for k, v in doc.items() if k != "content_hash"}
    try:
        actual = _hash(content)
    except (TypeError, ValueError) as e:
        raise SuiteError(f"suite content is not canonical JSON: {e}") from None
    if stored is None:
        raise SuiteError("suite has no content_hash")
    if stored != actual:
        raise SuiteError(f"suite content_hash mismatch: file says {str(stored)[:12]}…, content "
                         f"hashes to {actual[:12]}… (file modified or corrupt)")
    for key in ("name", "tasks"):
        if key not in doc:
            raise SuiteError(f"suite is missing field {key!r}")
    radius = float(doc.get("robot_radius", RobotConfig.radius))
    raw = doc["tasks"]
    if not isinstance(raw, list) or not raw:
        raise SuiteError("suite 'tasks' must be a non-empty list")
    tasks = [_parse_task(t, i) for i, t in enumerate(raw)]
    ids = [t.id for t in tasks]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise SuiteError(f"duplicate task id {dup!r}")
    worlds: list[World] = []
    if resolve:
        worlds = _resolve_worlds(tasks, base_dir)
        if check_clearance:
            check_task_clearance(tasks, worlds, radius)
        tasks = _fill_shortest(tasks, worlds, radius)
    return Suite(str(doc["name"]), str(doc.get("version", "1")), str(doc.get("description", "")),
                 radius, tuple(tasks), tuple(worlds), dict(doc.get("build", {})), path)


def _parse_task(t: Any, i: int) -> SuiteTask:
    if not isinstance(t, dict):
        raise SuiteError(f"task #{i} is not a JSON object")
    tid = str(t.get("id", f"#{i}"))
    try:
        start = tuple(float(v) for v in t["start"])
        goal = tuple(float(v) for v in t["goal"])
        world = t["world"]
        max_steps = int(t["max_steps"])
        sp = t.get("shortest_path")
        shortest = math.nan if sp is None else float(sp)
    except KeyError as e:
        raise SuiteError(f"task {tid!r} is missing field {e.args[0]!r}") from None
    except (TypeError, ValueError) as e:
        raise SuiteError(f"task {tid!r} has an invalid field: {e}") from None
    if len(start) != 3 or len(goal) != 2 or not all(map(math.isfinite, start + goal)):
        raise SuiteError(f"task {tid!r}: start must be 3 and goal 2 finite numbers")
    if max_steps < 1:
        raise SuiteError(f"task {tid!r}: max_steps must be positive, got {max_steps}")
    if not isinstance(world, dict) or not ("path" in world or "family" in world):
        raise SuiteError(f"task {tid!r}: world must be {{family, seed, ...}} or {{path}}")
    family = str(t.get("family", world.get("family", "custom")))
    return SuiteTask(tid, family, dict(world), start, goal, max_steps, shortest)  # type: ignore[arg-type]


def _resolve_worlds(tasks: Sequence[SuiteTask], base_dir: Path) -> list[World]:
    cache: dict[tuple, World] = {}
    out = []
    for t in tasks:
        ref = t.world
        key = (("path", str(ref["path"])) if "path" in ref
               else ("gen", ref["family"], ref.get("seed")))
        if key not in cache:
            cache[key] = _world_for(t, base_dir)
        w = cache[key]
        want = ref.get("content_hash")
        if want is not None and want != w.content_hash:
            src = ref.get("path") or f"{ref['family']}/{ref.get('seed')}"
            raise SuiteError(
                f"task {t.id!r}: world {src} has content hash {w.content_hash[:12]}…, the suite "
                f"expects {str(want)[:12]}… (generator or world file changed)"
            )
        out.append(w)
    return out


def _world_for(t: SuiteTask, base_dir: Path) -> World:
    ref = t.world
    if "path" in ref:
        p = Path(ref["path"])
        p = p if p.is_absolute() else base_dir / p
        from navdata.worlds.worldfile import load_world_file

        try:
            return load_world_file(p)
        except (WorldFileError, ValueError) as e:
            raise SuiteError(f"task {t.id!r}: {e}") from None
    from navdata.worlds import FAMILIES, GENERATOR_VERSIONS, generate

    fam = ref["family"]
    if fam not in FAMILIES:
        raise SuiteError(f"task {t.id!r}: unknown world family {fam!r} "
                         f"(known: {', '.join(FAMILIES)})")
    ver = ref.get("generator_version")
    if ver is not None and str(ver) != str(GENERATOR_VERSIONS[fam]):
        raise SuiteError(f"task {t.id!r}: suite needs {fam} generator version {ver}, "
                         f"this navdata has {GENERATOR_VERSIONS[fam]}")
    try:
        return generate(fam, int(ref["seed"]))
    except (KeyError, TypeError, ValueError) as e:
        raise SuiteError(
            f"task {t.id!r}: cannot generate world {fam}/{ref.get('seed')}: {e}"
        ) from None


def check_task_clearance(
    tasks: Sequence[SuiteTask], worlds: Sequence[World], radius: float
) -> None:
    """Every start and goal must be >= `radius` [m] from the world's geometry."""
    from navdata.worlds.tasks import exact_clearance

    for t, w in zip(tasks, worlds, strict=True):
        pts = np.array([t.start[:2], t.goal], np.float64)
        c = exact_clearance(w, pts)
        for what, ci, xy in (("start", c[0], t.start[:2]), ("goal", c[1], t.goal)):
            lo, hi = w.bounds[:2], w.bounds[2:]
            outside = not (lo[0] <= xy[0] <= hi[0] and lo[1] <= xy[1] <= hi[1])
            if ci < radius or outside:
                where = "outside the world bounds" if outside else "inside a wall"
                raise SuiteError(
                    f"task {t.id!r}: {what} ({xy[0]:.3f}, {xy[1]:.3f}) is {where} "
                    f"(clearance {ci:.3f} m < robot radius {radius} m)"
                )


def _fill_shortest(
    tasks: list[SuiteTask], worlds: Sequence[World], radius: float
) -> list[SuiteTask]:
    if all(math.isfinite(t.shortest_path) for t in tasks):
        return tasks
    from navdata.experts.astar import shortest_path_length

    out = []
    for t, w in zip(tasks, worlds, strict=True):
        if not math.isfinite(t.shortest_path):
            sp = shortest_path_length(w, np.array(t.start[:2]), np.array(t.goal), radius)
            if not math.isfinite(sp):
                raise SuiteError(f"task {t.id!r}: goal is not reachable from the start")
            t = SuiteTask(t.id, t.family, t.world, t.start, t.goal, t.max_steps, float(sp))
        out.append(t)
    return out


def seal_suite_file(path: str | Path) -> Suite:
    """Seal a hand-written suite file: fill in missing ``shortest_path`` values and
    (re)compute ``content_hash``, then verify it like `load_suite` and rewrite it."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise SuiteError(f"suite file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SuiteError(f"cannot read suite file {path}: {e}") from None
    if not isinstance(doc, dict):
        raise SuiteError(f"{path.name}: suite document is not a JSON object")
    doc.pop("content_hash", None)
    doc.setdefault("format", SUITE_FORMAT)
    doc["content_hash"] = _hash(doc)
    try:
        suite = suite_from_dict(doc, base_dir=path.parent, path=path)
    except SuiteError as e:
        raise SuiteError(f"{path.name}: {e}") from None
    suite.save(path)
    return suite

