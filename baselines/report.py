"""Results of the baseline runs: JSON a script can check, BASELINES.md and the plots.

    python -m baselines.report --runs out/runs --out results/baselines   # collect + render
    python -m baselines.report --out results/baselines --render-only     # re-render only

Collect reads every ``RUNS/*/result.json`` + ``metrics.json`` (written by
`baselines.train`) into ``offline.json`` (regime ``offline``: the paper's Table I
figures, val success per family, loss curves) and ``regimes.json`` (online regimes:
per seed the steps and wall time to the target, final success and the learning curve;
per regime the aggregate; the paper's claims beside ours), and ``--walltime-runs`` (the
pretrain-per runs made alone on the machine) into ``walltime.json``, and ``--precision-runs``
(fp32 against bf16, `baselines.report_precision`) into ``precision.json``. Render writes
BASELINES.md (generated, never edited by hand) and PNGs under ``docs/img/`` from those files only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

from baselines.io import write_json
from baselines.report_rows import (  # noqa: F401 - steps_to_levels is part of the report API
    LEVELS,
    family_cells,
    finished_runs,
    steps_to_levels,
)
from baselines.report_rows import cell as _f
from baselines.report_rows import mean as _mean
from baselines.report_rows import online_row as _online_row

REGIMES = ("scratch", "per-expert", "pretrain-per", "rlpd")
PAPER = {"step_ratio": 5.0, "reward_ratio": 2.0,
         "source": "Yang et al., 'Avoidance Navigation Based on Offline Pre-Training RL': "
                   "pre-training + prioritized expert replay needs ~20% of the training steps "
                   "(< 4 h vs > 2 days) and earns ~2x the episode reward"}
IMG = Path("docs/img")


def collect(runs: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    offline, online = [], []
    for run, res, met in finished_runs(runs):
        cfg = res["config"]
        tr = cfg["train"]
        algo = tr["algo"]
        if algo == "td3bc" and cfg.get("td3bc", {}).get("bc_alpha") == 0:
            algo = "td3bc, alpha=0 (BC)"
        base = {"run": run.name, "algo": algo, "seed": tr["seed"],
                "dataset": cfg["dataset"], "train": tr}
        if tr["regime"] == "offline":
            offline.append({**base, **_offline_row(res, met)})
        else:
            online.append({**base, "regime": tr["regime"], **_online_row(res, met)})
    machine = {"machine": f"{platform.machine()}, {os.cpu_count()} cores",
               "note": "shared build machine (other jobs running); wall times are loaded"}
    off = {"runs": offline, **machine}
    reg = {"runs": online, "regimes": _aggregate(online), "paper": PAPER, **machine}
    reg["claims"] = _claims(reg["regimes"])
    return off, reg


def collect_walltime(runs: Path) -> dict[str, Any] | None:
    """``walltime.json``: pretrain-per runs made one at a time on an otherwise idle machine,
    each stopping at the target (`baselines/benchmark.sh` stage ``walltime``)."""
    if not runs.is_dir():
        return None
    rows = []
    for run, res, _ in finished_runs(runs):
        tr = res["config"]["train"]
        rows.append({"run": run.name, "regime": tr["regime"], "seed": tr["seed"],
                     "dataset": res["config"]["dataset"]["name"],
                     "offline_updates": res["budget"]["offline_updates"],
                     "env_steps_to_target": res["env_steps_to_target"],
                     "wall_s_to_target": res["wall_s_to_target"],
                     "target": res["target"]})
    if not rows:
        return None
    return {"runs": rows, "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "note": "one run at a time, nothing else running, each stopped at the target"}


def best_checkpoint(runs: Path) -> Path:
    """``RUN/best/actor.safetensors`` of the run with the highest best eval success
    (val corridor tasks; ties: the run listed first)."""
    best, score = None, -1.0
    for run, res, _ in finished_runs(runs):
        if (res.get("best_success") or 0.0) > score:
            best, score = run, res.get("best_success") or 0.0
    if best is None:
        raise SystemExit(f"no finished runs in {runs}")
    return best / "best" / "actor.safetensors"


def collect_test(results: Path) -> list[dict[str, Any]]:
    """The learner's `navdata eval` results on the test suite (``RESULTS/test-*/``)."""
    rows = []
    for summ in sorted(results.glob("test-*/summary.json")):
        d = json.loads(summ.read_text())
        rows.append({"name": summ.parent.name, "policy": d["policy"], "suite": d["suite"],
                     "success": d["overall"]["success"], "spl": d["overall"]["spl"],
                     "collision": d["overall"]["collision"],
                     "families": {k: v["success"] for k, v in d["families"].items()},
                     "result": str(summ.parent)})
    return rows


def _offline_row(res: dict[str, Any], met: dict[str, Any]) -> dict[str, Any]:
    return {"table1": res.get("offline_losses"), "updates": res["updates"],
            "wall_s": res["train_seconds"],
            "val_success": (res.get("final_eval") or {}).get("families"),
            "val_success_overall": (res.get("final_eval") or {}).get("success"),
            "curve": [{k: r[k] for k in ("updates", "actor_loss", "critic_loss", "q")}
                      for r in met["offline"]]}


def _budget(r: dict[str, Any]) -> tuple[str, int, int, str]:
    init = r["train"].get("init_from") or ""
    name = re.sub(r"-s\d+$", "-s*", Path(init).parent.name) if init else ""  # seeds together
    return r["algo"], r["budget"]["offline_updates"], r["budget"]["online_env_steps"], name


def _groups(rows: list[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    """(label, runs) per regime, algorithm and budget. The comparison's learner is the
    algorithm of most pretrain-per runs; each regime's group with that algorithm and its
    most common budget is labelled with the regime's name, any other as
    ``regime [algo] (offline+online)`` (or ``(init: RUN, +online)``)."""
    algos = [r["algo"] for r in rows if r["regime"] == "pretrain-per"] or [r["algo"]
                                                                            for r in rows]
    main_algo = max(sorted(set(algos)), key=algos.count) if algos else ""
    out = []
    for regime in REGIMES:
        rs = [r for r in rows if r["regime"] == regime]
        count = Counter(_budget(r) for r in rs)
        seen = set()  # algorithms whose most common budget is labelled already
        for b in sorted(count, key=lambda b: (b[0] != main_algo, -count[b], b)):
            algo, off, on, init = b
            label = regime + ("" if algo == main_algo else f" [{algo}]")
            if init:
                label += f" (init: {init}, +{on})"
            elif algo in seen:
                label += f" ({off}+{on})"
            seen.add(algo)
            out.append((label, [r for r in rs if _budget(r) == b]))
    return out


def _aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out = {}
    for regime, rs in _groups(rows):
        steps = [r["env_steps_to_target"] for r in rs]
        out[regime] = {
            "seeds": [r["seed"] for r in rs],
            "reached": sum(s is not None for s in steps),
            "env_steps_to_target": steps,
            "env_steps_to_target_mean": _mean(steps) if all(s is not None for s in steps)
            else None,
            "wall_s_to_target": [r["wall_s_to_target"] for r in rs],
            "final_success_mean": _mean([r["final_success"] for r in rs]),
            "best_success_mean": _mean([r["best_success"] for r in rs]),
            "final_train_reward_mean": _mean([r["final_train_reward"] for r in rs]),
            "budget": rs[0]["budget"],
            "steps_to_level": _levels_mean(rs),
        }
    return out


def _levels_mean(rs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per level: how many seeds reached it, and the mean env steps / wall seconds when
    every seed did (else None)."""
    out = {}
    for lv in (f"{x:g}" for x in LEVELS):
        got = [(r.get("steps_to_level") or {}).get(lv, {}) for r in rs]
        steps = [g.get("env_steps") for g in got]
        every = bool(got) and all(s is not None for s in steps)
        out[lv] = {"reached": sum(s is not None for s in steps), "env_steps": steps,
                   "env_steps_mean": _mean(steps) if every else None,
                   "wall_s_mean": _mean([g.get("wall_s") for g in got]) if every else None}
    return out


def _claims(agg: dict[str, Any]) -> dict[str, Any]:
    """pretrain-per against every other group: the step ratio to the target (or, where the
    other never got there in some seed, a lower bound counting its budget for those
    seeds) and the ratio of the mean final training-episode rewards."""
    ours = agg.get("pretrain-per", {})

    def ratio(a: float | None, b: float | None) -> float | None:
        return a / b if a is not None and b is not None and a > 0 and b > 0 else None

    out: dict[str, Any] = {}
    mine = ours.get("env_steps_to_target_mean")
    for other in (k for k in agg if not k.startswith("pretrain-per")):
        o = agg[other]
        out[f"step_ratio_{other}_over_pretrain_per"] = ratio(
            o.get("env_steps_to_target_mean"), mine)
        bound = None
        if o.get("env_steps_to_target_mean") is None and mine:
            budget = o["budget"]["online_env_steps"]
            bound = _mean([budget if x is None else x for x in o["env_steps_to_target"]]) / mine
        out[f"step_ratio_{other}_over_pretrain_per_at_least"] = bound
        out[f"reward_ratio_pretrain_per_over_{other}"] = ratio(
            ours.get("final_train_reward_mean"), o.get("final_train_reward_mean"))
    out["note"] = ("a ratio is null where a regime did not reach the target within its "
                   "budget in every seed (then `at least` counts the budget for the seeds "
                   "that did not), or a mean reward is not positive")
    out["levels"] = _level_ratios(agg)
    return out


def _level_ratios(agg: dict[str, Any]) -> dict[str, Any]:
    """Step ratios other / pretrain-per at every success level both reached in all seeds.

    pretrain-per reaching a level at env step 0 (its offline policy is already there) has
    no finite ratio: it is reported as ``"inf"`` with the other regime's steps."""
    ours = (agg.get("pretrain-per") or {}).get("steps_to_level") or {}
    out: dict[str, Any] = {}
    for lv, mine in ours.items():
        row = {"pretrain-per": mine["env_steps_mean"]}
        for other in (k for k in agg if not k.startswith("pretrain-per")):
            theirs = ((agg.get(other) or {}).get("steps_to_level") or {}).get(lv) or {}
            a, b = theirs.get("env_steps_mean"), mine["env_steps_mean"]
            row[other] = a
            row[f"ratio_{other}"] = (None if a is None or b is None
                                     else "inf" if b == 0 else a / b)
        out[lv] = row
    return out


# --- rendering ---------------------------------------------------------------------------

def render(off: dict[str, Any], reg: dict[str, Any], path: Path,
           test: list[dict[str, Any]] | None = None, lr: dict[str, Any] | None = None,
           wall: dict[str, Any] | None = None, prec: dict[str, Any] | None = None) -> None:
    from baselines.report_precision import precision_section

    # regimes in REGIMES order however the JSON was written (write_json sorts keys)
    reg = {**reg, "regimes": dict(sorted(
        reg["regimes"].items(), key=lambda kv: (REGIMES.index(kv[0].split(" ")[0]), kv[0])))}
    lines = ["<!-- GENERATED FILE: never edit by hand. Regenerate with "
             "`python -m baselines.report` (from results/baselines/*.json). -->", "",
             "# navdata baselines", "",
             "The reference learner (`baselines/`, see docs/baselines.md) on navdata: offline "
             "pre-training (the paper's Algorithm 1), then online fine-tuning in the batched "
             "simulator (Algorithm 2) in four regimes. Every number comes from "
             "`results/baselines/offline.json` and `regimes.json`, produced by "
             "`bash baselines/benchmark.sh` (exact commands there).", "",
             f"Machine: {off.get('machine')}; {off.get('note')}.", "",
             "## Offline pre-training (paper Table I)", "",
             "| algorithm | dataset | updates | wall [s] | actor loss min / max / end | "
             "critic loss min / max / end | val success: corridor / house / office / maze |",
             "|---|---|---:|---:|---|---|---|"]
    for r in off["runs"]:
        t = r["table1"] or {}
        al, cl = t.get("actor_loss", {}), t.get("critic_loss", {})
        fam = r["val_success"] or {}
        lines.append(
            f"| {r['algo']} | {r['dataset']['name']} | {_f(r['updates'])} | {_f(r['wall_s'], 0)} | "
            f"{_f(al.get('min'))} / {_f(al.get('max'))} / {_f(al.get('end'))} | "
            f"{_f(cl.get('min'))} / {_f(cl.get('max'))} / {_f(cl.get('end'))} | "
            + family_cells(fam) + " |")
    seen = {r["dataset"]["name"]: r["dataset"] for r in off["runs"]}
    lines += ["", "Datasets: " + "; ".join(
        f"`{d['name']}` v{d['version']}: {_f(d['episodes'])} episodes, {_f(d['frames'])} "
        f"frames, manifest sha256 `{d['hash'][:12]}`" for d in seen.values()) + ". Critic "
              "loss is summed over the critics (2 for td3/td3bc/sac, 1 for ddpg); wall "
              "seconds are training time on the shared machine.",
              "", "![offline losses](docs/img/baselines_offline_losses.png)", "",
              "## Online fine-tuning: the four regimes", "",
              "Target: success >= "
              f"{_target(reg)} on the corridor tasks of navdata-v1-val; `—` = not reached "
              "within the budget.", "",
              "| regime | seeds | reached | env steps to target (per seed) | wall s to target "
              "| final success (mean) | best success (mean) | final train-episode reward (mean) "
              "| budget (offline updates, online env steps) |",
              "|---|---|---:|---|---|---:|---:|---:|---|"]
    for name, a in reg["regimes"].items():
        b = a["budget"]
        lines.append(
            f"| {name} | {a['seeds']} | {a['reached']}/{len(a['seeds'])} | "
            f"{', '.join(_f(x) for x in a['env_steps_to_target'])} | "
            f"{', '.join(_f(x, 0) for x in a['wall_s_to_target'])} | "
            f"{_f(a['final_success_mean'])} | {_f(a['best_success_mean'])} | "
            f"{_f(a['final_train_reward_mean'], 1)} | "
            f"{_f(b['offline_updates'])}, {_f(b['online_env_steps'])} |")
    c, agg = reg["claims"], reg["regimes"]
    lines += _levels_section(agg, c)

    def steps(r: str) -> str:
        a = agg.get(r)
        if not a:
            return "not run"
        if a["env_steps_to_target_mean"] is not None:
            return f"{a['env_steps_to_target_mean']:,.0f} env steps"
        n = a["budget"]["online_env_steps"]
        return f"{a['reached']}/{len(a['seeds'])} seeds reached it in {n:,}"

    def reward(r: str) -> str:
        return _f((agg.get(r) or {}).get("final_train_reward_mean"), 1)

    lines += ["", "### The paper's claims beside ours", "",
              "| claim | paper | navdata ratio | navdata values |", "|---|---:|---:|---|"]
    for other in (k for k in agg if not k.startswith("pretrain-per")):
        got = c.get(f"step_ratio_{other}_over_pretrain_per")
        low = c.get(f"step_ratio_{other}_over_pretrain_per_at_least")
        shown = _f(got) if got is not None else f"≥ {_f(low, 1)}" if low is not None else "—"
        lines.append(f"| env steps to {_target(reg)}: {other} / pretrain-per "
                     f"| ~{PAPER['step_ratio']:.0f}x (> 2 days vs < 4 h) | {shown} "
                     f"| {other}: {steps(other)}; pretrain-per: {steps('pretrain-per')} |")
    for other in (k for k in agg if not k.startswith("pretrain-per")):
        lines.append(f"| episode reward pretrain-per / {other} | ~{PAPER['reward_ratio']:.0f}x "
                     f"| {_f(c.get(f'reward_ratio_pretrain_per_over_{other}'))} "
                     f"| mean final train-episode reward: pretrain-per "
                     f"{reward('pretrain-per')}, {other} {reward(other)} |")
    lines += ["",
              f"{c.get('note', '')}.", "",
              "![online success and reward](docs/img/baselines_online.png)", ""]
    lines += (_walltime_section(wall) + precision_section(prec) + _test_section(test or [])
              + _lr_section(lr))
    path.write_text("\n".join(lines))


def _walltime_section(wall: dict[str, Any] | None) -> list[str]:
    if not wall:
        return []
    out = ["## Pipeline wall time with the machine to itself (`walltime.json`)", "",
           f"{wall['machine']}: {wall['note']}. The wall times in the table above come from "
           "runs made two at a time beside other jobs.", "",
           "| run | seed | offline updates | env steps to target | wall s to target |",
           "|---|---:|---:|---:|---:|"]
    for r in wall["runs"]:
        out.append(f"| {r['run']} | {r['seed']} | {_f(r['offline_updates'])} | "
                   f"{_f(r['env_steps_to_target'])} | {_f(r['wall_s_to_target'], 0)} |")
    return [*out, ""]


def _levels_section(agg: dict[str, Any], claims: dict[str, Any]) -> list[str]:
    """Env steps to every success level per regime, and the step ratios at each level."""
    levels = [f"{x:g}" for x in LEVELS]
    out = ["", "### Env steps to each val corridor success level", "",
           "Mean online env steps over the seeds (seeds that reached it / seeds); `—`: not "
           "every seed reached it. Env step 0 is the pre-trained policy before any online "
           "step.", "",
           "| regime | " + " | ".join(f"{float(lv):.0%}" for lv in levels) + " |",
           "|---|" + "---:|" * len(levels)]
    for name, a in agg.items():
        cells = []
        for lv in levels:
            d = (a.get("steps_to_level") or {}).get(lv)
            if d is None:
                cells.append("")
                continue
            cells.append(f"{_f(d['env_steps_mean'], 0)} ({d['reached']}/{len(a['seeds'])})")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    ratios = claims.get("levels") or {}
    others = [k for k in agg if not k.startswith("pretrain-per")]
    if ratios and others:
        out += ["", "Step ratio other regime / pretrain-per at each level (paper: ~5x; `inf`: "
                "pretrain-per was there before its first online step; `—`: one of the two "
                "did not reach it in every seed):", "",
                "| level | " + " | ".join(f"{o} / pretrain-per" for o in others) + " |",
                "|---|" + "---:|" * len(others)]
        for lv in levels:
            r = ratios.get(lv) or {}
            out.append(f"| {float(lv):.0%} | " + " | ".join(
                _f(r.get(f"ratio_{o}")) for o in others) + " |")
    return out


def _test_section(test: list[dict[str, Any]]) -> list[str]:
    out = ["## Zero-shot on navdata-v1-test (also on LEADERBOARD.md)", "",
           "Goal: >= 95% success on corridor and >= 85% on each of house, office, maze.", "",
           "| policy | corridor | house | office | maze | overall | SPL | collision | result |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in test:
        f = r["families"]
        out.append(f"| `{r['policy']}` | " + " | ".join(
            _f(f.get(k)) for k in ("corridor", "house", "office", "maze"))
            + f" | {_f(r['success'])} | {_f(r['spl'])} | {_f(r['collision'])} | "
              f"`{r['result']}` |")
    if not test:
        out.append("| (not evaluated yet) | | | | | | | | |")
    return [*out, ""]


def _lr_section(lr: dict[str, Any] | None) -> list[str]:
    if not lr:
        return []
    out = [f"## Learning rate ({lr['algo']}, {lr['updates']} offline updates, "
           "`python -m baselines.lr_sweep`)", "",
           "| lr | BC error init -> end | TD loss init -> end | mean Q(data) end | "
           "val corridor success |", "|---:|---|---|---:|---:|"]
    for r in lr["rows"]:
        i, e = r["init"], r["end"]
        out.append(f"| {r['lr']:g} | {_f(i['bc_mse'], 3)} -> {_f(e['bc_mse'], 3)} | "
                   f"{_f(i['td_loss'], 1)} -> {_f(e['td_loss'], 1)} | {_f(e['q_data'], 1)} | "
                   f"{_f(r['val_corridor_success'])} |")
    return [*out, ""]


def _target(reg: dict[str, Any]) -> str:
    for r in reg["runs"]:
        return f"{r['target']['success']:.0%}"
    return "90%"


def plot(off: dict[str, Any], reg: dict[str, Any], img: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    img.mkdir(parents=True, exist_ok=True)
    datasets = sorted({r["dataset"]["name"] for r in off["runs"]})
    fig, axes = plt.subplots(2, max(1, len(datasets)), figsize=(5 * max(1, len(datasets)), 6),
                             squeeze=False)
    for j, ds in enumerate(datasets):
        for r in (r for r in off["runs"] if r["dataset"]["name"] == ds):
            u = [p["updates"] for p in r["curve"]]
            axes[0, j].plot(u, [p["actor_loss"] for p in r["curve"]], label=r["algo"])
            axes[1, j].plot(u, [p["critic_loss"] for p in r["curve"]], label=r["algo"])
        axes[0, j].set_title(f"offline, {ds}: actor loss")
        axes[1, j].set_title("critic loss")
        axes[1, j].set_yscale("log")
        axes[1, j].set_xlabel("gradient updates")
        axes[0, j].legend()
    fig.tight_layout()
    p1 = img / "baselines_offline_losses.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for regime, rs in _groups(reg["runs"]):
        curves = [r["curve"] for r in rs if r["curve"]]
        if not curves:
            continue
        n = min(len(c) for c in curves)
        x = np.array([[p["env_steps"] for p in c[:n]] for c in curves]).mean(0)
        for ax, key in zip(axes, ("success", "train_reward"), strict=True):
            y = np.array([[np.nan if p[key] is None else p[key] for p in c[:n]]
                          for c in curves], float)
            if np.isnan(y).all():
                continue
            with warnings.catch_warnings():  # columns before the first finished episode
                warnings.simplefilter("ignore", RuntimeWarning)
                m, lo, hi = np.nanmean(y, 0), np.nanmin(y, 0), np.nanmax(y, 0)
            (line,) = ax.plot(x, m, label=f"{regime} ({len(curves)} seeds)")
            ax.fill_between(x, lo, hi, alpha=0.2, color=line.get_color())
    axes[0].set_title("val corridor success (band: min-max over seeds)")
    axes[1].set_title("training episode reward (last 100 episodes)")
    for ax in axes:
        ax.set_xlabel("online env steps")
    axes[0].legend()
    fig.tight_layout()
    p2 = img / "baselines_online.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]


def main(argv: list[str] | None = None) -> int:
    from baselines.report_precision import collect_precision, plot_precision

    ap = argparse.ArgumentParser(prog="python -m baselines.report", description=__doc__)
    ap.add_argument("--runs", type=Path, default=Path("out/runs"))
    ap.add_argument("--out", type=Path, default=Path("results/baselines"))
    ap.add_argument("--markdown", type=Path, default=Path("BASELINES.md"))
    ap.add_argument("--img", type=Path, default=IMG)
    ap.add_argument("--walltime-runs", type=Path, default=Path("out/runs-walltime"),
                    help="runs of the walltime stage (pretrain-per alone, to the target)")
    ap.add_argument("--precision-runs", type=Path, default=Path("out/runs-precision"),
                    help="runs of the precision stage (pretrain-per in fp32 and bf16)")
    ap.add_argument("--render-only", action="store_true")
    ap.add_argument("--print-best", action="store_true",
                    help="print the best/ actor of the run with the best val success, exit")
    a = ap.parse_args(argv)
    if a.print_best:
        print(best_checkpoint(a.runs))
        return 0
    if a.render_only:
        off = json.loads((a.out / "offline.json").read_text())
        reg = json.loads((a.out / "regimes.json").read_text())
    else:
        off, reg = collect(a.runs)
        a.out.mkdir(parents=True, exist_ok=True)
        write_json(a.out / "offline.json", off)
        write_json(a.out / "regimes.json", reg)
        wall = collect_walltime(a.walltime_runs)
        if wall is not None:
            write_json(a.out / "walltime.json", wall)
        prec = collect_precision(a.precision_runs)
        if prec is not None:
            write_json(a.out / "precision.json", prec)
    wall_path, prec_path = a.out / "walltime.json", a.out / "precision.json"
    wall = json.loads(wall_path.read_text()) if wall_path.is_file() else None
    prec = json.loads(prec_path.read_text()) if prec_path.is_file() else None
    lr_path = a.out / "lr_sweep.json"
    lr = json.loads(lr_path.read_text()) if lr_path.is_file() else None
    render(off, reg, a.markdown, collect_test(a.out), lr, wall, prec)
    plot(off, reg, a.img)
    plot_precision(prec, a.img)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
