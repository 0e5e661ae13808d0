"""navdata: datasets, a batched simulator and a benchmark for mapless 2D-laser navigation.

``import navdata`` registers the gymnasium environments and nothing more; the subpackages
(``navdata.dataset``, ``navdata.eval``, ``navdata.sim``, ...) load on first use, and
``navdata.load`` / ``navdata.evaluate`` are the entry points that also take ``hf://``
addresses (`navdata.sources`).
"""

__version__ = "0.1.0"

import importlib  # noqa: E402
import os as _os  # noqa: E402
from typing import Any  # noqa: E402

# numba vectorises math.sin & co. with Intel's SVML when icc_rt is installed: per-CPU
# bits, which exact generation rules out (docs/datasets.md). Only if numba is not loaded yet.
_os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

from navdata import envs as _envs  # noqa: E402,F401  (registers the gymnasium environments)

SUBMODULES = ("cli", "dataset", "demo", "deploy", "envs", "eval", "experts", "hub", "policies",
              "policy", "resources", "ros", "sim", "sources", "spec", "stats", "viz", "worlds")
"""What ``navdata.<name>`` loads on first use."""

_EXPORTS = {"load": "sources", "evaluate": "sources", "load_submission": "sources"}

__all__ = ["__version__", *SUBMODULES, *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"navdata.{_EXPORTS[name]}"), name)
    if name in SUBMODULES:
        return importlib.import_module(f"navdata.{name}")
    raise AttributeError(f"module 'navdata' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
