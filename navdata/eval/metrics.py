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
metrics with a percentile bootstrap (both from `navdata.stats`; fixed seed, so
deterministic). Means of ``time_to_goal`` are over successful episodes only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from navdata.stats import (  # noqa: F401 - re-exported: the metrics' public names
    BOOTSTRAP_SAMPLES,
    BOOTSTRAP_SEED,
    Z95,
    bootstrap_interval,
    spl,
    wilson_interval,
)

RATE_KEYS = ("success", "collision", "timeout", "failed")
MEAN_KEYS = ("spl", "barn", "time_to_goal", "path_length", "min_clearance", "smoothness")


def barn_score(success: np.ndarray, t: np.ndarray, t_opt: np.ndarray) -> np.ndarray:
    """success · t_opt / clip(t, 2 t_opt, 8 t_opt), (E,); 0 where not successful."""
    t_opt = np.asarray(t_opt, np.float64)
    tt = np.clip(np.nan_to_num(np.asarray(t, np.float64), nan=np.inf), 2 * t_opt, 8 * t_opt)
    ok = np.asarray(success, bool) & (t_opt > 0)
    return np.where(ok, t_opt / np.where(tt > 0, tt, 1.0), 0.0)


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
