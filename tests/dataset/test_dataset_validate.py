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
