"""The batched simulator: robot kinematics, lidar, collision, goal and reward
(`navdata.sim.core`), its gymnasium envs (`navdata.sim.env`) and the episode loop
(`navdata.sim.runner`). `set_threading` chooses numba's threading layer (entry points call
it; importing navdata never does)."""

from navdata.sim.threads import set_threading

__all__ = ["set_threading"]
