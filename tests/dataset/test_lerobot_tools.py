"""lerobot's own tools work on a navdata dataset in the reader environment (.venv-lerobot).

`make lerobot-env` installs a torchvision operator shim there (a .pth file), so that
`from lerobot.datasets.lerobot_dataset import LeRobotDataset` and the `lerobot-dataset-viz`
script run with nothing typed by hand. These run the tools exactly as a user would.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PEER_BIN = REPO / ".venv-lerobot" / "bin"


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("VIRTUAL_ENV")}
    env.update(HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", HF_HOME=str(tmp / "hf"),
               RUST_LOG="error", TQDM_DISABLE="1")
    return env


@pytest.fixture()
def peer_bin() -> Path:
    if os.environ.get("NAVDATA_SKIP_PEERS") == "1":
        pytest.skip("NAVDATA_SKIP_PEERS=1")
    if not (PEER_BIN / "python").exists():
        pytest.fail(f"{PEER_BIN / 'python'} is missing: run `make lerobot-env`")
    return PEER_BIN


def test_plain_import_of_lerobot_dataset_works(peer_bin, smoke_dir, tmp_path):
    code = ("from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
            f"ds = LeRobotDataset('navdata/smoke', root={str(smoke_dir)!r})\n"
            "print(len(ds), ds.num_episodes)\n")
    out = subprocess.run([str(peer_bin / "python"), "-c", code], capture_output=True, text=True,
                         env=_env(tmp_path), cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    frames, episodes = map(int, out.stdout.split())
    assert episodes == 10 and frames > 0


def test_lerobot_dataset_viz_writes_a_recording(peer_bin, smoke_dir, tmp_path):
    out = subprocess.run(
        [str(peer_bin / "lerobot-dataset-viz"), "--repo-id", "navdata/smoke",
         "--root", str(smoke_dir), "--episode-index", "1", "--save", "1",
         "--output-dir", str(tmp_path / "viz"), "--num-workers", "0"],
        capture_output=True, text=True, env=_env(tmp_path), cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rrd = sorted((tmp_path / "viz").glob("*.rrd"))
    assert len(rrd) == 1 and rrd[0].stat().st_size > 10_000
