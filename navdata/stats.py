"""Statistics every layer may use: SPL, Wilson score intervals, percentile bootstrap.

Plain numpy and the standard library only (no navdata imports), so the experts, the
evaluation metrics, the dataset summary and user scripts compute the same numbers.
All intervals are 95% by default and deterministic (the bootstrap has a fixed seed).
"""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054
"""Two-sided 95% standard-normal quantile."""
BOOTSTRAP_SAMPLES = 2000
"""Bootstrap resamples [count]."""
BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's resampling stream."""


def spl(success: np.ndarray, path: np.ndarray, shortest: np.ndarray) -> np.ndarray:
    """Success weighted by path length (Anderson et al. 2018), (E,) float64.

    ``success · S / max(P, S)`` per episode, with P the driven path length [m] and S the
    shortest collision-free path length [m]; 0 where the episode failed or S is not a
    finite positive length.
    """
    ok = np.asarray(success, bool)
    p = np.asarray(path, np.float64)
    s = np.asarray(shortest, np.float64)
    with np.errstate(invalid="ignore"):
        valid = ok & np.isfinite(s) & (s > 0)
    denom = np.where(valid, np.maximum(p, s), 1.0)
    return np.where(valid, np.where(valid, s, 0.0) / denom, 0.0)


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a rate: k successes in n trials; (nan, nan) for n = 0."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def bootstrap_interval(
    x: np.ndarray, *, samples: int = BOOTSTRAP_SAMPLES, seed: int = BOOTSTRAP_SEED
) -> tuple[float, float]:
    """95% percentile-bootstrap interval of the mean of `x` (NaNs dropped); deterministic.

    (nan, nan) when nothing finite is left; a constant sample gives (x, x).
    """
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan)
    if x.size == 1 or np.all(x == x[0]):
        return (float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(samples, x.size))
    means = x[idx].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return (float(lo), float(hi))
