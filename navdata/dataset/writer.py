"""Bulk LeRobot v3 writer: complete episodes in, a finished dataset directory out.

`write_dataset` consumes parts (a frames table and an episodes table each, holding
whole episodes in episode order), assigns the global frame `index`, packs episodes
into data files of at most `DATA_FILES_SIZE_IN_MB` (never splitting an episode),
computes stats in one streaming pass (Chan's parallel mean/variance merge) and
writes the metadata, the card and finally ``meta/navdata.json`` with the sha256 of
every other file. Output bytes depend only on the input tables.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pyarrow as pa

from navdata.dataset import format as fmt

log = logging.getLogger(__name__)


@dataclass
class Moments:
    """Running per-component count / mean / M2 / min / max of one feature."""

    count: int = 0
    mean: np.ndarray | None = None
    m2: np.ndarray | None = None
    vmin: np.ndarray | None = None
    vmax: np.ndarray | None = None

    def add(self, x: np.ndarray) -> None:
        x = np.ascontiguousarray(x).reshape(len(x), -1)
        if x.dtype == np.bool_:
            x = x.view(np.uint8)
        n = x.shape[0]
        if n == 0:
            return
        mean_b, m2_b, lo, hi = _block_moments(x)
        if self.count == 0:
            self.count, self.mean, self.m2, self.vmin, self.vmax = n, mean_b, m2_b, lo, hi
            return
        tot = self.count + n
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n / tot)
        self.m2 = self.m2 + m2_b + delta**2 * (self.count * n / tot)
        self.vmin = np.minimum(self.vmin, lo)
        self.vmax = np.maximum(self.vmax, hi)
        self.count = tot

    def to_dict(self) -> dict[str, list[float] | list[int]]:
        if self.count == 0:
            return {"count": [0]}
        std = np.sqrt(self.m2 / self.count)
        return {
            "min": self.vmin.tolist(),
            "max": self.vmax.tolist(),
            "mean": self.mean.tolist(),
            "std": std.tolist(),
            "count": [self.count],
        }


@numba.njit(cache=True)
def _block_moments(x):
    """Two-pass mean and M2 (sum of squared deviations), min, max per column, in float64,
    without (N, D) temporaries. x (N, D) numeric, N >= 1."""
    n, d = x.shape
    mean = np.zeros(d)
    lo = np.empty(d)
    hi = np.empty(d)
    for j in range(d):
        lo[j] = hi[j] = x[0, j]
    for i in range(n):
        for j in range(d):
            v = float(x[i, j])
            mean[j] += v
            lo[j] = min(lo[j], v)
            hi[j] = max(hi[j], v)
    mean /= n
    m2 = np.zeros(d)
    for i in range(n):
        for j in range(d):
            dv = float(x[i, j]) - mean[j]
            m2[j] += dv * dv
    return mean, m2, lo, hi


@numba.njit(cache=True)
def _segment_moments(x, starts, lengths):
    """Per-segment min, max, mean, population std per column (E, D) float64, two-pass.
    x (N, D) numeric; segment e is rows starts[e] .. starts[e] + lengths[e] (>= 1 row)."""
    e_n, d = starts.shape[0], x.shape[1]
    lo = np.empty((e_n, d))
    hi = np.empty((e_n, d))
    mean = np.zeros((e_n, d))
    std = np.zeros((e_n, d))
    for e in range(e_n):
        a, n = starts[e], lengths[e]
        for j in range(d):
            lo[e, j] = hi[e, j] = float(x[a, j])
        for i in range(a, a + n):
            for j in range(d):
                v = float(x[i, j])
                mean[e, j] += v
                lo[e, j] = min(lo[e, j], v)
                hi[e, j] = max(hi[e, j], v)
        for j in range(d):
            mean[e, j] /= n
        for i in range(a, a + n):
            for j in range(d):
                dv = float(x[i, j]) - mean[e, j]
                std[e, j] += dv * dv
        for j in range(d):
            std[e, j] = np.sqrt(std[e, j] / n)
    return lo, hi, mean, std


def _with_episode_stats(episodes: pa.Table, frames: pa.Table, starts: np.ndarray,
                        lengths: np.ndarray, features: Mapping[str, fmt.Feature]) -> pa.Table:
    """`episodes` plus the lerobot ``stats/<feature>/{min,max,mean,std,count}`` columns
    computed from each episode's frames (`fmt.episode_stats_columns`)."""
    count = pa.array([[int(n)] for n in lengths], pa.list_(pa.int64()))
    if len(lengths) and lengths.min() < 1:
        raise fmt.DatasetFormatError("episode of length 0")
    for key in features:
        x = np.ascontiguousarray(fmt.to_numpy(frames.column(key)))
        x = x.reshape(len(x), -1)
        if x.dtype == np.bool_:
            x = x.view(np.uint8)
        stats = _segment_moments(x, starts.astype(np.int64), lengths.astype(np.int64))
        for name, vals in zip(fmt.EPISODE_STATS[:4], stats, strict=True):
            arr = pa.FixedSizeListArray.from_arrays(pa.array(vals.reshape(-1)), vals.shape[1])
            episodes = episodes.append_column(f"stats/{key}/{name}",
                                              arr.cast(pa.list_(pa.float64())))
        episodes = episodes.append_column(f"stats/{key}/count", count)
    return episodes


@dataclass
class _FileBuffer:
    frames: list[pa.Table] = field(default_factory=list)
    n_frames: int = 0


def frames_per_file(features: Mapping[str, fmt.Feature]) -> int:
    """Most frames in one data file: the uncompressed size budget / bytes per frame."""
    per_frame = sum(np.dtype(f.dtype).itemsize * int(np.prod(f.shape)) for f in features.values())
    return max(1, fmt.DATA_FILES_SIZE_IN_MB * 1_000_000 // per_frame)


def write_dataset(
    root: str | Path,
    parts: Iterable[tuple[pa.Table, pa.Table]],
    *,
    scan_beams: int,
    state_beams: int = fmt.LidarConfig.state_beams,
    tasks: list[str],
    navdata_meta: dict[str, Any],
    render_card: Callable[[dict[str, Any]], str] | None = None,
    max_frames_per_file: int | None = None,
    fps: int = fmt.FPS,
) -> fmt.Info:
    """Write a whole dataset into `root` (created; must not exist or be empty).

    Args:
        root: output directory.
        parts: (frames, episodes) table pairs in episode order. frames has every
            `fmt.frame_features` column (its `index` is overwritten); episodes has
            `episode_index`, `length`, the `navdata/*` and `final/*` columns.
        scan_beams: beams B of the full scan.
        state_beams: range sectors K of the state (`LidarConfig.state_beams`).
        tasks: task strings; frame `task_index` indexes this list.
        navdata_meta: JSON-able navdata metadata; `files` (sha256s) is added.
        render_card: summary dict -> README.md text, or None for no card.
        max_frames_per_file: override of the size-derived file budget [frames] (tests).
        fps: frames per second, 1 / the control period (`fmt.fps_of`; the simulator's 2).
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    features = fmt.frame_features(scan_beams, state_beams)
    schema = fmt.frame_schema(features)
    max_frames = max_frames_per_file or frames_per_file(features)
    moments = {k: Moments() for k in features}
    buf = _FileBuffer()
    file_no = 0
    total = 0
    ep_tables: list[pa.Table] = []
    ep_files: list[np.ndarray] = []

    def flush() -> None:
        nonlocal file_no
        if not buf.frames:
            return
        table = pa.concat_tables(buf.frames)
        chunk, fidx = divmod(file_no, fmt.CHUNKS_SIZE)
        fmt.write_parquet(root / fmt.DATA_PATH.format(chunk_index=chunk, file_index=fidx), table)
        for k in features:
            moments[k].add(fmt.to_numpy(table.column(k)))
        buf.frames.clear()
        buf.n_frames = 0
        file_no += 1

    for frames, episodes in parts:
        if frames.schema.names != schema.names:
            raise fmt.DatasetFormatError(
                f"part has columns {frames.schema.names[:4]}…, not the format's"
            )
        lengths = fmt.to_numpy(episodes.column("length")).astype(np.int64)
        if int(lengths.sum()) != frames.num_rows:
            raise fmt.DatasetFormatError("part episode lengths do not add up to its frames")
        frames = frames.set_column(
            schema.get_field_index("index"), schema.field("index"),
            pa.array(np.arange(total, total + frames.num_rows, dtype=np.int64)),
        ).cast(schema)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        files = np.empty(len(lengths), dtype=np.int64)
        for e, (s, n) in enumerate(zip(starts, lengths, strict=True)):
            if buf.n_frames and buf.n_frames + n > max_frames:
                flush()
            buf.frames.append(frames.slice(int(s), int(n)))
            buf.n_frames += int(n)
            files[e] = file_no
        ep_tables.append(_with_episode_stats(episodes, frames, starts, lengths, features))
        ep_files.append(files)
        total += frames.num_rows
    flush()

    episodes_all = _episodes_table(ep_tables, ep_files, features, tasks)
    info = _write_meta(root, episodes_all, features, tasks, total, moments, navdata_meta,
                       render_card, fps)
    log.info("wrote %d episodes, %d frames in %d data files to %s", info.total_episodes, total,
             file_no, root)
    return info


def _write_meta(
    root: Path,
    episodes_all: pa.Table,
    features: Mapping[str, fmt.Feature],
    tasks: list[str],
    total: int,
    moments: dict[str, Moments],
    navdata_meta: dict[str, Any],
    render_card: Callable[[dict[str, Any]], str] | None,
    fps: int = fmt.FPS,
) -> fmt.Info:
    """Episodes, tasks, stats, info, card, then navdata.json (with every file's sha256)."""
    fmt.write_parquet(root / fmt.EPISODES_PATH.format(chunk_index=0, file_index=0), episodes_all)
    fmt.write_parquet(root / fmt.TASKS_PATH, fmt.tasks_table(tasks))
    fmt.write_json(root / fmt.STATS_PATH, {k: m.to_dict() for k, m in moments.items()})
    n_eps = episodes_all.num_rows
    info = fmt.Info(
        features=dict(features),
        total_episodes=n_eps,
        total_frames=total,
        total_tasks=len(tasks),
        fps=fps,
        splits={"train": f"0:{n_eps}"},
    )
    fmt.write_json(root / fmt.INFO_PATH, info.to_dict())
    summary = summarize(episodes_all, total)
    if render_card is not None:
        fmt.atomic_write_bytes(root / fmt.README_PATH, render_card(summary).encode())
    meta = dict(navdata_meta)
    meta["summary"] = summary
    meta["worlds"] = world_specs(episodes_all)
    meta["files"] = fmt.file_manifest(root)
    fmt.write_json(root / fmt.NAVDATA_PATH, fmt.seal_meta(meta))
    return info


def _episodes_table(
    ep_tables: list[pa.Table],
    ep_files: list[np.ndarray],
    features: Mapping[str, fmt.Feature],
    tasks: list[str],
) -> pa.Table:
    cols = fmt.episode_columns(features)
    if not ep_tables:
        return pa.schema([pa.field(k, t) for k, t in cols.items()]).empty_table()
    eps = pa.concat_tables(ep_tables)
    files = np.concatenate(ep_files)
    lengths = fmt.to_numpy(eps.column("length")).astype(np.int64)
    ends = np.cumsum(lengths)
    ep_index = fmt.to_numpy(eps.column("episode_index")).astype(np.int64)
    if not np.array_equal(ep_index, np.arange(len(ep_index))):
        raise fmt.DatasetFormatError("episodes are not numbered 0..N-1 in order")
    family_task = fmt.to_numpy(eps.column("task_index")).astype(np.int64)
    arrays: dict[str, pa.Array] = {
        "episode_index": pa.array(ep_index),
        "tasks": pa.array([[tasks[i]] for i in family_task], pa.list_(pa.string())),
        "length": pa.array(lengths),
        "dataset_from_index": pa.array(ends - lengths),
        "dataset_to_index": pa.array(ends),
        "data/chunk_index": pa.array(files // fmt.CHUNKS_SIZE),
        "data/file_index": pa.array(files % fmt.CHUNKS_SIZE),
        "meta/episodes/chunk_index": pa.array(np.zeros(len(lengths), np.int64)),
        "meta/episodes/file_index": pa.array(np.zeros(len(lengths), np.int64)),
    }
    for k in cols:
        if k not in arrays:
            arrays[k] = eps.column(k).combine_chunks()
    schema = pa.schema([pa.field(k, t, nullable=False) for k, t in cols.items()])
    return pa.Table.from_arrays([arrays[k] for k in cols], schema=schema)


def summarize(episodes: pa.Table, total_frames: int) -> dict[str, Any]:
    """Facts for the card and `navdata info`: counts, families, success rate, returns."""
    n = episodes.num_rows
    if n == 0:
        return {"episodes": 0, "frames": 0, "families": {}, "success_rate": 0.0}
    fam = episodes.column("navdata/family").to_pylist()
    ret = fmt.to_numpy(episodes.column("navdata/return")).astype(np.float64)
    succ = fmt.to_numpy(episodes.column("navdata/success")).astype(bool)
    cause = fmt.to_numpy(episodes.column("navdata/cause")).astype(np.int64)
    families = {f: fam.count(f) for f in sorted(set(fam))}
    return {
        "episodes": n,
        "frames": int(total_frames),
        "families": families,
        "success_rate": float(succ.mean()),
        "causes": {fmt.CAUSES[c]: int((cause == c).sum()) for c in sorted(fmt.CAUSES)},
        "return": {
            "mean": float(ret.mean()),
            "std": float(ret.std()),
            "min": float(ret.min()),
            "max": float(ret.max()),
        },
        "episode_length": {
            "mean": float(total_frames / n),
            "min": int(fmt.to_numpy(episodes.column("length")).min()),
            "max": int(fmt.to_numpy(episodes.column("length")).max()),
        },
    }


def world_specs(episodes: pa.Table) -> list[dict[str, Any]]:
    """The distinct worlds of the dataset in first-use order, with the episodes using each."""
    if episodes.num_rows == 0:
        return []
    cols = {k: episodes.column(f"navdata/{k}").to_pylist()
            for k in ("family", "world_seed", "world_generator_version", "world_hash")}
    specs: dict[tuple[str, int], dict[str, Any]] = {}
    for i, key in enumerate(zip(cols["family"], cols["world_seed"], strict=True)):
        if key not in specs:
            specs[key] = {"family": key[0], "seed": key[1],
                          "generator_version": cols["world_generator_version"][i],
                          "content_hash": cols["world_hash"][i], "episodes": []}
        specs[key]["episodes"].append(i)
    return list(specs.values())
