"""Fixed-angle growth planning for two-tape vine robots (docs/planning.md).

The robot turns only by +/- alpha at wrinkles and grows straight in between; the grown body is
the path. :func:`plan` turns a goal on a map into the grow/wrinkle program the controller runs.
Pure numpy / scipy / shapely.
"""

from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    GrowthPath,
    PlanInfeasible,
    Pose,
    TurnModel,
    solve_closure,
)
from vinedesign.plan.maps import WorkspaceMap, load_map, parse_map
from vinedesign.plan.planner import PlanResult, plan
from vinedesign.plan.problem import PlanProblem

__all__ = ["LEFT", "RIGHT", "GrowthPath", "PlanInfeasible", "PlanProblem", "PlanResult", "Pose", "TurnModel",
           "WorkspaceMap", "load_map", "parse_map", "plan", "solve_closure"]
