"""Peer check, run inside .venv-lerobot: read a navdata dataset with lerobot 0.4.4 (and a
torch DataLoader), Hugging Face `datasets`, Rerun's LeRobotReader and pyarrow, and compare
every value with EXPECTED.npz (what the simulator produced when the episodes were replayed).

    .venv-lerobot/bin/python tests/dataset/peers/check_lerobot.py DIR EXPECTED.npz

Prints one "ok" line per reader; exits 1 with a one-line reason on the first mismatch.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

# Columns compared: dataset feature -> key in EXPECTED.npz.
COMPARED = {
    "observation.state": "state",
    "observation.scan": "scan",
    "observation.pose": "pose",
    "action": "action",
    "next.reward": "reward",
    "next.reward.distance": "distance",
    "next.reward.collision": "collision",
    "next.reward.velocity": "velocity",
    "next.reward.arrive": "arrive",
    "next.done": "done",
    "next.terminated": "terminated",
    "next.truncated": "truncated",
    "next.cause": "cause",
    "episode_index": "episode_index",
    "frame_index": "frame_index",
}


def fail(msg: str) -> None:
    print(f"FAIL: {msg}", flush=True)
    sys.exit(1)


def compare(reader: str, got: dict[str, np.ndarray], exp: dict[str, np.ndarray]) -> None:
    for feat, key in COMPARED.items():
        if feat not in got:
            continue
        g = np.asarray(got[feat]).reshape(exp[key].shape)
        e = exp[key]
        if g.dtype == np.float32 and e.dtype == np.float64:
            e = e.astype(np.float32)  # torch.tensor / numpy formatters deliver float64 as float32
        if not np.array_equal(g.astype(e.dtype), e):
            bad = np.flatnonzero((g.astype(e.dtype) != e).reshape(len(g), -1).any(1))
            fail(f"{reader}: {feat} differs from the simulator at {bad.size} frames "
                 f"(first {bad[0]})")
    print(f"{reader} ok: {len(next(iter(got.values())))} frames, {len(got)} features", flush=True)


def check_lerobot(root: Path, exp: dict[str, np.ndarray], tasks: list[str]) -> None:
    import torch

    # torchvision's CUDA wheel imports beside CPU torch through the environment's shim
    # (scripts/lerobot_env/navdata_torchvision_shim.py, installed by scripts/lerobot_env.sh).
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("navdata/peer-check", root=root)
    n = len(exp["state"])
    if len(ds) != n or ds.num_episodes != int(exp["episode_index"].max()) + 1:
        fail(f"lerobot: {len(ds)} frames / {ds.num_episodes} episodes, expected {n}")
    if ds.fps != 2:
        fail(f"lerobot: fps {ds.fps}, expected 2")
    loader = torch.utils.data.DataLoader(ds, batch_size=64, shuffle=False, num_workers=0)
    cols: dict[str, list[np.ndarray]] = {}
    task_strings: list[str] = []
    for batch in loader:
        for k, v in batch.items():
            if k == "task":
                task_strings += list(v)
            elif k in COMPARED or k == "index":
                cols.setdefault(k, []).append(v.numpy())
    got = {k: np.concatenate(v) for k, v in cols.items()}
    if not np.array_equal(got["index"], np.arange(n)):
        fail("lerobot: index is not 0..N-1")
    want_tasks = [tasks[t] for t in exp["task_index"]]
    if task_strings != want_tasks:
        fail("lerobot: task strings differ")
    compare("lerobot LeRobotDataset + DataLoader", got, exp)


def check_lerobot_tools(root: Path, exp: dict[str, np.ndarray]) -> None:
    """lerobot's dataset tools (delete, split) work on the dataset: they read the
    per-episode stats columns and write a loadable dataset with the frames we expect."""
    import tempfile

    from lerobot.datasets.dataset_tools import delete_episodes, split_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("navdata/peer-check", root=root)
    n_ep = ds.num_episodes
    keep = exp["episode_index"] != 0
    with tempfile.TemporaryDirectory() as tmp:
        out = delete_episodes(ds, [0], output_dir=Path(tmp) / "del", repo_id="navdata/del")
        if out.num_episodes != n_ep - 1 or len(out) != int(keep.sum()):
            fail(f"lerobot delete_episodes: {out.num_episodes} episodes, {len(out)} frames")
        got = np.stack([out[i]["observation.state"].numpy() for i in range(len(out))])
        if not np.array_equal(got, exp["state"][keep]):
            fail("lerobot delete_episodes: states differ")
        if out.meta.stats is None or "action" not in out.meta.stats:
            fail("lerobot delete_episodes: no aggregated stats")
        parts = split_dataset(ds, splits={"a": 0.5, "b": 0.5}, output_dir=Path(tmp) / "split")
        if sum(p.num_episodes for p in parts.values()) != n_ep:
            fail("lerobot split_dataset: episodes lost")
    print("lerobot dataset tools ok", flush=True)


def check_datasets(root: Path, exp: dict[str, np.ndarray]) -> None:
    from datasets import load_dataset

    files = sorted(str(p) for p in root.glob("data/*/*.parquet"))
    ds = load_dataset("parquet", data_files=files, split="train").with_format("arrow")
    table = ds[:]  # a pyarrow Table: exact dtypes (the numpy formatter casts to float32)
    got = {}
    for k in COMPARED:
        col = table.column(k).combine_chunks()
        if hasattr(col, "flatten") and col.type.num_fields == 1:
            got[k] = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), -1)
        else:
            got[k] = col.to_numpy(zero_copy_only=False)
    compare("datasets load_dataset(parquet)", got, exp)


def check_rerun(root: Path, exp: dict[str, np.ndarray]) -> None:
    from rerun.experimental import LeRobotReader

    reader = LeRobotReader(root)
    n_ep = int(exp["episode_index"].max()) + 1
    if reader.version != "v3" or reader.episodes() != list(range(n_ep)):
        fail(f"rerun: version {reader.version}, episodes {reader.episodes()[:5]}…")
    cols: dict[str, list[np.ndarray]] = {}
    for ep in range(n_ep):
        length = int((exp["episode_index"] == ep).sum())
        for chunk in reader.stream(ep, video_mode="skip"):
            name = str(chunk.entity_path).lstrip("/")
            if name not in COMPARED or chunk.num_rows != length:
                continue  # static (1-row) chunks and features Rerun does not load
            rb = chunk.to_record_batch()
            col = rb.column(rb.num_columns - 1)
            frame = rb.column("frame_index").to_numpy()
            vals = np.stack([np.asarray(x, dtype=np.float64) for x in col.to_pylist()])
            cols.setdefault(name, []).append(vals[np.argsort(frame)])
    got = {k: np.concatenate(v) for k, v in cols.items()}
    for k in ("observation.state", "action", "next.reward", "next.cause"):
        if k not in got:
            fail(f"rerun: feature {k} not read")
    compare("rerun LeRobotReader", got, exp)


def check_pyarrow(root: Path, exp: dict[str, np.ndarray]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pa.concat_tables([pq.read_table(p) for p in sorted(root.glob("data/*/*.parquet"))])
    got = {}
    for k in COMPARED:
        col = t.column(k).combine_chunks()
        if pa.types.is_fixed_size_list(col.type):
            got[k] = col.flatten().to_numpy().reshape(len(col), -1)
        else:
            got[k] = col.to_numpy(zero_copy_only=False)
    compare("pyarrow", got, exp)


def main() -> None:
    root, expected = Path(sys.argv[1]), Path(sys.argv[2])
    exp = dict(np.load(expected))
    import pyarrow.parquet as pq

    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pandas().index.tolist()
    check_pyarrow(root, exp)
    check_datasets(root, exp)
    check_rerun(root, exp)
    check_lerobot(root, exp, tasks)
    check_lerobot_tools(root, exp)
    print("all peers ok", flush=True)


if __name__ == "__main__":
    main()
