"""`navdata validate`: each kind of damage gives a one-line message naming file and problem."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from navdata.cli import main
from navdata.dataset import format as fmt
from navdata.dataset import validate

DATA0 = fmt.DATA_PATH.format(chunk_index=0, file_index=0)
EPISODES0 = fmt.EPISODES_PATH.format(chunk_index=0, file_index=0)


def _cli(capsys, path) -> tuple[int, list[str]]:
    rc = main(["validate", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err


def _rewrite(path, fn) -> None:
    t = pq.read_table(path)
    pq.write_table(fn(t), path)


def test_intact_dataset_is_valid(smoke_dir, capsys):
    assert validate(smoke_dir) == []
    assert main(["validate", str(smoke_dir)]) == 0
    assert "valid" in capsys.readouterr().out


def test_truncated_parquet(smoke_copy, capsys):
    p = smoke_copy / DATA0
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and len(err) == 1
    assert err[0].startswith(f"navdata: invalid: {DATA0}: not a readable parquet file")


def test_flipped_byte(smoke_copy, capsys):
    p = smoke_copy / DATA0
    b = bytearray(p.read_bytes())
    b[len(b) // 3] ^= 0x01
    p.write_bytes(bytes(b))
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and len(err) == 1
    assert DATA0 in err[0] and ("sha256 mismatch" in err[0] or "corrupt" in err[0])


def test_flipped_byte_in_metadata_file(smoke_copy, capsys):
    p = smoke_copy / fmt.STATS_PATH
    s = p.read_text()
    p.write_text(s.replace('"count"', '"cOunt"', 1))
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [f"navdata: invalid: {fmt.STATS_PATH}: sha256 mismatch "
                               "(file modified or corrupt)"]


def test_missing_file(smoke_copy, capsys):
    (smoke_copy / DATA0).unlink()
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [f"navdata: invalid: {DATA0}: missing file"]


def test_missing_info(smoke_copy, capsys):
    (smoke_copy / fmt.INFO_PATH).unlink()
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [f"navdata: invalid: {fmt.INFO_PATH}: missing file"]


def test_schema_change(smoke_copy, capsys):
    def widen(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("next.reward")
        return t.set_column(i, "next.reward", t.column(i).cast(pa.float32()))

    _rewrite(smoke_copy / DATA0, widen)
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and len(err) == 1
    assert err[0].startswith(f"navdata: invalid: {DATA0}: schema change: column 'next.reward'")
    assert "float" in err[0]


def test_dropped_column(smoke_copy, capsys):
    _rewrite(smoke_copy / DATA0, lambda t: t.drop_columns(["next.success"]))
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [
        f"navdata: invalid: {DATA0}: schema change: missing column 'next.success'"]


def test_injected_nan(smoke_copy, capsys):
    def poison(t: pa.Table) -> pa.Table:
        r = fmt.to_numpy(t.column("next.reward")).copy()
        r[17] = np.nan
        return t.set_column(t.schema.get_field_index("next.reward"), "next.reward", pa.array(r))

    _rewrite(smoke_copy / DATA0, poison)
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [
        f"navdata: invalid: {DATA0}: column 'next.reward' has NaN/Inf at index 17"]


def test_injected_inf_in_vector_column(smoke_copy):
    def poison(t: pa.Table) -> pa.Table:
        s = fmt.to_numpy(t.column("observation.scan")).copy()
        s[5, 100] = np.inf
        typ = t.schema.field("observation.scan").type
        return t.set_column(t.schema.get_field_index("observation.scan"), "observation.scan",
                            fmt.to_arrow(s, typ))

    _rewrite(smoke_copy / DATA0, poison)
    assert validate(smoke_copy) == [
        f"{DATA0}: column 'observation.scan' has NaN/Inf at index 5"]


def test_episode_not_ending_where_done_says(smoke_copy):
    def early_end(t: pa.Table) -> pa.Table:
        for col in ("next.done", "next.truncated"):
            d = fmt.to_numpy(t.column(col)).copy()
            d[3] = True
            t = t.set_column(t.schema.get_field_index(col), col, pa.array(d))
        return t

    _rewrite(smoke_copy / DATA0, early_end)
    assert validate(smoke_copy) == [
        f"{DATA0}: episode 0 does not end where next.done says (index 3)"]


def test_done_inconsistent_with_terminated_truncated(smoke_copy):
    def flip(t: pa.Table) -> pa.Table:
        d = fmt.to_numpy(t.column("next.done")).copy()
        d[3] = True
        return t.set_column(t.schema.get_field_index("next.done"), "next.done", pa.array(d))

    _rewrite(smoke_copy / DATA0, flip)
    assert validate(smoke_copy) == [
        f"{DATA0}: next.done differs from next.terminated | next.truncated"]


def test_index_gap(smoke_copy):
    def gap(t: pa.Table) -> pa.Table:
        idx = fmt.to_numpy(t.column("index")).copy()
        idx[10:] += 1
        return t.set_column(t.schema.get_field_index("index"), "index", pa.array(idx))

    _rewrite(smoke_copy / DATA0, gap)
    assert validate(smoke_copy) == [f"{DATA0}: index is not continuous"]


def test_episodes_table_inconsistent(smoke_copy):
    def shorten(t: pa.Table) -> pa.Table:
        n = fmt.to_numpy(t.column("length")).copy()
        n[0] -= 1
        return t.set_column(t.schema.get_field_index("length"), "length", pa.array(n))

    _rewrite(smoke_copy / EPISODES0, shorten)
    assert validate(smoke_copy) == [
        f"{EPISODES0}: length differs from dataset_to_index - dataset_from_index"]


def test_stray_data_file(smoke_copy):
    (smoke_copy / "data/chunk-000/file-099.parquet").write_bytes(b"x")
    assert validate(smoke_copy) == [
        "data/chunk-000/file-099.parquet: unexpected file (not in the meta/navdata.json manifest)"]


def test_info_totals_lie(smoke_copy):
    p = smoke_copy / fmt.INFO_PATH
    d = json.loads(p.read_text())
    d["total_frames"] += 1
    p.write_text(json.dumps(d))
    (msg,) = validate(smoke_copy)
    assert msg.startswith(f"{EPISODES0}: episodes hold") and "info.json says" in msg


@pytest.mark.parametrize("target", ["nope", "file"])
def test_not_a_dataset(tmp_path, capsys, target):
    path = tmp_path / target
    if target == "file":
        path.write_text("x")
    rc, err = _cli(capsys, path)
    assert rc == 1 and err == [f"navdata: invalid: {path}: not a directory"]


def test_manifest_removed(smoke_copy):
    p = smoke_copy / fmt.NAVDATA_PATH
    d = json.loads(p.read_text())
    del d["files"]
    p.write_text(json.dumps(d))
    assert validate(smoke_copy) == [f"{fmt.NAVDATA_PATH}: no sha256 file manifest ('files')"]


# --- the manifest covers every file; nothing outside the dataset is read ---------------------


def _reseal(root) -> None:
    meta = json.loads((root / fmt.NAVDATA_PATH).read_text())
    meta["files"] = fmt.file_manifest(root)
    fmt.write_json(root / fmt.NAVDATA_PATH, fmt.seal_meta(meta))


def _edit_manifest(root, fn) -> None:
    """Edit the manifest and reseal meta/navdata.json (as an attacker who recomputes)."""
    p = root / fmt.NAVDATA_PATH
    meta = json.loads(p.read_text())
    fn(meta["files"])
    fmt.write_json(p, fmt.seal_meta(meta))


@pytest.fixture()
def hashed_paths(monkeypatch):
    """Every path validate hashes."""
    seen: list = []
    real = fmt.sha256_file

    def spy(path):
        seen.append(path)
        return real(path)

    monkeypatch.setattr(fmt, "sha256_file", spy)
    return seen


def test_navdata_json_edit_is_caught_by_its_self_hash(smoke_copy, capsys):
    p = smoke_copy / fmt.NAVDATA_PATH
    meta = json.loads(p.read_text())
    meta["sim"]["max_steps"] = 41
    p.write_text(json.dumps(meta))
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [f"navdata: invalid: {fmt.NAVDATA_PATH}: self-hash mismatch "
                               "(file modified or corrupt)"]
    del meta["self_sha256"]
    p.write_text(json.dumps(meta))
    assert validate(smoke_copy) == [
        f"{fmt.NAVDATA_PATH}: no self-hash ('self_sha256'); the file is unprotected"]


def test_unknown_file_anywhere_is_reported(smoke_copy):
    (smoke_copy / "meta" / "notes.txt").write_text("hi")
    (smoke_copy / ".hidden").write_text("x")
    assert validate(smoke_copy) == [
        ".hidden: unexpected file (not in the meta/navdata.json manifest)",
        "meta/notes.txt: unexpected file (not in the meta/navdata.json manifest)"]


def test_hub_download_metadata_is_not_an_unknown_file(smoke_copy):
    (smoke_copy / ".cache" / "huggingface" / "download").mkdir(parents=True)
    (smoke_copy / ".cache" / "huggingface" / "download" / "README.md.lock").write_text("")
    (smoke_copy / ".gitattributes").write_text("*.parquet filter=lfs\n")
    assert validate(smoke_copy) == []


def test_listed_but_unused_and_unknown_kind_are_reported(smoke_copy):
    import shutil

    shutil.copy(smoke_copy / DATA0, smoke_copy / "data/chunk-000/file-001.parquet")
    (smoke_copy / "extra.bin").write_bytes(b"\0")
    _reseal(smoke_copy)
    assert validate(smoke_copy) == [
        "data/chunk-000/file-001.parquet: listed in the manifest but used by no episode",
        "extra.bin: listed in the manifest but not part of the dataset format"]


@pytest.mark.parametrize("entry", ["../../../../etc/passwd", "/etc/passwd", "data/../../x",
                                   "./README.md", "data\\chunk-000"])
def test_manifest_path_leaving_the_dataset_is_refused_unread(smoke_copy, hashed_paths, entry):
    _edit_manifest(smoke_copy, lambda files: files.__setitem__(
        entry, {"sha256": "0" * 64, "bytes": 1}))
    (msg,) = validate(smoke_copy)
    assert msg.startswith(f"{fmt.NAVDATA_PATH}: manifest path {entry!r}") and "refused" in msg
    assert hashed_paths == []


def test_symlinks_are_refused_without_being_followed(smoke_copy, tmp_path, hashed_paths):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.txt").write_text("do not read")
    (smoke_copy / "README.md").unlink()
    (smoke_copy / "README.md").symlink_to(outside / "secret.txt")
    (smoke_copy / "data" / "chunk-001").symlink_to(outside, target_is_directory=True)
    problems = validate(smoke_copy)
    assert problems == [
        "README.md: symlink or special file in the dataset (refused, not followed)",
        "data/chunk-001: symlink or special file in the dataset (refused, not followed)"]
    assert all(smoke_copy in p.parents for p in hashed_paths)
    with pytest.raises(fmt.DatasetFormatError, match="symlink"):
        fmt.file_manifest(smoke_copy)


def test_symlinked_directory_on_a_manifest_path_is_refused(smoke_copy, tmp_path, hashed_paths):
    import shutil

    shutil.move(smoke_copy / "data", tmp_path / "data")
    (smoke_copy / "data").symlink_to(tmp_path / "data", target_is_directory=True)
    assert validate(smoke_copy) == [
        "data: symlink or special file in the dataset (refused, not followed)"]
    assert hashed_paths == []
    with pytest.raises(fmt.DatasetFormatError, match="symlink in the dataset"):
        fmt.manifest_path(smoke_copy, DATA0)


def test_symlinked_metadata_is_not_read(smoke_copy, tmp_path, monkeypatch):
    target = tmp_path / "elsewhere.json"
    target.write_text((smoke_copy / fmt.INFO_PATH).read_text())
    (smoke_copy / fmt.INFO_PATH).unlink()
    (smoke_copy / fmt.INFO_PATH).symlink_to(target)
    monkeypatch.setattr(fmt, "read_json", lambda *a: pytest.fail("read through a symlink"))
    assert validate(smoke_copy) == [
        f"{fmt.INFO_PATH}: symlink or special file in the dataset (refused, not followed)"]


@pytest.mark.parametrize("entry", ["deadbeef", None, {"sha256": 1, "bytes": 2},
                                   {"sha256": "0" * 64}, ["x"]])
def test_malformed_manifest_entry_is_one_line(smoke_copy, capsys, entry):
    _edit_manifest(smoke_copy, lambda files: files.__setitem__(fmt.STATS_PATH, entry))
    rc, err = _cli(capsys, smoke_copy)
    assert rc == 1 and err == [
        f"navdata: invalid: {fmt.NAVDATA_PATH}: manifest entry {fmt.STATS_PATH!r} is not "
        '{"sha256": <hex>, "bytes": <int>}']


def test_size_mismatch_is_a_checksum_problem(smoke_copy):
    _edit_manifest(smoke_copy, lambda files: files[fmt.STATS_PATH].__setitem__("bytes", 1))
    assert validate(smoke_copy) == [f"{fmt.STATS_PATH}: sha256 mismatch (file modified or "
                                    "corrupt)"]


# --- replay from the command line ------------------------------------------------------------


def test_cli_replay_valid_and_bad_arguments(smoke_dir, capsys):
    assert main(["validate", "--replay", "--no-progress", str(smoke_dir)]) == 0
    assert "valid (every episode verified by replay)" in capsys.readouterr().out
    assert main(["validate", "--replay", "--workers", "0", str(smoke_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["navdata: error: --workers must be >= 1, got 0"]
    assert main(["validate", "--scheduler", "tcp://127.0.0.1:1", str(smoke_dir)]) == 2
    assert capsys.readouterr().err.strip() == "navdata: error: --scheduler needs --executor dask"


def test_links_into_an_allowed_folder_only(smoke_copy, tmp_path):
    """A Hub cache snapshot links its files to the repo's blobs: `links_within` accepts
    exactly those links (to regular files inside that folder), nothing else."""
    import shutil

    blobs = tmp_path / "repo" / "blobs"
    blobs.mkdir(parents=True)
    shutil.move(smoke_copy / fmt.STATS_PATH, blobs / "abc")
    (smoke_copy / fmt.STATS_PATH).symlink_to(blobs / "abc")
    refused = [f"{fmt.STATS_PATH}: symlink or special file in the dataset (refused, not followed)"]
    assert validate(smoke_copy) == refused
    assert validate(smoke_copy, links_within=tmp_path / "repo") == []
    assert validate(smoke_copy, links_within=tmp_path / "elsewhere") == refused
    (smoke_copy / "meta" / "x").symlink_to(tmp_path / "repo" / "blobs" / "missing")
    assert validate(smoke_copy, links_within=tmp_path / "repo") == [
        "meta/x: symlink or special file in the dataset (refused, not followed)"]


def test_load_checks_the_self_hash_of_navdata_json(smoke_copy):
    from navdata.dataset import DatasetFormatError, load

    p = smoke_copy / fmt.NAVDATA_PATH
    meta = json.loads(p.read_text())
    meta["sim"]["reward"]["r_success"] = 1000.0
    p.write_text(json.dumps(meta))
    with pytest.raises(DatasetFormatError, match="self-hash mismatch"):
        load(smoke_copy)
