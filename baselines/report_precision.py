"""``precision.json``: the same pretrain-per runs in float32 and in bfloat16 matmuls.

Written by `baselines.report` from ``--precision-runs`` (`baselines/benchmark.sh` stage
``precision``: per seed, ``--precision fp32`` and ``--precision bf16`` running at the same
time, so both see the same load). It answers two questions with the trainer's own
results: does bf16 learn what fp32 learns (val success at the switch, to the target,
at the end, per family), and how much sooner it gets there (training seconds, updates per
training second).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from baselines.report_rows import cell as _f
from baselines.report_rows import family_cells, finished_runs
from baselines.report_rows import mean as _mean
from baselines.report_rows import online_row as _online_row

PRECISIONS = ("fp32", "bf16")
"""`--precision` values in report order (the trainer's are `baselines.td3.PRECISIONS`;
this module stays free of torch)."""


def collect_precision(runs: Path) -> dict[str, Any] | None:
    """Rows per run and per-precision means; None when `runs` holds no finished run."""
    if not runs.is_dir():
        return None
    rows = []
    for run, res, met in finished_runs(runs):
        tr = res["config"]["train"]
        online = _online_row(res, met)
        switch = [e["success"] for e in met["evals"] if e["phase"] == "offline"][-1:]
        losses = res.get("offline_losses") or {}
        rows.append({
            "run": run.name, "precision": tr.get("precision", "fp32"), "seed": tr["seed"],
            "updates": res["updates"], "train_seconds": res["train_seconds"],
            "updates_per_train_s": res["updates"] / res["train_seconds"],
            "offline_critic_loss_end": (losses.get("critic_loss") or {}).get("end"),
            "offline_actor_loss_end": (losses.get("actor_loss") or {}).get("end"),
            "success_at_switch": switch[0] if switch else None,
            "final_val_families": (res.get("final_eval") or {}).get("families"),
            **{k: online[k] for k in ("env_steps_to_target", "wall_s_to_target",
                                      "best_success", "final_success", "curve")}})
    if not rows:
        return None
    by = {}
    for prec in PRECISIONS:
        rs = [r for r in rows if r["precision"] == prec]
        if rs:
            by[prec] = {"seeds": [r["seed"] for r in rs], **{
                f"{k}_mean": _mean([r[k] for r in rs]) for k in (
                    "train_seconds", "updates_per_train_s", "success_at_switch",
                    "best_success", "final_success", "offline_critic_loss_end")},
                "reached_target": sum(r["env_steps_to_target"] is not None for r in rs),
                "wall_s_to_target": [r["wall_s_to_target"] for r in rs]}
    pairs = [(a, b) for a in rows for b in rows if a["seed"] == b["seed"]
             and a["precision"] == "fp32" and b["precision"] == "bf16"]
    ratio = {
        "updates_per_train_s_bf16_over_fp32": [
            round(b["updates_per_train_s"] / a["updates_per_train_s"], 3) for a, b in pairs],
        "wall_s_to_target_fp32_over_bf16": [
            round(a["wall_s_to_target"] / b["wall_s_to_target"], 3)
            if a["wall_s_to_target"] and b["wall_s_to_target"] else None for a, b in pairs]}
    return {"runs": rows, "by_precision": by, "per_seed_ratios": ratio,
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "note": "each seed's fp32 and bf16 runs ran at the same time on the shared "
                    "machine (the same load for both); wall seconds are training time"}


def precision_section(prec: dict[str, Any] | None) -> list[str]:
    """BASELINES.md's section on ``precision.json``."""
    if not prec:
        return []
    out = ["## bf16 matmuls against fp32 (`precision.json`)", "",
           f"{prec['machine']}: {prec['note']}. The same pretrain-per run (TD3+BC, the "
           "regimes' budget) with `--precision fp32` and `--precision bf16` (the 256 x 256 "
           "layers' matmuls in bfloat16, docs/baselines.md).", "",
           "| run | updates / train s | val corridor at switch | env steps to target | "
           "wall s to target | best | final | final val: corridor / house / office / maze |",
           "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in prec["runs"]:
        fam = r["final_val_families"] or {}
        out.append(f"| {r['run']} | {_f(r['updates_per_train_s'], 1)} | "
                   f"{_f(r['success_at_switch'])} | {_f(r['env_steps_to_target'])} | "
                   f"{_f(r['wall_s_to_target'], 0)} | {_f(r['best_success'])} | "
                   f"{_f(r['final_success'])} | "
                   + family_cells(fam) + " |")
    rat = prec["per_seed_ratios"]
    out += ["", "Per seed, bf16 / fp32 updates per training second: "
            + ", ".join(_f(x, 2) for x in rat["updates_per_train_s_bf16_over_fp32"])
            + "; fp32 / bf16 wall seconds to the target: "
            + ", ".join(_f(x, 2) for x in rat["wall_s_to_target_fp32_over_bf16"]) + ".", "",
            "![fp32 and bf16](docs/img/baselines_precision.png)", ""]
    return out


def plot_precision(prec: dict[str, Any] | None, img: Path) -> Path | None:
    """Val corridor success against env steps, fp32 and bf16: the mean over seeds, the
    seeds' range shaded."""
    if not prec:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 4))
    for color, name in zip(("C0", "C1"), PRECISIONS, strict=True):
        curves = [r["curve"] for r in prec["runs"] if r["precision"] == name and r["curve"]]
        if not curves:
            continue
        n = min(len(c) for c in curves)
        x = np.array([[p["env_steps"] for p in c[:n]] for c in curves]).mean(0)
        y = np.array([[p["success"] for p in c[:n]] for c in curves])
        ax.plot(x, y.mean(0), color=color, label=f"{name} ({len(curves)} seeds)")
        ax.fill_between(x, y.min(0), y.max(0), color=color, alpha=0.2)
    ax.set_xlabel("online env steps")
    ax.set_ylabel("val corridor success")
    ax.set_title("pretrain-per: fp32 vs bf16 matmuls")
    ax.legend(fontsize=8)
    fig.tight_layout()
    img.mkdir(parents=True, exist_ok=True)
    path = img / "baselines_precision.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
