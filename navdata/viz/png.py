"""Static pictures of episodes (matplotlib, no display): for documents and CI.

One panel per episode: the world (`navdata.worlds.plot.plot_world`), the driven
trajectory, start and goal, and one scan drawn as points at its real ranges from the
pose it was taken at, with the robot's footprint and heading there.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navdata.viz.frames import EpisodeFrames
from navdata.worlds.tasks import Tasks


def _frame_index(ep: EpisodeFrames, frame: int) -> int:
    n = ep.steps + 1
    if not -n <= frame < n:
        raise ValueError(f"--frame {frame} out of range: the episode has frames 0..{n - 1}")
    return frame % n


def draw_episode(ep: EpisodeFrames, ax: object, frame: int = -1) -> object:
    """Draw `ep` on matplotlib axes with the scan of `frame` (negative: from the end)."""
    from matplotlib.patches import Circle

    from navdata.worlds.plot import plot_world

    k = _frame_index(ep, frame)
    tasks = Tasks(ep.start[None], ep.goal[None])
    plot_world(ep.world, ax, tasks=tasks, trajectory=ep.pose, title=ep.label)
    pts = ep.scan_world()[k]
    hit = ep.scan[k] < ep.sim.lidar.range_max - 1e-4
    ax.plot(pts[hit, 0], pts[hit, 1], ".", color="tab:red", markersize=2.0,
            label=f"scan, frame {k}", zorder=4)
    x, y, th = ep.pose[k]
    r = ep.sim.robot.radius
    ax.add_patch(Circle((x, y), r, facecolor="tab:blue", alpha=0.5, edgecolor="tab:blue",
                        zorder=5, label=f"robot, frame {k}"))
    ax.plot([x, x + 2 * r * np.cos(th)], [y, y + 2 * r * np.sin(th)], "-", color="tab:blue",
            linewidth=1.5, zorder=5)
    ax.legend(loc="best", fontsize=7, framealpha=0.8)
    return ax


def save_episodes_png(episodes: Sequence[EpisodeFrames], path: str | Path, *, frame: int = -1,
                      dpi: int = 110) -> Path:
    """One panel per episode side by side, written to `path` (PNG)."""
    from navdata.worlds.plot import import_pyplot

    if not episodes:
        raise ValueError("no episodes to draw")
    for ep in episodes:
        _frame_index(ep, frame)
    plt = import_pyplot()
    n = len(episodes)
    cols = min(n, 3)
    rows = -(-n // cols)
    w, h = episodes[0].world.size
    panel = 5.0
    fig, axes = plt.subplots(rows, cols, figsize=(cols * panel, rows * panel * min(1.5, h / w)),
                             squeeze=False)
    for ax, ep in zip(axes.ravel(), episodes, strict=False):
        draw_episode(ep, ax, frame)
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    return save_figure(fig, path, dpi)


def save_figure(fig: Any, path: str | Path, dpi: int, **savefig: Any) -> Path:
    """Lay out, write (creating the directory) and close a matplotlib figure."""
    from navdata.worlds.plot import import_pyplot

    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, **savefig)
    import_pyplot().close(fig)
    return out
