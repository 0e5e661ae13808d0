"""Optional dependencies behind a clear message (torch, dask, ...)."""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, what: str, extra: str = "train") -> ModuleType:
    """Import `module` or raise ImportError saying which extra provides it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(
            f"{what} needs the optional package {module!r}: pip install 'navdata[{extra}]'"
        ) from None
