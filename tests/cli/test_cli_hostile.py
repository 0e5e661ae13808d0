"""Hostile input to world/sim/generate/info/demo/expert: one line, exit 2, nothing written
that should not be, and quickly (bounds are checked before any work)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from navdata.cli import main
from navdata.worlds import World, generate


def _one_line(capsys: pytest.CaptureFixture, argv: list[str], needle: str) -> str:
    assert main(argv) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navdata: error: "), cap.err
    assert needle in err[0], err[0]
    return err[0]


@pytest.fixture(scope="module")
def world_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate("maze", 1).save(tmp_path_factory.mktemp("w") / "w.json")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_world_show_of_a_device_is_refused_unread(capsys, tmp_path):
    _one_line(capsys, ["world", "show", "/dev/zero", "--out", str(tmp_path / "o.png")],
              "world file /dev/zero is not a regular file")


def test_world_show_of_a_fifo_or_directory_is_refused(capsys, tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # opening it for reading would block forever
    _one_line(capsys, ["world", "show", str(fifo), "--out", str(tmp_path / "o.png")],
              "is not a regular file")
    _one_line(capsys, ["world", "show", str(tmp_path), "--out", str(tmp_path / "o.png")],
              "is not a regular file")


def test_world_files_are_read_with_a_size_bound(capsys, tmp_path, world_file, monkeypatch):
    import navdata.worlds.world as world_mod

    size = world_file.stat().st_size
    monkeypatch.setattr(world_mod, "MAX_WORLD_FILE_BYTES", size)
    assert World.load(world_file) == generate("maze", 1)  # exactly at the bound: read
    monkeypatch.setattr(world_mod, "MAX_WORLD_FILE_BYTES", size - 1)
    with pytest.raises(world_mod.WorldFileError, match="is larger than"):
        World.load(world_file)


def test_world_show_bounds_tasks(capsys, tmp_path, world_file):
    _one_line(capsys, ["world", "show", str(world_file), "--out", str(tmp_path / "o.png"),
                       "--tasks", "1000000"], "--tasks must be an integer from 0 to 1000")
    assert not (tmp_path / "o.png").exists()


def test_world_show_and_expert_run_accept_the_same_image_formats(capsys, tmp_path, world_file):
    for suffix, magic in ((".svg", b"<?xml"), (".jpg", b"\xff\xd8")):
        out = tmp_path / f"w{suffix}"
        assert main(["world", "show", str(world_file), "--out", str(out)]) == 0
        assert out.read_bytes()[: len(magic)] == magic
    out = tmp_path / "run.pdf"
    assert main(["expert", "run", "--world", str(world_file), "--max-steps", "3",
                 "--out", str(out)]) in (0, 1)
    assert out.read_bytes()[:4] == b"%PDF"
    capsys.readouterr()
    for verb in (["world", "show", str(world_file)], ["expert", "run", "--world", str(world_file)]):
        _one_line(capsys, [*verb, "--out", str(tmp_path / "w.gif")],
                  "--out must end in .png, .svg, .pdf, .jpg, .jpeg")


def test_world_generate_refuses_to_overwrite_unless_forced(capsys, tmp_path):
    out = tmp_path / "w.json"
    out.write_text("precious")
    argv = ["world", "generate", "--family", "maze", "--seed", "1", "--out", str(out)]
    _one_line(capsys, argv, "exists (use --force to overwrite it)")
    assert out.read_text() == "precious"
    assert main([*argv, "--force"]) == 0
    assert World.load(out) == generate("maze", 1)


def test_world_generate_never_replaces_a_device_or_fifo(capsys, tmp_path):
    fifo = tmp_path / "w.json"
    os.mkfifo(fifo)
    _one_line(capsys, ["world", "generate", "--family", "maze", "--seed", "1", "--out",
                       str(fifo), "--force"], "is not a regular file")
    assert fifo.is_fifo() and sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]
    if os.path.exists("/dev/null"):
        _one_line(capsys, ["world", "generate", "--family", "maze", "--seed", "1", "--out",
                           "/dev/null", "--force"], "'/dev/null' is not a regular file")
        assert not os.path.exists("/dev/null.tmp")


def test_world_generate_into_a_directory_leaves_nothing(capsys, tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    _one_line(capsys, ["world", "generate", "--family", "maze", "--seed", "1", "--out", str(d)],
              "is a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]
    # the library's atomic save cleans its temp file up when the rename fails, too
    with pytest.raises(OSError):
        generate("maze", 1).save(d)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"] and not any(d.iterdir())


def test_world_generate_does_not_create_missing_directories(capsys, tmp_path):
    out = tmp_path / "no" / "such" / "w.json"
    _one_line(capsys, ["world", "generate", "--family", "maze", "--seed", "1", "--out", str(out)],
              f"directory '{tmp_path / 'no' / 'such'}' does not exist (create it first)")
    assert not (tmp_path / "no").exists()
    _one_line(capsys, ["world", "show", str(tmp_path / "x.json"), "--out",
                       str(out.with_suffix(".png"))],
              "does not exist (create it first)")


@pytest.mark.parametrize(("argv", "needle"), [
    (["sim", "run", "--family", "maze", "--envs", "100000000"],
     "--envs must be an integer from 1 to 4096, got '100000000'"),
    (["sim", "run", "--family", "maze", "--max-steps", "1" + "0" * 30],
     "--max-steps must be an integer from 1 to 100000"),
    (["generate", "--preset", "smoke-v1", "--episodes", "99999999999999999999", "--out", "ds"],
     "--episodes must be at most 10,000,000, got 99999999999999999999"),
    (["generate", "--preset", "smoke-v1", "--episodes", "2", "--workers", "100000",
      "--out", "ds"], "--workers must be at most 256"),
    (["demo", "--episodes", "99999999999999999999"], "--episodes must be an integer from 1"),
    (["demo", "--episodes", "0"], "--episodes must be an integer from 1"),
    (["demo", "--tasks-per-family", "-3"], "--tasks-per-family must be an integer from 1"),
])
def test_sizes_are_bounded(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    _one_line(capsys, argv, needle)
    assert list(tmp_path.iterdir()) == []


def test_demo_out_must_be_a_directory(capsys, tmp_path):
    (tmp_path / "f").write_text("mine")
    _one_line(capsys, ["demo", "--small", "--out", str(tmp_path / "f")],
              "exists and is not a directory")
    assert (tmp_path / "f").read_text() == "mine"


def test_info_of_a_missing_directory_names_it_once(capsys, tmp_path):
    missing = tmp_path / "nope"
    err = _one_line(capsys, ["info", str(missing)], "no such directory")
    assert err.count(str(missing)) == 1


def test_sim_policy_goal_seeker_and_its_deprecated_alias(capsys, caplog):
    import json

    argv = ["sim", "run", "--family", "corridor", "--seed", "1", "--envs", "2",
            "--max-steps", "30"]
    assert main([*argv, "--policy", "goal-seeker"]) == 0
    new = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert new["policy"] == "goal-seeker"
    assert main([*argv, "--policy", "goal"]) == 0
    old = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert old == new
    assert "--policy goal is deprecated: use --policy goal-seeker" in caplog.text
    assert main(argv) == 0  # goal-seeker is the default
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == new
