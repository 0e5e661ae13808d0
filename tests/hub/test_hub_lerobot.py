"""lerobot (in the .venv-lerobot peer environment) loads a pushed dataset by repo id from
the olah mirror, through the v3.0 tag that `navdata push` moves."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from conftest import require_olah

from navdata.hub import push_dataset

REPO_ROOT = Path(__file__).resolve().parents[2]
PEER_PY = REPO_ROOT / ".venv-lerobot" / "bin" / "python"
CHECKER = Path(__file__).resolve().parent / "peers" / "lerobot_by_repo_id.py"


def test_lerobot_loads_pushed_dataset_by_repo_id(smoke_dir, mirrors, standin, hf_env,
                                                 tmp_path, monkeypatch, request, repo_id):
    if os.environ.get("NAVDATA_SKIP_PEERS") == "1":
        pytest.skip("NAVDATA_SKIP_PEERS=1")
    if not PEER_PY.exists():
        pytest.fail(f"{PEER_PY} is missing: run `make lerobot-env` (or set NAVDATA_SKIP_PEERS=1)")
    require_olah()
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    res = push_dataset(smoke_dir, repo_id)
    olah = request.getfixturevalue("olah")
    env = {k: v for k, v in os.environ.items() if not k.startswith("VIRTUAL_ENV")}
    env.update(HF_ENDPOINT=olah.url, HF_HOME=str(tmp_path / "peer-hf"), TQDM_DISABLE="1",
               HF_HUB_DISABLE_PROGRESS_BARS="1")
    env.pop("HF_TOKEN", None)
    proc = subprocess.run([str(PEER_PY), str(CHECKER), repo_id, str(smoke_dir)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "lerobot by repo id ok: 6 episodes" in proc.stdout and "revision v3.0" in proc.stdout
    assert res.moved_codebase_tag
