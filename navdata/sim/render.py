"""Fast RGB frames of a navigation episode, drawn with numpy (no matplotlib per frame).

`FrameRenderer.frame` draws, on a fixed-size canvas (`RenderConfig.width` x `height`, the
world letterboxed into it, +y up): free space white, walls black, circles grey (cached
per world), the lidar rays that hit something light blue with their end points blue, the
driven trajectory orange from a green start dot, the goal a red disc of the goal
tolerance, and the robot a dark-blue disc of its radius with a white heading line. The
canvas size is fixed whatever the world, so frames of consecutive episodes can go into
one video (gymnasium's `RecordVideo`); both sides are multiples of 16 for video codecs.

`HumanWindow` shows frames in a matplotlib window (`render_mode="human"`), or refuses
with one line when no interactive display is available.
"""

from __future__ import annotations

import math
import os
import sys
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from navdata.sim.config import SimConfig
from navdata.worlds.world import World

__all__ = ["FrameRenderer", "HumanWindow", "RenderConfig", "RenderError", "Trails",
           "display_available"]

WHITE = np.array([255, 255, 255], np.uint8)
WALL = np.array([20, 20, 20], np.uint8)
CIRCLE = np.array([140, 140, 140], np.uint8)
RAY = np.array([200, 225, 250], np.uint8)
HIT = np.array([30, 100, 230], np.uint8)
TRAIL = np.array([255, 127, 14], np.uint8)
START = np.array([44, 160, 44], np.uint8)
GOAL = np.array([214, 39, 40], np.uint8)
ROBOT = np.array([20, 50, 120], np.uint8)


class RenderError(RuntimeError):
    """Rendering is not possible here (one-line message saying what to do instead)."""


@dataclass(frozen=True)
class RenderConfig:
    """How frames are drawn."""

    width: int = 512
    """Frame width [px] (a multiple of 16)."""
    height: int = 512
    """Frame height [px] (a multiple of 16)."""
    margin: int = 8
    """Blank border around the world's bounds [px]."""
    ray_every: int = 6
    """Draw every k-th lidar ray that hits something (0: none; the end points of all hits
    are always drawn). Each ray costs ~100 px of drawing."""
    cache_worlds: int = 16
    """Backgrounds (drawn worlds) kept per renderer [count]."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 32 <= v <= 4096 and v % 16 == 0):
                raise ValueError(f"RenderConfig.{name} must be a multiple of 16 in [32, 4096]")
        if not 0 <= self.margin < min(self.width, self.height) // 4:
            raise ValueError("RenderConfig.margin must be >= 0 and below a quarter of the size")
        if self.ray_every < 0:
            raise ValueError("RenderConfig.ray_every must be >= 0")
        if self.cache_worlds < 1:
            raise ValueError("RenderConfig.cache_worlds must be >= 1")


@dataclass(frozen=True)
class _View:
    """World [m] -> pixel transform: col = c0 + s·x, row = r0 − s·y."""

    scale: float  # [px/m]
    c0: float
    r0: float

    def px(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points [m] -> (..., 2) float (row, col) [px]."""
        xy = np.asarray(xy, np.float64)
        return np.stack([self.r0 - self.scale * xy[..., 1], self.c0 + self.scale * xy[..., 0]],
                        axis=-1)


class FrameRenderer:
    """Draws (H, W, 3) uint8 frames of robots in worlds (see the module docstring).

    Args:
        sim_config: robot radius, goal tolerance and lidar geometry come from it.
        config: canvas size and layers.
    """

    def __init__(self, sim_config: SimConfig | None = None,
                 config: RenderConfig | None = None) -> None:
        self.sim_config = sim_config if sim_config is not None else SimConfig()
        self.config = config if config is not None else RenderConfig()
        b = self.sim_config.lidar.beams
        ang = np.arange(b) * (2.0 * np.pi / b)  # beam k at k·2π/B CCW from the heading
        self._beam_angles = ang
        self._cache: OrderedDict[str, tuple[np.ndarray, np.ndarray, _View]] = OrderedDict()

    def view(self, world: World) -> _View:
        """The letterboxing transform of `world` on this canvas."""
        c = self.config
        xmin, ymin, xmax, ymax = world.bounds
        s = min((c.width - 2 * c.margin) / (xmax - xmin), (c.height - 2 * c.margin) / (ymax - ymin))
        c0 = (c.width - s * (xmax - xmin)) / 2 - s * xmin
        r0 = (c.height + s * (ymax - ymin)) / 2 + s * ymin
        return _View(s, c0, r0)

    def background(self, world: World) -> tuple[np.ndarray, np.ndarray, _View]:
        """The drawn world (read-only (H, W, 3) uint8), its free pixels ((H, W) bool) and
        its view, cached by content hash."""
        key = world.content_hash
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        c = self.config
        v = self.view(world)
        img = np.empty((c.height, c.width, 3), np.uint8)
        img[:] = WHITE
        for cx, cy, r in world.circles:
            (row, col), = v.px(np.array([[cx, cy]]))
            fill_disc(img, row, col, max(r * v.scale, 1.0), CIRCLE)
        if len(world.segments):
            seg = v.px(world.segments.reshape(-1, 2, 2))
            draw_segments(img, seg[:, 0], seg[:, 1], WALL, thick=True)
        free = (img == WHITE).all(axis=2)
        img.setflags(write=False)
        free.setflags(write=False)
        self._cache[key] = (img, free, v)
        if len(self._cache) > c.cache_worlds:
            self._cache.popitem(last=False)
        return img, free, v

    def frame(self, world: World, pose: np.ndarray, goal: np.ndarray,
              trajectory: np.ndarray | None = None, scan: np.ndarray | None = None) -> np.ndarray:
        """One frame: robot at `pose` (3,) [m, m, rad] driving to `goal` (2,) [m], after
        `trajectory` (T, >=2) [m] (positions since the episode start), seeing `scan` (B,)
        ranges [m]. Returns a new (height, width, 3) uint8 array."""
        bg, free, v = self.background(world)
        img = bg.copy()
        rob = self.sim_config.robot
        pose = np.asarray(pose, np.float64)
        (pr, pc), = v.px(pose[None, :2])
        if scan is not None:
            self._draw_scan(img, free, v, pose, np.asarray(scan, np.float64))
        if trajectory is not None and len(trajectory):
            t = v.px(np.asarray(trajectory, np.float64)[:, :2])
            if len(t) > 1:
                draw_segments(img, t[:-1], t[1:], TRAIL)
            fill_disc(img, t[0, 0], t[0, 1], 2.5, START)
        (gr, gc), = v.px(np.asarray(goal, np.float64)[None, :2])
        fill_disc(img, gr, gc, max(self.sim_config.goal_tolerance * v.scale, 3.0), GOAL)
        rad = max(rob.radius * v.scale, 3.0)
        fill_disc(img, pr, pc, rad, ROBOT)
        head = np.array([[pr - rad * math.sin(pose[2]), pc + rad * math.cos(pose[2])]])
        draw_segments(img, np.array([[pr, pc]]), head, WHITE)
        return img

    def _draw_scan(self, img: np.ndarray, free: np.ndarray, v: _View, pose: np.ndarray,
                   scan: np.ndarray) -> None:
        hit = scan < self.sim_config.lidar.range_max
        if not hit.any():
            return
        ang = pose[2] + self._beam_angles
        ends = np.stack([pose[0] + scan * np.cos(ang), pose[1] + scan * np.sin(ang)], axis=1)
        e = v.px(ends)
        k = self.config.ray_every
        if k:
            ray = hit.copy()
            ray[np.arange(len(ray)) % k != 0] = False
            o = np.broadcast_to(v.px(pose[None, :2]), e[ray].shape)
            rows, cols = segment_pixels(o, e[ray], *img.shape[:2])
            keep = free[rows, cols]  # rays never paint over walls
            img[rows[keep], cols[keep]] = RAY
        rows, cols = _clip_rc(np.rint(e[hit]).astype(np.int64), *img.shape[:2])
        img[rows, cols] = HIT
        img[np.minimum(rows + 1, img.shape[0] - 1), cols] = HIT


class Trails:
    """Per-env positions since each episode's start, (N, max_steps + 1, 2) [m] in one array."""

    def __init__(self, n: int, max_steps: int) -> None:
        self._xy = np.zeros((n, max_steps + 1, 2))
        self._len = np.zeros(n, np.int64)

    def restart(self, ids: np.ndarray, pose: np.ndarray) -> None:
        """Envs `ids` start new episodes at `pose[ids]` ((N, 3) poses)."""
        ids = np.asarray(ids, np.int64)
        self._xy[ids, 0] = pose[ids, :2]
        self._len[ids] = 1

    def extend(self, pose: np.ndarray, moved: np.ndarray) -> None:
        """Append `pose[i]` for every env with `moved[i]` ((N,) bool)."""
        ids = np.flatnonzero(moved & (self._len < self._xy.shape[1]))
        self._xy[ids, self._len[ids]] = pose[ids, :2]
        self._len[ids] += 1

    def get(self, i: int) -> np.ndarray:
        """(T, 2) positions of env `i`'s current episode [m]."""
        return self._xy[i, : self._len[i]]


class HumanWindow:
    """A matplotlib window that shows frames (render_mode="human")."""

    def __init__(self, fps: float) -> None:
        self.fps = float(fps)
        self._plt = _interactive_pyplot()
        self._fig: Any = None
        self._im: Any = None

    def show(self, frame: np.ndarray) -> None:
        plt = self._plt
        if self._fig is None or not plt.fignum_exists(self._fig.number):
            self._fig, ax = plt.subplots(figsize=(frame.shape[1] / 100, frame.shape[0] / 100))
            ax.set_axis_off()
            self._fig.subplots_adjust(0, 0, 1, 1)
            self._im = ax.imshow(frame)
            plt.show(block=False)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._fig is not None:
            self._plt.close(self._fig)
            self._fig = None


def display_available() -> bool:
    """Whether a window can be opened: macOS and Windows always; elsewhere only with an X11
    or Wayland display (`DISPLAY` / `WAYLAND_DISPLAY` set)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _interactive_pyplot() -> Any:
    """pyplot with an interactive backend, or RenderError (headless machine)."""
    if not display_available():
        raise RenderError(
            "render_mode='human' needs a display (DISPLAY/WAYLAND_DISPLAY is not set): use "
            "render_mode='rgb_array', e.g. with gymnasium.wrappers.RecordVideo")
    try:
        import matplotlib
        import matplotlib.pyplot as plt
    except ImportError:
        raise RenderError("render_mode='human' needs matplotlib") from None
    backend = str(matplotlib.get_backend()).lower()
    headless = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
    if backend in headless or "inline" in backend:
        raise RenderError(
            f"render_mode='human' needs a display, but matplotlib's backend is {backend!r} "
            "(no display here?): use render_mode='rgb_array', e.g. with "
            "gymnasium.wrappers.RecordVideo")
    return plt


# --- numpy rasterisation ---------------------------------------------------------------


def segment_pixels(p0: np.ndarray, p1: np.ndarray, h: int, w: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (rows, cols) of the segments p0[k] -> p1[k] ((K, 2) (row, col) [px]), sampled
    at most one pixel apart, clipped to an h x w canvas (duplicates possible)."""
    p0 = np.asarray(p0, np.float64)
    d = np.asarray(p1, np.float64) - p0
    n = np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1  # samples per segment
    n = np.minimum(n, 4 * (h + w))  # a segment far off the canvas is not sampled finer
    seg = np.repeat(np.arange(len(n)), n)
    first = np.cumsum(n) - n
    t = (np.arange(n.sum()) - first[seg]) / np.maximum(n[seg] - 1, 1)
    pts = np.rint(p0[seg] + t[:, None] * d[seg]).astype(np.int64)
    return _clip_rc(pts, h, w)


def draw_segments(img: np.ndarray, p0: np.ndarray, p1: np.ndarray, color: np.ndarray,
                  thick: bool = False) -> None:
    """Draw segments ((K, 2) (row, col) [px] ends) in `color`, 1 px wide (2 px if thick)."""
    if not len(p0):
        return
    h, w = img.shape[:2]
    rows, cols = segment_pixels(p0, p1, h, w)
    img[rows, cols] = color
    if thick:
        img[np.minimum(rows + 1, h - 1), cols] = color
        img[rows, np.minimum(cols + 1, w - 1)] = color


def fill_disc(img: np.ndarray, row: float, col: float, radius: float, color: np.ndarray) -> None:
    """Fill the disc of `radius` [px] centred at (`row`, `col`) [px], clipped to the canvas."""
    h, w = img.shape[:2]
    r0, r1 = max(int(row - radius), 0), min(int(row + radius) + 2, h)
    c0, c1 = max(int(col - radius), 0), min(int(col + radius) + 2, w)
    if r0 >= r1 or c0 >= c1:
        return
    rr = np.arange(r0, r1)[:, None] - row
    cc = np.arange(c0, c1)[None, :] - col
    img[r0:r1, c0:c1][rr * rr + cc * cc <= radius * radius] = color


def _clip_rc(pts: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    keep = (pts[:, 0] >= 0) & (pts[:, 0] < h) & (pts[:, 1] >= 0) & (pts[:, 1] < w)
    return pts[keep, 0], pts[keep, 1]
