"""The CLI's promise for every verb: bad input is one `navdata: error:` line and exit 2
(argparse's own errors included), a missing optional dependency names its extra, and
every option's --help shows its default."""

from __future__ import annotations

import argparse
import sys

import pytest

from navdata.cli import build_parser, main


def _one_line(capsys: pytest.CaptureFixture, argv: list[str], needle: str) -> str:
    assert main(argv) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1, cap.err
    assert err[0].startswith("navdata: error: ") and needle in err[0], err[0]
    assert "usage:" not in cap.err and "Traceback" not in cap.err
    return err[0]


@pytest.mark.parametrize(("argv", "needle"), [
    (["generate", "--preset", "smoke-v1", "--episodes", "x", "--out", "ds"],
     "generate: argument --episodes: invalid int value: 'x'"),
    (["demo", "--episodes", "x"], "demo: argument --episodes: invalid int value: 'x'"),
    (["demo", "--workers", "2.5"], "argument --workers: invalid int value"),
    (["eval", "--policy", "random", "--seed", "x"], "--seed must be an integer"),
    (["generate", "--episodes", "3"], "the following arguments are required: --preset"),
    (["world", "show", "w.json", "--out", "w.png", "--bogus"], "unrecognized arguments: --bogus"),
    (["world", "explode"], "world: argument ACTION: invalid choice: 'explode'"),
    (["fly"], "argument COMMAND: invalid choice: 'fly'"),
    (["sim", "run", "--family", "maze", "--world", "w.json"], "not allowed with argument"),
    (["generate", "--preset", "smoke-v1", "--episodes", "2", "--out", "ds",
      "--executor", "ray"], "argument --executor: invalid choice: 'ray'"),
])
def test_argparse_errors_are_one_line(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    _one_line(capsys, argv, needle)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_help_and_version_still_exit_0(capsys):
    for argv in (["--help"], ["world", "show", "--help"], ["--version"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0
    assert "navdata" in capsys.readouterr().out


def test_missing_optional_dependency_names_the_extra(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask", None)  # `import dask` now raises ImportError
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    err = _one_line(capsys, ["generate", "--preset", "smoke-v1", "--episodes", "2", "--out",
                             str(tmp_path / "ds"), "--executor", "dask", "--no-progress"],
                    "pip install 'navdata[dist]'")
    assert "dask" in err


@pytest.mark.parametrize(("module", "extra"), [
    ("torch", "train"), ("rerun", "viz"), ("pybullet", "physics"), ("huggingface_hub", "hub"),
    ("safetensors", "train"), ("distributed", "dist"),
])
def test_import_error_anywhere_in_a_verb_names_the_extra(capsys, monkeypatch, module, extra):
    import navdata.cli.world as world_cli

    def needs_it(args: argparse.Namespace) -> int:
        __import__(f"{module}.submodule")
        return 0

    monkeypatch.setitem(sys.modules, module, None)
    monkeypatch.setattr(world_cli, "_show", needs_it)
    _one_line(capsys, ["world", "show", "w.json", "--out", "w.png"],
              f"needs the optional package '{module}': pip install 'navdata[{extra}]'")


def test_unknown_import_error_is_still_one_line(capsys, monkeypatch):
    import navdata.cli.world as world_cli

    def broken(args: argparse.Namespace) -> int:
        import navdata_no_such_module  # noqa: F401

        return 0

    monkeypatch.setattr(world_cli, "_show", broken)
    _one_line(capsys, ["world", "show", "w.json", "--out", "w.png"], "navdata_no_such_module")


def _all_parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _all_parsers(sub)


def test_every_option_help_shows_its_default():
    checked = 0
    for p in _all_parsers(build_parser()):
        fmt = p._get_formatter()
        for a in p._actions:
            if not a.option_strings or a.required or a.default is argparse.SUPPRESS:
                continue
            if isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
                continue
            text = fmt._expand_help(a)
            says = "default" in text.lower() or getattr(a, "either_or", False)
            assert says, f"{p.prog} {a.option_strings[0]}: {text!r}"
            checked += 1
    assert checked > 30  # every verb's options were walked


def test_validate_keeps_its_exit_code_and_report(capsys, tmp_path):
    assert main(["validate", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navdata: invalid: ")
