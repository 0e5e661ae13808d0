"""Push through the real huggingface_hub client against a local stand-in for the Hub's
write API (`hubservers.HubStandIn`), then serve the pushed repo with olah and pull it."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path

import hubservers
import pytest
from conftest import FAKE_TOKEN, require_olah

from navdata.cli import main
from navdata.dataset import format as fmt
from navdata.dataset import validate
from navdata.hub import HubError, card_header, check_dataset_card, pull_dataset, push_dataset


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.startswith(".")}


def _tags(repo: Path) -> dict[str, str]:
    out = hubservers.git(repo, "for-each-ref", "refs/tags",
                         "--format=%(refname:short) %(objectname)")
    return dict(line.split() for line in out.splitlines())


def _no_token_anywhere(*roots: Path, texts: tuple[str, ...] = ()) -> None:
    for text in texts:
        assert FAKE_TOKEN not in text
    for root in roots:
        for p in root.rglob("*"):
            if p.is_file() and not p.is_symlink():
                assert FAKE_TOKEN.encode() not in p.read_bytes(), p


def _variant(src: Path, dst: Path, note: str) -> Path:
    """A valid dataset with other content: navdata.json carries a note (not in its manifest)."""
    shutil.copytree(src, dst)
    meta = json.loads((dst / fmt.NAVDATA_PATH).read_text())
    meta["note"] = note
    (dst / fmt.NAVDATA_PATH).write_text(fmt.canonical_json(fmt.seal_meta(meta)))
    assert validate(dst) == []
    return dst


def test_push_then_serve_then_pull_is_byte_identical(smoke_dir, mirrors, standin, hf_env,
                                                     tmp_path, monkeypatch, capsys, caplog,
                                                     request, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    caplog.set_level(logging.DEBUG)  # every log line of navdata and huggingface_hub
    assert main(["-v", "push", str(smoke_dir), repo_id]) == 0
    out = capsys.readouterr()
    assert "tagged v1.0.0, v3.0" in out.out
    repo = mirrors / "datasets" / repo_id
    tags = _tags(repo)
    head = hubservers.git(repo, "rev-parse", "main")
    assert tags == {"v1.0.0": head, "v3.0": head}
    commit = standin.commits[-1]
    assert sorted(commit["added"]) == sorted(_files(smoke_dir)) and commit["deleted"] == []
    assert commit["summary"] == "navdata smoke-v1 v1.0.0"
    [created] = standin.created
    assert (created["organization"], created["name"], created["type"]) == (
        *repo_id.split("/"), "dataset")
    assert created.get("visibility") in (None, "public")
    card = hubservers.git(repo, "show", "main:README.md")
    check_dataset_card(card + "\n")
    meta = card_header(card + "\n")
    assert meta["license"] == "apache-2.0" and "robotics" in meta["task_categories"]
    assert {"LeRobot", "navdata"} <= set(meta["tags"])
    assert meta["configs"][0]["data_files"] == "data/*/*.parquet"
    # the token went to the server (from HF_TOKEN), and nowhere else
    assert f"Bearer {FAKE_TOKEN}" in standin.auth_headers
    _no_token_anywhere(mirrors, smoke_dir, texts=(out.out, out.err, caplog.text))

    # the same version again: identical content, nothing uploaded
    n = len(standin.commits)
    assert main(["push", str(smoke_dir), repo_id, "--version", "1.0.0"]) == 0
    assert "already published" in capsys.readouterr().out and len(standin.commits) == n

    # serve what was pushed with the real olah; pull it back: byte-identical and valid
    require_olah()
    olah = request.getfixturevalue("olah")  # HF_ENDPOINT -> the session's olah
    root = pull_dataset(repo_id, version="1.0.0", to=tmp_path / "pulled")
    assert _files(root) == _files(smoke_dir) and validate(root) == []
    assert _files(pull_dataset(repo_id, revision="v3.0")) == _files(smoke_dir)
    assert olah.url in os.environ["HF_ENDPOINT"]
    _no_token_anywhere(tmp_path, texts=(caplog.text,))


def test_version_tags_are_never_overwritten(smoke_dir, mirrors, standin, hf_env, tmp_path,
                                            monkeypatch, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    v1 = push_dataset(smoke_dir, repo_id)
    other = _variant(smoke_dir, tmp_path / "other", "second release")
    n = len(standin.commits)
    with pytest.raises(HubError, match="tag v1.0.0 already exists with different content"):
        push_dataset(other, repo_id, version="1.0.0")
    assert len(standin.commits) == n
    repo = mirrors / "datasets" / repo_id
    assert _tags(repo)["v1.0.0"] == v1.commit

    v11 = push_dataset(other, repo_id, version="1.1.0")
    assert v11.moved_codebase_tag and _tags(repo) == {"v1.0.0": v1.commit, "v1.1.0": v11.commit,
                                                      "v3.0": v11.commit}
    private = push_dataset(smoke_dir, repo_id + "-private", private=True)
    assert private.tag == "v1.0.0" and standin.created[-1]["visibility"] == "private"
    # a patch of the older line does not pull lerobot's v3.0 back to it
    patch = push_dataset(_variant(smoke_dir, tmp_path / "patch", "patch"), repo_id, version="1.0.1")
    assert not patch.moved_codebase_tag and _tags(repo)["v3.0"] == v11.commit
    assert _tags(repo)["v1.0.0"] == v1.commit  # still the old content, and still there
    assert hubservers.git(repo, "show", f"{v1.commit}:meta/navdata.json") == (
        smoke_dir / fmt.NAVDATA_PATH).read_text().rstrip("\n")


def test_stale_card_is_rerendered_and_manifest_kept_valid(smoke_copy, mirrors, standin, hf_env,
                                                          monkeypatch, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    (smoke_copy / "README.md").write_text("old card\n")
    meta = json.loads((smoke_copy / fmt.NAVDATA_PATH).read_text())
    meta["files"]["README.md"] = {"sha256": fmt.sha256_file(smoke_copy / "README.md"),
                                  "bytes": (smoke_copy / "README.md").stat().st_size}
    (smoke_copy / fmt.NAVDATA_PATH).write_text(fmt.canonical_json(fmt.seal_meta(meta)))
    assert validate(smoke_copy) == []
    push_dataset(smoke_copy, repo_id)
    repo = mirrors / "datasets" / repo_id
    check_dataset_card(hubservers.git(repo, "show", "main:README.md") + "\n")
    pushed = json.loads(hubservers.git(repo, "show", "main:meta/navdata.json"))
    readme = hubservers.git(repo, "show", "main:README.md") + "\n"
    assert pushed["files"]["README.md"]["sha256"] == hashlib.sha256(readme.encode()).hexdigest()
    assert (smoke_copy / "README.md").read_text() == "old card\n"  # the local copy untouched


@pytest.mark.parametrize("case, message", [
    ("invalid", "is not a valid dataset"),
    ("no-token", "no Hugging Face token"),
    ("bad-token", "HTTP 401"),
    ("bad-id", "invalid repo id"),
    ("bad-version", "not semver"),
])
def test_push_bad_input(case, message, smoke_copy, standin, hf_env, monkeypatch, capsys, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    argv = ["push", str(smoke_copy), repo_id]
    if case == "invalid":
        (smoke_copy / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"truncated")
    elif case == "no-token":
        monkeypatch.delenv("HF_TOKEN")
    elif case == "bad-token":
        monkeypatch.setenv("HF_TOKEN", "hf_wrongtoken")
    elif case == "bad-id":
        argv[2] = "navdata/smoke/extra"
    elif case == "bad-version":
        argv += ["--version", "1.0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("navdata:")]
    assert "Traceback" not in err and len(lines) == 1 and message in lines[0], err
    assert "hf_wrongtoken" not in err and FAKE_TOKEN not in err
    if case != "bad-token":
        assert standin.requests == []  # refused before talking to the server
    assert standin.commits == []


def test_push_to_unreachable_server(smoke_dir, hf_env, monkeypatch, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", f"http://127.0.0.1:{hubservers.free_port()}")
    with pytest.raises(HubError, match="cannot reach http://127.0.0.1"):
        push_dataset(smoke_dir, repo_id)


def test_push_to_a_branch(smoke_dir, mirrors, standin, hf_env, tmp_path, monkeypatch, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", standin.url)
    v1 = push_dataset(smoke_dir, repo_id)
    dev = push_dataset(_variant(smoke_dir, tmp_path / "dev", "dev"), repo_id, version="2.0.0",
                       branch="dev")
    repo = mirrors / "datasets" / repo_id
    assert hubservers.git(repo, "rev-parse", "main") == v1.commit
    assert hubservers.git(repo, "rev-parse", "dev") == dev.commit == _tags(repo)["v2.0.0"]
    # unchanged content under a new version (e.g. a retry after the tag step failed):
    # no new commit, the tag lands on the commit main already has
    n = len(standin.commits)
    again = push_dataset(smoke_dir, repo_id, version="1.0.5")
    assert again.commit == v1.commit == _tags(repo)["v1.0.5"] and len(standin.commits) == n
