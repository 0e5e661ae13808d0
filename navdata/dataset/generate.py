"""Generate a dataset from a preset: fixed shards, local processes or Dask, resumable, atomic.

    generate("corridor-expert-v1", episodes=1000, out="out/corridor", workers=2)

Episodes are cut into fixed shards by index (`shard_size`, independent of the
worker count). Each shard runs as one batch (`rollout.run_episodes`) in a worker —
in-process (workers = 1), a spawned `ProcessPoolExecutor` whose workers die with the
parent, or a task on a Dask cluster (`navdata.dataset.parallel`) — and writes two
part files into ``OUT.partial/shards/`` atomically (temp + rename; the episodes part
is written last and marks the shard done). A rerun of the same job skips finished
shards whose part files are intact and regenerates damaged ones (truncated or
unreadable Parquet), so a run killed at any moment (even SIGKILL) resumes.
Finalisation writes the dataset into ``OUT.partial/final`` and renames it to OUT in
one step: a reader never sees a half-written dataset. The bytes depend
only on (preset, episodes, shard_size), not on executor or workers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt
from navdata.dataset.parallel import check_executor, map_tasks
from navdata.dataset.presets import Preset, get_preset

log = logging.getLogger(__name__)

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


def run_shard(preset_dict: dict[str, Any], shard: int, start: int, stop: int,
              partial: str) -> int:
    """Worker task: simulate episodes [start, stop) and write the shard's part files.

    Returns the number of frames. Top-level so spawn/Dask workers can import it.
    """
    from navdata.dataset.rollout import run_episodes

    preset = preset_from_dict(preset_dict)
    frames, episodes = run_episodes(preset, range(start, stop))
    fpath, epath = _shard_paths(Path(partial), shard)
    fmt.write_parquet(fpath, frames)
    fmt.write_parquet(epath, episodes)  # last: its presence marks the shard done
    return frames.num_rows


def shard_problem(partial: Path, shard: tuple[int, int, int]) -> str | None:
    """Why a finished-looking shard cannot be used (None if it can): both part files
    must be readable Parquet (footer intact) holding the shard's episodes and frames."""
    s, a, b = shard
    fpath, epath = _shard_paths(partial, s)
    try:
        if not fpath.is_file():
            return "frames part missing"
        lengths = pq.read_table(epath, columns=["episode_index", "length"])
        n_frames = pq.read_metadata(fpath).num_rows
    except (pa.ArrowException, OSError) as e:
        return f"unreadable ({str(e).splitlines()[0] if str(e) else type(e).__name__})"
    if lengths.column("episode_index").to_pylist() != list(range(a, b)):
        return f"holds other episodes than [{a}, {b})"
    if sum(lengths.column("length").to_pylist()) != n_frames:
        return "frames part does not hold the episodes' frames"
    return None


def _todo(partial: Path, shards: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """Shards to (re)run: not done, or done but damaged (those part files are removed)."""
    todo = []
    for sh in shards:
        fpath, epath = _shard_paths(partial, sh[0])
        if epath.exists():
            why = shard_problem(partial, sh)
            if why is None:
                continue
            log.warning("shard %d in %s is damaged (%s): regenerating it", sh[0], partial, why)
            epath.unlink()
            fpath.unlink(missing_ok=True)
        todo.append(sh)
    return todo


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
    dask_log_level: str = "warning",
) -> Path:
    """Generate (or finish generating) a dataset into `out`; returns the path.

    `dask_log_level` is the level of Dask's own logging with ``executor="dask"``
    ("warning" hides its INFO lines; "info" or "debug" shows them).
    """
    p = get_preset(preset) if isinstance(preset, str) else preset
    if shard_size is not None:
        if shard_size < 1:
            raise ValueError(f"--shard-size must be >= 1, got {shard_size}")
        p = dataclasses.replace(p, shard_size=int(shard_size))
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    check_executor(executor, workers, scheduler)
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    job = _job(p, int(episodes))
    if _check_out(out, partial, job):
        log.info("%s is already complete", out)
        return out
    _prepare_partial(partial, job)
    shards = [(s, a, min(a + p.shard_size, episodes))
              for s, a in enumerate(range(0, episodes, p.shard_size))]
    todo = _todo(partial, shards)
    log.info("%s: %d shards, %d to run (%s, %d workers)", p.name, len(shards), len(todo),
             executor, workers)
    if todo:
        pd, where = p.to_dict(), str(partial.resolve())
        tag = hashlib.sha256(where.encode()).hexdigest()[:12]  # distinct jobs, distinct keys
        update = _progress(episodes, shards, todo, progress)
        map_tasks(run_shard, [(pd, s, a, b, where) for s, a, b in todo],
                  lambda i, n: update(todo[i], n), executor=executor, workers=workers,
                  scheduler=scheduler, keys=[f"navdata-shard-{tag}-{s}" for s, _, _ in todo],
                  dask_log_level=dask_log_level)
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
    if p.backend != "kinematic":  # kinematic datasets keep the metadata of before backends
        meta["backend"] = p.backend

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
