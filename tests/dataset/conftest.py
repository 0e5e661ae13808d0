"""Shared tiny datasets for the dataset tests (smoke-v1: scripted driver, 40-step episodes)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from navdata.dataset import generate

SMOKE_EPISODES = 10


@pytest.fixture(scope="session")
def smoke_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished smoke-v1 dataset (10 episodes, 3 shards), generated in-process. Read-only."""
    out = tmp_path_factory.mktemp("smoke") / "ds"
    generate("smoke-v1", SMOKE_EPISODES, out, workers=1, progress=False)
    return out


@pytest.fixture()
def smoke_copy(smoke_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the smoke dataset that a test may corrupt."""
    dst = tmp_path / "ds"
    shutil.copytree(smoke_dir, dst)
    return dst
