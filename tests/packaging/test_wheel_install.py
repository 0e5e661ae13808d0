"""navdata installed from its wheel, outside the checkout, works like the editable install.

The wheel is built from this checkout and installed (``--no-deps``) into a fresh venv in a
temporary directory. The venv borrows the third-party dependencies of the running
interpreter through a ``.pth`` path line (that makes no network access necessary and keeps
the test fast); navdata itself, its suites (``navdata/suites/``) and its card template
(``navdata/cards/``) come from the wheel only: the editable finder of the checkout is not
loaded there, the commands run with the temporary directory as working directory, and the
test checks that ``navdata`` was imported from the new venv.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{cmd} failed ({out.returncode}):\n{out.stderr[-3000:]}"
    return out.stdout


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    base = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("VIRTUAL_ENV", "PYTHON", "NAVDATA_"))}
    env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1", TQDM_DISABLE="1",
               MPLBACKEND="Agg")
    dist = base / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
          "-q", "-w", str(dist), str(REPO)], cwd=base, env=env)
    wheels = sorted(dist.glob("navdata-*.whl"))
    assert len(wheels) == 1, wheels
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=base, env=env)
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=base, env=env).strip())
    deps = sysconfig.get_paths()["purelib"]
    (site / "_navdata_test_deps.pth").write_text(deps + "\n")
    _run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
          str(wheels[0])], cwd=base, env=env)
    # the console script, as pip would write it for this interpreter
    script = venv / "bin" / "navdata"
    script.write_text(f"#!{py}\nimport sys\nfrom navdata.cli import main\nsys.exit(main())\n")
    script.chmod(0o755)
    return venv, env


def test_imports_from_the_wheel_not_the_checkout(wheel_venv):
    venv, env = wheel_venv
    where = _run([str(venv / "bin" / "python"), "-c",
                  "import navdata, navdata.eval.suite as s, navdata.dataset.card as c;"
                  "print(navdata.__file__); print(s.STANDARD_SUITES_DIR); print(c.TEMPLATE_PATH)"],
                 cwd=venv.parent, env=env).split()
    for path in where:
        assert Path(path).resolve().is_relative_to(venv.resolve()), path
        assert Path(path).exists(), path


def test_generate_validate_eval_from_the_wheel(wheel_venv):
    venv, env = wheel_venv
    nav = str(venv / "bin" / "navdata")
    work = venv.parent / "work"
    work.mkdir()
    _run([nav, "generate", "--preset", "smoke-v1", "--episodes", "3", "--out", "ds"],
         cwd=work, env=env)
    card = (work / "ds" / "README.md").read_text()
    assert "navdata" in card and "smoke-v1" in card
    _run([nav, "validate", "ds"], cwd=work, env=env)
    summary = json.loads(_run([nav, "eval", "--policy", "goal-seeker", "--suite",
                               "navdata-v1-test", "--limit", "2", "--json"], cwd=work, env=env))
    assert summary["suite"].startswith("navdata-v1-test")
    assert summary["overall"]["episodes"] == 8
    assert 0.0 <= summary["overall"]["success"] <= 1.0
