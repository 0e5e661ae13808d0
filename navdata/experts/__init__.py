"""The expert: A* global paths on the inflated grid, DWA tracking them with the live scan.

    from navdata.experts import ExpertPolicy, plan, shortest_path_length

- `astar`: `plan(world, start, goal, robot_radius, PlannerConfig)` -> `PlanResult`;
  `shortest_path_length(world, start, goal, robot_radius)` (for SPL).
- `dwa`: `DWAConfig`, `decide(...)` -> `DWADecision` (batched trajectory generator and
  critics).
- `policy`: `ExpertPolicy(n_envs, sim_config, ExpertConfig)`, a privileged `Policy`.
- `rollout`: `run_episodes(episodes, n_envs)` drives the expert in `BatchSim`.
"""

from navdata.experts.astar import PlannerConfig, PlanResult, plan, shortest_path_length
from navdata.experts.dwa import DWAConfig, DWADecision
from navdata.experts.policy import ExpertConfig, ExpertPolicy
from navdata.experts.rollout import Episode, EpisodeOutcome, run_episodes

__all__ = [
    "DWAConfig",
    "DWADecision",
    "Episode",
    "EpisodeOutcome",
    "ExpertConfig",
    "ExpertPolicy",
    "PlanResult",
    "PlannerConfig",
    "plan",
    "run_episodes",
    "shortest_path_length",
]
