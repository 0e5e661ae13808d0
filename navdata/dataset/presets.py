"""Frozen, versioned dataset presets and the per-episode derivation of worlds and tasks.

A preset fixes everything that defines a dataset except its size: families, the
simulator config, the driver (expert, plus optional D4RL-style noise), the seed.
Episode i's world, task and every random number it uses derive from
(preset, i) only, never from the shard, worker or slot that runs it:

- families interleave: family f = i % F, the episode's number within its family is
  j = i // F (so any F consecutive episodes cover every family);
- world: the family's (j // tasks_per_world)-th world, seed train_lo + seed_offset +
  j // tasks_per_world (train seeds only, `SEED_SPLITS`); its world index
  w = (j // tasks_per_world) · F + f numbers all worlds of the preset;
- tasks: `sample_tasks(world, tasks_per_world, seed=task_seed(w))`, episode takes
  slot j % tasks_per_world;
- action noise: counter-based hash of (episode key, frame, component), see `uniform`.

Every number that shapes an episode is computed so that it has the same bits on every
CPU: integer hashing for the random streams, + − × ÷ √ for the action noise
(`action_noise`), the C library's scalar functions (`navdata.exactmath`) for the
simulator's and the expert's transcendental functions, never numpy's per-CPU SIMD
sin/cos/exp/log (docs/datasets.md lists every place checked).

The version rule: a change that can change the bytes a registered preset generates, on
any machine (a preset field, the simulator, the expert, the noise, the writer, the
order of any floating-point operation), bumps that preset's `version`: minor (1.1.0)
when the recipe is the same and only how it is computed changed, a new name (-v2) when
the recipe changed. `tests/dataset/test_dataset_pinned.py` pins a small dataset of every
preset, so such a change cannot go unnoticed. History:

- 1.0.0: the first release; the action noise used numpy's float64 log/cos/sin and the
  expert numpy's float64 exp/sin/cos, which give other bits on AVX-512 CPUs than on
  AVX2 ones (the published universal-expert-v1, corridor-noisy-v1 and
  universal-noisy-v1 were made on AVX-512 machines and do not regenerate elsewhere).
- 1.1.0 (universal-expert-v1, corridor-noisy-v1, universal-noisy-v1): CPU-independent
  (the bytes an AVX2 CPU gave for 1.0.0, now on every CPU, plus the new version string).
  corridor-expert-v1 stays 1.0.0: its published bytes are the ones every CPU gives
  (regenerated on AMD EPYC: the published manifest hash). smoke-v1 (never published,
  tests only) stays 1.0.0: its bytes did not change.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navdata.sim.config import SimConfig

DRIVERS = ("expert", "goal-seeker")
"""`expert`: navdata.experts.ExpertPolicy; `goal-seeker`: a scripted turn-toward-goal
policy (a stand-in and a weak-behaviour baseline)."""


@dataclass(frozen=True)
class Preset:
    """A dataset recipe. Changing any field means a new name/version."""

    name: str
    """`<mix>-<driver>-v<N>` identifier."""
    version: str
    """Dataset version (semver) written into the metadata."""
    families: tuple[str, ...]
    """World families, cycled over world indices."""
    driver: str = "expert"
    """One of `DRIVERS`."""
    sim: SimConfig = field(default_factory=SimConfig)
    """Simulator config of every episode."""
    expert: dict[str, Any] = field(default_factory=dict)
    """Top-level ExpertConfig field overrides; {} = the expert's defaults (the resolved
    config is recorded in meta/navdata.json)."""
    noise_std: float = 0.0
    """Gaussian noise std added to the driver's normalised actions [action units, of 2]."""
    random_prob: float = 0.0
    """Probability, per step, that the action is replaced by a uniform one in [-1, 1]²."""
    tasks_per_world: int = 8
    """Episodes (start/goal tasks) per generated world."""
    seed: int = 0
    """Base seed of the preset's task sampling and noise."""
    seed_offset: int = 0
    """Offset into the train world-seed range [seeds]."""
    task_clearance: float = 0.3
    """Minimum start/goal clearance to geometry [m]."""
    min_separation: float = 2.0
    """Minimum straight-line start-goal distance [m]."""
    shard_size: int = 256
    """Episodes per shard (the unit of work, resumability and parallelism)."""
    batch_envs: int = 64
    """Simultaneous environments inside a shard's BatchSim [envs]; slots are refilled as
    episodes end, so shard_size > batch_envs keeps the batch full (measured: 256/64 ran
    about 1.7x faster than 128/128 on universal-expert-v1)."""
    world_file: str | None = None
    """A world file (absolute path; any kind `load_world_file` reads) that every episode
    drives in instead of generated worlds; `families` is then (its family,) and world
    seeds are -1 (`with_world_file`). None: generated worlds."""
    world_hash: str | None = None
    """The content hash `world_file` must have (checked wherever it is loaded)."""
    backend: str = "kinematic"
    """Simulator backend of every episode (`navdata.sim.backends.BACKENDS`; `with_backend`).
    Only kinematic datasets replay bit for bit."""

    def __post_init__(self) -> None:
        if self.driver not in DRIVERS:
            raise ValueError(
                f"preset {self.name}: driver must be one of {DRIVERS}, got {self.driver!r}"
            )
        if not self.families:
            raise ValueError(f"preset {self.name}: no families")
        if not (0.0 <= self.random_prob <= 1.0) or self.noise_std < 0:
            raise ValueError(f"preset {self.name}: need 0 <= random_prob <= 1 and noise_std >= 0")
        from navdata.sim.backends import check_backend

        object.__setattr__(self, "backend", check_backend(self.backend))
        for name in ("tasks_per_world", "shard_size", "batch_envs"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"preset {self.name}: {name} must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["families"] = list(self.families)
        if self.world_file is None:  # generated worlds: the metadata of before world files
            del d["world_file"], d["world_hash"]
        if self.backend == "kinematic":  # the metadata of before backends
            del d["backend"]
        return d

    def tasks(self) -> list[str]:
        """LeRobot task strings, one per family (task_index = position in families)."""
        return [f"navigate to the goal in {'an' if fam[0] in 'aeiou' else 'a'} {fam} world"
                for fam in self.families]


_FAMILIES4 = ("corridor", "house", "office", "maze")

_PRESETS: dict[str, Preset] = {}


def _register(p: Preset) -> None:
    _PRESETS[p.name] = p


_register(Preset(name="corridor-expert-v1", version="1.0.0", families=("corridor",)))
_register(Preset(name="universal-expert-v1", version="1.1.0", families=_FAMILIES4, seed=1))
_register(
    Preset(
        name="corridor-noisy-v1", version="1.1.0", families=("corridor",),
        noise_std=0.3, random_prob=0.2, seed=2, seed_offset=50_000,
    )
)
_register(
    Preset(
        name="universal-noisy-v1", version="1.1.0", families=_FAMILIES4,
        noise_std=0.3, random_prob=0.2, seed=3, seed_offset=50_000,
    )
)
_register(
    Preset(
        name="smoke-v1", version="1.0.0", families=("corridor", "maze"),
        driver="goal-seeker", sim=SimConfig(max_steps=40), noise_std=0.2, random_prob=0.1,
        tasks_per_world=2, seed=9, shard_size=4, batch_envs=4,
    )
)
"""smoke-v1: tiny episodes for tests and CI smoke runs (scripted driver, 40-step limit)."""


def presets() -> dict[str, Preset]:
    """All registered presets by name."""
    return dict(_PRESETS)


def get_preset(name: str) -> Preset:
    try:
        return _PRESETS[name]
    except KeyError:
        known = ", ".join(sorted(_PRESETS))
        raise ValueError(f"unknown preset {name!r} (known: {known})") from None


# --- counter-based randomness ------------------------------------------------------------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser over uint64 arrays (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        z = np.asarray(x, dtype=np.uint64) + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def episode_key(preset: Preset, episode: np.ndarray) -> np.ndarray:
    """uint64 key of each episode index (N,), from the preset seed and the index only."""
    base = splitmix64(np.array([preset.seed], dtype=np.uint64))
    with np.errstate(over="ignore"):
        return splitmix64(base ^ splitmix64(np.asarray(episode, dtype=np.uint64)))


def uniform_bits(key: np.ndarray, frame: np.ndarray, stream: int) -> np.ndarray:
    """53-bit integers (N,) uint64, uniform in [0, 2^53): a pure function of (key, frame,
    stream)."""
    with np.errstate(over="ignore"):
        k = splitmix64(key ^ np.uint64(stream) * _GOLDEN)
        z = splitmix64(k + np.asarray(frame, dtype=np.uint64))
    return z >> np.uint64(11)


def uniform(key: np.ndarray, frame: np.ndarray, stream: int) -> np.ndarray:
    """Uniform floats in [0, 1), (N,): `uniform_bits` / 2^53 (exact)."""
    return uniform_bits(key, frame, stream).astype(np.float64) * (1.0 / (1 << 53))


def action_noise(keys: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(N, 2) standard normal action noise of (episode key, frame): Box–Muller over streams
    1 and 2 computed from + − × ÷ √ only (`navdata.exactmath.standard_normal`), so the
    same bits on every CPU. Version 1.0.0 of the presets used numpy's float64 log/cos/sin,
    whose bits depend on the CPU (AVX-512 vs AVX2)."""
    from navdata.exactmath import standard_normal

    return standard_normal(uniform_bits(keys, frames, 1), uniform_bits(keys, frames, 2))


def perturb_actions(
    preset: Preset, actions: np.ndarray, keys: np.ndarray, frames: np.ndarray
) -> np.ndarray:
    """D4RL-style degradation: a + N(0, noise_std²) (`action_noise`), clipped; with prob
    random_prob a uniform action instead. actions (N, 2) in [-1, 1]²; keys, frames (N,).
    Only integer arithmetic and + − × ÷ √: the same bits on every CPU."""
    a = np.asarray(actions, dtype=np.float64)
    if preset.noise_std > 0:
        a = np.clip(a + preset.noise_std * action_noise(keys, frames), -1.0, 1.0)
    if preset.random_prob > 0:
        pick = uniform(keys, frames, 3) < preset.random_prob
        rand = np.stack([uniform(keys, frames, 4), uniform(keys, frames, 5)], axis=1) * 2 - 1
        a = np.where(pick[:, None], rand, a)
    return a.astype(np.float32)


# --- worlds and tasks ---------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeSpec:
    """Where episode `index` runs: its world and start/goal."""

    index: int
    family: str
    task_index: int
    """Index of the family in preset.families (the LeRobot task)."""
    world_index: int
    world_seed: int
    task_slot: int
    start: tuple[float, float, float]
    """(x [m], y [m], θ [rad])."""
    goal: tuple[float, float]
    """(x [m], y [m])."""


def family_index(preset: Preset, episodes: np.ndarray) -> np.ndarray:
    """Index into preset.families (= the LeRobot task_index) of each episode index."""
    return np.asarray(episodes, dtype=np.int64) % len(preset.families)


def with_world_file(preset: Preset, path: str | Path) -> Preset:
    """`preset` driving every episode in the world file `path` (hash recorded)."""
    from navdata.worlds.worldfile import load_world_file

    world = load_world_file(path)
    return dataclasses.replace(preset, families=(world.family,),
                               world_file=str(Path(path).resolve()),
                               world_hash=world.content_hash)


def with_backend(preset: Preset, backend: str) -> Preset:
    """`preset` simulated on `backend` (recorded in the preset and the dataset metadata)."""
    return dataclasses.replace(preset, backend=backend)


def load_preset_world(preset: Preset) -> Any:
    """The World of a world-file preset, hash-checked (ValueError if it changed)."""
    from navdata.worlds.worldfile import load_world_file

    assert preset.world_file is not None
    world = load_world_file(preset.world_file)
    if preset.world_hash is not None and world.content_hash != preset.world_hash:
        raise ValueError(f"world file {preset.world_file} has content hash "
                         f"{world.content_hash[:12]}, the preset expects "
                         f"{preset.world_hash[:12]} (file changed)")
    return world


def world_of(preset: Preset, world_index: int) -> tuple[str, int]:
    """(family, world seed) of a world index; train seeds only (-1 for a world file)."""
    from navdata.worlds import SEED_SPLITS

    if preset.world_file is not None:
        return preset.families[0], -1

    f = len(preset.families)
    family = preset.families[world_index % f]
    lo, hi = SEED_SPLITS["train"]
    seed = int(lo) + preset.seed_offset + world_index // f
    if seed >= int(hi):
        raise ValueError(f"preset {preset.name}: world index {world_index} exceeds the train seeds")
    return family, seed


def task_seed(preset: Preset, world_index: int) -> int:
    k = splitmix64(np.array([preset.seed * 1_000_003 + world_index + 1], dtype=np.uint64))
    return int(k[0] >> np.uint64(33))


class WorldCache:
    """Generates each (family, seed) world and its task set once per process."""

    def __init__(self, preset: Preset) -> None:
        self.preset = preset
        self._worlds: dict[int, Any] = {}
        self._tasks: dict[int, Any] = {}

    def world(self, world_index: int) -> Any:
        if world_index not in self._worlds:
            from navdata.worlds import generate

            if self.preset.world_file is not None:
                shared = next(iter(self._worlds.values()), None)
                self._worlds[world_index] = shared or load_preset_world(self.preset)
                return self._worlds[world_index]
            family, seed = world_of(self.preset, world_index)
            self._worlds[world_index] = generate(family, seed)
        return self._worlds[world_index]

    def spec(self, index: int) -> EpisodeSpec:
        p = self.preset
        f = len(p.families)
        j = int(index) // f
        slot = j % p.tasks_per_world
        w = (j // p.tasks_per_world) * f + int(index) % f
        if w not in self._tasks:
            from navdata.worlds.tasks import sample_tasks

            self._tasks[w] = sample_tasks(
                self.world(w), p.tasks_per_world, task_seed(p, w),
                robot_radius=p.sim.robot.radius, clearance=p.task_clearance,
                min_separation=p.min_separation,
            )
        family, seed = world_of(p, w)
        t = self._tasks[w]
        return EpisodeSpec(
            index=int(index), family=family, task_index=p.families.index(family),
            world_index=w, world_seed=seed, task_slot=slot,
            start=tuple(float(x) for x in t.starts[slot]),  # type: ignore[arg-type]
            goal=tuple(float(x) for x in t.goals[slot]),  # type: ignore[arg-type]
        )
