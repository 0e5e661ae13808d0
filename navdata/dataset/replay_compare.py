"""One replay block's data and its comparisons (used by `navdata.dataset.replay`).

`BlockData` holds what the dataset stores for episodes [a, b) of one data file: the
episodes-table rows, the frames, the regenerated worlds and, when the dataset records
its preset, each episode's spec as the preset derives it. `check_specs` compares the
stored world spec and task with the regenerated / derived ones; `compare` compares the
simulated frames, final observations and outcomes with the stored ones, bit for bit.
Messages read ``episode E, frame T: <field> differs (...)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt
from navdata.dataset.reader import NavDataset
from navdata.sim.core import CAUSE_SUCCESS

FRAME_FIELDS = (
    "observation.state", "observation.scan", "observation.goal_polar", "observation.pose",
    "action", "next.reward", *(f"next.reward.{t}" for t in fmt.REWARD_TERMS),
    "next.terminated", "next.truncated", "next.done", "next.success", "next.cause",
    "timestamp", "frame_index", "episode_index", "task_index",
)
"""Compared frame columns, in the order a report names the first that differs."""

_EPISODE_COLS = ("length", "navdata/start", "navdata/goal", "navdata/world_seed",
                 "navdata/task_slot", "navdata/return", "navdata/success", "navdata/cause",
                 *(f"final/{k}" for k in fmt.OBSERVATION_KEYS))
_EPISODE_STR_COLS = ("navdata/family", "navdata/world_hash", "navdata/world_generator_version")


def differs(stored: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """(M,) rows where `expected` (cast to the stored dtype) is not bit-identical."""
    e = np.asarray(expected).astype(stored.dtype, copy=False)
    if stored.dtype.kind == "f":
        u = np.dtype(f"u{stored.dtype.itemsize}")
        ne = stored.view(u) != np.ascontiguousarray(e).view(u)
    else:
        ne = stored != e
    return ne.reshape(len(ne), -1).any(axis=1)


def _show(stored: np.ndarray, expected: np.ndarray) -> str:
    """'[k] stored x, replay y' for the first differing component k."""
    s = np.ascontiguousarray(np.atleast_1d(stored)).reshape(-1)
    e = np.ascontiguousarray(np.atleast_1d(np.asarray(expected).astype(s.dtype))).reshape(-1)
    k = int(np.flatnonzero(differs(s[:, None], e[:, None]))[0])
    where = f"[{k}] " if s.size > 1 else ""
    return f"{where}stored {s[k].item()!r}, replay {e[k].item()!r}"


@dataclass
class BlockData:
    """Stored data of episodes [a, b) (one data file) and what replay needs to run them."""

    a: int
    b: int
    sim_config: Any
    eps: dict[str, Any]
    frames: dict[str, np.ndarray]
    tasks: list[str]
    preset: Any
    seeds: np.ndarray | None
    worlds: list[Any] = field(default_factory=list)
    """Regenerated World of each episode (None where `check_specs` found a problem)."""

    def __post_init__(self) -> None:
        self.worlds = [None] * (self.b - self.a)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)

    @classmethod
    def load(cls, ds: NavDataset, a: int, b: int) -> BlockData:
        from navdata.dataset.checks import read_tasks
        from navdata.dataset.generate import preset_from_dict

        et = ds.episodes_table.slice(a, b - a)
        eps: dict[str, Any] = {k: fmt.to_numpy(et.column(k)) for k in _EPISODE_COLS}
        eps.update({k: et.column(k).to_pylist() for k in (*_EPISODE_STR_COLS, "tasks")})
        t = read_block_frames(ds, a, b)
        frames = {k: fmt.to_numpy(t.column(k)) for k in FRAME_FIELDS}
        tasks = read_tasks(ds.root)
        preset = (preset_from_dict(ds.meta["preset"]) if isinstance(ds.meta.get("preset"), dict)
                  else None)
        return cls(a, b, ds.sim_config(), eps, frames, tasks if isinstance(tasks, list) else [],
                   preset, noise_seeds(ds.meta, np.arange(a, b)))

    @property
    def starts(self) -> np.ndarray:
        return np.asarray(self.eps["navdata/start"], np.float64).reshape(-1, 3)

    @property
    def goals(self) -> np.ndarray:
        return np.asarray(self.eps["navdata/goal"], np.float64).reshape(-1, 2)

    @property
    def lengths(self) -> np.ndarray:
        return np.asarray(self.eps["length"], np.int64)

    def rows_of(self, sel: np.ndarray, counts: np.ndarray | None = None) -> np.ndarray:
        """Frame rows (in this block) of episodes `sel`, the first `counts` of each."""
        n = self.lengths[sel] if counts is None else counts
        if not len(sel):
            return np.zeros(0, np.int64)
        return np.concatenate([o + np.arange(k) for o, k in zip(self.offsets[sel], n,
                                                                 strict=True)])

    def actions_of(self, sel: np.ndarray) -> np.ndarray:
        return self.frames["action"][self.rows_of(sel)]

    # --- world spec and task ---------------------------------------------------------------

    def check_specs(self) -> dict[int, str]:
        """Regenerate each world (hash-checked) and compare the stored spec with the
        preset's; fills `worlds`; returns {episode: problem}."""
        from navdata.dataset.presets import WorldCache, world_of
        from navdata.worlds import FAMILIES, GENERATOR_VERSIONS, generate

        cache = WorldCache(self.preset) if self.preset is not None else None
        own: dict[tuple[str, int], Any] = {}
        out: dict[int, str] = {}
        for i in range(self.b - self.a):
            e, fam = self.a + i, self.eps["navdata/family"][i]
            seed = int(self.eps["navdata/world_seed"][i])
            if fam not in FAMILIES:
                out[e] = f"episode {e}: navdata/family {fam!r} is not a world family"
                continue
            spec = cache.spec(e) if cache is not None else None
            msg = self._spec_problem(i, spec)
            if msg:
                out[e] = msg
                continue
            try:
                if spec is not None and world_of(self.preset, spec.world_index) == (fam, seed):
                    world = cache.world(spec.world_index)
                elif (fam, seed) not in own:
                    world = own[fam, seed] = generate(fam, seed)
                else:
                    world = own[fam, seed]
            except (ValueError, TypeError, OverflowError) as err:
                out[e] = f"episode {e}: its world ({fam}, seed {seed}) cannot be generated ({err})"
                continue
            if self.eps["navdata/world_generator_version"][i] != str(GENERATOR_VERSIONS[fam]):
                out[e] = (f"episode {e}: navdata/world_generator_version "
                          f"{self.eps['navdata/world_generator_version'][i]!r} is not this "
                          f"navdata's {GENERATOR_VERSIONS[fam]!r} (cannot replay)")
            elif world.content_hash != self.eps["navdata/world_hash"][i]:
                out[e] = (f"episode {e}: navdata/world_hash "
                          f"{str(self.eps['navdata/world_hash'][i])[:12]} is not the hash of "
                          f"the regenerated world ({world.content_hash[:12]})")
            else:
                self.worlds[i] = world
        return out

    def _spec_problem(self, i: int, spec: Any) -> str | None:
        e = self.a + i
        task = int(self.frames["task_index"][self.offsets[i]])
        if task >= len(self.tasks) or self.eps["tasks"][i] != [self.tasks[task]]:
            return f"episode {e}: tasks {self.eps['tasks'][i]} is not its task_index's string"
        if spec is None:
            return None
        stored = {"navdata/family": self.eps["navdata/family"][i],
                  "navdata/world_seed": int(self.eps["navdata/world_seed"][i]),
                  "navdata/task_slot": int(self.eps["navdata/task_slot"][i]),
                  "navdata/start": tuple(float(x) for x in self.starts[i]),
                  "navdata/goal": tuple(float(x) for x in self.goals[i]), "task_index": task}
        derived = {"navdata/family": spec.family, "navdata/world_seed": spec.world_seed,
                   "navdata/task_slot": spec.task_slot, "navdata/start": spec.start,
                   "navdata/goal": spec.goal, "task_index": spec.task_index}
        for k, v in stored.items():
            if v != derived[k]:
                return (f"episode {e}: {k} {v!r} differs from the preset's episode spec "
                        f"{derived[k]!r}")
        return None

    # --- frames, final observation, outcome ------------------------------------------------

    def expected_frames(self, sel: np.ndarray, f: dict[str, np.ndarray]) -> dict[str, Any]:
        sectors = f["state"].shape[1] - 4 if len(f["state"]) else 36
        out: dict[str, Any] = {
            "observation.state": f["state"], "observation.scan": f["scan"],
            "observation.goal_polar": f["state"][:, sectors:sectors + 2],
            "observation.pose": f["pose"], "action": f["action"], "next.reward": f["reward"],
            **{f"next.reward.{t}": f[t] for t in fmt.REWARD_TERMS},
            "next.terminated": f["terminated"], "next.truncated": f["truncated"],
            "next.done": f["terminated"] | f["truncated"],
            "next.success": f["cause"] == CAUSE_SUCCESS, "next.cause": f["cause"],
            "timestamp": f["frame"].astype(np.float32) / np.float32(fmt.FPS),
            "frame_index": f["frame"], "episode_index": self.a + sel[f["ep"]],
        }
        if self.preset is not None:
            from navdata.dataset.presets import family_index

            out["task_index"] = family_index(self.preset, out["episode_index"])
        return out

    def compare(self, sel: np.ndarray, f: dict[str, np.ndarray],
                fin: dict[str, np.ndarray]) -> dict[int, str]:
        """{episode: first difference} of the simulated episodes `sel` (block indices)."""
        counts = np.bincount(f["ep"], minlength=len(sel)) if len(f.get("ep", ())) else \
            np.zeros(len(sel), np.int64)
        rows = self.rows_of(sel, counts)
        exp = self.expected_frames(sel, f)
        names = [k for k in FRAME_FIELDS if k in exp]
        bad = np.stack([differs(self.frames[k][rows], exp[k]) for k in names], axis=1) \
            if len(rows) else np.zeros((0, len(names)), bool)
        out: dict[int, str] = {}
        hit = np.flatnonzero(bad.any(axis=1))
        first = hit[np.unique(f["ep"][hit], return_index=True)[1]]
        n_obs = names.index("action")
        for r in first:
            col = int(np.argmax(bad[r]))
            k, e = names[col], int(exp["episode_index"][r])
            hint = ("; the frame's action does not lead to its stored outcome"
                    if col > n_obs and k.startswith("next.") else "")
            out[e] = (f"episode {e}, frame {int(f['frame'][r])}: {k} differs "
                      f"({_show(self.frames[k][rows[r]], exp[k][r])}{hint})")
        for j, i in enumerate(sel):
            e = self.a + int(i)
            if e not in out:
                msg = self._outcome_problem(j, int(i), f, fin)
                if msg:
                    out[e] = msg
        return out

    def _outcome_problem(self, j: int, i: int, f: dict[str, np.ndarray],
                         fin: dict[str, np.ndarray]) -> str | None:
        """Final observation and episodes-table outcome of simulated episode j (block i)."""
        e, n = self.a + i, int(self.lengths[i])
        if int(fin["sim_length"][j]) != n:
            return (f"episode {e}, frame {int(fin['sim_length'][j]) - 1}: length: the simulator "
                    f"ends the episode after {int(fin['sim_length'][j])} steps, stored {n}")
        sectors = fin["state"].shape[1] - 4
        final = {"final/observation.state": fin["state"][j], "final/observation.scan":
                 fin["scan"][j], "final/observation.goal_polar":
                 fin["state"][j, sectors:sectors + 2], "final/observation.pose": fin["pose"][j]}
        for k, v in final.items():
            stored = np.asarray(self.eps[k][i])
            if differs(stored[None], np.asarray(v)[None])[0]:
                return f"episode {e}, frame {n - 1}: {k} differs ({_show(stored, v)})"
        mine = f["ep"] == j
        cause = int(f["cause"][mine][-1])
        outcome = {"navdata/return": np.bincount(np.zeros(n, np.int64),
                                                 weights=f["reward"][mine])[0],
                   "navdata/cause": cause, "navdata/success": cause == CAUSE_SUCCESS}
        for k, v in outcome.items():
            stored = np.asarray(self.eps[k][i])
            if differs(stored[None], np.asarray(v)[None])[0]:
                return f"episode {e}: {k} differs ({_show(stored, v)})"
        return None


def noise_seeds(meta: dict[str, Any], episodes: np.ndarray) -> np.ndarray | None:
    """The noise seed of each episode index, as generation derives it (None if the
    dataset records no preset)."""
    from navdata.dataset.generate import preset_from_dict
    from navdata.dataset.presets import episode_key

    if not isinstance(meta.get("preset"), dict):
        return None
    preset = preset_from_dict(meta["preset"])
    return (episode_key(preset, np.asarray(episodes)) >> np.uint64(1)).astype(np.int64)


def read_block_frames(ds: NavDataset, a: int, b: int) -> pa.Table:
    """The frames of episodes [a, b) (all in one data file)."""
    et = ds.episodes_table
    row = {k: et.column(k)[a].as_py() for k in ("data/chunk_index", "data/file_index")}
    path = ds.root / fmt.DATA_PATH.format(chunk_index=row["data/chunk_index"],
                                          file_index=row["data/file_index"])
    t = pq.read_table(path)
    first = int(fmt.to_numpy(t.column("index"))[0]) if t.num_rows else 0
    lo = int(et.column("dataset_from_index")[a].as_py())
    hi = int(et.column("dataset_to_index")[b - 1].as_py())
    return t.slice(lo - first, hi - lo)
