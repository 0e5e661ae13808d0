"""The shared contract, on the ground floor (it imports nothing of navdata): the frozen
configuration of the robot, lidar, reward and episode, the episode-end cause codes, the
layout of the state vector and the mapping between normalised and physical actions.

Worlds, the simulator, the experts, the datasets and the evaluation all import it
(`navdata.sim.config` re-exports the configs). Every default follows the reference method
(a TurtleBot3 Burger trained with TD3 in Gazebo, see DESIGN.md); where the reference paper
gives no number we say where ours comes from. Every config is recorded in dataset and
result metadata (`to_dict`), so nothing depends on code defaults at read time.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

STATE_DIM = 40
"""Length of the reference state: 36 laser ranges, goal (d, bearing), previous (v, ω);
with another `LidarConfig.state_beams` K the state has K + 4 entries (`SimConfig.state_dim`)."""

CAUSE_RUNNING = 0
CAUSE_SUCCESS = 1
CAUSE_COLLISION = 2
CAUSE_TIMEOUT = 3
CAUSE_NAMES = ("running", "success", "collision", "timeout")
"""Episode-end cause code -> name (`CAUSE_NAMES[cause]`); the one definition (the
simulator, the datasets' ``next.cause`` and the evaluation use it)."""

REWARD_TERMS = ("r_distance", "r_collision", "r_velocity", "r_arrive")
"""The four reward terms, in the order they are summed (see `RewardConfig`)."""


@dataclass(frozen=True)
class RobotConfig:
    """A differential-drive disc robot (TurtleBot3 Burger)."""

    radius: float = 0.105
    """Collision radius [m] (TurtleBot3 Burger footprint radius, ROBOTIS e-manual)."""
    v_max: float = 0.22
    """Top linear speed [m/s] (Burger spec); the action's v is in [0, v_max], forward only."""
    w_max: float = 2.84
    """Top angular speed [rad/s] (Burger spec); ω is in [-w_max, w_max]."""
    acc_lim_v: float | None = None
    """Linear acceleration limit [m/s²] applied per sub-step, or None for none. The
    reference commands velocities directly; the Burger DWA limit is 2.5."""
    acc_lim_w: float | None = None
    """Angular acceleration limit [rad/s²] per sub-step, or None (Burger DWA: 3.2)."""

    def __post_init__(self) -> None:
        _positive(self, "radius", "v_max", "w_max")
        for name in ("acc_lim_v", "acc_lim_w"):
            val = getattr(self, name)
            if val is not None and not (math.isfinite(val) and val > 0):
                raise ValueError(f"RobotConfig.{name} must be positive or None, got {val}")


@dataclass(frozen=True)
class LidarConfig:
    """A 360° planar lidar at the robot centre (TurtleBot3 LDS-01)."""

    beams: int = 360
    """Beams of the full scan, evenly spaced; beam k points at k·2π/beams, CCW from heading."""
    range_min: float = 0.1
    """Minimum range [m] (LDS-01: 0.12; DESIGN.md: 0.1). Shorter readings are clipped up."""
    range_max: float = 6.5
    """Maximum range [m] (DESIGN.md). No return, or a return beyond it, reads range_max."""
    noise_std: float = 0.0
    """Gaussian range noise standard deviation [m]; 0 gives the exact scan."""
    dropout: float = 0.0
    """Probability that a beam returns nothing (reads range_max), in [0, 1)."""
    state_beams: int = 36
    """Range sectors K in the state (K + 4 entries, 40 by default): the full scan min-pooled
    over K equal sectors, sector j centred on angle j·2π/K (the nearest return in each).
    Honoured by the simulator, the gymnasium spaces, the policies and the datasets."""

    def __post_init__(self) -> None:
        _positive(self, "beams", "range_min", "range_max", "state_beams")
        if self.range_max <= self.range_min:
            raise ValueError("LidarConfig.range_max must exceed range_min")
        if self.beams % self.state_beams:
            raise ValueError(
                f"LidarConfig.beams ({self.beams}) must be a multiple of state_beams "
                f"({self.state_beams})"
            )
        if not 0.0 <= self.dropout < 1.0 or self.noise_std < 0:
            raise ValueError("LidarConfig.dropout must be in [0, 1) and noise_std >= 0")


@dataclass(frozen=True)
class RewardConfig:
    """r = r_distance + r_collision + r_velocity + r_arrive (reference paper, eq. 3-9).

    The paper names the constants but does not print their values; ours are chosen
    so one full-speed step toward the goal (0.11 m) earns about +2.2, the
    near-obstacle term is small against it, and arrival/crash dominate an episode.
    """

    w_distance: float = 20.0
    """r_distance = w_distance · (d_{t-1} − d_t) [1/m]."""
    d_threshold: float = 0.2
    """Clearance threshold on min(scan) [m] for r_collision."""
    r_c: float = -1.0
    """Collision-proximity penalty: r_c if d_threshold < min(scan) ≤ 2 d_threshold,
    2 r_c if min(scan) ≤ d_threshold, else 0."""
    v_slow: float = 0.1
    """r_linear = linear_penalty if v < v_slow [m/s] (paper: 0.1)."""
    linear_penalty: float = -4.0
    """Paper: −4."""
    w_fast: float = 0.5
    """r_angular = angular_penalty if |ω| > w_fast [rad/s] (paper: 0.5)."""
    angular_penalty: float = -1.0
    """Paper: −1."""
    r_success: float = 100.0
    """r_arrive on reaching the goal (R_success)."""
    r_fail: float = -100.0
    """r_arrive on collision (R_fail)."""


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines an episode's dynamics, sensing, reward and end."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    dt: float = 0.5
    """Control period [s] (reference: one action every 0.5 s)."""
    substeps: int = 10
    """Integration sub-steps per control period; collision is checked at each, so the
    robot moves at most v_max·dt/substeps (1.1 cm) between checks, far below its radius."""
    goal_tolerance: float = 0.2
    """Goal reached when the centre is within this distance of the goal [m]
    (TurtleBot3 DRL examples use 0.2)."""
    max_steps: int = 500
    """Step limit per episode (250 s of simulated time) -> truncated."""

    def __post_init__(self) -> None:
        _positive(self, "dt", "substeps", "goal_tolerance", "max_steps")

    @property
    def state_dim(self) -> int:
        """Length of the state vector: `lidar.state_beams` ranges + goal (d, bearing) +
        previous (v, ω) (40 by default)."""
        return self.state_layout.dim

    @property
    def state_layout(self) -> StateLayout:
        """Where each part of this config's state vector sits."""
        return StateLayout(self.lidar.state_beams)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimConfig:
        return config_from_dict(cls, d)


@dataclass(frozen=True)
class StateLayout:
    """The state vector, by name: `beams` min-pooled ranges [m], then the goal in the robot
    frame (distance [m], bearing [rad]), then the previous command (v [m/s], ω [rad/s]).

    Index the last axis with the fields below, e.g. ``state[:, layout.goal]`` is (N, 2);
    `SimConfig.state_layout` is the one of a config (K = `LidarConfig.state_beams`)."""

    beams: int = 36
    """K, the range sectors at the front of the state."""

    @classmethod
    def for_width(cls, dim: int) -> StateLayout:
        """The layout of a stored state vector of `dim` entries (K = dim − 4)."""
        return cls(int(dim) - 4)

    @property
    def ranges(self) -> slice:
        """The K ranges [m]."""
        return slice(0, self.beams)

    @property
    def goal(self) -> slice:
        """(distance [m], bearing [rad]) of the goal in the robot frame."""
        return slice(self.beams, self.beams + 2)

    @property
    def goal_distance(self) -> int:
        return self.beams

    @property
    def goal_bearing(self) -> int:
        return self.beams + 1

    @property
    def prev_command(self) -> slice:
        """The previous step's command (v [m/s], ω [rad/s]); zeros after a reset."""
        return slice(self.beams + 2, self.beams + 4)

    @property
    def dim(self) -> int:
        """Length of the state vector (K + 4)."""
        return self.beams + 4


def action_to_command(action: np.ndarray, robot: RobotConfig) -> np.ndarray:
    """(..., 2) normalised actions in [-1, 1]² -> float64 commands (v [m/s], ω [rad/s]):
    v = (a0 + 1)/2 · v_max (forward only), ω = a1 · w_max. The one definition (the
    simulators, the dataset checks); `command_to_action` is its inverse."""
    a = np.asarray(action, dtype=np.float64)
    cmd = np.empty(a.shape)
    cmd[..., 0] = (a[..., 0] + 1.0) * 0.5 * robot.v_max
    cmd[..., 1] = a[..., 1] * robot.w_max
    return cmd


def command_to_action(command: np.ndarray, robot: RobotConfig) -> np.ndarray:
    """(..., 2) commands (v [m/s], ω [rad/s]) -> float64 normalised actions (the inverse of
    `action_to_command`, up to rounding): a0 = 2 v / v_max − 1, a1 = ω / w_max."""
    c = np.asarray(command, dtype=np.float64)
    a = np.empty(c.shape)
    a[..., 0] = 2.0 * c[..., 0] / robot.v_max - 1.0
    a[..., 1] = c[..., 1] / robot.w_max
    return a


def config_from_dict(cls: type[T], d: dict[str, Any]) -> T:
    """Rebuild a (nested) frozen config dataclass from `dataclasses.asdict` output.

    Unknown keys are an error, so a config written by a newer navdata is not
    silently misread.
    """
    if not isinstance(d, dict):
        raise ValueError(f"{cls.__name__}: expected a dict, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(d) - set(fields)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown config keys {sorted(unknown)}")
    kwargs = {}
    for name, value in d.items():
        ftype = fields[name].type
        sub = _NESTED.get(ftype if isinstance(ftype, str) else getattr(ftype, "__name__", ""))
        kwargs[name] = config_from_dict(sub, value) if sub is not None else value
    return cls(**kwargs)


_NESTED: dict[str, type] = {
    "RobotConfig": RobotConfig,
    "LidarConfig": LidarConfig,
    "RewardConfig": RewardConfig,
}


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        val = getattr(obj, name)
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be positive, got {val!r}")
