"""The rows both reports read from a directory of runs (`baselines.report` for
BASELINES.md, `baselines.report_precision` for its fp32-against-bf16 section): finished
runs, their learning curves and online figures, and the table cells."""

from __future__ import annotations

import json
import statistics
from collections.abc import Iterator
from pathlib import Path
from typing import Any

LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9)
"""Val corridor success levels at which the env steps to reach them are reported (the
target is the last; the lower ones make the paper's step ratio measurable where no regime
reaches the target within its budget)."""


def read_run(run: Path) -> tuple[dict[str, Any], dict[str, Any]] | None:
    try:
        res = json.loads((run / "result.json").read_text())
        met = json.loads((run / "metrics.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return res, met


def finished_runs(runs: Path) -> Iterator[tuple[Path, dict[str, Any], dict[str, Any]]]:
    """(run directory, result, metrics) of every finished run in `runs`, by name."""
    for run in sorted(p for p in runs.iterdir() if p.is_dir()):
        got = read_run(run)
        if got is not None:
            yield run, *got


def learning_curve(met: dict[str, Any]) -> list[dict[str, Any]]:
    """The online evaluations, preceded by the one at the phase switch (env step 0) when
    the run had an offline phase."""
    evals = [e for e in met["evals"] if e["phase"] == "online"]
    switch = [e for e in met["evals"] if e["phase"] == "offline"][-1:]
    return switch + evals


def steps_to_levels(curve: list[dict[str, Any]], levels: tuple[float, ...] = LEVELS
                    ) -> dict[str, dict[str, Any]]:
    """{level: {"env_steps", "wall_s"}} of the first evaluation at or above each level
    (None where never reached)."""
    out = {}
    for lv in levels:
        hit = next((e for e in curve if e["success"] >= lv - 1e-9), None)
        out[f"{lv:g}"] = {"env_steps": hit["env_steps"] if hit else None,
                          "wall_s": hit["wall_s"] if hit else None}
    return out


def online_row(res: dict[str, Any], met: dict[str, Any]) -> dict[str, Any]:
    """The figures of one online run: steps to each level, final success, its curve."""
    evals = [e for e in met["evals"] if e["phase"] == "online"]
    curve = learning_curve(met)
    return {"steps_to_level": steps_to_levels(curve),
            "env_steps_to_target": res.get("env_steps_to_target"),
            "wall_s_to_target": res.get("wall_s_to_target"),
            "final_success": res.get("final_success"), "best_success": res.get("best_success"),
            "budget": res["budget"], "target": res["target"], "train_seconds": res["train_seconds"],
            "final_train_reward": evals[-1].get("train_reward") if evals else None,
            "curve": [{"env_steps": e["env_steps"], "success": e["success"],
                       "train_reward": e.get("train_reward"),
                       "train_success": e.get("train_success"), "wall_s": e["wall_s"]}
                      for e in curve]}


def mean(xs: list[Any]) -> float | None:
    """The mean of the values that are not None (None if there are none)."""
    xs = [x for x in xs if x is not None]
    return statistics.fmean(xs) if xs else None


def cell(x: Any, nd: int = 2) -> str:
    """A table cell: — for None, floats to `nd` places, thousands separated."""
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:,.{nd}f}"
    return f"{x:,}" if isinstance(x, int) else str(x)


def family_cells(fam: dict[str, Any]) -> str:
    """"corridor / house / office / maze" figures of a per-family dict (— where missing)."""
    return " / ".join(cell(fam.get(k)) for k in ("corridor", "house", "office", "maze"))
