"""Render the dataset card: ``cards/dataset_card.md`` (a `string.Template`) -> README.md.

The template lives in the repository's top-level ``cards/`` and ships inside the wheel
(`navdata.resources`), so a checkout and a wheel install render the same card; a missing
template is an OSError naming the path.
"""

from __future__ import annotations

import string
from pathlib import Path
from typing import Any

from navdata.dataset import format as fmt
from navdata.resources import resource_dir

TEMPLATE_PATH = resource_dir("cards") / "dataset_card.md"


def size_category(n: int) -> str:
    for lim, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"),
                      (1_000_000, "100K<n<1M"), (10_000_000, "1M<n<10M")):
        if n < lim:
            return name
    return "10M<n<100M"


def render_card(meta: dict[str, Any], summary: dict[str, Any], template: Path | None = None) -> str:
    """README.md text: the template filled with the facts of this dataset."""
    path = template or TEMPLATE_PATH
    try:
        text = path.read_text()
    except OSError as e:
        raise OSError(f"dataset card template {path}: {e.strerror or e}") from None
    preset = meta["preset"]
    lidar = meta["sim"]["lidar"]
    feats = fmt.frame_features(lidar["beams"], lidar["state_beams"])
    rows = ["| feature | dtype | shape |", "| --- | --- | --- |"]
    rows += [f"| `{k}` | {f.dtype} | {list(f.shape)} |" for k, f in feats.items()]
    ret = summary.get("return", {"mean": 0.0, "std": 0.0})
    lo, hi = meta["seed_split"]["train"]
    values = {
        "preset": preset["name"],
        "version": preset["version"],
        "driver": preset["driver"],
        "noise_std": preset["noise_std"],
        "random_prob": preset["random_prob"],
        "beams": lidar["beams"],
        "state_beams": lidar["state_beams"],
        "state_dim": lidar["state_beams"] + 4,
        "dt": meta["sim"]["dt"],
        "fps": fmt.FPS,
        "v_max": meta["sim"]["robot"]["v_max"],
        "w_max": meta["sim"]["robot"]["w_max"],
        "episodes": summary["episodes"],
        "frames": summary["frames"],
        "size_category": size_category(int(summary["frames"])),
        "families": ", ".join(f"{k} ({v})" for k, v in summary.get("families", {}).items()),
        "success_rate": f"{100 * summary.get('success_rate', 0.0):.1f} %",
        "return_mean": f"{ret['mean']:.2f}",
        "return_std": f"{ret['std']:.2f}",
        "causes": ", ".join(f"{k} {v}" for k, v in summary.get("causes", {}).items()),
        "seed_split": f"[{lo}, {hi})",
        "navdata_version": meta["navdata_version"],
        "features_table": "\n".join(rows),
        "cause_codes": ", ".join(f"{k} = {v}" for k, v in fmt.CAUSES.items()),
    }
    return string.Template(text).substitute(values)
