"""Repo ids, versions, hf:// addresses and the missing-extra message (no servers)."""

from __future__ import annotations

import sys

import pytest

from navdata.cli import main
from navdata.hub import HubError, parse_hf_uri, parse_repo_id, parse_version


@pytest.mark.parametrize("text", ["org/name", "Org-1/my_data.v2", "a/b"])
def test_valid_repo_ids(text):
    assert parse_repo_id(text) == text


@pytest.mark.parametrize("text", ["name", "a/b/c", "/name", "org/", "org/na me", "org/a--b",
                                  "org/a..b", "org/name.git", "-org/name", "o/" + "x" * 97])
def test_invalid_repo_ids(text):
    with pytest.raises(HubError, match="invalid repo id"):
        parse_repo_id(text)


def test_versions_and_uris():
    assert parse_version("1.2.3") == parse_version("v1.2.3") == "1.2.3"
    for bad in ("1.0", "1.0.0-rc1", "01.0.0", "v", "latest"):
        with pytest.raises(HubError, match="not semver"):
            parse_version(bad)
    assert parse_hf_uri("hf://org/name@v1.0.0") == ("org/name", "v1.0.0")
    assert parse_hf_uri("hf://org/name") == ("org/name", None)
    for bad in ("org/name", "hf://org/name@", "hf://name"):
        with pytest.raises(HubError):
            parse_hf_uri(bad)


def test_missing_extra_is_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "huggingface_hub", None)
    assert main(["pull", "org/name", "--to", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "navdata: error: the Hub needs huggingface_hub: pip install 'navdata[hub]'"
    assert not (tmp_path / "t").exists()
