"""navdata installed from its wheel, with its dependencies, outside the checkout, works.

The build goes the way ``python -m build`` goes: an sdist from this checkout, then the
wheel from the unpacked sdist (so a stale ``build/`` of the checkout cannot leak into it,
and the sdist is proven to carry the top-level ``worlds/`` and ``cards/``). The wheel is
installed with ``pip install WHEEL[train]`` into a fresh venv in a temporary directory:
pip resolves every dependency itself, through the machine's own pip configuration
(index, find-links, cache), as a user's install would; only torch is pinned to the
version the running interpreter has, because an open ``torch>=2.1`` pulls a multi-GB
CUDA build (the Makefile pins it the same way). Measured on the shared 2-core machine
with a warm pip cache: about 20 s for the base dependencies and 35 s more for torch when it
was quiet; 2 min for the whole venv and 1 min to delete it again (1.5 GB) at load 7.

Every command then runs in that venv with a working directory outside the checkout and
without ``PYTHONPATH``: the suites, the example worlds and the card templates come from
the wheel's ``navdata/_data/``, and ``python -m baselines.train`` from the wheel's
``baselines`` package; ``navdata suite build --check`` verifies the wheel's frozen test suite
against the installed generators.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

SHIPPED = ["navdata/_data/worlds/README.md", "navdata/_data/worlds/navdata-v1-test.json",
           "navdata/_data/worlds/navdata-v1-val.json", "navdata/_data/worlds/examples/lab.yaml",
           "navdata/_data/worlds/examples/office-map.yaml",
           "navdata/_data/worlds/examples/office-map.pgm",
           "navdata/_data/worlds/examples/office-map.json",
           "navdata/_data/worlds/examples/example-office.json",
           "navdata/_data/cards/dataset_card.md", "navdata/_data/cards/model_card.md",
           "navdata/resources.py", "navdata/py.typed", "baselines/__init__.py",
           "baselines/train.py"]


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{cmd} failed ({out.returncode}):\n{out.stderr[-3000:]}"
    return out.stdout


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory):
    """(base dir, wheel, sdist, env): the sdist of the checkout and the wheel built from it."""
    base = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("VIRTUAL_ENV", "PYTHON", "NAVDATA_"))}
    env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1", TQDM_DISABLE="1",
               MPLBACKEND="Agg")
    dist = base / "dist"
    sdist = dist / _run([sys.executable, "-c", "import sys; from setuptools import build_meta; "
                         "print(build_meta.build_sdist(sys.argv[1]))", str(dist)],
                        cwd=REPO, env=env).split()[-1]
    with tarfile.open(sdist) as tar:
        kw = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # 3.10.12+
        tar.extractall(base / "src", **kw)
    (src,) = (base / "src").iterdir()
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", str(dist), str(src)], cwd=base, env=env)
    (wheel,) = dist.glob("navdata-*.whl")
    yield base, wheel, sdist, env
    shutil.rmtree(base, ignore_errors=True)  # the venv holds ~1.5 GB (torch)


@pytest.fixture(scope="module")
def wheel_venv(built) -> tuple[Path, dict[str, str]]:
    base, wheel, _, env = built
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], cwd=base, env=env)
    torch = f"torch=={importlib.metadata.version('torch')}"  # the dev install's build
    _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", f"{wheel}[train]", torch],
         cwd=base, env=env, timeout=1500)
    return venv, env


def test_sdist_and_wheel_carry_worlds_cards_and_baselines(built):
    _, wheel, sdist, _ = built
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for path in ("setup.py", "worlds/navdata-v1-test.json", "worlds/examples/office-map.pgm",
                 "cards/dataset_card.md", "cards/model_card.md", "baselines/train.py"):
        assert path in names, path
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [p for p in SHIPPED if p not in names]
    assert not missing, missing
    # one copy: nothing of the checkout's top level beside the packages, no old locations
    tops = {n.split("/")[0] for n in names if not n.startswith("navdata-")}
    assert tops == {"navdata", "baselines"}, tops
    assert not [n for n in names if n.startswith(("navdata/suites/", "navdata/cards/"))]
    committed = {p.relative_to(REPO).as_posix() for d in ("worlds", "cards")
                 for p in (REPO / d).rglob("*") if p.is_file()}
    assert committed == {n.removeprefix("navdata/_data/") for n in names
                         if n.startswith("navdata/_data/")}


def test_imports_from_the_wheel_not_the_checkout(wheel_venv):
    venv, env = wheel_venv
    out = _run([str(venv / "bin" / "python"), "-c",
                "import navdata, baselines, navdata.eval.suite as s, navdata.dataset.card as c,"
                " navdata.hub as h, navdata.resources as r; assert r.checkout_root() is None;"
                "print(navdata.__file__, baselines.__file__, s.STANDARD_SUITES_DIR,"
                " c.TEMPLATE_PATH, h.MODEL_CARD_PATH)"], cwd=venv.parent, env=env).split()
    for path in out:
        assert Path(path).resolve().is_relative_to(venv.resolve()), path
        assert Path(path).exists(), path


def test_generate_validate_eval_train_from_the_wheel(wheel_venv):
    venv, env = wheel_venv
    nav, py = str(venv / "bin" / "navdata"), str(venv / "bin" / "python")
    work = venv.parent / "work"
    work.mkdir()
    _run([nav, "generate", "--preset", "smoke-v1", "--episodes", "3", "--out", "ds"],
         cwd=work, env=env)
    card = (work / "ds" / "README.md").read_text()
    assert "navdata `smoke-v1`" in card and "$" not in card.split("---")[1]  # rendered
    _run([nav, "validate", "ds"], cwd=work, env=env)
    summary = json.loads(_run([nav, "eval", "--policy", "goal-seeker", "--suite",
                               "navdata-v1-test", "--limit", "2", "--json"], cwd=work, env=env))
    assert summary["suite"].startswith("navdata-v1-test")
    assert summary["overall"]["episodes"] == 8
    assert 0.0 <= summary["overall"]["success"] <= 1.0
    _run([nav, "suite", "show", "navdata-v1-val"], cwd=work, env=env)
    checked = _run([nav, "suite", "build", "--check", "--split", "test"], cwd=work, env=env)
    assert checked.strip().endswith("navdata/_data/worlds/navdata-v1-test.json: ok"), checked

    assert "--offline-updates" in _run([py, "-m", "baselines.train", "--help"], cwd=work, env=env)
    examples = Path(_run([py, "-c", "from navdata.resources import resource_dir; "
                          "print(resource_dir('worlds') / 'examples')"], cwd=work, env=env).strip())
    res = json.loads(_run([py, "-m", "baselines.train", "--algo", "td3bc", "--dataset", "ds",
                           "--out", "run", "--offline-updates", "4", "--online-env-steps", "0",
                           "--batch-size", "32", "--threads", "1", "--final-eval-all", "false",
                           "--eval-suite", str(examples / "example-office.json"),
                           "--eval-family", "rosmap"], cwd=work, env=env).splitlines()[-1])
    assert res["updates"] == 4 and (work / "run" / "result.json").is_file()
