"""Entry point of the 3D planners: check the query against the scene, plan, measure the result."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from vinedesign.errors import InputError
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.plan3d.freespace import closure_candidates, plan_free_space3d, turn_limit_reason
from vinedesign.plan3d.path import Path3D, Problem3D
from vinedesign.plan3d.scene import Scene, self_clearance_mm
from vinedesign.plan3d.search import DEFAULT_MAX_EXPANSIONS, plan_search3d


def _num(v: float):
    return None if not math.isfinite(v) else round(float(v), 3)


@dataclass
class Plan3DResult:
    """A planned 3D body with the figures the CLI reports (mm, degrees)."""

    problem: Problem3D
    path: Path3D
    planning_time_ms: float
    scene: Scene | None = None

    @cached_property
    def min_clearance_mm(self) -> float:
        """Body surface to the nearest obstacle (fcl capsules); inf without obstacles."""
        if self.scene is None or not self.scene.obstacles:
            return math.inf
        return self.scene.body_clearance_mm(self.path.points(), self.problem.device.body_radius_mm)

    @cached_property
    def self_clearance_mm(self) -> float:
        return self_clearance_mm(self.path.points(), self.problem.device.body_width_mm)

    def to_json(self) -> dict:
        pts = self.path.points()
        heads = self.path.frames()[:, :, 0]
        yaw = np.degrees(np.arctan2(heads[:, 1], heads[:, 0]))
        pitch = np.degrees(np.arctan2(heads[:, 2], np.hypot(heads[:, 0], heads[:, 1])))
        goal = {"x_mm": self.problem.goal_xyz[0], "y_mm": self.problem.goal_xyz[1], "z_mm": self.problem.goal_xyz[2]}
        if self.problem.goal_heading is not None:
            goal.update(yaw_deg=self.problem.goal_heading[0], pitch_deg=self.problem.goal_heading[1])
        stats = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in self.path.stats.items()}
        return {
            "steps": self.path.steps(),
            "length_mm": round(self.path.length_mm, 3),
            "turns": self.path.turns,
            "tapes": list(self.path.tapes),
            "tape_positions_deg": dict(self.problem.device.tapes),
            "bends_deg": [round(b, 4) for b in self.path.bends_deg],
            "centreline": [[round(float(v), 3) for v in p] for p in pts],
            "headings": [{"yaw_deg": round(float(a), 4), "pitch_deg": round(float(b), 4)} for a, b in zip(yaw, pitch)],
            "min_clearance_mm": _num(self.min_clearance_mm),
            "self_clearance_mm": _num(self.self_clearance_mm),
            "planner": self.path.planner,
            "start": self.problem.start.as_json(),
            "goal": goal,
            "tip": {"x_mm": round(float(pts[-1][0]), 3), "y_mm": round(float(pts[-1][1]), 3),
                    "z_mm": round(float(pts[-1][2]), 3), "yaw_deg": round(float(yaw[-1]), 4),
                    "pitch_deg": round(float(pitch[-1]), 4)},
            "stats": stats,
            "planning_time_ms": round(self.planning_time_ms, 3),
        }


def check_endpoints(problem: Problem3D, scene: Scene) -> None:
    """Refuse a start or goal inside an obstacle grown by the body radius (InputError naming which)."""
    r = problem.device.body_radius_mm
    for name, xyz in (("start", problem.start.xyz), ("goal", np.asarray(problem.goal_xyz, float))):
        hit = scene.point_inside(xyz, r)
        if hit is not None:
            raise InputError(f"{name} = ({xyz[0]:g}, {xyz[1]:g}, {xyz[2]:g}): the body (radius {r:.1f} mm) there "
                             f"touches obstacle '{hit}'; valid: a point at least the body radius from every obstacle")


def plan3d(problem: Problem3D, scene: Scene | None = None, *, max_expansions: int = DEFAULT_MAX_EXPANSIONS) -> Plan3DResult:
    """Plan ``problem`` in free space (exact) or among the obstacles of ``scene`` (search).

    Raises :class:`InputError` for bad input and :class:`PlanInfeasible` when no body is found.
    """
    problem.validate()
    t0 = time.perf_counter()
    if scene is not None and scene.obstacles:
        check_endpoints(problem, scene)
        # the free-space optimum: a lower bound for the search, and a quick refusal when even free
        # space has no body of at most max_turns wrinkles (obstacles only remove bodies)
        free = next(closure_candidates(problem), None)
        if free is None:
            raise PlanInfeasible("turn_limit", turn_limit_reason(problem, " even without obstacles"))
        path = plan_search3d(problem, scene, max_expansions=max_expansions)
        path.stats["free_space_cost_mm"] = free[0]
    else:
        scene = None
        path = plan_free_space3d(problem)
    elapsed = (time.perf_counter() - t0) * 1e3
    miss = float(np.linalg.norm(path.points()[-1] - np.asarray(problem.goal_xyz, float)))
    if miss > problem.goal_tolerance_mm:
        raise PlanInfeasible("no_path", f"the tip misses the goal by {miss:.2f} mm (tolerance "
                             f"{problem.goal_tolerance_mm:g} mm)")
    return Plan3DResult(problem, path, elapsed, scene)
