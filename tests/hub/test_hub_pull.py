"""Pull through a real Hub-protocol server: olah, offline, serving git repos on loopback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import hubservers
import pytest
from conftest import require_olah

from navdata.cli import main
from navdata.hub import HubError, pull_dataset, verify_dataset
from navdata.sources import load

DATA = "data/chunk-000/file-000.parquet"


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.startswith(".")}


def _error_lines(stderr: str) -> list[str]:
    """navdata's own lines of stderr (the client's progress bars aside); no traceback."""
    assert "Traceback" not in stderr
    return [line for line in stderr.splitlines() if line.startswith("navdata:")]


def _snapshots(hf_home: Path) -> list[Path]:
    return sorted((hf_home / "hub").glob("datasets--*/snapshots/*"))


def test_pull_verifies_loads_and_works_offline(smoke_dir, mirrors, hf_env, tmp_path, capsys,
                                               monkeypatch, repo_id):
    require_olah()
    hubservers.serve_folder(mirrors, repo_id, smoke_dir, ["v1.0.0", "v3.0"])
    with hubservers.OlahServer(mirrors, tmp_path / "olah") as olah:  # this test's own: stopped
        monkeypatch.setenv("HF_ENDPOINT", olah.url)
        root = pull_dataset(repo_id, version="1.0.0")
        assert root.is_relative_to(hf_env)
        assert verify_dataset(root) == ([], [])
        assert verify_dataset(root, replay=True) == ([], [])  # the cache's links to blobs
        assert _files(root) == _files(smoke_dir)
        ds = load(f"hf://{repo_id}@v1.0.0")
        assert len(ds) == 6 and ds.total_frames == load(smoke_dir).total_frames

        copy = tmp_path / "copy"
        assert main(["pull", repo_id, "--version", "1.0.0", "--to", str(copy), "--replay"]) == 0
        assert "6 episodes" in (out := capsys.readouterr().out) and "verified by replay" in out
        assert _files(copy) == _files(smoke_dir)
        assert not list(tmp_path.glob(".copy*"))

    # the server is gone: the cache still serves the pulled version (verified again)
    ds = load(f"hf://{repo_id}@v1.0.0")
    assert len(ds) == 6
    with pytest.raises(HubError, match="cannot reach .* not in the local cache"):
        pull_dataset(repo_id, version="2.0.0")
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}  # read at import: a fresh process
    proc = subprocess.run([sys.executable, "-m", "navdata", "pull", repo_id, "--version",
                           "1.0.0"], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0 and "6 episodes" in proc.stdout, proc.stderr[-2000:]


def test_tampered_file_is_refused_and_nothing_kept(smoke_dir, mirrors, olah, hf_env, tmp_path,
                                                   capsys, repo_id):
    repo = hubservers.serve_folder(mirrors, repo_id, smoke_dir, ["v1.0.0"])
    blob = bytearray((repo / DATA).read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (repo / DATA).write_bytes(bytes(blob))
    hubservers.git(repo, "commit", "-qam", "tamper")
    hubservers.git(repo, "tag", "-f", "v1.0.0")

    target = tmp_path / "target"
    assert main(["pull", repo_id, "--version", "1.0.0", "--to", str(target)]) == 2
    err = _error_lines(capsys.readouterr().err)
    assert len(err) == 1 and "failed verification" in err[0] and DATA in err[0]
    assert not target.exists() and not list(tmp_path.glob(".target*"))
    assert _snapshots(hf_env) == []  # the bad snapshot and blob are evicted
    with pytest.raises(HubError, match="sha256 mismatch"):
        load(f"hf://{repo_id}@v1.0.0")

    (repo / DATA).write_bytes((smoke_dir / DATA).read_bytes())  # the publisher repairs it
    hubservers.git(repo, "commit", "-qam", "repair")
    hubservers.git(repo, "tag", "-f", "v1.0.0")
    assert _files(pull_dataset(repo_id, version="1.0.0", to=target)) == _files(smoke_dir)


def test_interrupted_download_fails_cleanly_then_resumes(smoke_dir, mirrors, olah, hf_env,
                                                         tmp_path, monkeypatch, repo_id):
    """The server drops the data file mid-transfer: the client resumes it from the byte it
    had (Range) until it gives up; the pull fails in one line leaving no snapshot and no
    target; the retry fetches only what is still missing (finished files stay cached)."""
    import huggingface_hub.constants

    # the client keeps what it wrote in chunks of this size (10 MB by default; the smoke
    # data file is smaller, so without this there would be nothing to resume from)
    monkeypatch.setattr(huggingface_hub.constants, "DOWNLOAD_CHUNK_SIZE", 1024)
    hubservers.serve_folder(mirrors, repo_id, smoke_dir, ["v1.0.0"])
    with hubservers.FlakyProxy(olah.port, DATA, cut_after=4096) as proxy:
        monkeypatch.setenv("HF_ENDPOINT", proxy.url)
        target = tmp_path / "target"
        with pytest.raises(HubError, match=f"{repo_id}@v1.0.0: cannot reach") as e:
            pull_dataset(repo_id, version="1.0.0", to=target)
        assert "\n" not in str(e.value)
        assert not target.exists() and _snapshots(hf_env) == []
        tries = [r for m, p, r in proxy.seen if m == "GET" and p.endswith(DATA)]
        assert tries[0] is None and "bytes=4096-" in tries[1:]
        first = len(proxy.seen)
        proxy.broken = False
        root = pull_dataset(repo_id, version="1.0.0", to=target)
        assert _files(root) == _files(smoke_dir)
        fetched = [p for m, p, _ in proxy.seen[first:] if m == "GET" and "/resolve/" in p]
        assert len(fetched) == 1 and fetched[0].endswith(DATA), fetched


@pytest.mark.parametrize("argv, message", [
    (["pull", "not a repo"], "invalid repo id"),
    (["pull", "a/b/c"], "invalid repo id"),
    (["pull", "REPO", "--version", "1.0"], "not semver"),
    (["pull", "REPO", "--revision", "v9.9.9"], "revision not found"),
    (["pull", "navdata/absent"], "repository not found"),
])
def test_bad_input_one_line_errors(argv, message, smoke_dir, mirrors, olah, tmp_path, capsys,
                                   repo_id):
    argv = [repo_id if a == "REPO" else a for a in argv]
    hubservers.serve_folder(mirrors, repo_id, smoke_dir, ["v1.0.0"])
    target = tmp_path / "t"
    assert main([*argv, "--to", str(target)]) == 2
    err = _error_lines(capsys.readouterr().err)
    assert len(err) == 1 and err[0].startswith("navdata: error:") and message in err[0], err
    assert not target.exists()


def test_unreachable_server(hf_env, monkeypatch, tmp_path, repo_id):
    monkeypatch.setenv("HF_ENDPOINT", f"http://127.0.0.1:{hubservers.free_port()}")
    with pytest.raises(HubError, match="cannot reach http://127.0.0.1"):
        pull_dataset(repo_id, version="1.0.0", to=tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_target_must_be_new_or_empty(smoke_dir, mirrors, olah, tmp_path, repo_id):
    hubservers.serve_folder(mirrors, repo_id, smoke_dir, ["v1.0.0"])
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "mine.txt").write_text("keep me")
    with pytest.raises(HubError, match="exists and is not this dataset"):
        pull_dataset(repo_id, version="1.0.0", to=busy)
    assert (busy / "mine.txt").read_text() == "keep me"
    shutil.rmtree(busy)
    busy.mkdir()
    assert pull_dataset(repo_id, version="1.0.0", to=busy) == busy
    assert pull_dataset(repo_id, version="1.0.0", to=busy) == busy  # already there: fine
