"""Benchmark half that runs inside .venv-lerobot: write SRC's frames with lerobot 0.4.4's own
`LeRobotDataset.create / add_frame / save_episode / finalize` path into OUT.

    .venv-lerobot/bin/python benchmarks/_lerobot_write.py SRC OUT

Prints one JSON line {"frames": ..., "seconds": ..., "frames_per_s": ...}; the timed part is
create .. finalize (frames are converted to per-frame dicts before the clock starts).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

_lib = torch.library.Library("torchvision", "DEF")  # CUDA torchvision wheel on CPU torch
_lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
_lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402
from lerobot.datasets.utils import DEFAULT_FEATURES  # noqa: E402


def _column(t: pa.Table, k: str) -> np.ndarray:
    col = t.column(k).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return col.flatten().to_numpy().reshape(len(col), -1)
    return col.to_numpy(zero_copy_only=False).reshape(len(col), 1)


def main() -> None:
    src, out = Path(sys.argv[1]), Path(sys.argv[2])
    info = json.loads((src / "meta" / "info.json").read_text())
    features = {k: {**v, "shape": tuple(v["shape"])} for k, v in info["features"].items()}
    user = {k: v for k, v in features.items() if k not in DEFAULT_FEATURES}
    t = pa.concat_tables([pq.read_table(p) for p in sorted(src.glob("data/*/*.parquet"))])
    tasks = pq.read_table(src / "meta" / "tasks.parquet").to_pandas().index.tolist()
    cols = {k: _column(t, k) for k in user}
    ep = t.column("episode_index").to_numpy()
    task = t.column("task_index").to_numpy()
    frames = [{k: cols[k][i] for k in user} | {"task": tasks[task[i]]} for i in range(len(ep))]
    t0 = time.perf_counter()
    ds = LeRobotDataset.create("navdata/bench", fps=info["fps"], features=user, root=out,
                               use_videos=False, robot_type=info.get("robot_type"))
    for i, frame in enumerate(frames):
        ds.add_frame(frame)
        if i + 1 == len(ep) or ep[i + 1] != ep[i]:
            ds.save_episode()
    ds.finalize()
    dt = time.perf_counter() - t0
    print(json.dumps({"frames": len(ep), "seconds": dt, "frames_per_s": len(ep) / dt}))


if __name__ == "__main__":
    main()
