"""Private suites: secret seeds outside the repository, results marked private, and the
leaderboard showing public and private scores side by side."""

from __future__ import annotations

import json
import os

import pytest

from navdata.cli import main
from navdata.eval import private
from navdata.eval.harness import evaluate
from navdata.eval.leaderboard import render
from navdata.eval.private import build_private_suite, create_secret, private_seeds
from navdata.eval.results import read_summary, write_result
from navdata.eval.suite import SuiteError, load_suite
from navdata.worlds import SEED_SPLITS

from .conftest import TINY


@pytest.fixture(scope="module")
def secret(tmp_path_factory):
    return create_secret(tmp_path_factory.mktemp("secret") / "secret.json")


def test_secret_file_rules(tmp_path, secret):
    assert (secret.stat().st_mode & 0o777) == 0o600
    with pytest.raises(SuiteError, match="exists already"):
        create_secret(secret)
    with pytest.raises(SuiteError, match="outside the repository"):
        create_secret(private._checkout_root() / "navdata" / "secret.json")
    loose = tmp_path / "loose.json"
    loose.write_text(secret.read_text())
    loose.chmod(0o644)
    with pytest.raises(SuiteError, match="readable by others"):
        build_private_suite(loose, TINY)


def test_private_seeds_are_secret_and_disjoint(secret):
    key = private.read_secret(secret)
    seeds = private_seeds(key, "maze", 50)
    assert seeds == private_seeds(key, "maze", 50) and len(set(seeds)) == 50
    assert private_seeds(b"another secret" * 3, "maze", 50) != seeds
    top = max(hi for lo, hi in SEED_SPLITS.values())
    assert min(seeds) >= top


def test_private_results_and_leaderboard(secret, tiny_suite, tmp_path):
    suite = build_private_suite(secret, TINY)
    assert suite.build["private"] is True and "private" in suite.name
    path = tmp_path / "p.json"
    suite.save(path)
    assert load_suite(path).content_hash == suite.content_hash
    res = tmp_path / "results"
    write_result(evaluate("goal-seeker", load_suite(path)), res / "private" / "goal-seeker")
    write_result(evaluate("goal-seeker", tiny_suite), res / "goal-seeker")
    write_result(evaluate("random", load_suite(path)), res / "private" / "random")
    assert read_summary(res / "private" / "goal-seeker")["private"] is True
    assert "private" not in read_summary(res / "goal-seeker")
    entries = [(p, read_summary(p)) for p in sorted(res.rglob("summary.json"))]
    text = render(entries)
    assert "## Public and private suites" in text and "ranking uses the **private**" in text
    rows = [ln for ln in text.split("## Public and private suites")[1].split("\n## ")[0]
            .splitlines() if ln.startswith("| 1 ") or ln.startswith("| 2 ")]
    assert "`goal-seeker`" in rows[0] and "`navdata-v1-test`" in rows[0]
    assert "`random` | – | –" in rows[1]
    assert f"## {suite.name} (suite version 1, hash `{suite.content_hash[:12]}` — private)" \
        in text


def test_private_suite_cli(tmp_path, capsys, monkeypatch):
    secret = tmp_path / "keys" / "s.json"
    secret.parent.mkdir()
    out = tmp_path / "suites" / "private.json"
    monkeypatch.setattr(private, "SuiteBuildConfig", lambda: TINY)
    assert main(["suite", "build", "--private", "--new-secret", "--secret", str(secret),
                 "--out", str(out)]) == 0
    assert (out.stat().st_mode & 0o077) == 0 and (secret.stat().st_mode & 0o077) == 0
    assert json.loads(out.read_text())["build"]["private"] is True
    capsys.readouterr()
    for argv, match in [
        (["--secret", str(secret), "--out", str(out)], "exists already"),
        (["--secret", str(secret)], "--private needs --secret FILE and --out FILE.json"),
        (["--new-secret", "--secret", str(secret), "--out", str(tmp_path / "x.json")],
         "exists already"),
        (["--secret", str(private._checkout_root() / "s.json"), "--out",
          str(tmp_path / "y.json")], "outside the repository"),
    ]:
        assert main(["suite", "build", "--private", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("navdata: error:") and match in err, err
    assert not os.path.exists(tmp_path / "x.json")
