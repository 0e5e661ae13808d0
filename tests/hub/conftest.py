"""Fixtures for the Hub tests: a generated smoke dataset, an isolated Hugging Face home,
the loopback servers of `hubservers.py` (olah mirror, push stand-in)."""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hubservers  # noqa: E402

from navdata.dataset import generate  # noqa: E402

pytest.importorskip("huggingface_hub", reason="the hub extra is not installed")

FAKE_TOKEN = "hf_navdataFAKEtoken0123456789abcdefXYZ"
"""A token that must never appear in any output, file or log (tests grep for it)."""


def require_olah() -> None:
    if not hubservers.OLAH_CLI.exists():
        pytest.skip(f"olah is not installed ({hubservers.OLAH_CLI} missing): "
                    "pip install -e '.[dev]' installs it")


@pytest.fixture(scope="session")
def smoke_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished smoke-v1 dataset (6 episodes), generated in-process. Read-only."""
    out = tmp_path_factory.mktemp("hub-smoke") / "ds"
    generate("smoke-v1", 6, out, workers=1, progress=False)
    return out


@pytest.fixture()
def hf_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty Hugging Face home (cache, no login) with FAKE_TOKEN as HF_TOKEN."""
    import huggingface_hub.constants as c

    home = tmp_path / "hf-home"
    for var in ("HF_ENDPOINT", "HF_HUB_CACHE", "HF_HUB_OFFLINE", "HF_TOKEN_PATH"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HF_HOME", str(home))
    monkeypatch.setenv("HF_TOKEN", FAKE_TOKEN)
    monkeypatch.setattr(c, "HF_TOKEN_PATH", str(home / "token"))
    monkeypatch.setattr(c, "HF_STORED_TOKENS_PATH", str(home / "stored_tokens"))
    return home


@pytest.fixture(scope="session")
def mirrors(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The served repositories, shared by the session (each test uses its own repo ids)."""
    return tmp_path_factory.mktemp("mirrors")


@pytest.fixture(scope="session")
def olah_server(mirrors: Path, tmp_path_factory: pytest.TempPathFactory):
    """One real olah for the session, offline, serving `mirrors` (started on first use)."""
    require_olah()
    with hubservers.OlahServer(mirrors, tmp_path_factory.mktemp("olah")) as server:
        yield server


@pytest.fixture()
def olah(olah_server, monkeypatch: pytest.MonkeyPatch, hf_env: Path):
    """The session's olah with HF_ENDPOINT pointing at it."""
    monkeypatch.setenv("HF_ENDPOINT", olah_server.url)
    return olah_server


@pytest.fixture()
def repo_id(request: pytest.FixtureRequest) -> str:
    """A repo id of this test's own (the mirrors are shared)."""
    name = re.sub(r"[^A-Za-z0-9]+", "-", request.node.name).strip("-")[:80]
    return f"navdata/{name}"


@pytest.fixture()
def standin(mirrors: Path, hf_env: Path):
    """The push stand-in over `mirrors` (accepts FAKE_TOKEN only)."""
    with hubservers.HubStandIn(mirrors, FAKE_TOKEN) as server:
        yield server


@pytest.fixture()
def smoke_copy(smoke_dir: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(smoke_dir, dst)
    return dst
