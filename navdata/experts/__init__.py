"""The expert: A* global paths on the inflated grid, DWA tracking them with the live scan.

    from navdata.experts import ExpertPolicy, plan, shortest_path_length
"""

from navdata.experts.astar import PlannerConfig, PlanResult, plan, shortest_path_length

__all__ = ["PlanResult", "PlannerConfig", "plan", "shortest_path_length"]
