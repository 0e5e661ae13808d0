"""Peer check, run inside .venv-lerobot: lerobot 0.4.4 loads a navdata dataset *by repo id*
from the Hub endpoint in HF_ENDPOINT (it resolves the revision through the ``v3.0`` tag) and
its values equal the local copy's (read with pyarrow).

    HF_ENDPOINT=http://127.0.0.1:PORT .venv-lerobot/bin/python lerobot_by_repo_id.py ORG/NAME DIR

Prints "lerobot by repo id ok: ..." or exits 1 with a one-line reason.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def main(repo_id: str, local: Path) -> None:
    import torch

    lib = torch.library.Library("torchvision", "DEF")  # CUDA torchvision wheel on CPU torch
    lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id)
    frames = pq.read_table(sorted(local.glob("data/*/*.parquet"))[0])
    if ds.num_frames != frames.num_rows:
        sys.exit(f"FAIL: lerobot has {ds.num_frames} frames, the local copy {frames.num_rows}")
    want = np.stack(frames.column("action").to_numpy(zero_copy_only=False))
    got = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    if not np.array_equal(got, want):
        sys.exit("FAIL: actions differ from the local copy")
    print(f"lerobot by repo id ok: {ds.num_episodes} episodes, {ds.num_frames} frames, "
          f"revision {ds.revision}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]))
