"""The README's Python snippet runs exactly as printed, in a fresh interpreter (so that
``import navdata`` alone must give ``navdata.load`` and the subpackages), on a small
dataset at the path it names."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def python_snippet() -> str:
    """The first ```python block under the README's "## Python" heading."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1]
    m = re.search(r"^```python\n(.*?)^```$", section, re.S | re.M)
    assert m is not None, "README.md: no ```python block under ## Python"
    return m.group(1)


def test_readme_python_snippet_runs_as_printed(tmp_path):
    from navdata.dataset import generate

    code = python_snippet()
    assert 'navdata.load("data/c")' in code  # the path the dataset below is written to
    generate("smoke-v1", 4, tmp_path / "data" / "c", progress=False)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code + "\nprint(len(t['s']), mixed.num_envs)"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    frames, envs = proc.stdout.split()[-2:]
    assert int(frames) > 0 and int(envs) == 64
