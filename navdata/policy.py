"""The policy interface: one protocol for experts, baselines, submissions and scripts.

A policy controls N environments at once. The harness (evaluation, dataset
generation, the demo) calls, in order::

    policy.reset(env_ids, worlds=..., goals=...)   # some episodes (re)started
    actions = policy.act(obs)                      # every control step, all N envs

Observations are a dict of batched arrays (N = number of environments):

    ``state``  (N, 40) float32  36 min-pooled ranges [m], goal distance [m], goal
                                bearing [rad, CCW, (-π, π]], previous (v [m/s], ω [rad/s])
    ``scan``   (N, B)  float32  full-resolution ranges [m], beam k at angle k·2π/B

A policy that sets ``privileged = True`` (an expert) also gets

    ``pose``   (N, 3)  float64  (x [m], y [m], θ [rad]) in the world frame
    ``goal``   (N, 2)  float64  goal (x, y) [m] in the world frame

and receives the `World` of every (re)started episode in `reset`. Nothing else is
privileged. Actions are float32 (N, 2) in [-1, 1]²: a[:, 0] maps linearly to
v in [0, v_max], a[:, 1] to ω in [-w_max, w_max] (see `navdata.sim.config`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from navdata.worlds.world import World

POLICY_API_VERSION = "navdata.policy/1"
OBS_KEYS = ("state", "scan")
PRIVILEGED_KEYS = ("pose", "goal")


@runtime_checkable
class Policy(Protocol):
    """Batched policy protocol (see module docstring)."""

    privileged: bool

    def reset(
        self,
        env_ids: np.ndarray,
        *,
        worlds: Sequence[World] | None = None,
        goals: np.ndarray | None = None,
    ) -> None:
        """Episodes in `env_ids` (int64 (K,)) start now; privileged policies get their
        worlds (K of them) and goals (K, 2) [m]; others get None."""
        ...

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Return float32 actions (N, 2) in [-1, 1]² for all N environments."""
        ...


def policy_observation(
    obs: Mapping[str, np.ndarray], pose: np.ndarray, goal: np.ndarray, privileged: bool
) -> dict[str, np.ndarray]:
    """The observation dict a policy acts on: `obs` (``state``, ``scan``) and, for a
    privileged policy, copies of ``pose`` (N, 3) and ``goal`` (N, 2) float64 [m, rad].

    The one place privileged observations are assembled (the episode runner uses it)."""
    out = dict(obs)
    if privileged:
        out["pose"] = np.array(pose, dtype=np.float64)
        out["goal"] = np.array(goal, dtype=np.float64)
    return out


def check_actions(actions: object, n: int) -> np.ndarray:
    """Validate a policy's output; return it as float32 (n, 2) or raise ValueError."""
    a = np.asarray(actions)
    if a.shape != (n, 2):
        raise ValueError(f"policy returned actions of shape {a.shape}, expected ({n}, 2)")
    if not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"policy returned non-numeric actions (dtype {a.dtype})")
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise ValueError("policy returned NaN or Inf actions")
    if (np.abs(a) > 1.0 + 1e-6).any():
        raise ValueError(
            f"policy returned actions outside [-1, 1] (max |a| = {float(np.abs(a).max()):.3g})"
        )
    return np.clip(a, -1.0, 1.0)
