"""Integrity check of a dataset directory: `validate(root)` -> list of one-line problems.

Checks, in order: info.json against the format; navdata.json; every file of the
sha256 manifest present (and no stray data files); the episodes table (numbering,
contiguous index ranges, totals); then each data file: readable Parquet, the exact
Arrow schema, index / episode / frame continuity, no NaN/Inf, actions in [-1, 1]²,
``next.done == terminated | truncated`` and true exactly at each episode's last
frame; finally each file's sha256. Each problem is "<relative path>: <what>".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from navdata.dataset import format as fmt


def validate(root: str | Path) -> list[str]:
    """All problems found (empty list: the dataset is valid)."""
    root = Path(root)
    if not root.is_dir():
        return [f"{root}: not a directory"]
    try:
        info = fmt.Info.load(root)
        meta = fmt.read_json(root / fmt.NAVDATA_PATH, fmt.NAVDATA_PATH)
    except fmt.DatasetFormatError as e:
        return [str(e)]
    if not isinstance(meta, dict) or meta.get("format") != fmt.NAVDATA_FORMAT_VERSION:
        return [f"{fmt.NAVDATA_PATH}: not navdata metadata of format {fmt.NAVDATA_FORMAT_VERSION}"]
    manifest: dict[str, Any] = meta.get("files") or {}
    if not isinstance(manifest, dict) or not manifest:
        return [f"{fmt.NAVDATA_PATH}: no sha256 file manifest ('files')"]
    problems = [f"{rel}: missing file" for rel in manifest if not (root / rel).is_file()]
    for p in sorted(root.glob("data/*/*.parquet")):
        rel = p.relative_to(root).as_posix()
        if rel not in manifest:
            problems.append(f"{rel}: unexpected file (not in the {fmt.NAVDATA_PATH} manifest)")
    if problems:
        return problems
    try:
        from navdata.dataset.reader import read_episodes

        eps = read_episodes(root)
    except fmt.DatasetFormatError as e:
        return [str(e)]
    problems += _check_episodes(eps, info)
    if problems:
        return problems
    features = info.features
    schema = fmt.frame_schema(features)
    ep_file = list(zip(fmt.to_numpy(eps.column("data/chunk_index")).tolist(),
                       fmt.to_numpy(eps.column("data/file_index")).tolist(), strict=True))
    bad_files: set[str] = set()
    for c, f in dict.fromkeys(ep_file):
        rel = fmt.DATA_PATH.format(chunk_index=c, file_index=f)
        sel = np.array([x == (c, f) for x in ep_file])
        msg = _check_data_file(root / rel, schema, eps.filter(pa.array(sel)))
        if msg:
            problems.append(f"{rel}: {msg}")
            bad_files.add(rel)
    for rel, entry in manifest.items():
        if rel in bad_files:
            continue
        if fmt.sha256_file(root / rel) != entry.get("sha256"):
            problems.append(f"{rel}: sha256 mismatch (file modified or corrupt)")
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


def _check_data_file(path: Path, schema: pa.Schema, eps: pa.Table) -> str | None:
    """First problem of one data file, or None."""
    try:
        t = pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        return f"not a readable parquet file (truncated or corrupt: {str(e).splitlines()[0]})"
    for field in schema:
        if field.name not in t.column_names:
            return f"schema change: missing column {field.name!r}"
        got = t.schema.field(field.name).type
        if got != field.type:
            return f"schema change: column {field.name!r} has type {got}, expected {field.type}"
    extra = [n for n in t.column_names if n not in schema.names]
    if extra:
        return f"schema change: unexpected column {extra[0]!r}"
    cols = {k: fmt.to_numpy(t.column(k)) for k in schema.names}
    for k, v in cols.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            row = int(np.flatnonzero(~np.isfinite(v).reshape(len(v), -1).all(axis=1))[0])
            return f"column {k!r} has NaN/Inf at index {int(cols['index'][row])}"
    if (np.abs(cols["action"]) > 1.0).any():
        return "column 'action' has values outside [-1, 1]"
    return _check_continuity(cols, eps)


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
