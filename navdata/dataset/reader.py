"""Read navdata datasets: episodes, offline-RL transitions, the worlds they ran in.

    >>> ds = navdata.dataset.load("out/corridor-expert-v1")
    >>> ds.episode(0)                       # Episode(index=0, length=87, state=(87, 40), ...)
    >>> t = ds.transitions(backend="torch")  # s, a, r, s_next, terminated, truncated

`load` validates ``meta/info.json`` against the format and the self-hash of
``meta/navdata.json`` on open (cheap); the full
integrity check (checksums, NaN, continuity) is `navdata.dataset.validate`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt
from navdata.spec import CAUSE_SUCCESS

TRANSITION_KEYS = ("s", "a", "r", "s_next", "terminated", "truncated")


@dataclass(frozen=True, repr=False)
class Episode:
    """One episode's arrays (T = length); frame t is (s_t, a_t) and the step's outcome."""

    index: int
    family: str
    world_seed: int
    world_hash: str
    start: np.ndarray
    """(3,) x [m], y [m], θ [rad]."""
    goal: np.ndarray
    """(2,) x [m], y [m]."""
    state: np.ndarray
    """(T, 40) float32 observation.state before each action."""
    scan: np.ndarray
    """(T, B) float32 full scan [m] before each action."""
    pose: np.ndarray
    """(T, 3) float64 pose before each action."""
    action: np.ndarray
    """(T, 2) float32 in [-1, 1]²."""
    reward: np.ndarray
    """(T,) float64."""
    reward_terms: dict[str, np.ndarray]
    """distance / collision / velocity / arrive -> (T,) float64."""
    terminated: np.ndarray
    truncated: np.ndarray
    cause: np.ndarray
    """(T,) int8 codes, see `fmt.CAUSES`."""
    next_state: np.ndarray
    """(T, 40) float32 observation.state after each action."""
    final_scan: np.ndarray
    """(B,) scan after the last action."""
    final_pose: np.ndarray
    """(3,) pose after the last action."""

    @property
    def length(self) -> int:
        return int(self.action.shape[0])

    @property
    def success(self) -> bool:
        return bool(self.length and self.cause[-1] == CAUSE_SUCCESS)

    def __repr__(self) -> str:
        parts = []
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                parts.append(f"{f.name}={v.shape}")
            elif isinstance(v, dict):
                parts.append(f"{f.name}={{{', '.join(f'{k}: {a.shape}' for k, a in v.items())}}}")
            elif f.name == "world_hash":
                parts.append(f"world_hash={v[:12]}")
            else:
                parts.append(f"{f.name}={v!r}")
        return f"Episode({', '.join(parts)})"


class NavDataset:
    """An opened dataset directory (metadata in memory, frames read on demand)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise fmt.DatasetFormatError(f"{self.root}: not a dataset directory")
        self.info = fmt.Info.load(self.root)
        self.meta: dict[str, Any] = fmt.read_json(self.root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
        if self.meta.get("format") != fmt.NAVDATA_FORMAT_VERSION:
            raise fmt.DatasetFormatError(
                f"{fmt.NAVDATA_PATH}: format {self.meta.get('format')!r}, expected "
                f"{fmt.NAVDATA_FORMAT_VERSION!r}"
            )
        sealed = fmt.check_meta_seal(self.meta)  # it holds the configs the data depends on
        if sealed:
            raise fmt.DatasetFormatError(sealed)
        self.episodes_table = read_episodes(self.root)
        if self.episodes_table.num_rows != self.info.total_episodes:
            raise fmt.DatasetFormatError(
                f"meta/episodes: {self.episodes_table.num_rows} episodes, info.json says "
                f"{self.info.total_episodes}"
            )
        self._from = fmt.to_numpy(self.episodes_table.column("dataset_from_index"))
        self._to = fmt.to_numpy(self.episodes_table.column("dataset_to_index"))

    def __len__(self) -> int:
        return self.info.total_episodes

    def __repr__(self) -> str:
        return (
            f"NavDataset({str(self.root)!r}, preset={self.meta.get('preset', {}).get('name')!r}, "
            f"episodes={len(self)}, frames={self.info.total_frames})"
        )

    @property
    def total_frames(self) -> int:
        return self.info.total_frames

    def data_files(self) -> list[Path]:
        """The data files in order (each holds consecutive whole episodes)."""
        ch = fmt.to_numpy(self.episodes_table.column("data/chunk_index"))
        fi = fmt.to_numpy(self.episodes_table.column("data/file_index"))
        seen = dict.fromkeys(zip(ch.tolist(), fi.tolist(), strict=True))
        return [self.root / fmt.DATA_PATH.format(chunk_index=c, file_index=f) for c, f in seen]

    def read_frames(self, columns: Sequence[str] | None = None) -> pa.Table:
        """All frames (optionally only `columns`) as one Arrow table, in index order."""
        tables = [pq.read_table(p, columns=list(columns) if columns else None)
                  for p in self.data_files()]
        if not tables:
            return fmt.frame_schema(self.info.features).empty_table()
        return pa.concat_tables(tables)

    def episode(self, i: int) -> Episode:
        """Episode `i` with all of its arrays."""
        if not 0 <= i < len(self):
            raise IndexError(f"episode {i} out of range (dataset has {len(self)})")
        row = {k: v[0] for k, v in self.episodes_table.slice(i, 1).to_pydict().items()}
        path = self.root / fmt.DATA_PATH.format(
            chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
        t = pq.read_table(path, filters=[("episode_index", "=", i)])
        col = {k: fmt.to_numpy(t.column(k)) for k in t.column_names}
        final_state = np.asarray(row["final/observation.state"], np.float32)
        return Episode(
            index=i, family=row["navdata/family"], world_seed=int(row["navdata/world_seed"]),
            world_hash=row["navdata/world_hash"],
            start=np.asarray(row["navdata/start"]), goal=np.asarray(row["navdata/goal"]),
            state=col["observation.state"], scan=col["observation.scan"],
            pose=col["observation.pose"], action=col["action"], reward=col["next.reward"],
            reward_terms={t_: col[f"next.reward.{t_}"] for t_ in fmt.REWARD_TERMS},
            terminated=col["next.terminated"], truncated=col["next.truncated"],
            cause=col["next.cause"].astype(np.int8),
            next_state=np.concatenate([col["observation.state"][1:], final_state[None]]),
            final_scan=np.asarray(row["final/observation.scan"], np.float32),
            final_pose=np.asarray(row["final/observation.pose"]),
        )

    def __iter__(self) -> Iterator[Episode]:
        for i in range(len(self)):
            yield self.episode(i)

    def world(self, i: int) -> Any:
        """Regenerate episode i's `World` from its stored spec (hash-checked)."""
        from navdata.worlds import generate

        row = self.episodes_table.slice(i, 1).to_pydict()
        if self.meta.get("source") == "real":
            return self._recording_world(i, row)
        world_file = self.meta.get("preset", {}).get("world_file")
        if world_file:  # a dataset driven in a world file (`navdata generate --world-file`)
            from navdata.worlds.worldfile import load_world_file

            w = load_world_file(world_file)
        else:
            w = generate(row["navdata/family"][0], int(row["navdata/world_seed"][0]))
        if w.content_hash != row["navdata/world_hash"][0]:
            raise fmt.DatasetFormatError(
                f"episode {i}: regenerated world hash {w.content_hash[:12]} differs from the "
                f"stored {row['navdata/world_hash'][0][:12]} (generator changed?)"
            )
        return w

    def _recording_world(self, i: int, row: dict[str, Any]) -> Any:
        """A real recording (`navdata.ros`) has no world: an empty one whose bounds hold
        the episode's poses and everything its lidar can see (viewers draw the scans)."""
        from navdata.worlds.world import World

        ep = self.episode(i)
        xy = np.vstack([ep.pose[:, :2], ep.final_pose[None, :2], ep.goal[None]])
        reach = float(self.sim_config().lidar.range_max)
        lo, hi = xy.min(axis=0) - reach, xy.max(axis=0) + reach
        return World(family=str(row["navdata/family"][0]),
                     seed=int(row["navdata/world_seed"][0]),
                     generator_version=str(row["navdata/world_generator_version"][0]),
                     bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
                     segments=np.zeros((0, 4)), circles=np.zeros((0, 3)),
                     name=f"recording {str(row['navdata/world_hash'][0])[:12]}")

    def sim_config(self) -> Any:
        from navdata.sim.config import SimConfig

        return SimConfig.from_dict(self.meta["sim"])

    def transitions(self, backend: str = "numpy", *, scan: bool = False) -> dict[str, Any]:
        """Offline-RL arrays over all frames (M): s (M, 40) f32, a (M, 2) f32 (the normalised
        action in [-1, 1]², see `navdata.policy`), r (M,) f64, s_next (M, 40) f32,
        terminated (M,) bool, truncated (M,) bool; with `scan`, also scan / scan_next (M, B).
        The same arrays are also under the D4RL names (CORL, d3rlpy, Minari): observations,
        actions, rewards, next_observations, terminals, timeouts. backend "numpy" or
        "torch" (lazy import)."""
        if backend not in ("numpy", "torch"):
            raise ValueError(f"backend must be 'numpy' or 'torch', got {backend!r}")
        cols = ["observation.state", "action", "next.reward", "next.terminated",
                "next.truncated", "episode_index"] + (["observation.scan"] if scan else [])
        t = self.read_frames(cols)
        out: dict[str, Any] = {
            "s": fmt.to_numpy(t.column("observation.state")),
            "a": fmt.to_numpy(t.column("action")),
            "r": fmt.to_numpy(t.column("next.reward")),
            "terminated": fmt.to_numpy(t.column("next.terminated")),
            "truncated": fmt.to_numpy(t.column("next.truncated")),
        }
        last = self._to - 1
        eps = self.episodes_table
        out["s_next"] = _shift_next(
            out["s"], last, fmt.to_numpy(eps.column("final/observation.state")))
        if scan:
            out["scan"] = fmt.to_numpy(t.column("observation.scan"))
            out["scan_next"] = _shift_next(
                out["scan"], last, fmt.to_numpy(eps.column("final/observation.scan")))
        out.update({d4rl: out[ours] for d4rl, ours in D4RL_KEYS.items()})
        if backend == "torch":
            from navdata.dataset._optional import require

            torch = require("torch", "transitions(backend='torch')")
            tensors = {k: torch.from_numpy(v if v.flags.writeable else v.copy())
                       for k, v in out.items() if k not in D4RL_KEYS}
            out = {**tensors, **{d4rl: tensors[ours] for d4rl, ours in D4RL_KEYS.items()}}
        return out


D4RL_KEYS = {
    "observations": "s", "actions": "a", "rewards": "r", "next_observations": "s_next",
    "terminals": "terminated", "timeouts": "truncated",
}
"""D4RL key -> `transitions()` key (the same array object under both names)."""


def _shift_next(x: np.ndarray, last: np.ndarray, final: np.ndarray) -> np.ndarray:
    nxt = np.empty_like(x)
    nxt[:-1] = x[1:]
    if len(last):
        nxt[last] = final
    return nxt


def read_episodes(root: Path) -> pa.Table:
    """The episodes table (all meta/episodes files, in order)."""
    paths = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not paths:
        raise fmt.DatasetFormatError("meta/episodes: missing file")
    try:
        return pa.concat_tables([pq.read_table(p) for p in paths])
    except (pa.ArrowInvalid, OSError) as e:
        raise fmt.DatasetFormatError(f"{paths[0].relative_to(root)}: unreadable ({e})") from None


def load(path: str | Path) -> NavDataset:
    """Open a dataset directory (validates info.json and navdata.json on open). An
    ``hf://ORG/NAME[@REV]`` address is opened by ``navdata.load`` (`navdata.sources`, which
    pulls and verifies it first)."""
    if str(path).startswith("hf://"):
        raise ValueError(f"{path}: navdata.dataset.load opens a local directory; "
                         "navdata.load(...) also pulls hf:// datasets")
    return NavDataset(path)
