"""Result files: ``summary.json`` and ``episodes.parquet`` in one directory per run.

``summary.json`` (format ``navdata.result/1``) holds the suite (name, version,
content hash), the navdata version, the policy (id, kind, hash, config), the
isolation the policy ran under, the resolved sim and eval configs, and the
metrics: ``overall`` and ``families.NAME``, each with ``success``,
``collision``, ``timeout``, ``failed``, ``spl``, ``barn``, ``time_to_goal``,
``path_length``, ``min_clearance``, ``smoothness``, their ``*_ci`` 95%
intervals and ``episodes``. It holds nothing that depends on wall-clock time,
so the same policy, suite and configs give the same bytes.

Step limits come from the suite's tasks (``max_steps`` each), not from
``sim_config.max_steps``, which the harness raises to the largest task limit.

``episodes.parquet`` has one row per task (`navdata.eval.harness.EPISODE_COLUMNS`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.harness import EPISODE_COLUMNS, EvalResult

RESULT_FORMAT = "navdata.result/1"
SUMMARY_FILE = "summary.json"
EPISODES_FILE = "episodes.parquet"


class ResultFileError(ValueError):
    """A result directory that cannot be read (one-line message)."""


def summary_dict(result: EvalResult) -> dict[str, Any]:
    """The JSON summary of a result (see module docstring)."""
    from navdata import __version__

    sub = result.extra.get("submission", {})
    return {
        "format": RESULT_FORMAT,
        "navdata_version": __version__,
        "suite": result.suite_name,
        "suite_version": result.extra.get("suite_version"),
        "suite_hash": result.suite_hash,
        "policy": sub.get("id"),
        "policy_kind": sub.get("kind"),
        "policy_hash": sub.get("hash"),
        "policy_config": sub.get("config"),
        "isolation": result.extra.get("isolation"),
        "sim_config": result.sim_config,
        "eval_config": result.eval_config,
        "env_steps": int(result.env_steps),
        "overall": result.summary["overall"],
        "families": result.summary["families"],
    }


def summary_json(result: EvalResult) -> str:
    return json.dumps(summary_dict(result), indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_result(result: EvalResult, out_dir: str | Path) -> Path:
    """Write ``summary.json`` and ``episodes.parquet`` into `out_dir`; return it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cols = {c: result.episodes[c] for c in EPISODE_COLUMNS}
    table = pa.table({c: pa.array(np.asarray(v).tolist()) for c, v in cols.items()})
    table = table.replace_schema_metadata({"navdata.result": summary_json(result)})
    tmp = out / (EPISODES_FILE + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(out / EPISODES_FILE)
    tmp = out / (SUMMARY_FILE + ".tmp")
    tmp.write_text(summary_json(result))
    tmp.replace(out / SUMMARY_FILE)
    return out


def read_summary(path: str | Path) -> dict[str, Any]:
    """Read a ``summary.json`` (or the directory holding it)."""
    p = Path(path)
    if p.is_dir():
        p = p / SUMMARY_FILE
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise ResultFileError(f"result summary not found: {p}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultFileError(f"cannot read result summary {p}: {e}") from None
    if not isinstance(d, dict) or d.get("format") != RESULT_FORMAT:
        raise ResultFileError(f"{p} is not a {RESULT_FORMAT} summary")
    for key in ("suite", "suite_hash", "policy", "overall", "families"):
        if key not in d:
            raise ResultFileError(f"{p} is missing field {key!r}")
    return d


def read_episodes(path: str | Path) -> dict[str, np.ndarray]:
    """Read ``episodes.parquet`` (or the directory holding it) as numpy columns."""
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_dir():
        p = p / EPISODES_FILE
    if not p.is_file():
        raise ResultFileError(f"episodes table not found: {p}")
    t = pq.read_table(p)
    return {name: t.column(name).to_numpy(zero_copy_only=False) for name in t.column_names}
