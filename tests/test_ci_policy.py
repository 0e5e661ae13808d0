"""CI fails where a user would: an unexpected skip fails a strict run (tests/conftest.py)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path


def test_unexpected_skip_fails_a_strict_run(tmp_path):
    here = Path(__file__).parent
    shutil.copy(here / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_x.py").write_text(
        "import pytest\n"
        "def test_missing():\n    pytest.importorskip('navdata_no_such_module')\n"
        "def test_display():\n    pytest.skip('needs Xvfb (a virtual X display)')\n")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)]
    env = {k: v for k, v in os.environ.items() if k != "NAVDATA_STRICT_SKIPS"}
    lax = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)
    strict = subprocess.run(cmd, cwd=tmp_path, env=env | {"NAVDATA_STRICT_SKIPS": "1"},
                            capture_output=True, text=True)
    assert lax.returncode == 0, lax.stdout
    assert strict.returncode == 1, strict.stdout
    assert "1 unexpected skip(s)" in strict.stdout and "navdata_no_such_module" in strict.stdout
    assert "test_display" not in strict.stdout.split("unexpected skip")[1]
