"""Generate a dataset from a preset: fixed shards, local processes or Dask, resumable, atomic.

    generate("corridor-expert-v1", episodes=1000, out="out/corridor", workers=2)

Episodes are cut into fixed shards by index (`shard_size`, independent of the
worker count). Each shard runs as one batch (`rollout.run_episodes`) in a worker —
in-process (workers = 1), a spawned `ProcessPoolExecutor`, or a task on a Dask
cluster — and writes two part files into ``OUT.partial/shards/`` atomically (temp +
rename; the episodes part is written last and marks the shard done). A rerun of the
same job skips finished shards, so a run killed at any moment (even SIGKILL)
resumes. Finalisation writes the dataset into ``OUT.partial/final`` and renames it
to OUT in one step: a reader never sees a half-written dataset. The bytes depend
only on (preset, episodes, shard_size), not on executor or workers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt
from navdata.dataset.presets import Preset, get_preset

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")
_JOB = "job.json"


def preset_from_dict(d: dict[str, Any]) -> Preset:
    from navdata.sim.config import SimConfig

    d = dict(d)
    d["families"] = tuple(d["families"])
    d["sim"] = SimConfig.from_dict(d["sim"])
    return Preset(**d)


def _shard_paths(partial: Path, shard: int) -> tuple[Path, Path]:
    base = partial / "shards" / f"shard-{shard:06d}"
    return base.with_suffix(".frames.parquet"), base.with_suffix(".episodes.parquet")


def run_shard(
    preset_dict: dict[str, Any], shard: int, start: int, stop: int, partial: str,
    threads: int | None = None,
) -> int:
    """Worker task: simulate episodes [start, stop) and write the shard's part files.

    `threads` caps numba's threads in this worker (so K workers do not oversubscribe
    the cores); results do not depend on it. Returns the number of frames.
    Top-level so spawn/Dask workers can import it.
    """
    from navdata.dataset.rollout import run_episodes

    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))

    preset = preset_from_dict(preset_dict)
    frames, episodes = run_episodes(preset, range(start, stop))
    fpath, epath = _shard_paths(Path(partial), shard)
    fmt.write_parquet(fpath, frames)
    fmt.write_parquet(epath, episodes)  # last: its presence marks the shard done
    return frames.num_rows


def _job(preset: Preset, episodes: int) -> dict[str, Any]:
    from navdata import __version__

    return {"preset": preset.to_dict(), "episodes": episodes, "navdata_version": __version__}


def _check_out(out: Path, partial: Path, job: dict[str, Any]) -> bool:
    """True if OUT already holds this finished job; raise if OUT holds something else."""
    if not out.exists():
        return False
    try:
        meta = fmt.read_json(out / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
    except fmt.DatasetFormatError:
        raise ValueError(f"output directory {out} exists and is not a navdata dataset") from None
    if meta.get("job") != job:
        raise ValueError(f"output directory {out} exists and holds a different dataset")
    if partial.exists():
        shutil.rmtree(partial)
    return True


def _prepare_partial(partial: Path, job: dict[str, Any]) -> None:
    jpath = partial / _JOB
    if jpath.exists():
        old = fmt.read_json(jpath, str(jpath))
        if old != job:
            raise ValueError(
                f"{partial} holds an unfinished different job (preset "
                f"{old.get('preset', {}).get('name')!r}, {old.get('episodes')} episodes); "
                "delete it or use another --out"
            )
    else:
        fmt.write_json(jpath, job)
    (partial / "shards").mkdir(parents=True, exist_ok=True)
    stale = partial / "final"
    if stale.exists():
        shutil.rmtree(stale)


def generate(
    preset: str | Preset,
    episodes: int,
    out: str | Path,
    *,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    shard_size: int | None = None,
    progress: bool = True,
) -> Path:
    """Generate (or finish generating) a dataset into `out`; returns the path."""
    p = get_preset(preset) if isinstance(preset, str) else preset
    if shard_size is not None:
        if shard_size < 1:
            raise ValueError(f"--shard-size must be >= 1, got {shard_size}")
        p = dataclasses.replace(p, shard_size=int(shard_size))
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if executor not in EXECUTORS:
        raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise ValueError("--scheduler needs --executor dask")
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    job = _job(p, int(episodes))
    if _check_out(out, partial, job):
        log.info("%s is already complete", out)
        return out
    _prepare_partial(partial, job)
    shards = [(s, a, min(a + p.shard_size, episodes))
              for s, a in enumerate(range(0, episodes, p.shard_size))]
    todo = [sh for sh in shards if not _shard_paths(partial, sh[0])[1].exists()]
    log.info("%s: %d shards, %d to run (%s, %d workers)", p.name, len(shards), len(todo),
             executor, workers)
    if todo:
        run = _run_dask if executor == "dask" else _run_local
        run(p, todo, partial, workers, scheduler, _progress(episodes, shards, todo, progress))
    final = partial / "final"
    _finalize(p, int(episodes), shards, partial, final, job)
    final.rename(out)
    shutil.rmtree(partial)
    log.info("dataset complete: %s", out)
    return out


def _progress(
    episodes: int, shards: list[tuple[int, int, int]], todo: list[tuple[int, int, int]], on: bool
) -> Callable[[tuple[int, int, int], int], None]:
    from tqdm import tqdm

    bar = tqdm(total=episodes, initial=episodes - sum(b - a for _, a, b in todo), unit="ep",
               desc="generate", disable=not on or None, dynamic_ncols=True)
    t0, frames = time.perf_counter(), [0]

    def update(shard: tuple[int, int, int], n_frames: int) -> None:
        frames[0] += n_frames
        bar.update(shard[2] - shard[1])
        rate = frames[0] / max(time.perf_counter() - t0, 1e-9)
        bar.set_postfix(frames=frames[0], fps=f"{rate:.0f}")
        if bar.n >= bar.total:
            bar.close()

    return update


def _run_local(
    p: Preset, todo: list, partial: Path, workers: int, _sched: Any, done: Callable
) -> None:
    pd = p.to_dict()
    if workers == 1:
        for sh in todo:
            done(sh, run_shard(pd, sh[0], sh[1], sh[2], str(partial)))
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        th = _threads_per_worker(workers)
        futs = {pool.submit(run_shard, pd, sh[0], sh[1], sh[2], str(partial), th): sh
                for sh in todo}
        for f in as_completed(futs):
            done(futs[f], f.result())


def _run_dask(p: Preset, todo: list, partial: Path, workers: int, scheduler: str | None,
              done: Callable) -> None:
    from navdata.dataset._optional import require

    require("distributed", "--executor dask", extra="dist")
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        pd = p.to_dict()
        th = _threads_per_worker(len(client.scheduler_info().get("workers", {})) or workers)
        where = str(partial.resolve())
        tag = hashlib.sha256(where.encode()).hexdigest()[:12]  # distinct jobs, distinct keys
        futs = [client.submit(run_shard, pd, sh[0], sh[1], sh[2], where, th,
                              key=f"navdata-shard-{tag}-{sh[0]}", pure=False) for sh in todo]
        index = {f.key: sh for f, sh in zip(futs, todo, strict=True)}
        for f in as_completed(futs):
            done(index[f.key], f.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def _parts(
    partial: Path, shards: list[tuple[int, int, int]]
) -> Iterator[tuple[pa.Table, pa.Table]]:
    for s, _, _ in shards:
        fpath, epath = _shard_paths(partial, s)
        yield pq.read_table(fpath), pq.read_table(epath)


def _finalize(p: Preset, episodes: int, shards: list, partial: Path, final: Path,
              job: dict[str, Any]) -> None:
    from navdata import __version__
    from navdata.dataset.card import render_card
    from navdata.dataset.writer import write_dataset
    from navdata.worlds import GENERATOR_VERSIONS, SEED_SPLITS

    meta: dict[str, Any] = {
        "format": fmt.NAVDATA_FORMAT_VERSION,
        "navdata_version": __version__,
        "job": job,
        "preset": p.to_dict(),
        "dataset_version": p.version,
        "sim": p.sim.to_dict(),
        "driver": p.driver,
        "expert": _expert_config(p),
        "split": "train",
        "seed_split": {k: list(v) for k, v in SEED_SPLITS.items()},
        "world_generators": dict(GENERATOR_VERSIONS),
        "causes": {str(k): v for k, v in fmt.CAUSES.items()},
        "tasks": p.tasks(),
        "transitions": "s'_t is observation.* of frame t+1 in the same episode; after an "
        "episode's last frame it is the final/observation.* columns of meta/episodes",
    }

    def card(summary: dict[str, Any]) -> str:
        return render_card(meta, summary)

    write_dataset(final, _parts(partial, shards), scan_beams=p.sim.lidar.beams,
                  state_beams=p.sim.lidar.state_beams,
                  tasks=p.tasks(), navdata_meta=meta, render_card=card)


def _expert_config(p: Preset) -> dict[str, Any] | None:
    if p.driver != "expert":
        return None
    from navdata.experts.policy import ExpertConfig, ExpertPolicy

    # the resolved config: DWA limits taken from the SimConfig it drives
    resolved = ExpertPolicy(1, sim_config=p.sim, config=ExpertConfig(**p.expert)).config
    return dataclasses.asdict(resolved)
