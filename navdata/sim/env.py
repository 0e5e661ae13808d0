"""Gymnasium environments over `BatchSim`: `NavVectorEnv` (N envs) and `NavEnv` (N = 1).

Both draw their episodes the same way, from per-env seeded streams: env i of a vector
env reset with `seed=s` uses the stream `np_random(s + i)` (gymnasium's convention for
vector seeds), which is exactly the stream of a `NavEnv` reset with `seed=s + i`, so
env i of a batch of N replays the episodes of the single env. Each episode reset
draws, in order: a world seed from `world_seeds` (skipped for a fixed `world`), a task
seed for `navdata.worlds.sample_tasks`, and a lidar-noise seed. Worlds are generated
through an LRU cache (`WORLD_CACHE_SIZE`).

Observations: `Dict(state=Box(40), scan=Box(B))` float32 (see `navdata.sim.core` for
the state layout); actions: `Box(-1, 1, (2,))` float32. `info` carries `pose` (3,),
`goal` (2,), the four reward terms, `cause` ("running", "success", "collision",
"timeout"), `steps`, `clearance` [m], `world_seed` (-1 for a fixed world) and
`world_hash`; the vector env gives the same keys batched, each with its `_key` mask.

Autoreset (vector env): `metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP`. When env
i's episode ends at step t, step t returns its final observation with terminated or
truncated set; the next `step` call ignores env i's action, resets it and returns its
first observation with reward 0, terminated = truncated = False and cause "running".

Rendering (`render_mode`, see `navdata.sim.render`): "rgb_array" makes `render()` return
a (512, 512, 3) uint8 frame of the map, robot, goal, trajectory and scan (the vector
env: a tuple of N frames), drawn with numpy, so `gymnasium.wrappers.RecordVideo` and
Stable-Baselines3's `make_vec_env` (which asks for "rgb_array") work; "human" shows the
frame (the vector env: env 0's) in a matplotlib window at every reset and step, and
refuses with one line where there is no display. `metadata["render_fps"]` plays
episodes `RENDER_SPEEDUP` times faster than real time (10 frames/s for dt = 0.5 s).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from navdata.sim.config import SimConfig
from navdata.sim.core import CAUSE_NAMES, REWARD_TERMS, BatchSim, StepResult
from navdata.sim.render import (
    FrameRenderer,
    HumanWindow,
    RenderConfig,
    Trails,
    display_available,
)
from navdata.sim.threads import set_threading
from navdata.worlds.world import World

WORLD_CACHE_SIZE = 256
"""Generated worlds kept per process (least recently used evicted)."""

_U32 = 2**31 - 1

RENDER_MODES = ["rgb_array", "human"]
"""The supported `render_mode`s (None: no rendering). An instance's `metadata` lists
"human" only where a window can be opened (`navdata.sim.render.display_available`)."""
RENDER_SPEEDUP = 5.0
"""Playback speed of rendered episodes relative to real time (`render_fps` = it / dt)."""


def render_fps(config: SimConfig) -> float:
    """Frames per second at which episodes of `config` play `RENDER_SPEEDUP`x real time."""
    fps = RENDER_SPEEDUP / config.dt
    return int(fps) if float(fps).is_integer() else fps


@functools.lru_cache(maxsize=WORLD_CACHE_SIZE)
def cached_world(family: str, seed: int) -> World:
    """`navdata.worlds.generate(family, seed)` through an LRU cache."""
    from navdata.worlds import generate

    return generate(family, seed)


def observation_space(config: SimConfig) -> spaces.Dict:
    """The single-env observation space for `config`."""
    lid, rob = config.lidar, config.robot
    k = lid.state_beams
    low = np.concatenate([np.full(k, lid.range_min), [0.0, -np.pi, 0.0, -rob.w_max]])
    high = np.concatenate([np.full(k, lid.range_max), [np.inf, np.pi, rob.v_max, rob.w_max]])
    return spaces.Dict({
        "state": spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32),
        "scan": spaces.Box(np.float32(lid.range_min), np.float32(lid.range_max),
                           (lid.beams,), dtype=np.float32),
    })


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


class _Episodes:
    """Draws worlds and tasks from per-env streams and resets them in a `BatchSim`."""

    def __init__(self, n: int, family: str, config: SimConfig | None, world: World | None,
                 world_seeds: tuple[int, int] | None, task_kwargs: Mapping[str, Any] | None,
                 backend: str = "kinematic"):
        from navdata.sim.backends import make_sim

        self.families = parse_families(family)
        if world is not None and not isinstance(world, World):
            raise ValueError(f"world must be a World, got {type(world).__name__}")
        self.config = config if config is not None else SimConfig()
        self.world = world
        self.world_seeds = _check_seed_range(world_seeds)
        self.task_kwargs = {"robot_radius": self.config.robot.radius, **dict(task_kwargs or {})}
        self.backend = backend
        self.sim = make_sim(n, self.config, 0, backend)
        self.world_seed = np.full(n, -1, np.int64)
        self.world_hash = np.array([""] * n, dtype=object)

    def reset(self, ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Draw and start a new episode in every env of `ids` from its stream."""
        from navdata.worlds import sample_tasks

        worlds, starts, goals, noise = [], [], [], []
        for i in ids:
            rng = rngs[i]
            if self.world is None:
                seed = int(rng.integers(*self.world_seeds))
                world = cached_world(self.families[i % len(self.families)], seed)
            else:
                seed, world = -1, self.world
            task = sample_tasks(world, 1, int(rng.integers(_U32)), **self.task_kwargs)
            noise.append(int(rng.integers(_U32)))
            worlds.append(world)
            starts.append(task.starts[0])
            goals.append(task.goals[0])
            self.world_seed[i] = seed
            self.world_hash[i] = world.content_hash
        self.sim.reset(ids, worlds, np.array(starts), np.array(goals), seeds=noise)

    def info(self, res: StepResult | None) -> dict[str, np.ndarray]:
        """Batched info arrays (N, ...) of the current state (and last step, if given)."""
        sim, n = self.sim, self.sim.n_envs
        info: dict[str, np.ndarray] = {
            "pose": sim.pose.copy(),
            "goal": sim.goal.copy(),
            "steps": sim.steps.copy(),
            "clearance": sim.clearance.copy(),
            "world_seed": self.world_seed.copy(),
            "world_hash": self.world_hash.copy(),
        }
        cause = np.zeros(n, np.int8) if res is None else res.cause
        info["cause"] = np.array([CAUSE_NAMES[c] for c in cause], dtype=object)
        for t in REWARD_TERMS:
            info[t] = np.zeros(n) if res is None else res.reward_terms[t]
        return info


def _metadata(cls_metadata: dict[str, Any], config: SimConfig) -> dict[str, Any]:
    """An instance's metadata: the render modes that work here and its render_fps."""
    modes = [m for m in RENDER_MODES if m != "human" or display_available()]
    return {**cls_metadata, "render_modes": modes, "render_fps": render_fps(config)}


class _Rendering:
    """What an env needs to render: the mode, trails, the frame renderer, a window."""

    def __init__(self, mode: str | None, n: int, config: SimConfig,
                 render_config: RenderConfig | None) -> None:
        if mode is not None and mode not in RENDER_MODES:
            raise ValueError(f"render_mode {mode!r} is not supported (expected None or one of "
                             f"{', '.join(RENDER_MODES)})")
        self.mode = mode
        self.trails = Trails(n, config.max_steps) if mode is not None else None
        rc = render_config if render_config is not None else RenderConfig()
        # One cached background per env's world (each ~1 MB), so N envs do not thrash.
        rc = dataclasses.replace(rc, cache_worlds=max(rc.cache_worlds, min(n, 256)))
        self.renderer = FrameRenderer(config, rc) if mode is not None else None
        self.window = HumanWindow(render_fps(config)) if mode == "human" else None

    def restart(self, sim: BatchSim, ids: np.ndarray) -> None:
        if self.trails is not None:
            self.trails.restart(ids, sim.pose)

    def extend(self, sim: BatchSim, moved: np.ndarray) -> None:
        if self.trails is not None:
            self.trails.extend(sim.pose, moved)

    def frame(self, sim: BatchSim, i: int, scan: np.ndarray, world: World | None) -> np.ndarray:
        """Env `i`'s frame; `world` is `sim.worlds[i]` (passed in: that list is a copy)."""
        assert self.renderer is not None and self.trails is not None
        if world is None:
            raise RuntimeError("call reset() before render()")
        return self.renderer.frame(world, sim.pose[i], sim.goal[i], self.trails.get(i), scan)

    def close(self) -> None:
        if self.window is not None:
            self.window.close()


def parse_families(family: str) -> tuple[str, ...]:
    """The families a `family` argument names: one family, a comma-separated list, or
    "all" (every generated family, in `navdata.worlds.FAMILIES` order)."""
    from navdata.worlds import FAMILIES

    names = list(FAMILIES) if family == "all" else [f.strip() for f in str(family).split(",")]
    bad = [f for f in names if f not in FAMILIES]
    if bad or not names:
        raise ValueError(f"unknown family {family!r} (expected one of {sorted(FAMILIES)}, "
                         "a comma-separated list of them, or 'all')")
    return tuple(names)


def _check_seed_range(world_seeds: tuple[int, int] | None) -> tuple[int, int]:
    if world_seeds is None:
        from navdata.worlds import SEED_SPLITS

        return tuple(SEED_SPLITS["train"])  # type: ignore[return-value]
    try:
        lo, hi = (int(x) for x in world_seeds)
    except (TypeError, ValueError):
        msg = f"world_seeds must be a (lo, hi) pair of ints, got {world_seeds!r}"
        raise ValueError(msg) from None
    if not 0 <= lo < hi:
        raise ValueError(f"world_seeds must satisfy 0 <= lo < hi, got ({lo}, {hi})")
    return lo, hi


class NavVectorEnv(VectorEnv):
    """`num_envs` navigation envs stepped as one `BatchSim` (native NEXT_STEP autoreset).

    Args:
        num_envs: N.
        family: world family (`corridor`, `house`, `office`, `maze`), a comma-separated
            list of them or "all": env i then draws its worlds from the list's
            (i mod length)-th family, so every family trains in a fixed share of the envs.
        config: simulation config (default `SimConfig()`).
        world: a fixed world for every episode (tasks are still drawn), or None.
        world_seeds: half-open range (lo, hi) of world seeds to draw from (default the
            train split `navdata.worlds.SEED_SPLITS["train"]`).
        task_kwargs: extra keyword arguments for `navdata.worlds.sample_tasks`.
        render_mode: None, "rgb_array" (`render()` -> tuple of N (H, W, 3) uint8 frames)
            or "human" (env 0 in a window).
        render_config: frame size and layers (default `RenderConfig()`).
        backend: simulator backend, "kinematic" (default) or "pybullet" (a wheeled
            TurtleBot3's rigid-body dynamics; needs navdata[physics]).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": RENDER_MODES,
                "render_fps": render_fps(SimConfig())}

    def __init__(self, num_envs: int = 1, *, family: str, config: SimConfig | None = None,
                 world: World | None = None, world_seeds: tuple[int, int] | None = None,
                 task_kwargs: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 render_config: RenderConfig | None = None, backend: str = "kinematic"):
        set_threading()  # an entry point: numba's layer, unless one was chosen already
        self._ep = _Episodes(num_envs, family, config, world, world_seeds, task_kwargs, backend)
        self.num_envs = num_envs
        self.config = self._ep.config
        self._render = _Rendering(render_mode, num_envs, self.config, render_config)
        self.metadata = _metadata(type(self).metadata, self.config)
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space()
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(num_envs, bool)

    @property
    def sim(self) -> BatchSim:
        """The underlying batched simulator."""
        return self._ep.sim

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        """Reset all envs (or those in `options["reset_mask"]`); env i is seeded `seed + i`."""
        n = self.num_envs
        if seed is not None or not self._rngs:
            seeds = seed if isinstance(seed, list) else [
                None if seed is None else seed + i for i in range(n)]
            if len(seeds) != n:
                raise ValueError(f"got {len(seeds)} seeds for {n} envs")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            self._np_random = self._rngs[0]
        mask = np.ones(n, bool) if not options or "reset_mask" not in options else \
            np.asarray(options["reset_mask"], bool)
        ids = np.flatnonzero(mask)
        self._ep.reset(ids, self._rngs)
        self._autoreset[ids] = False
        self._render.restart(self.sim, ids)
        if self.render_mode == "human":
            self.render()
        return self.sim.observe(), _with_masks(self._ep.info(None))

    def step(self, actions: np.ndarray):
        redo = np.flatnonzero(self._autoreset)
        if redo.size:
            self._ep.reset(redo, self._rngs)
            self._render.restart(self.sim, redo)
        moved = ~self._autoreset
        res = self.sim.step(actions, active=moved)
        self._render.extend(self.sim, moved)
        self._autoreset = res.terminated | res.truncated
        info = _with_masks(self._ep.info(res))
        if self.render_mode == "human":
            self.render()
        return res.obs, res.reward, res.terminated, res.truncated, info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """rgb_array: one (H, W, 3) uint8 frame per env; human: show env 0; None: nothing."""
        if self.render_mode is None:
            return None
        scan, worlds = self.sim.observe()["scan"], self.sim.worlds
        if self.render_mode == "human":
            assert self._render.window is not None
            self._render.window.show(self._render.frame(self.sim, 0, scan[0], worlds[0]))
            return None
        return tuple(self._render.frame(self.sim, i, scan[i], worlds[i])
                     for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        self._render.close()
        _close_sim(self.sim)


class NavEnv(gymnasium.Env):
    """One navigation env: the N = 1 case of `BatchSim` (same arguments as `NavVectorEnv`;
    with render_mode "rgb_array", `render()` returns one (H, W, 3) uint8 frame)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": render_fps(SimConfig())}

    def __init__(self, *, family: str, config: SimConfig | None = None,
                 world: World | None = None, world_seeds: tuple[int, int] | None = None,
                 task_kwargs: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 render_config: RenderConfig | None = None, backend: str = "kinematic"):
        if len(parse_families(family)) > 1:  # env i of n trains in family i mod n: one env, one
            raise ValueError(f"NavEnv takes one family, got {family!r} (a list or 'all' "
                             "mixes families across the envs of a NavVectorEnv)")
        set_threading()  # an entry point: numba's layer, unless one was chosen already
        self._ep = _Episodes(1, family, config, world, world_seeds, task_kwargs, backend)
        self.config = self._ep.config
        self._render = _Rendering(render_mode, 1, self.config, render_config)
        self.metadata = _metadata(type(self).metadata, self.config)
        self.render_mode = render_mode
        self.observation_space = observation_space(self.config)
        self.action_space = action_space()
        self._ended = False
        self._scan: np.ndarray | None = None

    @property
    def sim(self) -> BatchSim:
        return self._ep.sim

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        ids = np.zeros(1, np.int64)
        self._ep.reset(ids, [self.np_random])
        self._ended = False
        self._render.restart(self.sim, ids)
        obs = _first(self.sim.observe())
        self._scan = obs["scan"]
        if self.render_mode == "human":
            self.render()
        return obs, _unbatch(self._ep.info(None))

    def step(self, action: np.ndarray):
        if self._ended:
            raise RuntimeError("episode has ended: call reset() before step()")
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {a.shape}")
        res = self.sim.step(a[None])
        self._render.extend(self.sim, _ONE)
        self._ended = bool(res.terminated[0] or res.truncated[0])
        obs = _first(res.obs)
        self._scan = obs["scan"]
        if self.render_mode == "human":
            self.render()
        return (obs, float(res.reward[0]), bool(res.terminated[0]),
                bool(res.truncated[0]), _unbatch(self._ep.info(res)))

    def render(self) -> np.ndarray | None:
        """rgb_array: the current (H, W, 3) uint8 frame; human: show it; None: nothing."""
        if self.render_mode is None:
            return None
        if self._scan is None:
            raise RuntimeError("call reset() before render()")
        frame = self._render.frame(self.sim, 0, self._scan, self.sim.worlds[0])
        if self.render_mode == "human":
            assert self._render.window is not None
            self._render.window.show(frame)
            return None
        return frame

    def close(self) -> None:
        self._render.close()
        _close_sim(self.sim)
        super().close()


def _close_sim(sim: Any) -> None:
    """Release a backend's resources (the pybullet clients); BatchSim holds none."""
    if hasattr(sim, "close"):
        sim.close()


_ONE = np.ones(1, bool)


def _first(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v[0] for k, v in obs.items()}


def _unbatch(info: dict[str, np.ndarray]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in info.items():
        x = v[0]
        out[k] = x.copy() if isinstance(x, np.ndarray) else (x.item() if hasattr(x, "item") else x)
    return out


def _with_masks(info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    n = len(info["pose"])
    out = dict(info)
    for k in info:
        out["_" + k] = np.ones(n, bool)
    return out
