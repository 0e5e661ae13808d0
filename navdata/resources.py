"""Where the files that ship beside the code are found: ``worlds/`` and ``cards/``.

The repository's top-level ``worlds/`` (the frozen suites, example world files) and
``cards/`` (the dataset and model card templates) are the one source of these files.
The wheel build maps them into the package as ``navdata/_data/worlds/`` and
``navdata/_data/cards/`` (``setup.py``); nothing is committed twice.

`resource_dir(name)` is the one place that finds them, the same way wherever navdata
runs: from a checkout (``navdata/`` next to navdata's own ``pyproject.toml``: a plain
checkout on ``sys.path`` or an editable install) the top-level folder, from an installed
wheel the package's copy. The checkout wins, so a build copy left inside a checkout can
never shadow the committed files. Imports nothing of navdata.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

__all__ = ["RESOURCES", "PACKAGE_DATA_DIR", "checkout_root", "resource_dir"]

RESOURCES = ("worlds", "cards")
"""The shipped folders: their names at the repository top and under `PACKAGE_DATA_DIR`."""
PACKAGE_DATA_DIR = Path(__file__).resolve().parent / "_data"
"""``navdata/_data/``: where the wheel carries `RESOURCES` (absent in a checkout)."""
_PROJECT_NAME = re.compile(r'^name\s*=\s*"navdata"\s*$', re.MULTILINE)


@cache
def checkout_root() -> Path | None:
    """The repository root if this navdata runs from a checkout (the folder above the
    package holds navdata's ``pyproject.toml``), else None (an installed wheel)."""
    root = Path(__file__).resolve().parents[1]
    try:
        text = (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return None
    return root if _PROJECT_NAME.search(text) else None


def resource_dir(name: str) -> Path:
    """The directory of the shipped folder `name` (one of `RESOURCES`): the checkout's
    top-level folder if navdata runs from a checkout, else the installed package's copy.
    The path is returned even when it does not exist (the reader's error names it)."""
    if name not in RESOURCES:
        raise ValueError(f"unknown resource folder {name!r} (known: {', '.join(RESOURCES)})")
    root = checkout_root()
    return root / name if root is not None else PACKAGE_DATA_DIR / name
