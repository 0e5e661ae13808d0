"""`navdata expert run`."""

from __future__ import annotations

from pathlib import Path

import pytest

from navdata.cli import main


def test_expert_run_plots_and_reports(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run.png"
    rc = main(["expert", "run", "--family", "maze", "--seed", "5", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "outcome: success" in text and "path length" in text
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--family", "nope"], "unknown world family"),
        (["--family", "maze", "--seed", "x"], "--seed must be a non-negative integer"),
        (["--family", "maze", "--task-seed", "-1"], "--task-seed must be a non-negative integer"),
        (["--family", "maze", "--out", "a.gif"], "--out must end in .png, .svg, .pdf, .jpg"),
        (["--family", "maze", "--out", "/nonexistent/a.png"], "does not exist"),
        (["--family", "maze", "--max-steps", "99999999999999999999"], "--max-steps must be"),
        (["--world", "/nonexistent/w.json"], "world file not found"),
    ],
)
def test_expert_run_bad_input(args: list, needle: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["expert", "run", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
