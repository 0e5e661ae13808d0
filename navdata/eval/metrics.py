"""Per-episode metrics and their aggregation with 95% confidence intervals.

Per episode (`episode_metrics`, batched over E episodes):

* ``success``, ``collision``, ``timeout``, ``failed`` (the policy failed: raised,
  hung, bad output; ``failure_reason`` says why): exactly one is true;
* ``path_length`` [m]: distance driven; ``shortest_path`` [m]: the shortest
  collision-free path for the robot's radius (precomputed in the suite);
* ``spl`` = success · shortest / max(path, shortest) (Anderson et al. 2018);
* ``time_to_goal`` [s]: steps · dt on success, NaN otherwise;
* ``min_clearance`` [m]: smallest distance from the robot's disc to an obstacle;
* ``smoothness`` [rad/s]: mean |Δω| between consecutive applied commands;
* ``barn`` = success · t_opt / clip(t, 2 t_opt, 8 t_opt), t_opt = shortest / v_max
  (the BARN challenge score, Xiao et al. 2022).

Aggregates (`summarize`): rates with Wilson score intervals, means of continuous
metrics with a percentile bootstrap (fixed seed, so deterministic). Means of
``time_to_goal`` are over successful episodes only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

Z95 = 1.959963984540054
RATE_KEYS = ("success", "collision", "timeout", "failed")
MEAN_KEYS = ("spl", "barn", "time_to_goal", "path_length", "min_clearance", "smoothness")
BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 0


def spl(success: np.ndarray, path: np.ndarray, shortest: np.ndarray) -> np.ndarray:
    """Success weighted by path length, (E,)."""
    s = np.asarray(success, np.float64)
    denom = np.maximum(np.asarray(path, np.float64), np.asarray(shortest, np.float64))
    return np.where(s > 0, s * np.asarray(shortest) / np.where(denom > 0, denom, 1.0), 0.0)


def barn_score(success: np.ndarray, t: np.ndarray, t_opt: np.ndarray) -> np.ndarray:
    """success · t_opt / clip(t, 2 t_opt, 8 t_opt), (E,); 0 where not successful."""
    t_opt = np.asarray(t_opt, np.float64)
    tt = np.clip(np.nan_to_num(np.asarray(t, np.float64), nan=np.inf), 2 * t_opt, 8 * t_opt)
    ok = np.asarray(success, bool) & (t_opt > 0)
    return np.where(ok, t_opt / np.where(tt > 0, tt, 1.0), 0.0)


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials."""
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
    """95% percentile-bootstrap interval of the mean (NaNs dropped); deterministic."""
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


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def summarize_group(ep: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Aggregate one group of episodes: rates (Wilson) and means (bootstrap), JSON-able."""
    n = int(len(ep["success"]))
    out: dict[str, Any] = {"episodes": n}
    for key in RATE_KEYS:
        k = int(np.asarray(ep[key], bool).sum())
        out[key] = _num(k / n) if n else None
        out[f"{key}_ci"] = [_num(v) for v in wilson_interval(k, n)]
    for key in MEAN_KEYS:
        x = np.asarray(ep[key], np.float64)
        finite = x[np.isfinite(x)]
        out[key] = _num(float(finite.mean())) if finite.size else None
        out[f"{key}_ci"] = [_num(v) for v in bootstrap_interval(x)]
    return out


def summarize(ep: Mapping[str, np.ndarray], families: Sequence[str] | None = None) -> dict:
    """``{"overall": {...}, "families": {name: {...}}}`` over an episodes table."""
    fam = np.asarray(ep["family"]).astype(str)
    names = list(families) if families is not None else sorted(set(fam.tolist()))
    groups = {}
    for name in names:
        mask = fam == name
        groups[name] = summarize_group({k: np.asarray(v)[mask] for k, v in ep.items()})
    return {"overall": summarize_group(ep), "families": groups}
