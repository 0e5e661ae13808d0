"""LEADERBOARD.md, generated from result files (``results/**/summary.json``) only.

One section per suite (name, version, content hash; private suites marked); in it
one row per policy, ranked by overall success then SPL: per-family success / SPL,
overall success with its 95% Wilson interval, SPL, BARN score, collision and timeout
rates. When private results exist, a first table puts each policy's public and private
scores side by side, ranked by the private ones (public suites can be memorised).
Results on another simulator backend than the exact kinematic one (``"backend":
"pybullet"`` in the summary; none recorded reads as kinematic) get their own section
per suite, and a "physics transfer" table per suite puts each policy's kinematic and
pybullet success side by side with the gap.

Within a suite section the rows are grouped by **track** (`track_of`; the rules are in
docs/official-eval.md): *mapless reactive* (weights-only MLP actors: the state in, an
action out, nothing kept between steps: the paper's setting), *learned with memory*
(weights-only actors with a history or a recurrent state) and *open* (any code, which
may build a map from its own scans and odometry and plan on it; the privileged expert
is this track's reference). The ``checks`` column says whether a row can be reproduced:
``exact`` (weights scored with the exact evaluator `navdata.eval.exact`, or navdata's
own builtins), ``non-exact`` (weights scored before it), ``deterministic`` /
``NOT deterministic`` (code, from `navdata.eval.determinism`), ``unchecked``; for a
sandboxed row it adds who enforced the memory limit when the kernel did not (``memory
limit: watcher``: the harness's own count, on a host without a delegated cgroup).

Integrity: every summary must be well-formed (`read_summary`); two result files for
the same policy name, suite and backend are refused (`ResultFileError` naming both); the
reference names (``expert``, ``goal-seeker``, ``random``) belong to the built-in
reference policies only; names and paths are sanitised before they reach Markdown.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from navdata.eval.results import ResultFileError, read_summary, result_backend
from navdata.eval.submission import reserved_look_alike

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
    return [(p, read_summary(p)) for p in sorted(root.rglob("summary.json"))]


def _md(text: Any, limit: int = 80) -> str:
    """`text` safe inside a Markdown table cell in backticks: printable ASCII only, no
    ``|``, backtick, ``<``/``>``; at most `limit` characters."""
    clean = "".join(c if c.isascii() and c.isprintable() and c not in "|`<>\\" else "?"
                    for c in str(text))
    return clean[:limit]


def _fmt(v: Any, digits: int = 2) -> str:
    return "–" if not isinstance(v, (int, float)) or isinstance(v, bool) else f"{v:.{digits}f}"


def _rows(entries: list[tuple[Path, dict[str, Any]]]) -> list[dict[str, Any]]:
    best: dict[str, tuple[Path, dict[str, Any]]] = {}
    for p, d in entries:
        if reserved_look_alike(d["policy"]) is not None and d.get("policy_kind") != "builtin":
            raise ResultFileError(f"{p}: the name {d['policy']!r} is reserved for the "
                                  f"reference policy (this result is a {d.get('policy_kind')!r}"
                                  " submission)")
        if d["policy"] in best:
            raise ResultFileError(f"two results for {_md(d['policy'])!r} on {_md(d['suite'])}: "
                                  f"{best[d['policy']][0]} and {p} (remove or rename one)")
        best[d["policy"]] = (p, d)
    rows = [d | {"_path": p} for p, d in best.values()]
    rows.sort(key=lambda d: (-(d["overall"].get("success") or 0.0),
                             -(d["overall"].get("spl") or 0.0), d["policy"]))
    return rows


def _family_order(names: set[str]) -> list[str]:
    from navdata.worlds import FAMILIES

    return [f for f in FAMILIES if f in names] + sorted(names - set(FAMILIES))


INTRO = (
    "Success rate and SPL per family (success / SPL), overall success with its 95% Wilson "
    "interval, SPL, BARN score, collision and timeout rates. Reference rows: `expert` "
    "(A* + DWA, privileged: it sees the map), `goal-seeker` (turn toward the goal and "
    "drive), `random`; these names are reserved for them.\n",
    "To be scored: `navdata eval --policy P --suite SUITE --out results/NAME`, where P is a "
    "directory with `policy.py` defining `make_policy()`, `module:factory`, or a directory "
    "holding `actor.safetensors` + `actor.json` (an MLP config); code and weights run "
    "sandboxed. The row name is `--name`, else the `--out` directory's name (`NAME`); one "
    "row per name and suite. Tune on `navdata-v1-val` (the default suite); "
    "`navdata-v1-test` is for the final number; then `navdata leaderboard`.\n",
    "Tracks: *mapless reactive* (weights-only MLP actors, the paper's setting), *learned "
    "with memory* (weights-only actors with a history or recurrent state), *open* (any "
    "code; mapping from its own scans allowed). `checks`: `exact` (the exact weights "
    "evaluator or a builtin: the same episodes on every x86-64 CPU), `deterministic` "
    "(code re-run on a sample in other batch positions: identical), `NOT deterministic`, "
    "`non-exact`, `unchecked`. Rules: docs/official-eval.md.\n",
)


TRACKS = ("mapless reactive", "learned with memory", "open")
"""Leaderboard tracks, in display order (docs/official-eval.md)."""
MEMORY_ARCHITECTURES = ("history-mlp", "gru", "lstm")
"""Weights architectures that carry information between steps (the memory track)."""


def track_of(summary: dict[str, Any]) -> str:
    """The track of a result: weights MLP → mapless reactive, weights with memory → learned
    with memory, code → open; builtins by what they use (the expert sees the map: open)."""
    kind = summary.get("policy_kind")
    if kind == "builtin":
        return "open" if summary.get("policy") == "expert" else "mapless reactive"
    if kind == "weights":
        arch = (summary.get("policy_config") or {}).get("architecture")
        return "learned with memory" if arch in MEMORY_ARCHITECTURES else "mapless reactive"
    return "open"


def checks_of(summary: dict[str, Any]) -> str:
    """The ``checks`` cell: can this row be reproduced (module docstring)."""
    from navdata.eval.exact import EVALUATOR_VERSION

    kind = summary.get("policy_kind")
    evaluator = summary.get("evaluator")
    det = summary.get("determinism")
    if isinstance(det, dict) and det.get("identical") is False:
        first = (det.get("first_difference") or {}).get("task_id", "?")
        return f"NOT deterministic (task {_md(first, 40)})"
    if kind == "builtin":
        return "exact"
    if kind == "weights":
        cell = "exact" if evaluator == EVALUATOR_VERSION else "non-exact"
    elif isinstance(det, dict):
        cell = f"deterministic ({int(det.get('checked') or 0)} re-run)"
    else:
        cell = "unchecked"
    iso = summary.get("isolation") or {}
    if iso.get("kind") == "bubblewrap":
        memory = (iso.get("enforcement") or {}).get("memory")
        if memory != "cgroup":  # the harness's watcher, or a result from before it was recorded
            cell += "; memory limit: " + ("watcher" if memory == "watcher" else "not recorded")
    return cell


def _cells(r: dict[str, Any], rank: int, fams: list[str], base: Path | None) -> list[str]:
    o = r["overall"]
    ci = o.get("success_ci") or [None, None]
    fam_cells = []
    for f in fams:
        g = r["families"].get(f)
        fam_cells.append("–" if g is None else f"{_fmt(g['success'])} / {_fmt(g['spl'])}")
    path = r["_path"].resolve().parent
    rel = path.relative_to(base) if base is not None and path.is_relative_to(base) else path
    return [str(rank), f"`{_md(r['policy'])}`", _md(r.get("policy_kind") or "?", 16),
            *fam_cells, f"{_fmt(o['success'])} [{_fmt(ci[0])}, {_fmt(ci[1])}]",
            _fmt(o["spl"]), _fmt(o.get("barn")), _fmt(o.get("collision")),
            _fmt(o.get("timeout")), str(o.get("episodes", "?")), checks_of(r),
            f"`{_md(rel.as_posix(), 200)}`"]


def _score_cells(x: tuple[str, dict] | None) -> tuple[str, str]:
    if x is None:
        return "–", "–"
    return f"`{_md(x[0])}`", f"{_fmt(x[1].get('success'))} / {_fmt(x[1].get('spl'))}"


def _side_by_side(groups: dict[tuple[str, str], list]) -> list[str]:
    """Public vs private scores per policy (only when private results exist)."""
    public: dict[str, tuple[str, dict]] = {}
    private: dict[str, tuple[str, dict]] = {}
    for (suite, _, backend), group in sorted(groups.items()):
        if backend != "kinematic":
            continue
        for _, d in group:
            side = private if d.get("private") else public
            side.setdefault(d["policy"], (suite, d["overall"]))
    if not private:
        return []
    names = sorted(set(public) | set(private), key=lambda n: (
        -(private.get(n, ("", {}))[1].get("success") or 0.0),
        -(private.get(n, ("", {}))[1].get("spl") or 0.0), n))
    lines = ["## Public and private suites\n",
             "The ranking uses the **private** suite: its worlds and tasks come from a secret "
             "seed and never reach a submission, so its scores cannot be memorised. Public "
             "scores are shown beside them.\n",
             "| # | policy | public suite | public success / SPL | private suite | "
             "private success / SPL |", "|---|---|---|---|---|---|"]
    for rank, n in enumerate(names, 1):
        pub, prv = public.get(n), private.get(n)
        cells = [*_score_cells(pub), *_score_cells(prv)]
        lines.append(f"| {rank} | `{_md(n)}` | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _gap(kin: dict[str, Any] | None, phys: dict[str, Any] | None) -> str:
    a = None if kin is None else kin.get("success")
    b = None if phys is None else phys.get("success")
    if not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return "–"
    return f"{b - a:+.2f}"


def _transfer(groups: dict[tuple[str, str, str], list]) -> list[str]:
    """Per suite with non-kinematic results: each policy's kinematic and physics success."""
    suites = sorted({(s, h) for s, h, b in groups if b != "kinematic"})
    if not suites:
        return []
    lines = ["## Physics transfer (sim-to-sim)\n",
             "The same policy and tasks on the exact kinematic simulator and on the pybullet "
             "backend (a wheeled TurtleBot3 with rigid-body dynamics, `--backend pybullet`); "
             "gap = pybullet success − kinematic success. See docs/physics.md.\n"]
    for suite, shash in suites:
        backends = sorted({b for s, h, b in groups if (s, h) == (suite, shash)} - {"kinematic"})
        by: dict[str, dict[str, dict[str, Any]]] = {}
        for b in ("kinematic", *backends):
            for _, d in groups.get((suite, shash, b), []):
                by.setdefault(d["policy"], {})[b] = d["overall"]
        lines.append(f"### {_md(suite)} (hash `{_md(shash[:12])}`)\n")
        head = ["#", "policy", "kinematic success / SPL"]
        for b in backends:
            head += [f"{_md(b, 16)} success / SPL", f"gap ({_md(b, 16)})"]
        lines += ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
        first = backends[0]
        names = sorted(by, key=lambda n: (-((by[n].get(first) or {}).get("success") or 0.0),
                                          -((by[n].get("kinematic") or {}).get("success")
                                            or 0.0), n))
        for rank, n in enumerate(names, 1):
            kin = by[n].get("kinematic")
            cells = [str(rank), f"`{_md(n)}`", _score_cells(("", kin) if kin else None)[1]]
            for b in backends:
                phys = by[n].get(b)
                cells += [_score_cells(("", phys) if phys else None)[1], _gap(kin, phys)]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def render(entries: list[tuple[Path, dict[str, Any]]], base: Path | None = None) -> str:
    """The Markdown text of the leaderboard for these result summaries."""
    lines = [HEADER, "# navdata leaderboard\n", *INTRO]
    by_suite: dict[tuple[str, str, str], list] = {}
    for p, d in entries:
        key = (d["suite"], d["suite_hash"], result_backend(d))
        by_suite.setdefault(key, []).append((p, d))
    if not by_suite:
        lines.append("_No results yet._\n")
    lines += _side_by_side(by_suite)
    lines += _transfer(by_suite)
    for (suite, shash, backend), group in sorted(by_suite.items()):
        rows = _rows(group)
        version = _md(rows[0].get("suite_version") or "?", 16)
        private = " — private" if any(r.get("private") for r in rows) else ""
        if backend != "kinematic":
            private += f" — {_md(backend, 16)} backend"
        fams = _family_order({_md(f, 32) for r in rows for f in r["families"]})
        lines.append(f"## {_md(suite)} (suite version {version}, hash `{_md(shash[:12])}`"
                     f"{private})\n")
        head = ["#", "policy", "kind", *fams, "success (95% CI)", "SPL", "BARN", "collision",
                "timeout", "episodes", "checks", "result"]
        for track in TRACKS:
            in_track = [r for r in rows if track_of(r) == track]
            if not in_track:
                continue
            lines.append(f"### Track: {track}\n")
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "|".join(["---"] * len(head)) + "|")
            for rank, r in enumerate(in_track, 1):
                r = r | {"families": {_md(k, 32): v for k, v in r["families"].items()}}
                lines.append("| " + " | ".join(_cells(r, rank, fams, base)) + " |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_leaderboard(results_dir: str | Path = "results",
                      out: str | Path = "LEADERBOARD.md") -> Path:
    """Regenerate `out` from the result files under `results_dir`; return its path."""
    import os
    import tempfile

    out = Path(out)
    if out.is_symlink():
        raise ResultFileError(f"{out} is a symlink: refusing to write through it")
    text = render(collect(results_dir), base=out.resolve().parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.resolve().parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


REFERENCE_POLICIES = ("expert", "goal-seeker", "random")
"""The leaderboard's fixed rows, re-run by `rerun_reference`."""
REFERENCE_SUITES = {"navdata-v1-test": ".", "navdata-v1-val": "val"}
"""Suites with reference rows → their directory under ``results/``."""


def rerun_reference(results_dir: str | Path = "results",
                    suites: tuple[str, ...] = tuple(REFERENCE_SUITES),
                    policies: tuple[str, ...] = REFERENCE_POLICIES,
                    progress: bool = False) -> list[Path]:
    """Evaluate the reference policies on `suites` and write
    ``results_dir/[SUITE_DIR/]NAME`` for each (after a change to the simulator, the expert
    or a policy config)."""
    from navdata.eval.harness import evaluate
    from navdata.eval.results import write_result
    from navdata.eval.suite import load_suite

    out = []
    for suite in suites:
        loaded = load_suite(suite)
        where = Path(results_dir) / REFERENCE_SUITES.get(suite, suite)
        for name in policies:
            res = evaluate(name, loaded, progress=progress)
            out.append(write_result(res, where / name))
            log.info("%s on %s: success %.3f, spl %.3f", name, suite,
                     res.summary["overall"]["success"], res.summary["overall"]["spl"])
    return out
