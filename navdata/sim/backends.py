"""Simulator backends by name: one constructor for everything that drives episodes.

`make_sim(n_envs, config, seed, backend)` returns an object with `BatchSim`'s contract
(`reset`, `step` -> `StepResult`, `observe`, read-only `pose`, `goal`, `steps`,
`velocity`, `clearance`, `ended`, `worlds`):

- `kinematic` (the default): `navdata.sim.core.BatchSim`, exact unicycle kinematics and
  an exact lidar (numba);
- `pybullet`: `navdata.sim.physics.PybulletSim`, a wheeled TurtleBot3's rigid-body
  dynamics and `rayTestBatch` lidar (the `physics` extra).
"""

from __future__ import annotations

from typing import Any

from navdata.sim.config import SimConfig

BACKENDS = ("kinematic", "pybullet")
DEFAULT_BACKEND = "kinematic"


def check_backend(name: object) -> str:
    """The backend's canonical name, or a one-line ValueError listing the known ones."""
    if name in (None, "default"):
        return DEFAULT_BACKEND
    if name not in BACKENDS:
        raise ValueError(f"unknown simulator backend {name!r}: choose one of "
                         f"{', '.join(BACKENDS)}")
    return str(name)


def make_sim(n_envs: int, config: SimConfig | None = None, seed: int = 0,
             backend: str = DEFAULT_BACKEND) -> Any:
    """A simulator of `n_envs` envs on `backend` (see the module docstring)."""
    backend = check_backend(backend)
    if backend == "pybullet":
        from navdata.sim.physics import PybulletSim

        return PybulletSim(n_envs, config, seed)
    from navdata.sim.core import BatchSim

    return BatchSim(n_envs, config, seed)
