"""Warm-started replanning for the closed loop: plan once, then replan from each measured tip pose.

The loop (docs/planning.md, "Replanning in the loop"): the board grows the next run and makes
the next wrinkle, a camera measures the tip pose, and :meth:`Replanner.after_wrinkle` plans the
rest from it within ``replan_ms`` (the board's wrinkle cycle is 2 s; issue 19 aims at a p95 of
at most 200 ms). The replan is warm-started from the previous plan:

* the rest of the previous plan, re-closed from the measured pose by the closure LP to the goal
  region (:func:`reclose_rest`: same wrinkles, new lengths), is the
  search's incumbent when it is still a valid plan (map, itself, chance constraint);
* the map's preparation (inflation, visibility graph, obstacle pieces) and the goal's Dijkstra
  stay on the :class:`~vinedesign.plan.maps.WorkspaceMap` between replans.

When the search finds nothing within the budget, the re-closed rest is returned if it keeps the
chance constraint (``source == "reclosed"``); otherwise the result is ``None`` with the reason,
and the caller keeps the rest of the previous plan (``source == "previous"``). Pure planning: no
mesh kernel, no board.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from vinedesign.errors import InputError
from vinedesign.plan.geometry import (
    GrowthPath,
    PlanInfeasible,
    body_clear_of_itself,
    Pose,
    TurnModel,
    headings_from_turns,
    planning_radius_mm,
    segment_lower_bounds,
    solve_closure_region,
    wrap_deg,
)
from vinedesign.plan.maps import WorkspaceMap
from vinedesign.plan.planner import PlanResult, plan
from vinedesign.plan.problem import PlanProblem
from vinedesign.plan.search import _Robust, check_incumbent

#: Default replanning budget (ms): well inside the 2 s wrinkle cycle and under issue 19's 200 ms p95.
DEFAULT_REPLAN_MS = 150.0
#: Where a replan's body came from.
SOURCES = ("search", "reclosed", "previous", "in_goal")


@dataclass
class ReplanResult:
    """One replan after a wrinkle.

    ``result`` is the new plan from the measured pose, or ``None`` (tip already in the goal
    region, or no plan: then ``reason`` says why and the caller keeps the previous plan's rest).
    ``source``: ``search`` (the search's body), ``reclosed`` (the previous plan's rest re-closed
    from the measured pose, its lengths possibly polished: the search found nothing with other
    wrinkles, or nothing in its budget),
    ``previous`` (no new plan) or ``in_goal`` (the tip is inside the goal region: no steps).
    ``ms`` is the wall time of the replan, ``expansions`` the search's, ``warm_start`` whether the
    re-closed rest was a valid incumbent.
    """

    result: PlanResult | None
    source: str
    ms: float
    expansions: int
    in_goal: bool
    warm_start: bool = False
    reason: str | None = None
    #: with ``source == "previous"``: the previous plan re-closed from the measured pose, clear of
    #: the map and itself nominally but over the risk budget (or ``None``); a caller may prefer it
    #: to the unchanged previous rest, which no longer reaches the goal
    over_budget_rest: GrowthPath | None = None
    #: with ``source == "previous"`` and ``Replanner(relax=True)``: the search's body with the chance
    #: constraint off (the clearance term still charges its risk bound), or ``None``
    relaxed: PlanResult | None = None

    @property
    def steps(self) -> list[dict]:
        """The board program of the new plan (empty in the goal region or without a plan)."""
        return [] if self.result is None else self.result.path.steps()


def reclose_rest(pose: Pose, sides, angles_deg, problem) -> GrowthPath | None:
    """The rest of the previous plan from the measured ``pose``: same wrinkles, lengths re-solved
    by the closure LP to the goal region so that its tip ends inside it again (``None`` if it no
    longer can). The LP moves the extra length onto the two bracketing headings."""
    heads = headings_from_turns(pose.heading_deg, sides, angles_deg)
    lb = segment_lower_bounds(len(sides), problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
    lengths = solve_closure_region(np.asarray(problem.goal_xy, dtype=float) - pose.xy, heads, lb,
                                   planning_radius_mm(problem.goal_tolerance_mm))
    if lengths is None:
        return None
    return GrowthPath(pose, tuple(sides), tuple(float(a) for a in angles_deg), tuple(float(v) for v in lengths))


def reclose_nearest(pose: Pose, sides, angles_deg, lengths_mm, problem) -> GrowthPath | None:
    """The rest of the previous plan from the measured ``pose`` with a *small change* of its
    lengths that brings its tip back onto the goal: the minimum-norm correction ``l_prev + U^T
    (U U^T)^-1 residual`` of ``U l = goal - pose`` (the least ``|l - l_prev|``); a segment pushed
    below its bound is held there and the others re-solved (an active-set heuristic: not the
    exact least-change QP when bounds bind). It keeps the body near the previous nominal path, which is what the
    closed-loop chance constraint assumes a replan does. ``None`` when the free segments' headings
    cannot absorb the residual."""
    heads = headings_from_turns(pose.heading_deg, sides, angles_deg)
    lb = segment_lower_bounds(len(sides), problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
    hr = np.radians(heads)
    U = np.vstack([np.cos(hr), np.sin(hr)])
    target = np.asarray(problem.goal_xy, dtype=float) - pose.xy
    l0 = np.maximum(np.asarray(lengths_mm, dtype=float), lb)
    held = np.zeros(l0.size, dtype=bool)
    for _ in range(l0.size + 1):
        l = np.where(held, lb, l0)
        Uf = U[:, ~held]
        gram = Uf @ Uf.T
        if Uf.shape[1] < 2 or np.linalg.cond(gram) > 1e10:
            return None
        l[~held] += Uf.T @ np.linalg.solve(gram, target - U @ l)
        low = ~held & (l < lb - 1e-9)
        if not low.any():
            break
        held |= low
    else:
        return None
    if np.hypot(*(U @ l - target)) > planning_radius_mm(problem.goal_tolerance_mm) + 1e-6 or np.any(l < lb - 1e-9):
        return None
    return GrowthPath(pose, tuple(sides), tuple(float(a) for a in angles_deg), tuple(float(v) for v in np.maximum(l, lb)))


def in_goal_region(pose: Pose, problem: PlanProblem) -> bool:
    """Whether a tip pose is inside the goal region (position disc, and the heading tolerance
    when the goal has a heading)."""
    if math.hypot(pose.x_mm - problem.goal_xy[0], pose.y_mm - problem.goal_xy[1]) > problem.goal_tolerance_mm:
        return False
    if problem.goal_heading_deg is None:
        return True
    return abs(float(wrap_deg(pose.heading_deg - problem.goal_heading_deg))) <= problem.heading_tolerance_deg + 1e-9


def straight_finish_mm(pose: Pose, problem: PlanProblem, wmap: WorkspaceMap | None = None) -> float | None:
    """Length (mm) of the shortest straight grow from ``pose`` whose tip ends inside the goal
    region and whose body stays clear of the map, or ``None``.

    The ray from the tip meets the disc of radius ``rho`` about the goal iff its distance ``d``
    from the goal is at most ``rho`` and the goal is not behind by more than ``rho``; the
    shortest such grow is ``max(lb, projection - sqrt(rho^2 - d^2))``, ``lb`` the query's
    ``single_mm`` (the wrinkle cycle's last advance after a wrinkle). The heading must already
    be within the goal's heading tolerance (a straight grow does not turn).
    """
    if problem.goal_heading_deg is not None and \
            abs(float(wrap_deg(pose.heading_deg - problem.goal_heading_deg))) > problem.heading_tolerance_deg + 1e-9:
        return None
    rho = max(planning_radius_mm(problem.goal_tolerance_mm), 0.0)
    hr = math.radians(pose.heading_deg)
    ux, uy = math.cos(hr), math.sin(hr)
    gx, gy = problem.goal_xy[0] - pose.x_mm, problem.goal_xy[1] - pose.y_mm
    along, off = ux * gx + uy * gy, abs(ux * gy - uy * gx)
    if off > rho + 1e-9:
        return None
    half = math.sqrt(max(rho * rho - off * off, 0.0))
    if along + half < problem.single_mm:
        return None   # the disc lies before the least grow
    length = max(problem.single_mm, along - half, 0.0)
    if wmap is not None and (wmap.obstacles or wmap.bounds is not None):
        imap = wmap.inflate(problem.body_radius_mm, problem.margin_mm)
        end = np.array([[pose.x_mm + length * ux, pose.y_mm + length * uy]])
        if length > 0 and not imap.segments_free(pose.xy[None, :], end)[0]:
            return None
    return length


class Replanner:
    """Plans ``problem`` once (:meth:`first`), then replans from each measured pose
    (:meth:`after_wrinkle`), warm-started from the previous plan, within ``replan_ms``.

    ``warm=False`` replans from scratch (no incumbent, the goal's Dijkstra recomputed; the map's
    one-off preparation is still kept): the comparison the benchmark prints. ``relax=True`` adds,
    when no body keeps the chance constraint from the measured pose, a second search (in the
    last third of the budget, which the first search then leaves) with the constraint off (its risk still charged by the clearance term), offered as
    ``ReplanResult.relaxed``: the receding-horizon constraint can become unresolvable after a large
    turn error (the rest's risk is re-evaluated from where the tip is), and a loop has to grow
    something.
    """

    def __init__(self, problem: PlanProblem, wmap: WorkspaceMap | None, *, replan_ms: float = DEFAULT_REPLAN_MS,
                 warm: bool = True, relax: bool = False):
        if not (isinstance(replan_ms, (int, float)) and math.isfinite(replan_ms) and replan_ms > 0):
            raise InputError(f"replan_ms = {replan_ms!r}: the replanning budget must be a positive number of ms; "
                             f"valid: > 0 (default {DEFAULT_REPLAN_MS:g})")
        self.problem = problem.validate()
        self.wmap = wmap
        self.replan_ms = float(replan_ms)
        self.warm = bool(warm)
        self.relax = bool(relax)
        self.current: GrowthPath | None = None   # the plan whose next wrinkle the board makes
        self.history: list[ReplanResult] = []

    def first(self) -> PlanResult:
        """The full plan from ``problem.start`` (the query's own budget); raises
        :class:`PlanInfeasible` when there is none."""
        result = plan(self.problem, self.wmap)
        self.current = result.path
        return result

    def subproblem(self, measured: Pose, *, streak, turn_model: TurnModel, wrinkles_done: int,
                   grown_since_wrinkle_mm: float = 0.0, measurement_std_mm: float | None = None,
                   measurement_std_deg: float | None = None) -> PlanProblem:
        """The query from a measured pose right after a wrinkle: the next run at least the spacing
        (a body without further wrinkles at least the cycle's last advance), less what was grown
        since the wrinkle; the streak carried; the wrinkles left under the cap; the turn model as
        calibrated so far; the replanning budget."""
        p = self.problem
        grown = max(0.0, float(grown_since_wrinkle_mm))
        cap = None if p.max_turns is None else max(0, p.max_turns - int(wrinkles_done))
        sub = p.with_start(measured, first_mm=max(0.0, p.spacing_mm - grown), initial_streak=tuple(streak),
                           max_turns=cap, single_mm=max(0.0, p.last_mm - grown))
        # with relax the search keeps a third of the budget for the relaxed search, so that a
        # replan stays within replan_ms either way (up to one search step past it)
        return replace(sub, turn_model=turn_model, max_ms=self.replan_ms * (2.0 / 3.0 if self.relax else 1.0),
                       measurement_std_mm=p.measurement_std_mm if measurement_std_mm is None else measurement_std_mm,
                       measurement_std_deg=(p.measurement_std_deg if measurement_std_deg is None
                                            else measurement_std_deg)).validate()

    def after_wrinkle(self, measured: Pose, *, streak: tuple[str | None, int], turn_model: TurnModel,
                      wrinkles_done: int, grown_since_wrinkle_mm: float = 0.0,
                      measurement_std_mm: float | None = None,
                      measurement_std_deg: float | None = None) -> ReplanResult:
        """Replan from ``measured``, the tip pose measured right after the next wrinkle of the
        current plan (its first wrinkle is taken as done)."""
        t0 = time.perf_counter()
        sub = self.subproblem(measured, streak=streak, turn_model=turn_model, wrinkles_done=wrinkles_done,
                              grown_since_wrinkle_mm=grown_since_wrinkle_mm, measurement_std_mm=measurement_std_mm,
                              measurement_std_deg=measurement_std_deg)
        prev = self.current
        rest_sides = tuple(prev.sides[1:]) if prev is not None and prev.turns else ()
        if in_goal_region(measured, sub):
            out = ReplanResult(None, "in_goal", (time.perf_counter() - t0) * 1e3, 0, True)
            self.current = GrowthPath(measured, (), (), (0.0,))
            self.history.append(out)
            return out
        imap = None
        if self.wmap is not None and (self.wmap.obstacles or self.wmap.bounds is not None):
            imap = self.wmap.inflate(sub.body_radius_mm, sub.margin_mm)
            if not self.warm:
                imap._goal_bounds.clear()   # from scratch: the goal's geodesic distances too
        valid, over_budget = self._reclosed(measured, prev, rest_sides, streak, turn_model, sub, imap)
        options = {"incumbent": valid} if (valid is not None and imap is not None) else None
        try:
            result = plan(sub, self.wmap, search_options=options)
        except (PlanInfeasible, InputError) as exc:
            ms = (time.perf_counter() - t0) * 1e3
            if valid is not None:
                self.current = valid
                out = ReplanResult(PlanResult(sub, valid, ms, imap), "reclosed", ms, -1, False, True,
                                   f"the search found no body within {self.replan_ms:g} ms ({exc}); the previous "
                                   f"plan's rest, re-closed from the measured pose, keeps the constraints")
            else:
                # the caller keeps the previous plan's rest (or takes over_budget_rest)
                if prev is not None:
                    self.current = GrowthPath(measured, rest_sides, tuple(prev.turn_angles_deg[1:]),
                                              tuple(prev.lengths_mm[1:]), prev.planner)
                relaxed = None
                if self.relax and imap is not None and not isinstance(exc, InputError):
                    # no body keeps the risk budget from here: the least costly one with the risk
                    # bound charged (clearance weight) but not capped, in a second budget
                    opts = {"incumbent": over_budget} if over_budget is not None else None
                    try:
                        left = max(self.replan_ms - (time.perf_counter() - t0) * 1e3, 0.1 * self.replan_ms)
                        relaxed = plan(replace(sub, clear_probability=0.0, max_ms=left), self.wmap,
                                       search_options=opts)
                    except (PlanInfeasible, InputError):
                        relaxed = None
                    ms = (time.perf_counter() - t0) * 1e3
                out = ReplanResult(None, "previous", ms, -1, False, False, str(exc), over_budget, relaxed)
            self.history.append(out)
            return out
        rest = valid
        path = result.path
        warm = bool(path.stats.get("warm_start", False))
        # the search kept the re-closed rest's wrinkles (its lengths possibly polished)
        source = "reclosed" if (rest is not None and warm and path.sides == rest.sides) else "search"
        self.current = path
        out = ReplanResult(result, source, (time.perf_counter() - t0) * 1e3, int(path.stats.get("expansions", 0)),
                           False, warm)
        self.history.append(out)
        return out

    def _reclosed(self, measured, prev, rest_sides, streak, turn_model, sub, imap):
        """The previous plan's rest re-closed from ``measured``, least change first
        (:func:`reclose_nearest`), then the closure LP (:func:`reclose_rest`): ``(the first that
        is a valid plan of sub, the first that is only over the risk budget)``."""
        if prev is None or not self.warm:
            return None, None
        angles = turn_model.angles_deg(rest_sides, tuple(streak)) if rest_sides else ()
        cands = [c for c in (reclose_nearest(measured, rest_sides, angles, prev.lengths_mm[1:], sub),
                             reclose_rest(measured, rest_sides, angles, sub)) if c is not None]
        if imap is None:
            clear = [c for c in cands if body_clear_of_itself(c.points(), sub.body_width_mm, sub.spacing_mm)]
            return (clear[0] if clear else None), None
        robust = _Robust(sub, imap)
        for c in cands:
            risk = check_incumbent(c, sub, imap, robust)
            if risk is not None:
                c.stats["risk"] = risk
                return c, None
        robust.budget = math.inf
        for c in cands:
            if check_incumbent(c, sub, imap, robust) is not None:
                return None, c
        return None, None

    def straight_finish(self, measured: Pose, *, grown_since_wrinkle_mm: float = 0.0) -> float | None:
        """Length of a straight grow from ``measured`` that ends in the goal region and keeps clear
        of the map (:func:`straight_finish_mm` with the cycle's last advance net of what was grown
        since the last wrinkle), or ``None``."""
        p = self.problem
        sub = p.with_start(measured, single_mm=max(0.0, p.last_mm - max(0.0, grown_since_wrinkle_mm)))
        return straight_finish_mm(measured, sub, self.wmap)
