"""`navdata sim run`: output and one-line errors."""

from __future__ import annotations

import json

import pytest

from navdata.cli import main


def test_sim_run_prints_summary(capsys):
    assert main(["sim", "run", "--family", "maze", "--seed", "2", "--envs", "3",
                 "--policy", "forward", "--max-steps", "20"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith("env 0: ")
    summary = json.loads(lines[-1])
    assert summary["episodes"] == 3 and sum(summary["causes"].values()) == 3
    assert summary["mean_steps"] <= 20


def test_sim_run_from_world_file(tmp_path, capsys):
    from navdata.worlds import generate

    path = generate("house", 1).save(tmp_path / "w.json")
    assert main(["sim", "run", "--world", str(path), "--envs", "1", "--max-steps", "5"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["family"] == "house"


@pytest.mark.parametrize("argv, message", [
    (["--family", "castle"], "unknown world family"),
    (["--family", "maze", "--seed", "-3"], "--seed must be"),
    (["--family", "maze", "--seed", "1.5"], "--seed must be"),
    (["--family", "maze", "--envs", "0"], "--envs must be"),
    (["--family", "maze", "--policy", "fly"], "unknown policy"),
    (["--world", "/nonexistent/w.json"], "world file not found"),
])
def test_sim_run_bad_input_one_line(argv, message, capsys):
    assert main(["sim", "run", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and err.startswith("navdata: error:")
