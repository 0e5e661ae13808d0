"""Peers read our datasets: lerobot 0.4.4 (+ torch DataLoader), Hugging Face `datasets`,
Rerun's LeRobotReader and pyarrow, all run in the separate .venv-lerobot environment and
compared value by value with a replay of the episodes in the simulator."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from navdata.dataset import load, validate
from navdata.dataset.replay import replay
from navdata.dataset.writer import write_dataset

REPO = Path(__file__).resolve().parents[2]
PEER_PY = REPO / ".venv-lerobot" / "bin" / "python"
CHECKER = Path(__file__).resolve().parent / "peers" / "check_lerobot.py"


def _peer_env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("VIRTUAL_ENV")}
    env.update(HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", HF_HOME=str(tmp / "hf"),
               RUST_LOG="error", TQDM_DISABLE="1")
    return env


def _require_env() -> None:
    if os.environ.get("NAVDATA_SKIP_PEERS") == "1":
        pytest.skip("NAVDATA_SKIP_PEERS=1")
    if not PEER_PY.exists():
        pytest.fail(f"{PEER_PY} is missing: run `make lerobot-env` (or set NAVDATA_SKIP_PEERS=1)")


def _multi_file_copy(src: Path, dst: Path) -> Path:
    """Rewrite the smoke dataset with at most 60 frames per data file (several files)."""
    ds = load(src)
    frames = ds.read_frames()
    eps = ds.episodes_table
    keep = ["episode_index", "length"] + [c for c in eps.column_names
                                         if c.startswith(("navdata/", "final/"))]
    part = eps.select(keep).append_column(
        "task_index", pa.array([ds.meta["tasks"].index(t[0]) for t in
                                eps.column("tasks").to_pylist()], pa.int64()))
    write_dataset(dst, [(frames, part)], scan_beams=ds.info.scan_beams, tasks=ds.meta["tasks"],
                  navdata_meta={k: v for k, v in ds.meta.items() if k not in ("files", "summary")},
                  max_frames_per_file=60)
    return dst


def test_lerobot_datasets_rerun_pyarrow_read_our_values(smoke_dir, tmp_path):
    _require_env()
    multi = _multi_file_copy(smoke_dir, tmp_path / "multi")
    assert len(list((multi / "data" / "chunk-000").glob("*.parquet"))) >= 3
    assert validate(multi) == []
    for root in (smoke_dir, multi):
        ds = load(root)
        expected = tmp_path / f"{root.name}-expected.npz"
        np.savez(expected, **replay(ds))
        proc = subprocess.run([str(PEER_PY), str(CHECKER), str(root), str(expected)],
                              capture_output=True, text=True, timeout=300,
                              env=_peer_env(tmp_path))
        out = proc.stdout
        assert proc.returncode == 0, f"peer check failed: {out[-2000:]}{proc.stderr[-2000:]}"
        for reader in ("lerobot LeRobotDataset + DataLoader ok",
                       "datasets load_dataset(parquet) ok", "rerun LeRobotReader ok",
                       "pyarrow ok", "lerobot dataset tools ok", "all peers ok"):
            assert reader in out
        assert f"{ds.total_frames} frames" in out


def test_missing_peer_env_fails_with_instructions(monkeypatch, tmp_path):
    monkeypatch.delenv("NAVDATA_SKIP_PEERS", raising=False)
    monkeypatch.setitem(globals(), "PEER_PY", tmp_path / "absent" / "python")
    with pytest.raises(pytest.fail.Exception, match="run `make lerobot-env`"):
        _require_env()
