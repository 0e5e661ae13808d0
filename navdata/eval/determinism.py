"""Is a scored policy deterministic and batch-independent? Re-run a sample and compare.

The harness steps up to `EvalConfig.batch_size` episodes together and refills slots as
episodes end, so a task's batch neighbours and position depend on the batch size and on
every other episode's length. A policy whose action for one robot depends on the others
(a batch statistic, a shared recurrent state indexed by slot, ...) or on randomness it
does not seed from the task gives episodes that another run, or another machine, cannot
reproduce; its row cannot be checked.

`check_determinism` re-runs an evenly spaced sample of the evaluated tasks in reverse
order with a small batch (so every sampled task gets other neighbours and another slot)
and compares each episode's outcome, length, driven path length, final goal distance
and minimum clearance bit for bit with the scored one. Episodes that a sandbox limit
failed in either run (a time limit depends on the machine's load) are not compared. The
record (``summary.json`` ``"determinism"``)::

    {"checked": 16, "identical": true, "first_difference": null,
     "batch_size": 3, "order": "reversed"}

``first_difference`` names the first task that differed: ``{"task_id", "column",
"scored", "rerun"}``. The weights evaluator is exact and batch-independent by
construction (`navdata.eval.exact`), so for weights the check confirms it; for code it
is the only evidence.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

COMPARED = ("success", "collision", "timeout", "steps", "path_length",
            "final_goal_distance", "min_clearance")
"""Episode columns compared bit for bit."""
DEFAULT_SAMPLE = 16
"""Tasks re-run by default (4 % of a 400-task suite)."""
RERUN_BATCH = 3
"""Batch size of the re-run (different from any sane scoring batch size)."""


def sample_rows(n_rows: int, sample: int) -> list[int]:
    """`sample` evenly spaced row indices of `n_rows` (all when fewer)."""
    if n_rows <= sample:
        return list(range(n_rows))
    return sorted({int(i) for i in np.linspace(0, n_rows - 1, sample).round()})


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return bool(np.float64(a).tobytes() == np.float64(b).tobytes()
                    or (np.isnan(a) and np.isnan(b)))
    return bool(a == b)


def compare(scored: dict[str, np.ndarray], rerun: dict[str, np.ndarray],
            rows: list[int]) -> dict[str, Any]:
    """Compare `rerun` (its own row order) with rows `rows` of `scored` by task index."""
    where = {int(t): r for r, t in enumerate(rerun["task_index"])}
    checked, first = 0, None
    for r in rows:
        task = int(scored["task_index"][r])
        q = where.get(task)
        if q is None:
            continue
        if bool(scored["failed"][r]) or bool(rerun["failed"][q]):
            continue
        checked += 1
        for col in COMPARED:
            a, b = scored[col][r].item(), rerun[col][q].item()
            if not _same(a, b):
                if first is None:
                    first = {"task_id": str(scored["task_id"][r]), "column": col,
                             "scored": a, "rerun": b}
                break
    return {"checked": checked, "identical": first is None, "first_difference": first}


def check_determinism(submission: Any, suite: Any, result: Any, *, sim_config: Any = None,
                      config: Any = None, sample: int = DEFAULT_SAMPLE) -> dict[str, Any]:
    """Re-run `sample` of `result`'s tasks (reversed, batch `RERUN_BATCH`) with a fresh
    copy of `submission` and compare them with the scored episodes (module docstring)."""
    from navdata.eval.harness import EvalConfig, evaluate

    config = config or EvalConfig()
    eps = result.episodes
    rows = sample_rows(len(eps["task_index"]), sample)
    tasks = [int(eps["task_index"][r]) for r in rows][::-1]
    rerun = evaluate(submission, suite, sim_config=sim_config, tasks=tasks,
                     config=dataclasses.replace(config, batch_size=RERUN_BATCH))
    out = compare(eps, rerun.episodes, rows)
    return out | {"batch_size": RERUN_BATCH, "order": "reversed"}


def describe(record: dict[str, Any]) -> str:
    """One line for the terminal and the leaderboard's notes."""
    if record.get("identical"):
        return f"deterministic on {record.get('checked')} re-run episodes"
    d = record.get("first_difference") or {}
    return (f"stochastic or batch-dependent: task {d.get('task_id')} re-ran with "
            f"{d.get('column')} {d.get('rerun')!r} against {d.get('scored')!r} scored")
