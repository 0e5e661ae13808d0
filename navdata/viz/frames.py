"""What a view shows of one episode: `EpisodeFrames`, built from a dataset or a rollout.

Frame t follows the dataset convention: the pose and scan *before* action t, and the
outcome of step t (applied velocity, reward terms). There are T + 1 poses and scans
(the last one is the observation after the final step) and T steps. No Rerun here:
this module and the PNG path work with the core dependencies only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from navdata.dataset.format import REWARD_TERMS
from navdata.sim.config import SimConfig
from navdata.sim.core import CAUSE_NAMES
from navdata.worlds.world import World


@dataclass(frozen=True, repr=False)
class EpisodeFrames:
    """One episode to draw (T steps, B beams).

    Attributes:
        world: the world it ran in.
        start: (3,) start pose x [m], y [m], θ [rad].
        goal: (2,) goal x [m], y [m].
        pose: (T + 1, 3) float64 pose before each action, then the final pose.
        scan: (T + 1, B) float32 full scan [m] before each action, then the final scan;
            beam k at angle k·2π/B from the heading, CCW.
        velocity: (T, 2) applied (v [m/s], ω [rad/s]) at the end of step t.
        reward_terms: term name (`REWARD_TERMS`) -> (T,) float64 reward of step t.
        cause: the episode's end (`navdata.sim.core.CAUSE_*`).
        sim: the simulator config it ran with (radius, dt, goal tolerance, lidar range).
        label: one-line title (episode, family, outcome).
        info: extra key -> text shown beside the episode (task id, failure reason, ...).
    """

    world: World
    start: np.ndarray
    goal: np.ndarray
    pose: np.ndarray
    scan: np.ndarray
    velocity: np.ndarray
    reward_terms: dict[str, np.ndarray]
    cause: int
    sim: SimConfig = field(default_factory=SimConfig)
    label: str = ""
    info: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = self.velocity.shape[0]
        if self.pose.shape != (t + 1, 3) or self.scan.shape[0] != t + 1:
            raise ValueError(f"EpisodeFrames: {t} steps need {t + 1} poses and scans, got "
                             f"pose {self.pose.shape}, scan {self.scan.shape}")
        bad = [k for k in REWARD_TERMS if np.shape(self.reward_terms.get(k)) != (t,)]
        if bad:
            raise ValueError(f"EpisodeFrames: reward terms {bad} missing or not ({t},)")

    @property
    def steps(self) -> int:
        """T, the number of control steps."""
        return int(self.velocity.shape[0])

    @property
    def reward(self) -> np.ndarray:
        """(T,) total reward of each step (sum of the terms)."""
        return np.sum([self.reward_terms[k] for k in REWARD_TERMS], axis=0).reshape(-1)

    @property
    def ret(self) -> np.ndarray:
        """(T,) undiscounted return after each step."""
        return np.cumsum(self.reward)

    @property
    def min_range(self) -> np.ndarray:
        """(T + 1,) smallest range of each scan [m]."""
        return self.scan.min(axis=1)

    @property
    def cause_name(self) -> str:
        return CAUSE_NAMES[self.cause]

    def scan_world(self) -> np.ndarray:
        """(T + 1, B, 2) world-frame points [m] of every scan, at the pose it was taken."""
        return scan_world_points(self.scan, self.pose)

    def __repr__(self) -> str:
        shapes = [f"{f.name}={getattr(self, f.name).shape}" for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)]
        return f"EpisodeFrames({self.label!r}, steps={self.steps}, {', '.join(shapes)})"


def beam_angles(beams: int) -> np.ndarray:
    """(B,) beam angles [rad] in the robot frame (beam k at k·2π/B, CCW from the heading)."""
    return 2.0 * np.pi * np.arange(beams) / beams


def scan_robot_points(scan: np.ndarray) -> np.ndarray:
    """(..., B, 2) robot-frame points [m] of (..., B) ranges."""
    a = beam_angles(scan.shape[-1])
    s = np.asarray(scan, np.float64)
    return np.stack([s * np.cos(a), s * np.sin(a)], axis=-1)


def scan_world_points(scan: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(N, B, 2) world-frame points [m] of (N, B) ranges taken at (N, 3) poses."""
    p = scan_robot_points(scan)
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    x = pose[:, 0, None] + c * p[..., 0] - s * p[..., 1]
    y = pose[:, 1, None] + s * p[..., 0] + c * p[..., 1]
    return np.stack([x, y], axis=-1)


def from_dataset(ds: Any, i: int) -> EpisodeFrames:
    """Episode `i` of an opened `NavDataset` (world regenerated and hash-checked)."""
    ep = ds.episode(i)
    world = ds.world(i)
    sim = ds.sim_config()
    return EpisodeFrames(
        world=world, start=np.asarray(ep.start, float), goal=np.asarray(ep.goal, float),
        pose=np.concatenate([ep.pose, ep.final_pose[None]]),
        scan=np.concatenate([ep.scan, ep.final_scan[None]]),
        velocity=np.asarray(ep.next_state[:, 38:40], np.float64),
        reward_terms={k: np.asarray(v, np.float64) for k, v in ep.reward_terms.items()},
        cause=int(ep.cause[-1]) if ep.length else 0, sim=sim,
        label=f"episode {i}: {ep.family} seed {ep.world_seed}, "
              f"{CAUSE_NAMES[int(ep.cause[-1])] if ep.length else 'empty'} in {ep.length} steps",
        info={"episode": str(i), "family": ep.family, "world_seed": str(ep.world_seed),
              "world_hash": ep.world_hash[:12]},
    )
