"""CLI: one-line errors for bad input, `navdata info`, `navdata generate` end to end."""

from __future__ import annotations

import pytest

from navdata.cli import main
from navdata.dataset import load


@pytest.mark.parametrize(
    ("argv", "msg"),
    [
        (["--preset", "nope-v9", "--episodes", "2"], "unknown preset 'nope-v9'"),
        (["--preset", "smoke-v1", "--episodes", "0"], "--episodes must be >= 1, got 0"),
        (["--preset", "smoke-v1", "--episodes", "2", "--workers", "0"], "--workers must be >= 1"),
        (["--preset", "smoke-v1", "--episodes", "2", "--shard-size", "0"],
         "--shard-size must be >= 1"),
        (["--preset", "smoke-v1", "--episodes", "2", "--scheduler", "tcp://127.0.0.1:1"],
         "--scheduler needs --executor dask"),
    ],
)
def test_generate_bad_input_is_one_line(tmp_path, capsys, argv, msg):
    rc = main(["generate", *argv, "--out", str(tmp_path / "ds"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("navdata: error: ") and msg in err[0]
    assert not (tmp_path / "ds").exists()


def test_generate_into_foreign_directory_is_one_line(tmp_path, capsys):
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "notes.txt").write_text("mine")
    rc = main(["generate", "--preset", "smoke-v1", "--episodes", "2", "--out",
               str(tmp_path / "ds"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err == [f"navdata: error: output directory {tmp_path / 'ds'} exists and "
                               "is not a navdata dataset"]
    assert (tmp_path / "ds" / "notes.txt").read_text() == "mine"


def test_generate_then_info(tmp_path, capsys):
    out = tmp_path / "ds"
    rc = main(["generate", "--preset", "smoke-v1", "--episodes", "3", "--out", str(out),
               "--no-progress"])
    assert rc == 0 and capsys.readouterr().out.strip() == str(out)
    ds = load(out)
    assert len(ds) == 3
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "episodes     3" in text and f"frames       {ds.total_frames}" in text
    assert "smoke-v1" in text and "success rate" in text and "MB on disk" in text
    assert "corridor 2, maze 1" in text


def test_info_of_non_dataset_is_one_line(tmp_path, capsys):
    rc = main(["info", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("navdata: error: ")
    assert "meta/info.json: missing file" in err[0]


def test_load_errors_name_the_problem(tmp_path):
    from navdata.dataset import DatasetFormatError

    with pytest.raises(DatasetFormatError, match="not a dataset directory"):
        load(tmp_path / "nope")
