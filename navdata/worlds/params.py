"""Validation helpers for the generators' frozen parameter dataclasses.

Every error names the dataclass and the field, e.g.
``CorridorParams.corridor_width must be >= 0.8 [...], got 0.3``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

from navdata.spec import RobotConfig

T = TypeVar("T")

ROBOT_RADIUS = RobotConfig.radius
"""The robot the generators design for [m] (TurtleBot3 Burger); passages are sized for it."""

MIN_PASSAGE = 0.8
"""Narrowest doorway / passage / obstacle gap a generator may create [m]:
2 × ROBOT_RADIUS (0.21 m) + 0.59 m margin for a planner (the issue asks for >= ~0.8 m)."""


def check_number(
    obj: Any, name: str, *, lo: float | None = None, hi: float | None = None, why: str = ""
) -> None:
    """Raise ValueError unless getattr(obj, name) is a finite number in [lo, hi]."""
    val = getattr(obj, name)
    cls = type(obj).__name__
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise ValueError(f"{cls}.{name} must be a finite number, got {val!r}")
    reason = f" ({why})" if why else ""
    if lo is not None and val < lo:
        raise ValueError(f"{cls}.{name} must be >= {lo}{reason}, got {val!r}")
    if hi is not None and val > hi:
        raise ValueError(f"{cls}.{name} must be <= {hi}{reason}, got {val!r}")


def check_int(obj: Any, name: str, *, lo: int, hi: int) -> None:
    """Raise ValueError unless getattr(obj, name) is an int in [lo, hi]."""
    val = getattr(obj, name)
    if isinstance(val, bool) or not isinstance(val, int):
        raise ValueError(f"{type(obj).__name__}.{name} must be an integer, got {val!r}")
    check_number(obj, name, lo=lo, hi=hi)


def check_range(obj: Any, lo_name: str, hi_name: str, *, lo: float, hi: float) -> None:
    """Check a (min, max) pair of fields: both in [lo, hi] and min <= max. Integer bounds
    make both fields integers."""
    for name in (lo_name, hi_name):
        if isinstance(lo, int) and isinstance(hi, int):
            check_int(obj, name, lo=lo, hi=hi)
        else:
            check_number(obj, name, lo=lo, hi=hi)
    if getattr(obj, lo_name) > getattr(obj, hi_name):
        cls = type(obj).__name__
        raise ValueError(
            f"{cls}.{lo_name} ({getattr(obj, lo_name)}) must be <= {cls}.{hi_name} "
            f"({getattr(obj, hi_name)})"
        )


def make_params(cls: type[T], params: Any) -> T:
    """Build a params dataclass from None, an instance, or a dict of overrides (unknown
    keys are an error naming them and listing the valid ones)."""
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if not isinstance(params, dict):
        raise ValueError(f"{cls.__name__}: params must be a dict, got {type(params).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise ValueError(
            f"{cls.__name__}: unknown parameter(s) {', '.join(unknown)} "
            f"(valid: {', '.join(names)})"
        )
    return cls(**params)
