"""Rebuild a dataset's environments from its metadata and re-run its recorded actions.

`replay(ds)` regenerates each episode's world from its stored spec (hash-checked),
resets a fresh `BatchSim` (config from meta/navdata.json) at the stored start and
goal, feeds the stored actions and returns what the simulator produced, frame for
frame in dataset order. For the deterministic simulator this equals the stored
data exactly; the replay test and the peer checks compare against it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from navdata.dataset import format as fmt
from navdata.dataset.reader import NavDataset


def replay(ds: NavDataset, episodes: Sequence[int] | None = None) -> dict[str, np.ndarray]:
    """Simulate `episodes` (default all) with their recorded actions, all in one batch.

    Returns (M,)-leading arrays over the episodes' frames in order: state, scan, pose,
    action, reward, distance, collision, velocity, arrive, terminated, truncated, done,
    cause, episode_index, frame_index, task_index, next_state (obs after the step).
    Raises ValueError if the simulator ends an episode at another step than stored.
    """
    from navdata.dataset.generate import preset_from_dict
    from navdata.dataset.presets import episode_key
    from navdata.sim.core import BatchSim

    eps = np.arange(len(ds)) if episodes is None else np.asarray(sorted(episodes), np.int64)
    et = ds.episodes_table
    lo = fmt.to_numpy(et.column("dataset_from_index"))[eps]
    length = fmt.to_numpy(et.column("length"))[eps]
    frames = ds.read_frames(["action", "task_index"])
    actions = fmt.to_numpy(frames.column("action"))
    task_index = fmt.to_numpy(frames.column("task_index"))
    starts = fmt.to_numpy(et.column("navdata/start"))[eps]
    goals = fmt.to_numpy(et.column("navdata/goal"))[eps]
    worlds = [ds.world(int(i)) for i in eps]
    preset = preset_from_dict(ds.meta["preset"])
    n = len(eps)
    sim = BatchSim(n, config=ds.sim_config())
    seeds = (episode_key(preset, eps) >> np.uint64(1)).astype(np.int64)
    obs = sim.reset(np.arange(n), worlds, starts, goals, seeds=seeds)
    rec: dict[str, list[np.ndarray]] = {}
    for t in range(int(length.max()) if n else 0):
        active = t < length
        ids = np.flatnonzero(active)
        act = np.zeros((n, 2), np.float32)
        act[ids] = actions[lo[ids] + t]
        pose = sim.pose.copy()
        out = sim.step(act, active=active)
        done = out.terminated | out.truncated
        early = active & done & (t + 1 < length)
        late = active & ~done & (t + 1 == length)
        if early.any() or late.any():
            i = int(np.flatnonzero(early | late)[0])
            raise ValueError(
                f"episode {int(eps[i])}: the simulator {'ended' if early[i] else 'did not end'} "
                f"at step {t + 1}, the dataset says length {int(length[i])}"
            )
        row = {
            "state": obs["state"], "scan": obs["scan"], "pose": pose, "action": act,
            "reward": out.reward, "terminated": out.terminated, "truncated": out.truncated,
            "done": done, "cause": out.cause, "next_state": out.obs["state"],
            "episode_index": eps, "frame_index": np.full(n, t, np.int64),
            **{term: out.reward_terms[f"r_{term}"] for term in fmt.REWARD_TERMS},
        }
        for k, v in row.items():
            rec.setdefault(k, []).append(np.asarray(v)[ids])
        obs = out.obs
    cols = {k: np.concatenate(v) for k, v in rec.items()}
    order = np.lexsort((cols["frame_index"], cols["episode_index"]))
    res = {k: v[order] for k, v in cols.items()}
    res["task_index"] = task_index[np.concatenate([np.arange(a, a + m) for a, m in zip(lo, length,
                                                                                       strict=True)])]
    return res
