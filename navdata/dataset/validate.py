"""Check a dataset directory: `validate(root)` -> list of one-line problems ([] = valid).

Stages, each run only if the previous ones found nothing (a later stage's findings
mean little on a dataset whose bytes are already damaged):

1. structure: no symlink or special file anywhere (reported before anything is read,
   never followed); info.json against the format; meta/navdata.json, its self-hash (it holds
   the simulator config that replay trusts) and its sha256 manifest, whose every entry
   must be a relative path inside the dataset reached through no symlink; every file of
   the manifest present, every file present in the manifest (unknown files are reported);
2. the episodes table (numbering, contiguous index ranges, totals) and its data files
   (each used and listed, none listed but unused);
3. bytes: each data file readable Parquet with the exact Arrow schema, index / episode /
   frame continuity, no NaN/Inf, actions in [-1, 1]², ``next.done == terminated |
   truncated`` and true exactly at each episode's last frame; each file's size and sha256;
4. meaning (`navdata.dataset.checks`): the cheap semantic checks of the frames, the
   episodes table and the metadata, stats.json recomputed;
5. with ``replay=True`` (`navdata.dataset.replay`): every episode re-simulated from its
   world spec, start, goal and actions and compared bit for bit.

Each problem is "<relative path>: <what>" (frame problems name episode, frame, field).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import checks
from navdata.dataset import format as fmt
from navdata.dataset.parallel import check_executor

LAYOUT = (fmt.README_PATH, fmt.INFO_PATH, fmt.STATS_PATH, fmt.TASKS_PATH)
"""Fixed files of the layout; besides these only data and episodes files are expected."""


def validate(
    root: str | Path,
    *,
    replay: bool = False,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = False,
    dask_log_level: str = "warning",
    links_within: str | Path | None = None,
) -> list[str]:
    """All problems found (empty list: the dataset is valid).

    Args:
        root: dataset directory.
        replay: also re-simulate every episode and compare it bit for bit (stage 5).
        workers, executor, scheduler, dask_log_level: where replay runs, as for
            `navdata.dataset.generate` (local processes or Dask).
        progress: a tqdm bar on stderr during replay.
        links_within: a directory that file symlinks of the dataset may point into (the
            Hugging Face cache folder of a pulled snapshot, whose files link to its
            blobs); every other symlink is refused. Default: no symlink accepted.

    Raises ValueError only for bad arguments (never for a bad dataset).
    """
    check_executor(executor, workers, scheduler)
    root = Path(root)
    if not root.is_dir():
        return [f"{root}: not a directory"]
    within = Path(links_within) if links_within is not None else None
    files, refused = fmt.walk_dataset(root, within)
    if refused:  # before anything is read: a link is never followed
        return [f"{rel}: symlink or special file in the dataset (refused, not followed)"
                for rel in refused]
    try:
        info = fmt.Info.load(root)
        meta = fmt.read_json(root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
    except fmt.DatasetFormatError as e:
        return [str(e)]
    problems = _check_meta(meta)
    if problems:
        return problems
    backend = fmt.dataset_backend(meta)
    if replay and meta.get("source") == "real":
        raise ValueError(f"{root} holds real recordings (source: real, imported from ROS bags): "
                         "replay does not apply, there is no simulated world to re-run "
                         "(validate it without --replay)")
    if replay and backend != "kinematic":
        raise ValueError(f"{root} was generated on the {backend} backend: bit-exact replay "
                         "holds only for the kinematic backend (validate it without --replay)")
    manifest: dict[str, Any] = meta["files"]
    problems = _check_tree(root, manifest, files, within)
    if problems:
        return problems
    try:
        from navdata.dataset.reader import read_episodes

        eps = read_episodes(root)
    except fmt.DatasetFormatError as e:
        return [str(e)]
    problems = _check_episodes(eps, info) or _check_used(eps, manifest)
    if problems:
        return problems
    problems, stats = _check_data_files(root, info, meta, eps, manifest)
    if problems:
        return problems
    problems = checks.check_metadata(root, info, meta, eps, stats)
    if problems or not replay:
        return problems
    from navdata.dataset.replay import verify

    return verify(root, workers=workers, executor=executor, scheduler=scheduler,
                  progress=progress, dask_log_level=dask_log_level)


def _check_meta(meta: Any) -> list[str]:
    if not isinstance(meta, dict) or meta.get("format") != fmt.NAVDATA_FORMAT_VERSION:
        return [f"{fmt.NAVDATA_PATH}: not navdata metadata of format {fmt.NAVDATA_FORMAT_VERSION}"]
    manifest = meta.get("files")
    if not isinstance(manifest, dict) or not manifest:
        return [f"{fmt.NAVDATA_PATH}: no sha256 file manifest ('files')"]
    for rel, entry in manifest.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("sha256"), str)
                and isinstance(entry.get("bytes"), int) and not isinstance(entry["bytes"], bool)):
            return [f"{fmt.NAVDATA_PATH}: manifest entry {rel!r} is not "
                    '{"sha256": <hex>, "bytes": <int>}']
    msg = fmt.check_meta_seal(meta)
    return [msg] if msg else []


def _check_tree(root: Path, manifest: dict[str, Any], files: list[str],
                within: Path | None) -> list[str]:
    """Manifest paths inside the dataset and present; no unknown file."""
    problems = []
    for rel in manifest:
        try:
            fmt.manifest_path(root, rel, within)
        except fmt.DatasetFormatError as e:
            problems.append(str(e))
    problems += [f"{rel}: unexpected file (not in the {fmt.NAVDATA_PATH} manifest)"
                 for rel in files if rel not in manifest and rel != fmt.NAVDATA_PATH]
    return problems


def _check_used(eps: pa.Table, manifest: dict[str, Any]) -> list[str]:
    """Every data file the episodes use is listed; every listed file is used."""
    used = {fmt.DATA_PATH.format(chunk_index=c, file_index=f) for c, f in zip(
        fmt.to_numpy(eps.column("data/chunk_index")).tolist(),
        fmt.to_numpy(eps.column("data/file_index")).tolist(), strict=True)}
    problems = [f"{rel}: used by the episodes table but not in the {fmt.NAVDATA_PATH} manifest"
                for rel in sorted(used - set(manifest))]
    for rel in manifest:
        if rel.startswith("data/") and rel not in used:
            problems.append(f"{rel}: listed in the manifest but used by no episode")
        elif not (rel in LAYOUT or rel.startswith(("data/", "meta/episodes/"))):
            problems.append(f"{rel}: listed in the manifest but not part of the dataset format")
    return problems


def _check_episodes(eps: pa.Table, info: fmt.Info) -> list[str]:
    name = fmt.EPISODES_PATH.format(chunk_index=0, file_index=0)
    want = fmt.episode_columns(info.features)
    missing = [k for k in want if k not in eps.column_names]
    if missing:
        return [f"{name}: missing column {missing[0]!r}"]
    idx = fmt.to_numpy(eps.column("episode_index"))
    lo = fmt.to_numpy(eps.column("dataset_from_index"))
    hi = fmt.to_numpy(eps.column("dataset_to_index"))
    length = fmt.to_numpy(eps.column("length"))
    if not np.array_equal(idx, np.arange(len(idx))):
        return [f"{name}: episode_index is not 0..{len(idx) - 1} in order"]
    if len(idx) != info.total_episodes:
        return [f"{name}: {len(idx)} episodes, info.json says {info.total_episodes}"]
    if len(idx) and (lo[0] != 0 or not np.array_equal(lo[1:], hi[:-1])):
        return [f"{name}: dataset_from_index/dataset_to_index ranges are not contiguous"]
    if not np.array_equal(hi - lo, length) or (length < 1).any():
        return [f"{name}: length differs from dataset_to_index - dataset_from_index"]
    total = int(hi[-1]) if len(hi) else 0
    if total != info.total_frames:
        return [f"{name}: episodes hold {total} frames, info.json says {info.total_frames}"]
    return []


def _check_data_files(root: Path, info: fmt.Info, meta: dict[str, Any], eps: pa.Table,
                      manifest: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    """Stages 3 and 4 in one pass over the data files (one file in memory at a time);
    returns stage 3's problems if there are any, else stage 4's, and the recomputed stats."""
    from navdata.dataset.writer import Moments

    ctx = _semantic_context(root, meta)
    schema = fmt.frame_schema(info.features)
    ep_file = list(zip(fmt.to_numpy(eps.column("data/chunk_index")).tolist(),
                       fmt.to_numpy(eps.column("data/file_index")).tolist(), strict=True))
    ep_cols = checks.episode_columns(eps)
    moments = {k: Moments() for k in info.features}
    damaged: list[str] = []
    meaning: list[str] = [ctx] if isinstance(ctx, str) else []
    for c, f in dict.fromkeys(ep_file):
        rel = fmt.DATA_PATH.format(chunk_index=c, file_index=f)
        sel = np.array([x == (c, f) for x in ep_file])
        cols, msg = _check_data_file(root / rel, schema, eps.filter(pa.array(sel)))
        msg = msg or _hash_problem(root, rel, manifest[rel])
        if msg:
            damaged.append(f"{rel}: {msg}")
            continue
        if damaged or isinstance(ctx, str):
            continue
        sim, tasks, families = ctx
        sub = {k: (v[sel] if isinstance(v, np.ndarray) else
                   [x for x, s in zip(v, sel, strict=True) if s]) for k, v in ep_cols.items()}
        msg = (checks.check_frames(cols, sub, sim, len(tasks),
                                   exact_motion=fmt.dataset_backend(meta) == "kinematic",
                                   measured=meta.get("source") == "real")
               or checks.check_episode_outcomes(cols, sub, tasks, families))
        if msg:
            meaning.append(f"{rel}: {msg}")
        for k in info.features:
            moments[k].add(cols[k])
    for rel, entry in manifest.items():
        if not rel.startswith("data/"):
            msg = _hash_problem(root, rel, entry)
            if msg:
                damaged.append(f"{rel}: {msg}")
    return (damaged or meaning), {k: m.to_dict() for k, m in moments.items()}


def _hash_problem(root: Path, rel: str, entry: dict[str, Any]) -> str | None:
    path = root / rel
    if path.stat().st_size != entry["bytes"] or fmt.sha256_file(path) != entry["sha256"]:
        return "sha256 mismatch (file modified or corrupt)"
    return None


def _semantic_context(root: Path, meta: dict[str, Any]) -> tuple[Any, list[str], Any] | str:
    """(SimConfig, task strings, preset families or None), or the problem."""
    from navdata.sim.config import SimConfig

    try:
        sim = SimConfig.from_dict(meta["sim"])
    except (KeyError, TypeError, ValueError) as e:
        return f"{fmt.NAVDATA_PATH}: no valid simulator config 'sim' ({e})"
    tasks = checks.read_tasks(root)
    if isinstance(tasks, str):
        return tasks
    if meta.get("tasks") is not None and tasks != meta["tasks"]:
        return f"{fmt.TASKS_PATH}: tasks differ from {fmt.NAVDATA_PATH}'s task list"
    return sim, tasks, _families(meta)


def _families(meta: dict[str, Any]) -> list[str] | None:
    fams = (meta.get("preset") or {}).get("families") if isinstance(meta.get("preset"),
                                                                     dict) else None
    return [str(f) for f in fams] if isinstance(fams, list) else None


def _check_data_file(
    path: Path, schema: pa.Schema, eps: pa.Table
) -> tuple[dict[str, np.ndarray], str | None]:
    """(columns, first byte-level problem of one data file or None)."""
    try:
        t = pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        return {}, f"not a readable parquet file (truncated or corrupt: {str(e).splitlines()[0]})"
    for field in schema:
        if field.name not in t.column_names:
            return {}, f"schema change: missing column {field.name!r}"
        got = t.schema.field(field.name).type
        if got != field.type:
            return {}, f"schema change: column {field.name!r} has type {got}, expected {field.type}"
    extra = [n for n in t.column_names if n not in schema.names]
    if extra:
        return {}, f"schema change: unexpected column {extra[0]!r}"
    cols = {k: fmt.to_numpy(t.column(k)) for k in schema.names}
    for k, v in cols.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            row = int(np.flatnonzero(~np.isfinite(v).reshape(len(v), -1).all(axis=1))[0])
            return cols, f"column {k!r} has NaN/Inf at index {int(cols['index'][row])}"
    if (np.abs(cols["action"]) > 1.0).any():
        return cols, "column 'action' has values outside [-1, 1]"
    return cols, _check_continuity(cols, eps)


def _check_continuity(cols: dict[str, np.ndarray], eps: pa.Table) -> str | None:
    lo = fmt.to_numpy(eps.column("dataset_from_index"))
    hi = fmt.to_numpy(eps.column("dataset_to_index"))
    ep_idx = fmt.to_numpy(eps.column("episode_index"))
    n = len(cols["index"])
    if n != int((hi - lo).sum()):
        return f"{n} rows, the episodes table expects {int((hi - lo).sum())}"
    if not np.array_equal(cols["index"], np.arange(lo[0], hi[-1])):
        return "index is not continuous"
    lengths = hi - lo
    if not np.array_equal(cols["episode_index"], np.repeat(ep_idx, lengths)):
        return "episode_index does not match the episodes table"
    starts = np.repeat(lo, lengths)
    if not np.array_equal(cols["frame_index"], cols["index"] - starts):
        return "frame_index is not 0..length-1 within each episode"
    done = cols["next.done"]
    if not np.array_equal(done, cols["next.terminated"] | cols["next.truncated"]):
        return "next.done differs from next.terminated | next.truncated"
    if (cols["next.terminated"] & cols["next.truncated"]).any():
        return "a frame is both terminated and truncated"
    last = np.zeros(n, bool)
    last[hi - lo[0] - 1] = True
    if not np.array_equal(done, last):
        row = int(np.flatnonzero(done != last)[0])
        return (f"episode {int(cols['episode_index'][row])} does not end where next.done says "
                f"(index {int(cols['index'][row])})")
    return None
