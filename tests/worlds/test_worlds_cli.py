"""`navdata world generate|show`: round trip, PNG written, one-line errors."""

from __future__ import annotations

import json

import pytest

from navdata.cli import main
from navdata.worlds import World, generate


def test_generate_then_show(tmp_path, capsys):
    out = tmp_path / "w.json"
    assert main(["world", "generate", "--family", "house", "--seed", "3", "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    w = World.load(out)
    assert w == generate("house", 3)
    for part in ("house", "seed=3", w.content_hash[:12], f"segments={len(w.segments)}",
                 f"circles={len(w.circles)}"):
        assert part in line
    png = tmp_path / "w.png"
    assert main(["world", "show", str(out), "--out", str(png), "--seed", "4"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_generate_with_params(tmp_path, capsys):
    out = tmp_path / "m.json"
    argv = ["world", "generate", "--family", "maze", "--seed", "2", "--param", "cell_size=2.0",
            "--param", "loop_fraction=0", "--out", str(out)]
    assert main(argv) == 0
    assert World.load(out) == generate("maze", 2, {"cell_size": 2.0, "loop_fraction": 0})


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert match in err, err


@pytest.mark.parametrize(
    "args, match",
    [
        (["--family", "castle", "--seed", "1"], "unknown world family"),
        (["--family", "maze", "--seed", "-1"], "--seed must be a non-negative integer"),
        (["--family", "maze", "--seed", "1.5"], "--seed must be a non-negative integer"),
        (["--family", "corridor", "--seed", "1", "--param", "corridor_width_min=0.3"],
         "corridor_width_min"),
        (["--family", "maze", "--seed", "1", "--param", "nonsense"], "KEY=VALUE"),
        (["--family", "maze", "--seed", "1", "--param", "walls=3"], "unknown parameter"),
    ],
)
def test_generate_errors_are_one_line(tmp_path, capsys, args, match):
    _one_line_error(capsys, ["world", "generate", *args, "--out", str(tmp_path / "x.json")], match)
    assert not (tmp_path / "x.json").exists()


def test_show_errors_are_one_line(tmp_path, capsys):
    good = generate("maze", 1).to_json()
    truncated, not_json, bad_hash = tmp_path / "t.json", tmp_path / "n.json", tmp_path / "h.json"
    truncated.write_text(good[: len(good) // 2])
    not_json.write_text("this is not json")
    d = json.loads(good)
    d["bounds"][2] += 1.0
    bad_hash.write_text(json.dumps(d))
    png = str(tmp_path / "o.png")
    _one_line_error(capsys, ["world", "show", str(truncated), "--out", png], "not valid JSON")
    _one_line_error(capsys, ["world", "show", str(not_json), "--out", png], "not valid JSON")
    _one_line_error(capsys, ["world", "show", str(bad_hash), "--out", png], "content_hash mismatch")
    _one_line_error(capsys, ["world", "show", str(tmp_path / "missing.json"), "--out", png],
                    "not found")
    (tmp_path / "ok.json").write_text(good)
    _one_line_error(capsys, ["world", "show", str(tmp_path / "ok.json"), "--out", png,
                             "--seed", "x"], "--seed must be a non-negative integer")
