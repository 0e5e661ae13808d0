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

A result on a private suite (`navdata.eval.standard.build_private_suite`) also holds
``"private": true``.

``evaluator`` says how the policy's actions were computed: ``exact-1`` (weights: the
exact forward pass of `navdata.eval.exact`, the same bits on every CPU), ``builtin``
(navdata's own policies, exact by construction) or ``code`` (submitted code: navdata
cannot vouch for its bits; see ``determinism``). ``determinism`` (when checked:
`navdata.eval.determinism`) holds ``checked``, ``identical`` and ``first_difference``.
``scored_on`` records the machine (``cpu``: `cpu_model`); it is the one field that
differs between machines, so it is left out of the copy of the summary stored in the
metadata of ``episodes.parquet``, whose bytes are the same everywhere.

``episodes.parquet`` has one row per task (`navdata.eval.harness.EPISODE_COLUMNS`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from navdata.eval.harness import EPISODE_COLUMNS, EvalResult

RESULT_FORMAT = "navdata.result/1"
SUMMARY_FILE = "summary.json"
EPISODES_FILE = "episodes.parquet"


class ResultFileError(ValueError):
    """A result directory that cannot be read (one-line message)."""


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else `platform.processor`), e.g.
    "AMD EPYC" or "Intel(R) Xeon(R) Platinum 8480C", plus the machine architecture."""
    import platform

    name = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "Model")):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    name = name or platform.processor() or "unknown CPU"
    return f"{name} ({platform.machine()})"


MACHINE_FIELDS = ("scored_on",)
"""Summary fields that describe the machine, not the result (`comparable` drops them)."""


def evaluator_of(kind: str | None) -> str:
    """The ``evaluator`` a policy of this kind is scored with (module docstring)."""
    from navdata.eval.exact import EVALUATOR_VERSION

    return {"weights": EVALUATOR_VERSION, "builtin": "builtin"}.get(str(kind), "code")


def comparable(summary: dict[str, Any]) -> dict[str, Any]:
    """`summary` without the machine's fields: equal for the same run on any machine."""
    return {k: v for k, v in summary.items() if k not in MACHINE_FIELDS}


def summary_dict(result: EvalResult, *, machine: bool = True) -> dict[str, Any]:
    """The JSON summary of a result (see module docstring); `machine` False leaves out
    `MACHINE_FIELDS`."""
    from navdata import __version__

    sub = result.extra.get("submission", {})
    extra: dict[str, Any] = {}
    if "determinism" in result.extra:
        extra["determinism"] = result.extra["determinism"]
    if machine:
        extra["scored_on"] = {"cpu": cpu_model()}
    return extra | {
        "evaluator": evaluator_of(sub.get("kind")),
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
    } | ({"private": True} if result.extra.get("private") else {}) | _backend_field(result)


def _backend_field(result: EvalResult) -> dict[str, str]:
    """``{"backend": NAME}`` for a non-kinematic result; nothing for a kinematic one (results
    without the field read as kinematic: `result_backend`)."""
    backend = result.eval_config.get("backend", "kinematic")
    return {} if backend == "kinematic" else {"backend": backend}


def result_backend(summary: dict[str, Any]) -> str:
    """The simulator backend a summary was evaluated on ("kinematic" when not recorded)."""
    backend = summary.get("backend")
    if backend is None:
        backend = (summary.get("eval_config") or {}).get("backend", "kinematic")
    return str(backend)


def summary_json(result: EvalResult, *, machine: bool = True) -> str:
    return json.dumps(summary_dict(result, machine=machine), indent=1, sort_keys=True,
                      allow_nan=False) + "\n"


def check_out_dir(out_dir: str | Path) -> Path:
    """`out_dir` if a result may be written there: not a symlink, nor a non-directory, and
    no symlinked result files inside (one-line `ResultFileError`)."""
    out = Path(out_dir)
    if out.is_symlink():
        raise ResultFileError(f"result directory {out} is a symlink: refusing to write "
                              "through it")
    if out.exists() and not out.is_dir():
        raise ResultFileError(f"result directory {out} exists and is not a directory")
    for name in (SUMMARY_FILE, EPISODES_FILE):
        if (out / name).is_symlink():
            raise ResultFileError(f"{out / name} is a symlink: refusing to write through it")
    return out


def write_result(result: EvalResult, out_dir: str | Path) -> Path:
    """Write ``summary.json`` and ``episodes.parquet`` into `out_dir`; return it. Each file
    is written to a fresh temporary file beside it and renamed into place (never through a
    symlink: `check_out_dir`)."""
    import tempfile

    import pyarrow as pa
    import pyarrow.parquet as pq

    out = check_out_dir(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    check_out_dir(out)
    cols = {c: result.episodes[c] for c in EPISODE_COLUMNS}
    table = pa.table({c: pa.array(np.asarray(v).tolist()) for c, v in cols.items()})
    text = summary_json(result)
    table = table.replace_schema_metadata({"navdata.result": summary_json(result,
                                                                          machine=False)})
    for name, write in ((EPISODES_FILE, lambda f: pq.write_table(table, f)),
                        (SUMMARY_FILE, lambda f: f.write(text.encode()))):
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=out)
        try:
            with os.fdopen(fd, "wb") as f:
                write(f)
            os.chmod(tmp, 0o644)
            os.replace(tmp, out / name)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return out


def _is_num(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _check_group(p: Path, where: str, g: Any) -> None:
    if not isinstance(g, dict):
        raise ResultFileError(f"{p}: {where} is not an object")
    for key in ("success", "spl", "collision", "timeout", "barn", "failed"):
        if key in g and not _is_num(g[key]):
            raise ResultFileError(f"{p}: {where}.{key} is not a number")
    if "success" not in g or "spl" not in g:
        raise ResultFileError(f"{p}: {where} has no success/spl")
    ci = g.get("success_ci")
    if ci is not None and not (isinstance(ci, list) and len(ci) == 2 and all(map(_is_num, ci))):
        raise ResultFileError(f"{p}: {where}.success_ci is not a pair of numbers")
    if "episodes" in g and not (isinstance(g["episodes"], int)
                                and not isinstance(g["episodes"], bool)):
        raise ResultFileError(f"{p}: {where}.episodes is not an integer")


def read_summary(path: str | Path) -> dict[str, Any]:
    """Read and check a ``summary.json`` (or the directory holding it): every field the
    leaderboard uses has the right type, else a one-line `ResultFileError`."""
    p = Path(path)
    if p.is_dir():
        p = p / SUMMARY_FILE
    try:
        if p.stat().st_size > 16 << 20:
            raise ResultFileError(f"result summary {p} is larger than 16 MiB")
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise ResultFileError(f"result summary not found: {p}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ResultFileError(f"cannot read result summary {p}: {e}") from None
    if not isinstance(d, dict) or d.get("format") != RESULT_FORMAT:
        raise ResultFileError(f"{p} is not a {RESULT_FORMAT} summary")
    for key in ("suite", "suite_hash", "policy", "overall", "families"):
        if key not in d:
            raise ResultFileError(f"{p} is missing field {key!r}")
    for key in ("suite", "suite_hash", "policy"):
        if not isinstance(d[key], str) or not d[key]:
            raise ResultFileError(f"{p}: field {key!r} is not a non-empty string")
    for key in ("policy_kind", "suite_version"):
        if d.get(key) is not None and not isinstance(d[key], str):
            raise ResultFileError(f"{p}: field {key!r} is not a string")
    _check_group(p, "overall", d["overall"])
    if not isinstance(d["families"], dict):
        raise ResultFileError(f"{p}: field 'families' is not an object")
    for name, g in d["families"].items():
        _check_group(p, f"families.{name}", g)
    if not isinstance(d.get("backend", "kinematic"), str):
        raise ResultFileError(f"{p}: field 'backend' is not a string")
    if not isinstance(d.get("private", False), bool):
        raise ResultFileError(f"{p}: field 'private' is not true/false")
    if d.get("evaluator") is not None and not isinstance(d["evaluator"], str):
        raise ResultFileError(f"{p}: field 'evaluator' is not a string")
    det = d.get("determinism")
    if det is not None and not (isinstance(det, dict)
                                and isinstance(det.get("identical"), bool)):
        raise ResultFileError(f"{p}: field 'determinism' has no true/false 'identical'")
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
