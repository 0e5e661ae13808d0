"""Verification by replay: re-simulate a dataset's episodes and compare bit for bit.

Every navdata episode is determined by its world spec (family, seed), its start and
goal, the simulator config of meta/navdata.json, its recorded actions and, for noisy
lidars, its noise seed (derived from the preset seed and the episode index, exactly as
generation seeds it). `verify(root)` regenerates each episode's world (checking the
content hash), re-derives its spec from the preset (family, seed, slot, start, goal,
task), resets a `BatchSim` at the stored start and goal, feeds the stored actions and
compares every stored frame with what the simulator produces: observation.state, scan,
goal_polar and pose, next.reward and each term, terminated, truncated, done, success,
cause, timestamp and the indices; then the final observation and the episodes table's
length, return, success, cause, task and family.

Replay is batched (`ReplayBatch`: up to `BATCH_ENVS` episodes in one BatchSim, slots
refilled as episodes end) and parallel on the executors of generation (blocks of
episodes as tasks, `navdata.dataset.parallel`). The report names, per differing
episode, the first frame and field that differ.

`replay(ds)` is the plain form: the simulated arrays of a set of episodes.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navdata.dataset import format as fmt
from navdata.dataset.reader import NavDataset
from navdata.dataset.replay_compare import BlockData, noise_seeds

BATCH_ENVS = 256
"""Simultaneous episodes in one replay BatchSim [envs]."""
BLOCK_EPISODES = 512
"""Most episodes per replay task (one data file's episodes are split into such blocks;
fewer when that gives every worker at least two blocks)."""
MIN_BLOCK_EPISODES = 32
"""Fewest episodes per replay task (below this the per-task overhead dominates)."""
MAX_REPORTED = 10
"""Differing episodes listed in the report (the rest are counted)."""


class ReplayBatch:
    """Re-simulate episodes from starts, goals and actions, `BATCH_ENVS` at a time.

    Args:
        sim_config: the dataset's SimConfig.
        worlds: (E,) World of each episode.
        starts: (E, 3) start poses; goals: (E, 2) goals [m].
        seeds: (E,) noise seeds (int), or None.
        actions: (M, 2) float32 actions of all episodes, episode after episode.
        lengths: (E,) stored episode lengths [frames].
    """

    def __init__(self, sim_config: Any, worlds: Sequence[Any], starts: np.ndarray,
                 goals: np.ndarray, seeds: np.ndarray | None, actions: np.ndarray,
                 lengths: np.ndarray, batch_envs: int = BATCH_ENVS) -> None:
        self.cfg, self.worlds = sim_config, list(worlds)
        self.starts, self.goals, self.seeds = starts, goals, seeds
        self.actions, self.lengths = actions, np.asarray(lengths, np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        self.batch_envs = int(max(1, min(batch_envs, len(self.lengths))))

    def run(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(frames, finals): frames in (episode, frame) order, keys state, scan, pose,
        action, reward, distance, collision, velocity, arrive, terminated, truncated,
        cause, ep, frame (each episode for min(stored length, simulated length) frames);
        finals (E,)-leading: state, scan, pose after the last step, sim_length."""
        from navdata.sim.core import BatchSim

        e_count, n = len(self.lengths), self.batch_envs
        sim = BatchSim(n, config=self.cfg)
        slot_ep = np.full(n, -1, np.int64)
        active = np.zeros(n, bool)
        queue = list(range(e_count - 1, -1, -1))
        log: dict[str, list[np.ndarray]] = {}
        shape = {k: v.shape[1] for k, v in sim.observe().items()}
        fin = {"state": np.zeros((e_count, shape["state"]), np.float32),
               "scan": np.zeros((e_count, shape["scan"]), np.float32),
               "pose": np.zeros((e_count, 3)), "sim_length": np.zeros(e_count, np.int64)}

        def start(slots: np.ndarray) -> None:
            eps = np.array([queue.pop() for _ in slots], np.int64)
            seeds = None if self.seeds is None else self.seeds[eps]
            sim.reset(slots, [self.worlds[e] for e in eps], self.starts[eps], self.goals[eps],
                      seeds=seeds)
            slot_ep[slots] = eps
            active[slots] = True

        if e_count:
            start(np.arange(n))
        obs = sim.observe()
        while active.any():
            ids = np.flatnonzero(active)
            eps, t = slot_ep[ids], sim.steps[ids].copy()
            act = np.zeros((n, 2), np.float32)
            act[ids] = self.actions[self.offsets[eps] + t]
            pose = sim.pose[ids].copy()
            out = sim.step(act, active=active)
            rec = {"ep": eps, "frame": t, "state": obs["state"][ids], "scan": obs["scan"][ids],
                   "pose": pose, "action": act[ids], "reward": out.reward[ids],
                   **{k: out.reward_terms[f"r_{k}"][ids] for k in fmt.REWARD_TERMS},
                   "terminated": out.terminated[ids], "truncated": out.truncated[ids],
                   "cause": out.cause[ids]}
            for k, v in rec.items():
                log.setdefault(k, []).append(v)
            # an episode stops where the simulator ends it or where the dataset does
            ended = ids[(out.terminated | out.truncated)[ids] | (t + 1 >= self.lengths[eps])]
            if ended.size:
                e = slot_ep[ended]
                fin["sim_length"][e] = sim.steps[ended]
                fin["state"][e], fin["scan"][e] = out.obs["state"][ended], out.obs["scan"][ended]
                fin["pose"][e] = out.pose[ended]
                active[ended] = False
                if queue:
                    start(ended[: len(queue)])
            obs = sim.observe()
        cols = {k: np.concatenate(v) for k, v in log.items()}
        order = np.lexsort((cols["frame"], cols["ep"])) if cols else np.zeros(0, np.int64)
        return {k: v[order] for k, v in cols.items()}, fin


def replay(ds: NavDataset, episodes: Sequence[int] | None = None) -> dict[str, np.ndarray]:
    """Simulate `episodes` (default all) with their recorded actions.

    Returns (M,)-leading arrays over the episodes' frames in order: state, scan, pose,
    action, reward, distance, collision, velocity, arrive, terminated, truncated, done,
    cause, episode_index, frame_index, task_index, next_state (obs after the step).
    Raises ValueError if the simulator ends an episode at another step than stored, or
    for a dataset of another backend than the kinematic one (not bit-exact).
    """
    backend = fmt.dataset_backend(ds.meta)
    if backend != "kinematic":
        raise ValueError(f"this dataset was generated on the {backend} backend: replay is "
                         "bit-exact only for the kinematic backend")
    eps = np.arange(len(ds)) if episodes is None else np.asarray(sorted(episodes), np.int64)
    et = ds.episodes_table
    lo = fmt.to_numpy(et.column("dataset_from_index"))[eps]
    length = fmt.to_numpy(et.column("length"))[eps]
    frames = ds.read_frames(["action", "task_index"])
    rows = np.concatenate([np.arange(a, a + m) for a, m in zip(lo, length, strict=True)]
                          ) if len(eps) else np.zeros(0, np.int64)
    actions = fmt.to_numpy(frames.column("action"))[rows]
    batch = ReplayBatch(ds.sim_config(), [ds.world(int(i)) for i in eps],
                        fmt.to_numpy(et.column("navdata/start"))[eps],
                        fmt.to_numpy(et.column("navdata/goal"))[eps],
                        noise_seeds(ds.meta, eps), actions, length)
    f, fin = batch.run()
    early = np.flatnonzero(fin["sim_length"] < length)
    if early.size:
        i = int(early[0])
        raise ValueError(f"episode {int(eps[i])}: the simulator ended at step "
                         f"{int(fin['sim_length'][i])}, the dataset says length {int(length[i])}")
    ends = np.cumsum(length) - 1
    late = np.flatnonzero(~(f["terminated"][ends] | f["truncated"][ends]))
    if late.size:
        i = int(late[0])
        raise ValueError(f"episode {int(eps[i])}: the simulator did not end at step "
                         f"{int(length[i])}, the dataset says length {int(length[i])}")
    nxt = np.empty_like(f["state"])
    nxt[:-1] = f["state"][1:]
    nxt[ends] = fin["state"]
    out = {k: f[k] for k in ("state", "scan", "pose", "action", "reward", *fmt.REWARD_TERMS,
                             "terminated", "truncated", "cause")}
    out.update(done=f["terminated"] | f["truncated"], episode_index=eps[f["ep"]],
               frame_index=f["frame"], next_state=nxt,
               task_index=fmt.to_numpy(frames.column("task_index"))[rows])
    return out


# --- verification ----------------------------------------------------------------------------


def verify(root: str | Path, *, workers: int = 1, executor: str = "local",
           scheduler: str | None = None, progress: bool = False,
           dask_log_level: str = "warning", block_episodes: int = BLOCK_EPISODES,
           stats: dict[str, float] | None = None) -> list[str]:
    """Replay-verify every episode of the dataset at `root`; one line per differing
    episode (at most `MAX_REPORTED`, then a count), [] if all agree.

    The dataset must have passed `validate`'s other stages (this trusts its structure);
    on a Dask cluster, the workers must see it at the same path (as for generation).
    `stats`, if given, receives ``frames`` and ``seconds`` (for throughput reports).
    """
    from tqdm import tqdm

    from navdata.dataset.parallel import map_tasks

    root = Path(root).resolve()
    try:
        ds = NavDataset(root)  # checks the self-hash of the config replay trusts
    except fmt.DatasetFormatError as e:
        return [str(e)]
    try:
        ds.sim_config()
        noise_seeds(ds.meta, np.zeros(1, np.int64))  # the preset, if recorded, rebuilds
    except (KeyError, TypeError, ValueError) as e:
        return [f"{fmt.NAVDATA_PATH}: cannot rebuild the simulator config or preset ({e})"]
    per_task = -(-len(ds) // (2 * workers)) if workers > 1 else block_episodes
    blocks = replay_blocks(ds, max(MIN_BLOCK_EPISODES, min(block_episodes, per_task)))
    found: list[tuple[int, str]] = []
    bar = tqdm(total=len(ds), unit="ep", desc="replay", disable=not progress or None,
               dynamic_ncols=True)
    frames = [0]

    def done(i: int, result: tuple[list[tuple[int, str]], int]) -> None:
        found.extend(result[0])
        frames[0] += result[1]
        bar.update(blocks[i][1] - blocks[i][0])

    tag = uuid.uuid4().hex[:12]  # every verification its own keys on a shared scheduler
    t0 = time.perf_counter()
    try:
        map_tasks(verify_block, [(str(root), a, b) for a, b in blocks], done,
                  executor=executor, workers=workers, scheduler=scheduler,
                  keys=[f"navdata-replay-{tag}-{a}" for a, _ in blocks],
                  dask_log_level=dask_log_level)
    finally:
        bar.close()
    if stats is not None:
        stats.update(frames=frames[0], seconds=time.perf_counter() - t0)
    found.sort()
    lines = [f"replay: {msg}" for _, msg in found[:MAX_REPORTED]]
    if len(found) > MAX_REPORTED:
        lines.append(f"replay: {len(found) - MAX_REPORTED} more episodes differ")
    return lines


def replay_blocks(ds: NavDataset, block_episodes: int) -> list[tuple[int, int]]:
    """[a, b) episode ranges, each within one data file and at most block_episodes long."""
    et = ds.episodes_table
    key = (fmt.to_numpy(et.column("data/chunk_index")) * fmt.CHUNKS_SIZE
           + fmt.to_numpy(et.column("data/file_index")))
    cuts = np.flatnonzero(np.diff(key)) + 1
    out = []
    for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(key)]]),
                    strict=True):
        out += [(int(s), int(min(s + block_episodes, b))) for s in range(a, b, block_episodes)]
    return out


def verify_block(root: str, a: int, b: int) -> tuple[list[tuple[int, str]], int]:
    """Worker task: replay episodes [a, b) of the dataset at root and compare them.

    Returns ([(episode, "episode E, frame T: field ...")...] for differing episodes,
    frames simulated). Top-level so spawn/Dask workers can import it."""
    ds = NavDataset(root)
    ctx = BlockData.load(ds, a, b)
    problems = ctx.check_specs()
    ok = np.array([e not in problems for e in range(a, b)], bool)
    if ok.any():
        sel = np.flatnonzero(ok)
        batch = ReplayBatch(ctx.sim_config, [ctx.worlds[i] for i in sel], ctx.starts[sel],
                            ctx.goals[sel], None if ctx.seeds is None else ctx.seeds[sel],
                            ctx.actions_of(sel), ctx.lengths[sel])
        frames, finals = batch.run()
        problems.update(ctx.compare(sel, frames, finals))
        n = len(frames.get("ep", ()))
    else:
        n = 0
    return sorted(problems.items()), n
