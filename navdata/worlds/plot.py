"""Matplotlib drawings of worlds, tasks, paths and trajectories (Agg backend, no display).

Walls black, circles grey, start a green dot with an arrow along its heading, goal a red
star, planned path blue dashed, driven trajectory orange; a legend names each layer drawn.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from navdata.worlds.tasks import Tasks
from navdata.worlds.world import World

__all__ = ["IMAGE_SUFFIXES", "plot_world", "save_world_png"]

IMAGE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg")
"""Image formats `save_world_png` and the CLI's `--out` write (chosen by the suffix)."""


def import_pyplot():
    """matplotlib.pyplot, on the Agg backend unless one was chosen already."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_world(
    world: World,
    ax: Any = None,
    *,
    tasks: Tasks | None = None,
    path: np.ndarray | None = None,
    trajectory: np.ndarray | None = None,
    title: str | None = None,
) -> Any:
    """Draw `world` (and optionally tasks, a path (P, 2) and a trajectory (T, >=2)) on
    `ax` (a new figure's axes if None); returns the axes."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    plt = import_pyplot()
    if ax is None:
        w, h = world.size
        scale = 8.0 / max(w, h)
        _, ax = plt.subplots(figsize=(max(3.0, w * scale) + 0.5, max(3.0, h * scale) + 0.5))
    seg = world.segments
    if len(seg):
        ax.add_collection(LineCollection(seg.reshape(-1, 2, 2), colors="black", linewidths=1.2))
    for cx, cy, r in world.circles:
        ax.add_patch(Circle((cx, cy), r, facecolor="0.55", edgecolor="0.3", linewidth=0.5))
    if path is not None and len(path):
        p = np.asarray(path)
        ax.plot(p[:, 0], p[:, 1], "--", color="tab:blue", linewidth=1.0, label="path")
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], "-", color="tab:orange", linewidth=1.2, label="trajectory")
    if tasks is not None:
        s, g = tasks.starts, tasks.goals
        ax.quiver(s[:, 0], s[:, 1], np.cos(s[:, 2]), np.sin(s[:, 2]), color="tab:green",
                  angles="xy", scale_units="xy", scale=2.0, width=0.006, zorder=3)
        ax.plot(s[:, 0], s[:, 1], "o", color="tab:green", markersize=4, zorder=3,
                label="start" if len(s) == 1 else "starts")
        ax.plot(g[:, 0], g[:, 1], "*", color="tab:red", markersize=11, zorder=3,
                label="goal" if len(g) == 1 else "goals")
    xmin, ymin, xmax, ymax = world.bounds
    pad = 0.02 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else f"{world.family} seed {world.seed}")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return ax


def save_world_png(world: World, path: str | Path, *, dpi: int = 100, **kw: Any) -> Path:
    """Plot `world` (keywords as `plot_world`) and write an image to `path` (format from
    its suffix, one of `IMAGE_SUFFIXES`; PNG for the usual `.png`)."""
    plt = import_pyplot()
    ax = plot_world(world, **kw)
    fig = ax.figure
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
