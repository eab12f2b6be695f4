"""Entry point of the planners: check the query against the map, run a planner, measure the result."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from shapely.geometry import Point

from vinedesign.errors import InputError
from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import GrowthPath, PlanInfeasible, body_clear_of_itself, self_clearance_mm, wrap_deg
from vinedesign.plan.maps import InflatedMap, WorkspaceMap
from vinedesign.plan.paper import plan_paper
from vinedesign.plan.problem import PlanProblem
from vinedesign.plan.search import plan_search
from vinedesign.plan.robust import path_segment_risks
from vinedesign.plan.cost import cost_terms

PLANNERS = ("optimal", "paper")


@dataclass
class PlanResult:
    """A planned body with the figures the CLI reports (mm, degrees)."""

    problem: PlanProblem
    path: GrowthPath
    planning_time_ms: float
    inflated: InflatedMap | None = None

    @cached_property
    def min_clearance_mm(self) -> float:
        """Body surface to the nearest obstacle or wall (shapely, original polygons); inf without a map.

        Measured on first use, not during planning (it is a report figure, not a planning step).
        """
        return self.inflated.clearance_mm(self.path.points()) if self.inflated is not None else math.inf

    @cached_property
    def risk(self) -> float:
        """Bound on the probability that the body hits an obstacle or the wall under the turn
        spread (:mod:`vinedesign.plan.robust`); 0 without a map or without spread."""
        if "risk" in self.path.stats:
            return float(self.path.stats["risk"])
        return self.risk_of(None)

    def risk_of(self, risk_model: str | None) -> float:
        """The same bound under ``risk_model`` (``closed_loop`` or ``open_loop``; None: the query's)."""
        if self.inflated is None or self.problem.spread_rad <= 0.0:
            return 0.0
        return float(path_segment_risks(self.inflated.obstacle_pieces(), self.path.points(), self.problem.spread_rad,
                                        **self.problem.risk_options(risk_model)).sum())

    @cached_property
    def open_loop_clear_probability(self) -> float:
        """Lower bound of the probability that the body, executed open loop (no replanning), keeps
        clear of every obstacle and wall (always computed, whatever the query's risk model)."""
        if not self.problem.closed_loop:
            return self.clear_probability
        return max(0.0, 1.0 - self.risk_of("open_loop"))

    @property
    def clear_probability(self) -> float:
        """Lower bound of the probability that the body keeps clear of every obstacle and wall."""
        return max(0.0, 1.0 - self.risk)

    @property
    def cost(self) -> dict:
        """Each cost term's contribution (mm of tube) and the total (:mod:`vinedesign.plan.cost`)."""
        return cost_terms(self.path, self.problem, self.risk)

    @property
    def optimality_gap(self) -> float | None:
        """Certified gap ``(cost - lower bound) / cost`` of the obstacle search over its lattice; 0
        for the exact free-space planner, ``None`` for the paper's baseline."""
        if self.path.planner == "paper":
            return None
        return float(self.path.stats.get("optimality_gap", 0.0))

    @cached_property
    def self_clearance_mm(self) -> float:
        """Body surface to itself (non-neighbouring parts, rule of ``self_clearance_mm``); inf if none."""
        return self_clearance_mm(self.path.points(), self.problem.body_width_mm)

    def to_json(self) -> dict:
        """The program and its figures as one JSON-ready object."""
        tip = self.path.tip()
        pts = self.path.points()

        def num(v: float):
            return None if not math.isfinite(v) else round(float(v), 3)

        goal = {"x_mm": self.problem.goal_xy[0], "y_mm": self.problem.goal_xy[1]}
        if self.problem.goal_heading_deg is not None:
            goal["heading_deg"] = self.problem.goal_heading_deg
        return {
            "steps": self.path.steps(),
            "length_mm": round(self.path.length_mm, 3),
            "turns": self.path.turns,
            "centreline": [[round(float(x), 3), round(float(y), 3)] for x, y in pts],
            "min_clearance_mm": num(self.min_clearance_mm),
            "self_clearance_mm": num(self.self_clearance_mm),
            "planner": self.path.planner,
            "start": {"x_mm": self.problem.start.x_mm, "y_mm": self.problem.start.y_mm,
                      "heading_deg": self.problem.start.heading_deg},
            "goal": goal,
            "tip": {"x_mm": round(tip.x_mm, 3), "y_mm": round(tip.y_mm, 3), "heading_deg": round(tip.heading_deg, 3)},
            "turn_angles_deg": [round(a, 4) for a in self.path.turn_angles_deg],
            "headings_deg": [round(float(h), 4) for h in self.path.headings_deg()],
            "planning_time_ms": round(self.planning_time_ms, 3),
            "cost": {k: round(v, 3) for k, v in self.cost.items()},
            "cost_weights": {"turn_weight_mm": self.problem.turn_weight_mm,
                             "streak_weight_mm": self.problem.streak_weight_mm,
                             "clearance_weight_mm": self.problem.clearance_weight_mm},
            "risk_model": self.problem.risk_model,
            "clear_probability": round(self.clear_probability, 6),
            "open_loop_clear_probability": round(self.open_loop_clear_probability, 6),
            "measurement_std_mm": self.problem.measurement_std_mm,
            "measurement_std_deg": self.problem.measurement_std_deg,
            "clear_probability_target": self.problem.clear_probability,
            "spread_deg": self.problem.turn_model.spread_deg,
            "optimality_gap": None if self.optimality_gap is None else round(self.optimality_gap, 6),
            "search": {k: (round(v, 3) if isinstance(v, float) else v) for k, v in self.path.stats.items()
                       if k in ("expansions", "shots", "stopped", "warm_start", "search_ms", "risk_rejections")},
        }


def check_endpoints(problem: PlanProblem, imap: InflatedMap) -> None:
    """Refuse a start or goal the body cannot occupy (InputError naming which and why)."""
    for name, xy in (("start", problem.start.xy), ("goal", np.asarray(problem.goal_xy, dtype=float))):
        if imap.free_bounds is not None and not imap.free_bounds.contains(Point(float(xy[0]), float(xy[1]))):
            raise InputError(f"{name} = ({xy[0]:g}, {xy[1]:g}): must lie inside the workspace bounds with room for the "
                             f"body radius {imap.radius_mm:.1f} mm; valid: a point at least that far inside the bounds")
        k = imap.blocking_obstacle(xy)
        if k is not None:
            raise InputError(f"{name} = ({xy[0]:g}, {xy[1]:g}): lies inside obstacle {k} inflated by the body radius "
                             f"{imap.radius_mm:.1f} mm; valid: a point at least that far from every obstacle")


def plan(problem: PlanProblem, wmap: WorkspaceMap | None = None, planner: str = "optimal", *,
         search_options: dict | None = None) -> PlanResult:
    """Plan ``problem`` on ``wmap`` (None for free space) with the ``optimal`` or ``paper`` planner.

    Raises :class:`InputError` for bad input and :class:`PlanInfeasible` when no path exists.
    """
    if planner not in PLANNERS:
        raise InputError(f"--planner = {planner!r}: unknown planner; valid: {', '.join(PLANNERS)}")
    problem.validate()
    t0 = time.perf_counter()
    imap = None
    if wmap is not None and (wmap.obstacles or wmap.bounds is not None):
        imap = wmap.inflate(problem.body_radius_mm, problem.margin_mm)
        check_endpoints(problem, imap)
    width = problem.body_width_mm

    if planner == "paper":
        def accept(path: GrowthPath) -> bool:
            return body_clear_of_itself(path.points(), width, problem.spacing_mm) and (imap is None or imap.path_free(path.points()))
        path = plan_paper(problem, accept=accept)
    elif imap is None:
        path = plan_free_space(problem)
    else:
        path = plan_search(problem, imap, **(search_options or {}))
    elapsed = (time.perf_counter() - t0) * 1e3
    pts = path.points()
    tip = pts[-1]
    miss = float(np.hypot(*(tip - np.asarray(problem.goal_xy, dtype=float))))
    if miss > problem.goal_tolerance_mm:
        raise PlanInfeasible("no_path", f"the {planner} planner's tip misses the goal by {miss:.2f} mm "
                                        f"(tolerance {problem.goal_tolerance_mm:g} mm)")
    if problem.goal_heading_deg is not None:
        off = abs(float(wrap_deg(path.tip().heading_deg - problem.goal_heading_deg)))
        if off > problem.heading_tolerance_deg + 1e-9:
            raise PlanInfeasible("heading_unreachable", f"the {planner} planner ends on heading {path.tip().heading_deg:.2f} deg, "
                                                        f"{off:.2f} deg from the goal heading (tolerance "
                                                        f"{problem.heading_tolerance_deg:.3g} deg)")
    return PlanResult(problem, path, elapsed, imap)
