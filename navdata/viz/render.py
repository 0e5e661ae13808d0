"""Draw one frame of an .rrd recording's map with matplotlib, from the logged data only.

Headless machines cannot screenshot the Rerun viewer; this reads the recording back
with Rerun's own reader (`rerun.chunk.RrdReader`), takes every component under
``<prefix>map/`` at the latest frame <= the one asked for (static data always), and
draws LineStrips2D as lines, Points2D as discs or dots and Arrows2D as arrows, in
the logged colours and radii [m]. What the picture shows is what the file holds.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

KINDS = ("LineStrips2D", "Points2D", "Arrows2D")
BACKGROUND = "#1c1c1e"


def latest_at(path: str | Path, frame: int, prefix: str = "") -> dict[str, dict[str, Any]]:
    """entity -> component -> value at `frame` (latest at or before it; static included)
    for the entities under ``/<prefix>map``."""
    from navdata.viz.record import require_rerun

    require_rerun()
    from rerun.chunk import RrdReader

    root = f"/{prefix}map"
    best: dict[str, dict[str, tuple[float, Any]]] = defaultdict(dict)
    try:
        chunks = RrdReader(str(path)).stream().to_chunks()
    except Exception as e:  # noqa: BLE001 - rerun raises several types for a bad file
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"{path}: not a readable .rrd recording ({msg})") from None
    for ch in chunks:
        ent = ch.entity_path
        if not (ent == root or ent.startswith(root + "/")):
            continue
        b = ch.to_record_batch()
        names = [n for n in b.schema.names if n.split(":")[0] in KINDS]
        if ch.is_static:
            for n in names:
                best[ent][n] = (np.inf, b.column(n)[0].as_py())
            continue
        frames = np.asarray(b.column("frame").to_pylist())
        ok = np.flatnonzero(frames <= frame)
        if not ok.size:
            continue
        for n in names:
            col = b.column(n)
            for i in ok[np.argsort(frames[ok])][::-1]:  # latest non-null row
                if col[int(i)].is_valid:
                    t = float(frames[i])
                    if best[ent].get(n, (-np.inf,))[0] < t or n not in best[ent]:
                        best[ent][n] = (t, col[int(i)].as_py())
                    break
    return {e: {n: v for n, (_, v) in comps.items()} for e, comps in best.items()}


def _rgba(colors: Any, n: int, default: tuple[float, ...]) -> np.ndarray:
    """(n, 4) floats in [0, 1] from packed 0xRRGGBBAA uint32 colours (one or per item)."""
    if not colors:
        return np.tile(np.array(default, float), (n, 1))
    c = np.asarray(colors, np.uint32)
    rgba = np.stack([(c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255, c & 255], -1) / 255.0
    return np.tile(rgba, (n, 1)) if len(rgba) == 1 else rgba[:n]


def _radius(radii: Any, n: int, default: float) -> np.ndarray:
    if not radii:
        return np.full(n, default)
    r = np.asarray(radii, float)
    return np.full(n, r[0]) if len(r) == 1 else r[:n]


def _draw(ax: Any, ent: str, comps: dict[str, Any], pts_per_m: float) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    z = 2 + ent.count("/")
    strips = comps.get("LineStrips2D:strips")
    if strips:
        n = len(strips)
        col = _rgba(comps.get("LineStrips2D:colors"), n, (0.9, 0.9, 0.9, 1.0))
        w = 2 * _radius(comps.get("LineStrips2D:radii"), n, 0.01) * pts_per_m
        ax.add_collection(LineCollection([np.asarray(s) for s in strips], colors=col,
                                         linewidths=np.maximum(w, 0.4), zorder=z))
    pos = comps.get("Points2D:positions")
    if pos:
        p = np.asarray(pos)
        col = _rgba(comps.get("Points2D:colors"), len(p), (1.0, 1.0, 1.0, 1.0))
        rad = _radius(comps.get("Points2D:radii"), len(p), 0.02)
        if rad.max() >= 0.05:
            for (x, y), r, c in zip(p, rad, col, strict=True):
                ax.add_patch(Circle((x, y), r, color=c, zorder=z))
        else:
            ax.scatter(p[:, 0], p[:, 1], s=(2 * rad * pts_per_m) ** 2, c=col, linewidths=0,
                       zorder=z)
    org = comps.get("Arrows2D:origins")
    vec = comps.get("Arrows2D:vectors")
    if org and vec:
        o, v = np.asarray(org), np.asarray(vec)
        col = _rgba(comps.get("Arrows2D:colors"), len(o), (1.0, 1.0, 1.0, 1.0))
        ax.quiver(o[:, 0], o[:, 1], v[:, 0], v[:, 1], color=col, angles="xy",
                  scale_units="xy", scale=1.0, width=0.004, zorder=z + 1)


def _panel(ax: Any, data: dict[str, dict[str, Any]], lo: np.ndarray, hi: np.ndarray,
           width_in: float, title: str) -> None:
    ax.set_facecolor(BACKGROUND)
    pts_per_m = 72.0 * width_in * 0.8 / max(float(hi[0] - lo[0]), 1e-9)
    for ent in sorted(data, key=lambda e: e.count("/")):
        _draw(ax, ent, data[ent], pts_per_m)
    pad = 0.02 * float(max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.tick_params(colors="0.7")
    ax.set_title(title, color="0.9")


def render_frame(path: str | Path, frame: int, out: str | Path, *, prefix: str = "",
                 around: float | None = None, title: str | None = None,
                 dpi: int = 110) -> Path:
    """Draw the map of recording `path` at `frame` to the PNG `out` (dark background,
    like the viewer's); with `around` [m], a second panel shows the square of that
    half-width centred on the robot (marked on the map)."""
    from matplotlib.patches import Rectangle

    from navdata.worlds.plot import import_pyplot

    data = latest_at(path, frame, prefix)
    walls = data.get(f"/{prefix}map/world/walls", {}).get("LineStrips2D:strips")
    if not walls:
        raise ValueError(f"{path}: no /{prefix}map/world/walls at frame {frame}")
    xy = np.concatenate([np.asarray(s).reshape(-1, 2) for s in walls])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    robot = data.get(f"/{prefix}map/robot", {}).get("Points2D:positions")
    zoom = around is not None and bool(robot)
    plt = import_pyplot()
    size = 7.0
    aspect = float(hi[1] - lo[1]) / max(float(hi[0] - lo[0]), 1e-9)
    fig, axes = plt.subplots(1, 2 if zoom else 1, squeeze=False,
                             figsize=(size * (2 if zoom else 1), max(3.0, size * aspect)))
    fig.patch.set_facecolor(BACKGROUND)
    title = title or f"{Path(path).name}, frame {frame}"
    _panel(axes[0, 0], data, lo, hi, size, title)
    if zoom:
        c = np.asarray(robot[0], float)
        a = float(around)  # type: ignore[arg-type]
        axes[0, 0].add_patch(Rectangle(tuple(c - a), 2 * a, 2 * a, fill=False,
                                       edgecolor="yellow", linewidth=1.0, zorder=20))
        _panel(axes[0, 1], data, c - a, c + a, size, f"around the robot (±{a:g} m)")
    from navdata.viz.png import save_figure

    return save_figure(fig, out, dpi, facecolor=fig.get_facecolor())
