"""Rerun recordings of `EpisodeFrames`: the map, the robot, the scan and the time series.

Entity paths (``P`` is empty for the sequential layout and ``episode_<k>`` side by
side)::

    P/map/world/walls        LineStrips2D   the world's segments          [m]
    P/map/world/obstacles    LineStrips2D   circle outlines               [m]
    P/map/start, P/map/goal  Arrows2D / Points2D (goal radius = goal tolerance)
    P/map/robot              Points2D       footprint (radius = robot radius), per frame
    P/map/robot/heading      Arrows2D       heading, per frame
    P/map/trajectory         LineStrips2D   the path driven so far, per frame
    P/map/scan               Points2D       scan returns in the world frame, per frame
    P/scan/points            Points2D       all beams in the robot frame, per frame
    P/plots/velocity/{v,w}   Scalars        applied v [m/s], ω [rad/s] of step t
    P/plots/reward/{distance,collision,velocity,arrive,total}   Scalars, step t
    P/plots/return           Scalars        return after step t
    P/plots/min_range        Scalars        min(scan) [m], per frame
    P/info                   TextDocument   the episode's label and info

Timelines: ``frame`` (sequence; frame t = the observation before action t, as in the
dataset; frame T = the final observation) and ``sim_time`` (duration, frame · dt [s]).
Sequential: episodes follow each other on the same paths, frame numbers continue;
per-episode constants (world, goal) are logged at the episode's first frame, so the
viewer shows the world of the episode under the cursor. Side by side: every episode
under its own prefix, all starting at frame 0. Per-frame data goes in with
`send_columns` (one call per entity and episode).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from navdata.dataset.format import REWARD_TERMS
from navdata.viz.frames import EpisodeFrames, scan_robot_points

log = logging.getLogger(__name__)

LAYOUTS = ("sequential", "side-by-side")
APP_ID = "navdata"

WALL = (225, 225, 225)
OBSTACLE = (160, 160, 160)
ROBOT = (60, 140, 255, 160)
HEADING = (255, 230, 90)
TRAJECTORY = (255, 150, 40)
SCAN = (255, 60, 60)
GOAL = (60, 200, 90, 150)
START = (60, 200, 90)

# Hook for extra per-episode layers (the expert's path and candidates): called with
# (rec, episode number, frames, prefix, first frame).
Extra = Callable[[Any, int, EpisodeFrames, str, int], None]


def require_rerun() -> Any:
    """Import rerun, or raise a one-line error naming the extra."""
    try:
        import rerun as rr
    except ImportError:
        raise ImportError("Rerun recordings need rerun-sdk: pip install 'navdata[viz]'",
                          name="rerun") from None
    return rr


def has_display() -> bool:
    """Whether a viewer window can open (macOS/Windows, or X11/Wayland on Linux)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def episode_prefix(layout: str, k: int) -> str:
    """Entity-path prefix of episode number k (0-based, in the order given)."""
    return f"episode_{k}/" if layout == "side-by-side" else ""


def circle_outline(circles: np.ndarray, n: int = 32) -> list[np.ndarray]:
    """(C, 3) circles (cx, cy, r) -> C closed (n + 1, 2) polylines [m]."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    ring = np.stack([np.cos(a), np.sin(a)], axis=-1)
    return [c[:2] + c[2] * ring for c in np.asarray(circles).reshape(-1, 3)]


def step_times(rr: Any, frames: np.ndarray, dt: float) -> list[Any]:
    """The two time columns (frame, sim_time = frame · dt [s]) of `frames`."""
    return [rr.TimeColumn("frame", sequence=frames),
            rr.TimeColumn("sim_time", duration=frames.astype(np.float64) * dt)]


def log_episode(rec: Any, ep: EpisodeFrames, prefix: str = "", first_frame: int = 0) -> int:
    """Log one episode starting at frame `first_frame`; returns the frame after its last."""
    rr = require_rerun()
    t = ep.steps
    frames = first_frame + np.arange(t + 1, dtype=np.int64)
    step_idx = step_times(rr, frames[:-1], ep.sim.dt)
    all_idx = step_times(rr, frames, ep.sim.dt)
    _log_constants(rr, rec, ep, prefix, first_frame)
    pos = ep.pose[:, :2]
    heading = 2.0 * ep.sim.robot.radius * np.stack(
        [np.cos(ep.pose[:, 2]), np.sin(ep.pose[:, 2])], axis=-1)
    rec.send_columns(f"{prefix}map/robot", indexes=all_idx,
                     columns=rr.Points2D.columns(positions=pos))
    rec.send_columns(f"{prefix}map/robot/heading", indexes=all_idx,
                     columns=rr.Arrows2D.columns(origins=pos, vectors=heading))
    rec.send_columns(f"{prefix}map/trajectory", indexes=all_idx,
                     columns=rr.LineStrips2D.columns(strips=[pos[: i + 1] for i in range(t + 1)]))
    hits = ep.scan < ep.sim.lidar.range_max - 1e-4  # beams at range_max saw nothing
    world = ep.scan_world()
    rec.send_columns(f"{prefix}map/scan", indexes=all_idx,
                     columns=rr.Points2D.columns(positions=world[hits]).partition(
                         hits.sum(axis=1)))
    beams = ep.scan.shape[1]
    rec.send_columns(f"{prefix}scan/points", indexes=all_idx,
                     columns=rr.Points2D.columns(
                         positions=scan_robot_points(ep.scan).reshape(-1, 2)).partition(
                         np.full(t + 1, beams)))
    series = {"velocity/v": ep.velocity[:, 0], "velocity/w": ep.velocity[:, 1],
              **{f"reward/{k}": ep.reward_terms[k] for k in REWARD_TERMS},
              "reward/total": ep.reward, "return": ep.ret}
    for name, values in series.items():
        rec.send_columns(f"{prefix}plots/{name}", indexes=step_idx,
                         columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)))
    rec.send_columns(f"{prefix}plots/min_range", indexes=all_idx,
                     columns=rr.Scalars.columns(scalars=ep.min_range.astype(np.float64)))
    return int(frames[-1]) + 1


def _log_constants(rr: Any, rec: Any, ep: EpisodeFrames, prefix: str, first_frame: int) -> None:
    """World, start, goal and label at the episode's first frame; styles as static."""
    rec.set_time("frame", sequence=first_frame)
    rec.set_time("sim_time", duration=first_frame * ep.sim.dt)
    seg = ep.world.segments.reshape(-1, 2, 2)
    rec.log(f"{prefix}map/world/walls", rr.LineStrips2D(seg, colors=WALL, radii=0.015))
    rec.log(f"{prefix}map/world/obstacles",
            rr.LineStrips2D(circle_outline(ep.world.circles), colors=OBSTACLE, radii=0.015))
    rec.log(f"{prefix}map/goal", rr.Points2D([ep.goal], radii=ep.sim.goal_tolerance,
                                             colors=GOAL, labels="goal"))
    s = ep.start
    rec.log(f"{prefix}map/start", rr.Arrows2D(origins=[s[:2]], vectors=[
        [0.4 * np.cos(s[2]), 0.4 * np.sin(s[2])]], colors=START, labels="start"))
    lines = [f"# {ep.label}", "", f"outcome: **{ep.cause_name}** after {ep.steps} steps, "
             f"return {float(ep.ret[-1]) if ep.steps else 0.0:.2f}"]
    lines += [f"- {k}: {v}" for k, v in ep.info.items()]
    rec.log(f"{prefix}info", rr.TextDocument("\n".join(lines), media_type="text/markdown"))
    rec.reset_time()
    r = ep.sim.robot.radius
    rec.log(f"{prefix}map/robot", rr.Points2D.from_fields(radii=r, colors=ROBOT), static=True)
    rec.log(f"{prefix}map/robot/heading", rr.Arrows2D.from_fields(colors=HEADING, radii=0.01),
            static=True)
    rec.log(f"{prefix}map/trajectory", rr.LineStrips2D.from_fields(colors=TRAJECTORY, radii=0.015),
            static=True)
    rec.log(f"{prefix}map/scan", rr.Points2D.from_fields(colors=SCAN, radii=0.025), static=True)
    rec.log(f"{prefix}scan/points", rr.Points2D.from_fields(colors=SCAN, radii=0.025),
            static=True)
    rec.log(f"{prefix}scan/robot", rr.Points2D([[0.0, 0.0]], radii=r, colors=ROBOT),
            static=True)
    rec.log(f"{prefix}scan/heading", rr.Arrows2D(origins=[[0.0, 0.0]], vectors=[[2 * r, 0.0]],
                                                 colors=HEADING), static=True)
    for name, unit in (("velocity/v", "v [m/s]"), ("velocity/w", "ω [rad/s]"),
                       *((f"reward/{k}", f"r_{k}") for k in REWARD_TERMS),
                       ("reward/total", "r"), ("return", "return"),
                       ("min_range", "min range [m]")):
        rec.log(f"{prefix}plots/{name}", rr.SeriesLines(names=unit), static=True)


def blueprint(layout: str, n_episodes: int, extra_plots: Sequence[str] = (),
              text_logs: Sequence[str] = ()) -> Any:
    """The viewer layout: map view(s) left; scan, episode info, plots (``P/plots/<name>``
    for the standard and `extra_plots` names) and text logs (``P/<name>``) right."""
    import rerun.blueprint as rrb

    def side(p: str) -> Any:
        plots = [rrb.TimeSeriesView(name=name, origin=f"/{p}plots/{name}")
                 for name in ("velocity", "reward", "return", "min_range", *extra_plots)]
        plots += [rrb.TextLogView(name=name, origin=f"/{p}{name}") for name in text_logs]
        return rrb.Vertical(
            rrb.Horizontal(rrb.Spatial2DView(name="scan (robot frame)", origin=f"/{p}scan"),
                           rrb.TextDocumentView(name="episode", origin=f"/{p}info")),
            *plots, name=p.rstrip("/") or "plots")

    if layout == "side-by-side" and n_episodes > 1:
        maps = [rrb.Spatial2DView(name=f"episode {k}", origin=f"/episode_{k}/map")
                for k in range(n_episodes)]
        tabs = rrb.Tabs(*[side(f"episode_{k}/") for k in range(n_episodes)])
        body = rrb.Horizontal(rrb.Grid(*maps), tabs, column_shares=[3, 2])
    else:
        p = episode_prefix(layout, 0)
        body = rrb.Horizontal(rrb.Spatial2DView(name="map", origin=f"/{p}map"), side(p),
                              column_shares=[3, 2])
    return rrb.Blueprint(body, rrb.TimePanel(state="expanded"), collapse_panels=False)


@contextmanager
def recording(path: str | Path | None, layout: str, n_episodes: int,
              extra_plots: Sequence[str] = (), text_logs: Sequence[str] = (),
              spawn: bool = False) -> Any:
    """A RecordingStream writing `path` (via a temp file, renamed when complete), or
    spawning the viewer when `spawn`; yields the stream."""
    rr = require_rerun()
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    rec = rr.RecordingStream(APP_ID, recording_id=f"navdata-{os.getpid()}-{id(object())}")
    rec.set_log_time_enabled(False)  # only the frame and sim_time timelines
    rec.set_log_tick_enabled(False)
    bp = blueprint(layout, n_episodes, extra_plots, text_logs)
    tmp = None
    if spawn:
        rec.spawn(default_blueprint=bp)
    else:
        out = Path(path)  # type: ignore[arg-type]
        tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
        rec.save(tmp, default_blueprint=bp)
    ok = False
    try:
        yield rec
        ok = True
    finally:
        rec.flush()
        rec.disconnect()
        if tmp is not None:
            if ok:
                os.replace(tmp, path)  # type: ignore[arg-type]
            else:
                tmp.unlink(missing_ok=True)


def write_episodes(episodes: Sequence[EpisodeFrames], path: str | Path | None, *,
                   layout: str = "sequential", spawn: bool = False,
                   extra: Extra | None = None, extra_plots: Sequence[str] = (),
                   text_logs: Sequence[str] = ()) -> int:
    """Record `episodes` to `path` (.rrd) or the spawned viewer; returns frames logged.

    `extra(rec, k, frames, prefix, first_frame)` adds layers per episode (see `Extra`);
    `extra_plots` / `text_logs` name the views it needs in the blueprint."""
    if not episodes:
        raise ValueError("no episodes to record")
    total = 0
    with recording(path, layout, len(episodes), extra_plots, text_logs, spawn) as rec:
        nxt = 0
        for k, ep in enumerate(episodes):
            prefix = episode_prefix(layout, k)
            first = nxt if layout == "sequential" else 0
            nxt = log_episode(rec, ep, prefix, first)
            if extra is not None:
                extra(rec, k, ep, prefix, first)
            total += ep.steps + 1
    return total
