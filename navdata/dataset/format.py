"""The on-disk contract of a navdata dataset: LeRobot v3.0 plus navdata's own metadata.

This module is the single owner of the format (like lerobot's ``datasets/utils.py``):
path templates, the feature schema, the typed `Info` of ``meta/info.json``, the
Arrow types of every column and the deterministic Parquet/JSON writers. Everything
else in `navdata.dataset` goes through it.

Layout of a dataset root::

    README.md                                         dataset card (HF YAML header)
    data/chunk-000/file-000.parquet                   frames, episodes never split
    meta/info.json                                    `Info` (lerobot's info.json)
    meta/stats.json                                   min/max/mean/std/count per feature
    meta/tasks.parquet                                task string (pandas index) + task_index
    meta/episodes/chunk-000/file-000.parquet          one row per episode
    meta/navdata.json                                 configs, preset, seeds split, sha256s

Frame t of an episode holds the observation *before* action t and everything the
environment returned for that step under ``next.*``. The next observation s'_t is
frame t+1's observation; for the last frame of an episode it is stored once, in the
episodes table (``final/observation.*`` columns), not per frame. Vectors are
``fixed_size_list<T>[D]`` columns and shape-(1,) features scalar columns, exactly as
lerobot 0.4.4 reads them.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.sim.config import CAUSE_NAMES, LidarConfig, RobotConfig, SimConfig
from navdata.sim.config import REWARD_TERMS as SIM_REWARD_TERMS

CODEBASE_VERSION = "v3.0"
"""LeRobot dataset format version written into info.json."""
NAVDATA_FORMAT_VERSION = "navdata.dataset/2"
"""Version of navdata's own metadata (meta/navdata.json, extra columns). 2: `next.cause`
float32 (was int8), per-episode ``stats/*`` columns, feature descriptions and unit names."""
FPS = round(1.0 / SimConfig.dt)
"""Frames per second of the simulator's datasets: one frame per control period
(1 / `SimConfig.dt`, 2 fps). A dataset of another control period (`navdata import-bag
--dt`) has fps = 1 / its ``sim.dt`` (`fps_of`), which must be a whole number."""


def fps_of(dt: float) -> int | None:
    """Frames per second of a dataset of control period dt [s], or None if 1/dt is not a
    whole number (lerobot's fps is an integer)."""
    fps = 1.0 / float(dt)
    n = round(fps)
    return n if n >= 1 and abs(fps - n) <= 1e-9 * n else None
ROBOT_TYPE = "turtlebot3_burger_2d"

CHUNKS_SIZE = 1000
"""Files per chunk directory (lerobot's DEFAULT_CHUNK_SIZE)."""
DATA_FILES_SIZE_IN_MB = 100
"""Target uncompressed size of one data file [MB]; files split only between episodes."""

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
NAVDATA_PATH = "meta/navdata.json"
README_PATH = "README.md"

CAUSES = dict(enumerate(CAUSE_NAMES))
"""Cause codes (navdata.sim.config CAUSE_*): `next.cause` (float32 in the frames, so Rerun
reads it) and `navdata/cause` (int8, episodes table); stored in meta/navdata.json too."""

PARQUET_OPTIONS: dict[str, Any] = {"compression": "snappy", "use_dictionary": False}
"""Fixed writer options: with the same pyarrow, same table -> same bytes."""

REWARD_TERMS = tuple(t.removeprefix("r_") for t in SIM_REWARD_TERMS)
"""Reward term suffixes: column ``next.reward.<term>`` holds sim reward_terms ``r_<term>``."""


class DatasetFormatError(ValueError):
    """A dataset that does not follow the format (one-line message naming file and problem)."""


@dataclass(frozen=True)
class Feature:
    """One column of the frames table (lerobot feature dict entry)."""

    dtype: str
    """numpy / datasets dtype name: float32, float64, int64, int8, bool."""
    shape: tuple[int, ...]
    """Per-frame shape; (1,) is stored as a scalar column."""
    names: tuple[str, ...] | None = None
    """Names of the vector components (with their unit: ``_m``, ``_rad``, ``_mps``,
    ``_radps``, ``_norm`` for the normalised action), or None."""
    description: str | None = None
    """What the feature holds, its units and (for the action) the mapping to physical
    units; written to info.json as ``description`` (lerobot and Rerun ignore it)."""

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "dtype": self.dtype,
            "shape": list(self.shape),
            "names": list(self.names) if self.names is not None else None,
        }
        if self.description is not None:
            d["description"] = self.description
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Feature:
        names = d.get("names")
        desc = d.get("description")
        return cls(
            dtype=str(d["dtype"]),
            shape=tuple(int(x) for x in d["shape"]),
            names=tuple(str(n) for n in names) if isinstance(names, list) else None,
            description=str(desc) if desc is not None else None,
        )

    @property
    def arrow_type(self) -> pa.DataType:
        base = pa.from_numpy_dtype(np.dtype(self.dtype))
        if self.shape == (1,):
            return base
        if len(self.shape) != 1:
            raise DatasetFormatError(f"unsupported feature shape {self.shape}")
        return pa.list_(base, self.shape[0])


ACTION_MAPPING = (
    "v = (a[0] + 1) / 2 * v_max [m/s], omega = a[1] * w_max [rad/s], with v_max and w_max "
    f"from meta/navdata.json sim.robot (defaults {RobotConfig.v_max} m/s, "
    f"{RobotConfig.w_max} rad/s)"
)
"""How the normalised action maps to the commanded velocities."""

FEATURE_DESCRIPTIONS = {
    "observation.state": (
        "{k} min-pooled lidar ranges [m] (sector j centred on j*360/{k} deg, CCW from "
        "heading), goal distance [m], goal bearing [rad, CCW, (-pi, pi]], previous applied "
        "v [m/s] and omega [rad/s] (physical units, not normalised)"),
    "observation.scan": "full lidar scan [m], beam k at angle k*2*pi/B CCW from heading",
    "observation.goal_polar": "goal distance [m] and bearing [rad] (copy of state entries)",
    "observation.pose": "robot pose in the world frame: x [m], y [m], theta [rad]",
    "action": "normalised command a in [-1, 1]^2 (not physical units): " + ACTION_MAPPING,
    "next.reward": "reward of the step: sum of the next.reward.* terms",
    "next.cause": ("how the step ended, as a number: "
                   + ", ".join(f"{c} = {n}" for c, n in enumerate(CAUSE_NAMES))
                   + " (float32 so Rerun's LeRobot reader loads it; exact small integers)"),
}
"""info.json ``description`` of the features that need one (units, mappings)."""


def state_names(state_beams: int = LidarConfig.state_beams) -> tuple[str, ...]:
    """Names of the state entries: ``range_0`` .. ``range_{K-1}``, then goal and velocity."""
    return tuple(f"range_{j}_m" for j in range(state_beams)) + (
        "goal_distance_m", "goal_bearing_rad", "prev_v_mps", "prev_w_radps")


STATE_NAMES = state_names()
"""The default (40-entry) state's names."""


def frame_features(
    scan_beams: int, state_beams: int = LidarConfig.state_beams
) -> dict[str, Feature]:
    """The frame schema for a lidar of `scan_beams` beams and a state of `state_beams`
    range sectors (`LidarConfig.state_beams`), in column order."""
    f32, f64, scalar = "float32", "float64", (1,)
    d = FEATURE_DESCRIPTIONS
    feats: dict[str, Feature] = {
        "observation.state": Feature(f32, (state_beams + 4,), state_names(state_beams),
                                     d["observation.state"].format(k=state_beams)),
        "observation.scan": Feature(f32, (int(scan_beams),), None, d["observation.scan"]),
        "observation.goal_polar": Feature(f32, (2,), ("distance_m", "bearing_rad"),
                                          d["observation.goal_polar"]),
        "observation.pose": Feature(f64, (3,), ("x_m", "y_m", "theta_rad"),
                                    d["observation.pose"]),
        "action": Feature(f32, (2,), ("v_norm", "w_norm"), d["action"]),
        "next.reward": Feature(f64, scalar, None, d["next.reward"]),
    }
    for term in REWARD_TERMS:
        feats[f"next.reward.{term}"] = Feature(f64, scalar)
    for flag in ("done", "success", "terminated", "truncated"):
        feats[f"next.{flag}"] = Feature("bool", scalar)
    feats["next.cause"] = Feature("float32", scalar, None, d["next.cause"])
    feats["timestamp"] = Feature(f32, scalar)
    for idx in ("frame_index", "episode_index", "index", "task_index"):
        feats[idx] = Feature("int64", scalar)
    return feats


OBSERVATION_KEYS = (
    "observation.state",
    "observation.scan",
    "observation.goal_polar",
    "observation.pose",
)
"""Observation features; each has a ``final/<key>`` column in the episodes table."""


def frame_schema(features: Mapping[str, Feature]) -> pa.Schema:
    return pa.schema([pa.field(k, f.arrow_type, nullable=False) for k, f in features.items()])


def episode_columns(features: Mapping[str, Feature]) -> dict[str, pa.DataType]:
    """Columns of meta/episodes/*.parquet: lerobot's, then navdata's (``navdata/``, ``final/``)."""
    cols: dict[str, pa.DataType] = {
        "episode_index": pa.int64(),
        "tasks": pa.list_(pa.string()),
        "length": pa.int64(),
        "dataset_from_index": pa.int64(),
        "dataset_to_index": pa.int64(),
        "data/chunk_index": pa.int64(),
        "data/file_index": pa.int64(),
        "meta/episodes/chunk_index": pa.int64(),
        "meta/episodes/file_index": pa.int64(),
    }
    cols.update(episode_stats_columns(features))
    cols.update(EPISODE_NAVDATA_COLUMNS)
    for key in OBSERVATION_KEYS:
        cols[f"final/{key}"] = features[key].arrow_type
    return cols


EPISODE_STATS = ("min", "max", "mean", "std", "count")
"""Per-episode statistics of every feature, as lerobot's writer stores them."""


def episode_stats_columns(features: Mapping[str, Feature]) -> dict[str, pa.DataType]:
    """``stats/<feature>/<stat>`` columns of the episodes table (lerobot 0.4 layout): min,
    max, mean, std (population) as list<float64> of the feature's length (1 for scalars,
    bools as 0/1), count as list<int64> [1] (the episode's frames)."""
    cols: dict[str, pa.DataType] = {}
    for key in features:
        for name in EPISODE_STATS:
            cols[f"stats/{key}/{name}"] = pa.list_(pa.int64() if name == "count"
                                                   else pa.float64())
    return cols


EPISODE_NAVDATA_COLUMNS: dict[str, pa.DataType] = {
    "navdata/family": pa.string(),
    "navdata/world_seed": pa.int64(),
    "navdata/world_generator_version": pa.string(),
    "navdata/world_hash": pa.string(),
    "navdata/task_slot": pa.int64(),
    "navdata/start": pa.list_(pa.float64(), 3),
    "navdata/goal": pa.list_(pa.float64(), 2),
    "navdata/return": pa.float64(),
    "navdata/success": pa.bool_(),
    "navdata/cause": pa.int8(),
}
"""Per-episode provenance: world spec, task (start x, y, θ; goal x, y [m]) and outcome."""


@dataclass(frozen=True)
class Info:
    """meta/info.json, typed; `validate` is called on construction and on read."""

    features: dict[str, Feature]
    """Frame features, in column order."""
    total_episodes: int = 0
    total_frames: int = 0
    total_tasks: int = 0
    fps: int = FPS
    """Frames per second [1/s]: 1 / the control period ``sim.dt`` of meta/navdata.json
    (checked by `navdata.dataset.checks.check_metadata`)."""
    codebase_version: str = CODEBASE_VERSION
    robot_type: str | None = ROBOT_TYPE
    chunks_size: int = CHUNKS_SIZE
    data_files_size_in_mb: int = DATA_FILES_SIZE_IN_MB
    """Target data file size [MB]."""
    video_files_size_in_mb: int = 200
    """Unused (no videos) [MB]; kept because lerobot writes it."""
    splits: dict[str, str] = field(default_factory=dict)
    data_path: str = DATA_PATH
    video_path: str | None = None

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if self.codebase_version != CODEBASE_VERSION:
            raise DatasetFormatError(
                f"{INFO_PATH}: codebase_version {self.codebase_version!r}, expected "
                f"{CODEBASE_VERSION!r}"
            )
        if isinstance(self.fps, bool) or not isinstance(self.fps, int) or self.fps < 1:
            raise DatasetFormatError(f"{INFO_PATH}: fps {self.fps!r} is not a positive integer")
        if self.data_path != DATA_PATH:
            raise DatasetFormatError(
                f"{INFO_PATH}: data_path {self.data_path!r} is not {DATA_PATH!r}"
            )
        for name in ("total_episodes", "total_frames", "total_tasks"):
            if int(getattr(self, name)) < 0:
                raise DatasetFormatError(f"{INFO_PATH}: {name} is negative")
        expected = frame_features(self.scan_beams, self.state_beams)
        if self.features != expected:
            bad = sorted(set(expected) ^ set(self.features)) or [
                k for k in expected if expected[k] != self.features[k]
            ]
            raise DatasetFormatError(f"{INFO_PATH}: features differ from the format at {bad[:3]}")

    @property
    def scan_beams(self) -> int:
        scan = self.features.get("observation.scan")
        if scan is None or len(scan.shape) != 1:
            raise DatasetFormatError(f"{INFO_PATH}: no 1-D observation.scan feature")
        return int(scan.shape[0])

    @property
    def state_beams(self) -> int:
        """Range sectors K of the state (its length is K + 4)."""
        state = self.features.get("observation.state")
        if state is None or len(state.shape) != 1 or state.shape[0] < 5:
            raise DatasetFormatError(f"{INFO_PATH}: no 1-D observation.state feature")
        return int(state.shape[0]) - 4

    def to_dict(self) -> dict[str, Any]:
        return {
            "codebase_version": self.codebase_version,
            "robot_type": self.robot_type,
            "total_episodes": self.total_episodes,
            "total_frames": self.total_frames,
            "total_tasks": self.total_tasks,
            "chunks_size": self.chunks_size,
            "data_files_size_in_mb": self.data_files_size_in_mb,
            "video_files_size_in_mb": self.video_files_size_in_mb,
            "fps": self.fps,
            "splits": dict(self.splits),
            "data_path": self.data_path,
            "video_path": self.video_path,
            "features": {k: f.to_dict() for k, f in self.features.items()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Info:
        try:
            feats = {str(k): Feature.from_dict(v) for k, v in d["features"].items()}
            return cls(
                features=feats,
                total_episodes=int(d["total_episodes"]),
                total_frames=int(d["total_frames"]),
                total_tasks=int(d["total_tasks"]),
                fps=d["fps"],
                codebase_version=str(d["codebase_version"]),
                robot_type=d.get("robot_type"),
                chunks_size=int(d["chunks_size"]),
                data_files_size_in_mb=int(d["data_files_size_in_mb"]),
                video_files_size_in_mb=int(d.get("video_files_size_in_mb", 200)),
                splits=dict(d.get("splits", {})),
                data_path=str(d["data_path"]),
                video_path=d.get("video_path"),
            )
        except (KeyError, TypeError, AttributeError) as e:
            raise DatasetFormatError(f"{INFO_PATH}: missing or malformed field {e}") from None

    @classmethod
    def load(cls, root: str | Path) -> Info:
        return cls.from_dict(read_json(Path(root) / INFO_PATH, INFO_PATH))


# --- deterministic writers ----------------------------------------------------------------


def canonical_json(obj: Any) -> str:
    """Sorted, indented JSON with a trailing newline: the same object gives the same bytes."""
    return json.dumps(obj, sort_keys=True, indent=2, allow_nan=False) + "\n"


def read_json(path: Path, name: str) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetFormatError(f"{name}: missing file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetFormatError(f"{name}: not valid JSON ({e})") from None


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write via a temp file + fsync + rename, so the path is either absent or complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, canonical_json(obj).encode())


def write_parquet(path: Path, table: pa.Table) -> None:
    """Write a table atomically with the fixed `PARQUET_OPTIONS`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, tmp, **PARQUET_OPTIONS)
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def tasks_table(tasks: list[str]) -> pa.Table:
    """meta/tasks.parquet as lerobot reads it: the task string is the pandas index."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "navdata", "version": NAVDATA_FORMAT_VERSION},
        "pandas_version": "2.0.0",
    }
    schema = pa.schema([("task_index", pa.int64()), ("task", pa.string())]).with_metadata(
        {b"pandas": json.dumps(pandas_meta, sort_keys=True).encode()}
    )
    return pa.table(
        {
            "task_index": pa.array(range(len(tasks)), pa.int64()),
            "task": pa.array(tasks, pa.string()),
        },
        schema=schema,
    )


# --- arrays <-> arrow ------------------------------------------------------------------------


def to_arrow(values: np.ndarray, typ: pa.DataType) -> pa.Array:
    """A numpy column (N,) or (N, D) -> an Arrow array of `typ` (scalar or fixed_size_list)."""
    if pa.types.is_fixed_size_list(typ):
        flat = np.ascontiguousarray(values, dtype=typ.value_type.to_pandas_dtype()).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, typ.value_type), typ.list_size)
    return pa.array(np.ascontiguousarray(values).astype(typ.to_pandas_dtype(), copy=False), typ)


def to_numpy(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """An Arrow column -> numpy (N,) or (N, D), zero-copy where Arrow allows."""
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    if pa.types.is_fixed_size_list(column.type):
        d = column.type.list_size
        flat = column.flatten().to_numpy(zero_copy_only=False)
        return flat.reshape(-1, d)
    return column.to_numpy(zero_copy_only=False)


def table_from_arrays(
    columns: Mapping[str, np.ndarray], types: Mapping[str, pa.DataType]
) -> pa.Table:
    """Build a table with exactly the columns of `types`, in that order."""
    missing = [k for k in types if k not in columns]
    if missing:
        raise DatasetFormatError(f"missing columns {missing[:3]}")
    schema = pa.schema([pa.field(k, t, nullable=False) for k, t in types.items()])
    return pa.Table.from_arrays([to_arrow(columns[k], t) for k, t in types.items()], schema=schema)


# --- file manifest and the self-hash of meta/navdata.json -----------------------------------

MANIFEST_IGNORED = (".cache/huggingface/", ".gitattributes")
"""Paths a copy may add that are not part of the dataset: huggingface_hub's download
metadata and the Hub repository's default attributes file (prefixes, posix)."""
SELF_HASH_KEY = "self_sha256"
"""Key of meta/navdata.json holding the sha256 of its own canonical JSON without the key."""


def _ignored(rel: str) -> bool:
    return any(rel == p or (p.endswith("/") and rel.startswith(p)) for p in MANIFEST_IGNORED)


def _allowed_link(p: Path, links_within: Path | None) -> bool:
    """A symlink to a regular file inside `links_within` (a Hub cache repo's blobs)."""
    if links_within is None:
        return False
    target = Path(os.path.realpath(p))
    return (target.is_relative_to(Path(os.path.realpath(links_within)))
            and target.is_file() and stat.S_ISREG(target.stat().st_mode))


def walk_dataset(root: Path, links_within: Path | None = None) -> tuple[list[str], list[str]]:
    """(regular files, refused entries) under root, as sorted posix paths, never following
    a link: a symlink (to a file or a directory) or any other non-regular file is refused
    and not descended into. `MANIFEST_IGNORED` paths are left out of both lists.

    `links_within`: a directory that file symlinks may point into (the Hugging Face cache
    folder of a pulled repo, whose snapshot files link to its blobs); such links count as
    files. Directory links are always refused."""
    files: list[str] = []
    refused: list[str] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        base = Path(dirpath)
        for name in list(dirnames):
            p = base / name
            rel = p.relative_to(root).as_posix()
            if p.is_symlink():
                dirnames.remove(name)
                if not _ignored(rel + "/"):
                    refused.append(rel)
            elif _ignored(rel + "/"):
                dirnames.remove(name)
        for name in filenames:
            p = base / name
            rel = p.relative_to(root).as_posix()
            if _ignored(rel):
                continue
            st = p.lstat()
            ok = stat.S_ISREG(st.st_mode) or (stat.S_ISLNK(st.st_mode)
                                              and _allowed_link(p, links_within))
            (files if ok else refused).append(rel)
    return sorted(files), sorted(refused)


def file_manifest(root: Path) -> dict[str, dict[str, Any]]:
    """sha256 and size of every file under root except meta/navdata.json itself.

    Raises DatasetFormatError if root holds a symlink or another non-regular file."""
    files, refused = walk_dataset(root)
    if refused:
        raise DatasetFormatError(f"{refused[0]}: symlink or special file in the dataset")
    return {rel: {"sha256": sha256_file(root / rel), "bytes": (root / rel).stat().st_size}
            for rel in files if rel != NAVDATA_PATH}


def manifest_path(root: Path, rel: Any, links_within: Path | None = None) -> Path:
    """The file of manifest entry `rel` inside root, checked without following links.

    Raises DatasetFormatError unless `rel` is a relative posix path of plain names that
    stays inside root and names a regular file reached through no symlink (but for a
    last component linking into `links_within`, see `walk_dataset`)."""
    if not isinstance(rel, str) or not rel or "\\" in rel or "\0" in rel or rel.startswith("/"):
        raise DatasetFormatError(f"{NAVDATA_PATH}: manifest path {rel!r} is not a relative "
                                 "posix path inside the dataset (refused)")
    parts = rel.split("/")
    if any(p in ("", ".", "..") for p in parts) or ":" in parts[0]:
        raise DatasetFormatError(f"{NAVDATA_PATH}: manifest path {rel!r} leaves the dataset "
                                 "or is not normalised (refused)")
    p = root
    for i, part in enumerate(parts):
        p = p / part
        if p.is_symlink() and not (i == len(parts) - 1 and _allowed_link(p, links_within)):
            raise DatasetFormatError(f"{rel}: symlink in the dataset (refused, not followed)")
        if i < len(parts) - 1 and p.exists() and not p.is_dir():
            raise DatasetFormatError(f"{rel}: missing file")
    if not p.exists():
        raise DatasetFormatError(f"{rel}: missing file")
    if not stat.S_ISREG(p.stat().st_mode):  # p is no link here, or an allowed one
        raise DatasetFormatError(f"{rel}: not a regular file (refused)")
    return p


def meta_self_hash(meta: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of `meta` without its `SELF_HASH_KEY`."""
    body = {k: v for k, v in meta.items() if k != SELF_HASH_KEY}
    return hashlib.sha256(canonical_json(body).encode()).hexdigest()


def seal_meta(meta: Mapping[str, Any]) -> dict[str, Any]:
    """`meta` with its self-hash added (what writers store as meta/navdata.json)."""
    out = {k: v for k, v in meta.items() if k != SELF_HASH_KEY}
    out[SELF_HASH_KEY] = meta_self_hash(out)
    return out


def check_meta_seal(meta: Mapping[str, Any]) -> str | None:
    """None if meta/navdata.json's self-hash matches its content, else the problem."""
    got = meta.get(SELF_HASH_KEY)
    if got is None:
        return f"{NAVDATA_PATH}: no self-hash ({SELF_HASH_KEY!r}); the file is unprotected"
    if got != meta_self_hash(meta):
        return f"{NAVDATA_PATH}: self-hash mismatch (file modified or corrupt)"
    return None


def dataset_backend(meta: dict[str, Any]) -> str:
    """The simulator backend a dataset was generated on ("kinematic" when not recorded),
    from its ``meta/navdata.json``."""
    preset = meta.get("preset")
    inner = preset.get("backend") if isinstance(preset, dict) else None
    return str(meta.get("backend") or inner or "kinematic")
