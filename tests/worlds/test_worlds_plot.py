"""plot_world / save_world_png draw every layer and write a real PNG."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from navdata.worlds import generate, sample_tasks  # noqa: E402
from navdata.worlds.plot import plot_world, save_world_png  # noqa: E402


def test_plot_world_layers():
    w = generate("office", 2)
    t = sample_tasks(w, 2, 0)
    path = np.stack([t.starts[0, :2], t.goals[0]])
    traj = np.column_stack([np.linspace(1, 3, 10), np.linspace(1, 2, 10), np.zeros(10)])
    ax = plot_world(w, tasks=t, path=path, trajectory=traj, title="x")
    assert ax.get_title() == "x"
    assert len(ax.collections) >= 2  # walls + start arrows
    assert len(ax.patches) == len(w.circles)
    labels = [ln.get_label() for ln in ax.lines]
    assert "path" in labels and "trajectory" in labels
    assert ax.get_xlim()[0] < w.bounds[0] and ax.get_xlim()[1] > w.bounds[2]
    plt.close(ax.figure)


def test_save_world_png(tmp_path):
    out = save_world_png(generate("maze", 1), tmp_path / "sub" / "m.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert plt.get_fignums() == []  # the figure was closed


def test_legend_names_start_goal_and_every_layer():
    w = generate("maze", 1)
    t = sample_tasks(w, 1, 0)
    traj = np.column_stack([np.linspace(1, 3, 10), np.linspace(1, 2, 10)])
    ax = plot_world(w, tasks=t, trajectory=traj)
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert labels == ["trajectory", "start", "goal"]
    plt.close(ax.figure)
    ax = plot_world(w, tasks=sample_tasks(w, 3, 0))
    assert [x.get_text() for x in ax.get_legend().get_texts()] == ["starts", "goals"]
    plt.close(ax.figure)
    ax = plot_world(w)
    assert ax.get_legend() is None  # nothing to name
    plt.close(ax.figure)
