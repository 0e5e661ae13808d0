"""LEADERBOARD.md, generated from result files (``results/**/summary.json``) only.

One section per suite (name, version, content hash); in it one row per policy,
ranked by overall success then SPL: per-family success / SPL, overall success
with its 95% Wilson interval, SPL, BARN score, collision and timeout rates. When
several result files exist for the same policy and suite, the one whose path
sorts last wins (a deterministic choice; the duplicates are logged).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from navdata.eval.results import ResultFileError, read_summary

log = logging.getLogger(__name__)

HEADER = (
    "<!-- GENERATED FILE: never edit by hand. Regenerate with `navdata leaderboard` "
    "(from results/**/summary.json). -->\n"
)


def collect(results_dir: str | Path) -> list[tuple[Path, dict[str, Any]]]:
    """Every readable result summary under `results_dir`, in path order."""
    root = Path(results_dir)
    if not root.is_dir():
        raise ResultFileError(f"results directory not found: {root}")
    out = []
    for p in sorted(root.rglob("summary.json")):
        try:
            out.append((p, read_summary(p)))
        except ResultFileError as e:
            log.warning("skipping %s", e)
    return out


def _fmt(v: Any, digits: int = 2) -> str:
    return "–" if v is None else f"{float(v):.{digits}f}"


def _rows(entries: list[tuple[Path, dict[str, Any]]]) -> list[dict[str, Any]]:
    best: dict[str, tuple[Path, dict[str, Any]]] = {}
    for p, d in entries:
        if d["policy"] in best:
            log.info("duplicate result for %s on %s: %s replaces %s", d["policy"], d["suite"],
                     p, best[d["policy"]][0])
        best[d["policy"]] = (p, d)
    rows = [d | {"_path": p} for p, d in best.values()]
    rows.sort(key=lambda d: (-(d["overall"].get("success") or 0.0),
                             -(d["overall"].get("spl") or 0.0), d["policy"]))
    return rows


def _family_order(names: set[str]) -> list[str]:
    from navdata.worlds import FAMILIES

    return [f for f in FAMILIES if f in names] + sorted(names - set(FAMILIES))


def render(entries: list[tuple[Path, dict[str, Any]]], base: Path | None = None) -> str:
    """The Markdown text of the leaderboard for these result summaries."""
    lines = [HEADER, "# navdata leaderboard\n",
             "Success rate and SPL per family (success / SPL), overall success with its 95% "
             "Wilson interval, SPL, BARN score, collision and timeout rates. Reference rows: "
             "`expert` (A* + DWA, privileged: it sees the map), `goal-seeker` (turn toward "
             "the goal and drive), `random`.\n",
             "To be scored: `navdata eval --policy P --suite navdata-v1-test --out "
             "results/NAME`, where P is a directory with `policy.py` defining `make_policy()` "
             "(run sandboxed), `module:factory`, or `actor.safetensors` with `actor.json` "
             "(an MLP config) beside it; then `navdata leaderboard`.\n"]
    by_suite: dict[tuple[str, str], list] = {}
    for p, d in entries:
        by_suite.setdefault((d["suite"], d["suite_hash"]), []).append((p, d))
    if not by_suite:
        lines.append("_No results yet._\n")
    for (suite, shash), group in sorted(by_suite.items()):
        rows = _rows(group)
        version = rows[0].get("suite_version") or "?"
        fams = _family_order({f for r in rows for f in r["families"]})
        lines.append(f"## {suite} (suite version {version}, hash `{shash[:12]}`)\n")
        head = ["#", "policy", "kind", *fams, "success (95% CI)", "SPL", "BARN", "collision",
                "timeout", "episodes", "result"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "|".join(["---"] * len(head)) + "|")
        for rank, r in enumerate(rows, 1):
            o = r["overall"]
            ci = o.get("success_ci") or [None, None]
            fam_cells = []
            for f in fams:
                g = r["families"].get(f)
                fam_cells.append("–" if g is None else f"{_fmt(g['success'])} / {_fmt(g['spl'])}")
            path = r["_path"].resolve().parent
            rel = path.relative_to(base) if base is not None and path.is_relative_to(base) else path
            cells = [str(rank), f"`{r['policy']}`", str(r.get("policy_kind", "?")), *fam_cells,
                     f"{_fmt(o['success'])} [{_fmt(ci[0])}, {_fmt(ci[1])}]", _fmt(o["spl"]),
                     _fmt(o.get("barn")), _fmt(o.get("collision")), _fmt(o.get("timeout")),
                     str(o.get("episodes", "?")), f"`{rel.as_posix()}`"]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_leaderboard(results_dir: str | Path = "results",
                      out: str | Path = "LEADERBOARD.md") -> Path:
    """Regenerate `out` from the result files under `results_dir`; return its path."""
    out = Path(out)
    text = render(collect(results_dir), base=out.resolve().parent)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    return out


REFERENCE_POLICIES = ("expert", "goal-seeker", "random")
"""The leaderboard's fixed rows, re-run by `rerun_reference`."""


def rerun_reference(results_dir: str | Path = "results", suite: str = "navdata-v1-test",
                    policies: tuple[str, ...] = REFERENCE_POLICIES) -> list[Path]:
    """Evaluate the reference policies on `suite` and write ``results_dir/NAME`` for each
    (after a change to the simulator, the expert or a policy config)."""
    from navdata.eval.harness import evaluate
    from navdata.eval.results import write_result
    from navdata.eval.suite import load_suite

    loaded = load_suite(suite)
    out = []
    for name in policies:
        res = evaluate(name, loaded)
        out.append(write_result(res, Path(results_dir) / name))
        log.info("%s: success %.3f, spl %.3f", name, res.summary["overall"]["success"],
                 res.summary["overall"]["spl"])
    return out

