"""Planning among obstacles: best-first search over wrinkle points with a closure shot at every expansion.

State (docs/planning.md, "Search among obstacles"): the tip just after a wrinkle (or at the
start): position, heading, same-side streak and number of wrinkles so far. An expansion grows
one straight run from a small set of lengths (the spacing times 1, 1.5, 2, 3, 5, 8, ...) and
wrinkles left or right. At every expansion the free-space closure
(:func:`vinedesign.plan.freespace.closure_paths`) is tried as a *shot* to the goal: its
cheapest words are checked against the inflated map and the body grown so far, and a clear one
is a candidate solution. Nodes are ordered by ``f = g + h``, ``g`` the cost grown so far and
``h`` an admissible lower bound of the rest (:class:`GeodesicHeuristic`: shortest path of the
centreline around the inflated obstacles on a visibility graph, or the straight distance); the
search stops when the best open ``f`` cannot beat the best candidate (nodes are *chosen* by
``g + (1 + w) h``, which goes deeper along the near-optimal band; the stop test uses ``f``). The result is then
*polished*: with its heading sequence fixed, the lengths move along the straight line towards
the closure LP optimum (the end point stays on the goal, because it is linear in the lengths)
as far as the body stays clear.

The optimum is over this lattice of run lengths plus exact closures, not over all paths.
"""

from __future__ import annotations

import heapq
import math
import sys
import time

import numpy as np
import shapely

from vinedesign.plan.freespace import closure_paths
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    SIDE_SIGN,
    EPS_MM,
    GrowthPath,
    PlanInfeasible,
    Pose,
    body_clear_of_itself,
    new_runs_self_clearance_mm,
    planning_radius_mm,
    solve_closure_region,
    segment_lower_bounds,
    wrap_deg,
)
from vinedesign.plan.cost import total_cost
from vinedesign.plan.maps import InflatedMap
from vinedesign.plan.robust import path_segment_risks, runs_risk
from vinedesign.plan.sweep_few import sweep_few_wrinkles
from vinedesign.plan.visibility import GeodesicBound
from vinedesign.plan.geometry import streak_counts
from vinedesign.plan.freespace import plan_free_space

#: Run lengths tried at each expansion, in units of the spacing, added to the run's lower bound.
LENGTH_STEPS = (0.0, 1.0, 2.5, 5.0, 9.0)
#: Duplicate states are merged on a grid of this many spacings (with the heading to 0.01 deg).
MERGE_CELL = 0.25
#: Weight w of the expansion order g + (1 + w) h (the stopping rule does not depend on it).
ORDER_WEIGHT = 0.05
#: Wrinkle counts swept exhaustively (on a length grid) before the search.
FEW_WRINKLES = 3
#: A progress bar (stderr) appears once a search has run this long.
PROGRESS_AFTER_S = 0.5


class _Node:
    __slots__ = ("xy", "heading", "streak", "turns", "g", "parent", "run_mm", "side", "angle", "points", "stage",
                 "f", "open", "wpts", "risk")

    def __init__(self, xy, heading, streak, turns, g, parent, run_mm, side, angle, points, wpts, risk):
        self.xy, self.heading, self.streak, self.turns, self.g = xy, heading, streak, turns, g
        self.parent, self.run_mm, self.side, self.angle, self.points = parent, run_mm, side, angle, points
        self.wpts, self.risk = wpts, risk   # wrinkle points so far (repeats kept), collision-risk bound so far
        self.stage = 0   # 0: straight-line bound, 1: geodesic bound, 2: shot tried (free-space bound)
        self.f = math.inf   # current lower bound of the cost of any body through this node
        self.open = False


def _prefix(node: _Node) -> tuple[list[str], list[float], list[float]]:
    sides, angles, runs = [], [], []
    while node.parent is not None:
        sides.append(node.side)
        angles.append(node.angle)
        runs.append(node.run_mm)
        node = node.parent
    return sides[::-1], angles[::-1], runs[::-1]


def turns_needed(xy, heading_deg: float, problem, ahead: bool) -> int:
    """Fewest further wrinkles from a tip at ``xy`` on ``heading_deg`` (an admissible count).

    The displacement to the goal is a non-negative combination of the headings the body takes,
    so unless the goal lies straight ahead the headings must reach its bearing ``e`` (relative
    to the heading, turning one way: ``e``, or the other: ``360 - e``), each wrinkle turning by
    at most ``alpha`` (the largest angle). With a goal heading ``g`` the walk must then end
    within the tolerance of ``g``: directly if ``g`` lies beyond ``e``, else after coming back,
    ``(2 e - g - tol) / alpha`` steps in all.
    """
    alpha = max(problem.nominal_angles_deg) * problem.turn_model.factor

    def reach(angle: float) -> int:
        return max(0, math.ceil(angle / alpha - 1e-9))

    # the goal is a disc of radius rho: its bearing is known up to asin(rho / distance)
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    dist = math.hypot(problem.goal_xy[0] - xy[0], problem.goal_xy[1] - xy[1])
    slack = 180.0 if dist <= rho else math.degrees(math.asin(rho / dist)) if rho > 0 else 0.0
    if ahead:
        bear = 0.0
    else:
        bear = (math.degrees(math.atan2(problem.goal_xy[1] - xy[1], problem.goal_xy[0] - xy[0]))
                - heading_deg + 180.0) % 360.0 - 180.0
        if abs(bear) < 1e-6 or abs(bear) <= slack:
            ahead, bear = True, 0.0   # on the ray (to rounding, or within the disc): no wrinkle needed
    side = 1.0 if bear >= 0.0 else -1.0
    routes = ([(max(0.0, abs(bear) - slack), side), (max(0.0, 360.0 - abs(bear) - slack), -side)]
              if not ahead else [(0.0, 1.0)])
    if problem.goal_heading_deg is None:
        return max(0 if ahead else 1, min(reach(e) for e, _ in routes))
    tol = problem.heading_tolerance_deg
    g0 = (problem.goal_heading_deg - heading_deg + 180.0) % 360.0 - 180.0
    best = math.inf
    for e, orient in routes:
        for g in (orient * g0, orient * g0 - 360.0, orient * g0 + 360.0):
            if g + tol >= e:
                k = max(reach(e), reach(abs(g) - tol) if g - tol > 0 else reach(-g - tol) if g + tol < 0 else 0)
            else:
                k = reach(2.0 * e - g - tol)
            best = min(best, k)
    return max(0 if ahead else 1, int(best))


def _first_run_bound(node: _Node, heur: GeodesicBound, imap: InflatedMap, goal: np.ndarray, lb_run: float,
                     cap: int, problem) -> tuple[float, bool | None]:
    """Admissible bound (mm) of the rest of the cost from ``node``, looking one run ahead, and
    whether the goal is visible from the node (``None`` when that was not tested on the way).

    Unless the goal lies straight ahead (then the body may end in one straight run), the body
    first grows a run of length ``L >= lb_run`` on the node's heading and then wrinkles; the
    rest is at least the geodesic distance ``D`` from there, and ``D`` drops by at most ``L -
    lb_run`` along the (free) run, so the rest is at least ``lb_run + D(node + lb_run u)``, plus
    the turn weight times the wrinkles still needed (:func:`turns_needed`). ``inf`` when that
    first run is blocked (or no wrinkle is left) and the goal is not ahead.
    """
    hr = math.radians(node.heading)
    ux, uy = math.cos(hr), math.sin(hr)
    gx, gy = goal[0] - node.xy[0], goal[1] - node.xy[1]
    straight = math.hypot(gx, gy)
    # goal on the heading ray (1e-6 deg, looser than the closure's own test) and far enough
    lb_single = problem.single_mm if node.parent is None else problem.last_mm
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    if rho > 0.0:
        # the ray passes within rho of the goal, and its part inside the disc is not all before lb_single
        along, off = ux * gx + uy * gy, abs(ux * gy - uy * gx)
        ahead = off <= rho and along + math.sqrt(max(rho * rho - off * off, 0.0)) >= lb_single - EPS_MM
    else:
        ahead = straight >= lb_single - EPS_MM and abs(ux * gy - uy * gx) <= straight * 1e-8 and ux * gx + uy * gy >= 0
    tw = problem.turn_weight_mm
    bound = math.inf
    sees_goal = None
    if node.turns < cap:
        k_turn = turns_needed(node.xy, node.heading, problem, False)
        if lb_run > EPS_MM:
            end = np.array([node.xy[0] + lb_run * ux, node.xy[1] + lb_run * uy])
            run_free, d_end, sees_goal = heur.look_ahead(node.xy, end, imap.blocked_region)
            if run_free:
                bound = lb_run + max(d_end - rho, 0.0) + tw * k_turn
        else:
            bound = max(heur(node.xy) - rho, 0.0) + tw * k_turn
    if ahead:
        bound = min(bound, max(straight - rho, 0.0) + tw * turns_needed(node.xy, node.heading, problem, True))
    return bound, sees_goal


class _Robust:
    """The chance constraint of one query: the map's obstacle pieces, the spread and the budget."""

    def __init__(self, problem, imap: InflatedMap):
        self.sigma = problem.spread_rad
        self.on = self.sigma > 0.0 and (problem.clear_probability > 0.0 or problem.clearance_weight_mm > 0.0)
        self.pieces = imap.obstacle_pieces() if self.on else None
        self.budget = problem.risk_budget if self.on else math.inf
        self.weight = problem.clearance_weight_mm
        self.rejected = 0   # bodies or runs refused by the chance constraint
        self.options = problem.risk_options()   # closed or open loop, measurement errors

    def body_risk(self, points: np.ndarray, first_segment: int = 0) -> float:
        """Risk bound of the segments of ``points`` from ``first_segment`` on (0 when off)."""
        if self.pieces is None:
            return 0.0
        return float(path_segment_risks(self.pieces, points, self.sigma, first_segment, **self.options).sum())


def _shoot(node: _Node, problem, imap: InflatedMap, goal, lb_run: float, is_root: bool, shot_tries: int,
           robust: _Robust):
    """Free-space closure from ``node``: ``(free-space optimum cost, clear shot or None, its
    collision-risk bound)``, or ``None`` if no word reaches the goal at all from this state."""
    width, s = problem.body_width_mm, problem.spacing_mm
    prefix_pts = node.points
    full_prefix = np.vstack([problem.start.xy[None, :], node.wpts])   # vertices with repeats kept
    n_prefix = node.wpts.shape[0]
    accepted_risk = [0.0]

    def accept(path: GrowthPath) -> bool:
        pts = path.points()
        if not imap.path_free(pts):
            return False
        if not body_clear_of_itself(np.vstack([prefix_pts, pts[1:]]), width, s):
            return False
        if robust.on:
            risk = robust.body_risk(np.vstack([full_prefix, pts[1:]]), n_prefix)
            if node.risk + risk > robust.budget:
                robust.rejected += 1
                return False
            accepted_risk[0] = risk
        return True

    shot, info = closure_paths(
        Pose(float(node.xy[0]), float(node.xy[1]), float(node.heading)), goal,
        turn_model=problem.turn_model, nominals=problem.nominal_angles_deg, spacing_mm=s, first_lb_mm=lb_run,
        single_lb_mm=problem.single_mm if is_root else problem.last_mm,
        last_mm=problem.last_mm, max_turns=problem.turn_cap - node.turns, goal_heading_deg=problem.goal_heading_deg,
        heading_tol_deg=problem.heading_tolerance_deg, initial_streak=node.streak,
        turn_weight_mm=problem.turn_weight_mm, streak_weight_mm=problem.streak_weight_mm,
        accept=accept, max_accept_calls=shot_tries, goal_radius_mm=planning_radius_mm(problem.goal_tolerance_mm))
    if "free_cost" not in info:
        return None
    return info["free_cost"], shot, accepted_risk[0]


def check_incumbent(path: GrowthPath, problem, imap: InflatedMap, robust: _Robust) -> float | None:
    """Risk bound of a complete body offered as a warm start, or ``None`` if it is not a valid
    plan of ``problem`` (goal, heading, spacing, map, self-contact, chance constraint)."""
    if path.start != problem.start or path.turns > problem.turn_cap:
        return None
    tip = path.tip()
    if math.hypot(tip.x_mm - problem.goal_xy[0], tip.y_mm - problem.goal_xy[1]) > problem.goal_tolerance_mm:
        return None
    if problem.goal_heading_deg is not None and \
            abs(float(wrap_deg(tip.heading_deg - problem.goal_heading_deg))) > problem.heading_tolerance_deg + 1e-9:
        return None
    lb = segment_lower_bounds(path.turns, problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
    if np.any(np.asarray(path.lengths_mm) < lb - 1e-6):
        return None
    pts = path.points()
    if not imap.path_free(pts) or not body_clear_of_itself(pts, problem.body_width_mm, problem.spacing_mm):
        return None
    risk = robust.body_risk(pts)
    return risk if risk <= robust.budget else None


def plan_search(problem, imap: InflatedMap, *, max_expansions: int = 4000, shot_tries: int = 4,
                time_limit_s: float = 20.0, use_geodesic: bool = True, polish: bool = True,
                suboptimality: float = 0.02, order_weight: float = ORDER_WEIGHT,
                merge_cell: float = MERGE_CELL, incumbent: GrowthPath | None = None,
                progress: bool = False, few_wrinkles: bool = True) -> GrowthPath:
    """Cheapest collision-free body from the start to the goal among ``imap``'s obstacles.

    The cost is :func:`vinedesign.plan.cost.total_cost` (length, wrinkles, streaks, clearance
    term) and every body keeps the chance constraint (``problem.clear_probability`` under the
    turn spread, :mod:`vinedesign.plan.robust`). ``suboptimality`` (default 2 %) stops the search
    once no open node can beat the best body by more than that fraction. ``order_weight`` ``w``
    picks the next node by ``g + (1 + w) h``; the stopping rule uses the plain bounds, so ``w``
    changes the speed and which body within the tolerance is found, not the guarantee.

    Budget: after ``problem.max_ms`` the best body found so far is returned, with the certified
    gap ``(cost - lower bound) / cost`` in ``stats["optimality_gap"]``, or ``time_budget`` is
    raised if there is none yet; ``time_limit_s`` and ``max_expansions`` are hard limits beyond
    the budget (for ``max_ms=None``). ``incumbent`` (a complete body, e.g.
    the rest of the previous plan re-closed from the measured pose) is a warm start: it bounds
    the search from the first node, and so is the cheapest clear body of the few-wrinkle sweep
    (:mod:`vinedesign.plan.sweep_few`, up to ``FEW_WRINKLES`` wrinkles; ``few_wrinkles=False``
    turns it off). ``progress`` shows a bar on stderr once the search has run
    for ``PROGRESS_AFTER_S``.

    Raises :class:`PlanInfeasible`: ``blocked`` when the search exhausts its limits without a
    clear body, ``time_budget`` when the time budget ran out first, ``turn_limit`` / ``heading_unreachable`` when even free space would not do.
    """
    # the map's preparation (visibility graph, obstacle pieces) and the goal's Dijkstra are kept on
    # the map and are not part of the search budget
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    goal = np.asarray(problem.goal_xy, dtype=float)
    if rho > 0.0 and imap.blocked_region is not None and \
            imap.blocked_region.intersects(shapely.Point(goal[0], goal[1]).buffer(rho)):
        # geodesic distance minus rho bounds the rest only when the goal disc is free (the last
        # straight piece to the centre must not cross an obstacle): fall back to the straight line
        use_geodesic = False
    heur = imap.goal_bound(goal, use_geodesic)
    robust = _Robust(problem, imap)
    t_start = time.perf_counter()
    tm = problem.turn_model
    s = problem.spacing_mm
    width = problem.body_width_mm
    cap = problem.turn_cap
    goal = np.asarray(problem.goal_xy, dtype=float)
    nominals = problem.nominal_angles_deg
    cell = merge_cell * s
    head_q = 0.01
    streak_cap = 4 if tm.streak_decrement_deg > 0 else 1
    tw, sw, cw = problem.turn_weight_mm, problem.streak_weight_mm, robust.weight
    soft_deadline = t_start + problem.max_ms / 1e3 if problem.max_ms is not None else math.inf
    hard_deadline = t_start + time_limit_s
    keep = 1.0 / (1.0 + suboptimality)

    start = problem.start
    root = _Node(start.xy, start.heading_deg, problem.initial_streak, 0, 0.0, None, 0.0, None, 0.0,
                 start.xy[None, :], np.zeros((0, 2)), 0.0)
    # Two heaps over the same open nodes (stale entries skipped): ``by_f`` keeps the smallest
    # lower bound, which decides when to stop; ``by_key`` chooses the next node by g + (1 + w) h,
    # which goes deeper along the near-optimal band instead of widening it. The stopping rule only
    # uses ``by_f``, so the result keeps the same guarantee (within ``suboptimality`` of the best
    # open bound) whatever the order.
    counter = 0
    by_f: list = []
    by_key: list = []
    # anytime order: until a first body is known, nodes are chosen as if wrinkles were free
    # (the turn weight left out of g and h: the near-shortest band is narrow and a shot soon
    # lands, so a budget-limited search has something to return); then the heap is re-keyed with
    # the full cost. The stop rule always uses the full bounds.
    w1 = 1.0 + order_weight
    free_turns = [incumbent is None]

    def order_key(nd: _Node, f_new: float) -> float:
        if free_turns[0]:
            return nd.g - tw * nd.turns + w1 * (f_new - nd.g - tw * turns_needed(nd.xy, nd.heading, problem, False))
        return nd.g + w1 * (f_new - nd.g)

    def push(nd: _Node, f_new: float) -> None:
        nonlocal counter
        counter += 1
        nd.f, nd.open = f_new, True
        heapq.heappush(by_f, (f_new, counter, nd))
        heapq.heappush(by_key, (order_key(nd, f_new), -nd.turns, counter, nd, f_new))

    def rekey() -> None:
        nonlocal by_key
        free_turns[0] = False
        by_key = [(order_key(e[3], e[4]), e[1], e[2], e[3], e[4]) for e in by_key if e[3].open and e[3].f == e[4]]
        heapq.heapify(by_key)

    def f_min() -> float:
        while by_f and (not by_f[0][2].open or by_f[0][2].f != by_f[0][0]):
            heapq.heappop(by_f)
        return by_f[0][0] if by_f else math.inf

    push(root, max(heur(start.xy) - rho, 0.0))
    best_g: dict = {}
    best_cost = math.inf
    best_path: GrowthPath | None = None
    best_risk = 0.0
    warm = False
    if incumbent is not None:
        risk = check_incumbent(incumbent, problem, imap, robust)
        if risk is not None:
            best_path, best_risk, warm = incumbent, risk, True
            best_cost = total_cost(incumbent, problem, risk)
    # up to one wrinkle before the search (three bodies; one found prunes the search), two and
    # three after it, in what is left of the budget (under load the sweep would eat the budget)
    few = sweep_few_wrinkles(problem, imap, robust, min(1, FEW_WRINKLES), soft_deadline) if few_wrinkles else None
    if few is not None and few[2] < best_cost - 1e-9:
        best_path, best_risk, best_cost = few
    if best_path is not None:
        free_turns[0] = False
    pruned_f = math.inf   # smallest bound of a node dropped because it could not beat the best by the tolerance
    expansions = 0
    first_at = 0 if best_path is not None else None   # expansions before the first body
    shots = 0
    root_unreachable = False
    stopped = "converged"
    bar = None

    while by_key:
        _, _, _, node, f = heapq.heappop(by_key)
        if not node.open or node.f != f:
            continue   # stale entry
        if f_min() >= best_cost * keep - 1e-9:
            break
        node.open = False
        if f >= best_cost * keep - 1e-9:
            pruned_f = min(pruned_f, f)
            continue   # cannot improve the best body by more than the tolerance
        now = time.perf_counter()
        if now > soft_deadline:
            node.open = True   # still open: its bound counts in the gap
            stopped = "budget"
            break
        if expansions >= max_expansions or now > hard_deadline:
            node.open = True
            stopped = "expansion_limit" if expansions >= max_expansions else "time_limit"
            break
        if progress and bar is None and now - t_start > PROGRESS_AFTER_S:
            from tqdm import tqdm  # noqa: PLC0415 - only long searches show a bar
            bar = tqdm(desc="plan search", unit=" expansions", file=sys.stderr, leave=False, initial=expansions,
                       mininterval=0.25)
        if bar is not None and expansions != bar.n:
            bar.n = expansions
            bar.set_postfix_str("no body yet" if best_path is None else
                                f"best {best_cost:.0f} mm, bound {min(f_min(), best_cost):.0f} mm", refresh=True)
        is_root = node.parent is None
        lb_run = problem.first_mm if is_root else s

        if node.stage == 0:
            # lazy heuristic: the geodesic bound is computed only for nodes that reach the front
            node.stage = 1
            h_geo, sees_goal = _first_run_bound(node, heur, imap, goal, lb_run, cap, problem)
            if not math.isfinite(h_geo):
                continue   # the next run is blocked and the goal is not straight ahead
            if sees_goal is None and not is_root:
                sees_goal = heur.goal_visible(node.xy)
            if not (is_root or sees_goal):
                node.stage = 2   # the goal is hidden: a free-space shot would hit the obstacle
            if node.g + h_geo > f + 1e-9:
                push(node, node.g + h_geo)
                continue
            f = max(f, node.g + h_geo)
        if node.stage == 1:
            # shot: exact free-space closure from this node, checked against map and body; its
            # free-space optimum also tightens the node's bound
            node.stage = 2
            shots += 1
            refined = _shoot(node, problem, imap, goal, lb_run, is_root, shot_tries, robust)
            if refined is None:
                if is_root:
                    root_unreachable = True
                continue   # not even free space reaches the goal from here
            free_cost, shot, shot_risk = refined
            if shot is not None:
                cost = node.g + _cost(shot, tw, sw, node.streak) + cw * shot_risk
                if cost < best_cost - 1e-9:
                    if free_turns[0]:
                        rekey()
                    if best_path is None:
                        first_at = expansions
                    sides, angles, runs = _prefix(node)
                    best_cost = cost
                    best_risk = node.risk + shot_risk
                    best_path = GrowthPath(start, tuple(sides) + shot.sides, tuple(angles) + shot.turn_angles_deg,
                                           _join_runs(runs, shot.lengths_mm), "optimal")
            f_new = max(f, node.g + free_cost)
            if f_new > f + 1e-9:
                if f_new < best_cost * keep - 1e-9:
                    push(node, f_new)
                else:
                    pruned_f = min(pruned_f, f_new)
                continue
        expansions += 1
        prefix_pts = node.points
        if node.turns >= cap:
            continue

        # --- expansions: grow a run, then wrinkle
        hr = math.radians(node.heading)
        u = np.array([math.cos(hr), math.sin(hr)])
        runs = [lb_run + step * s for step in LENGTH_STEPS if lb_run + step * s > EPS_MM or is_root]
        grown = [r for r in runs if r > EPS_MM]
        n_clear = len(runs) - len(grown)   # a zero run at the root needs no check
        run_risk = [0.0] * len(runs)
        if grown:
            ends = node.xy[None, :] + np.asarray(grown)[:, None] * u[None, :]
            # a longer run contains the shorter ones: keep the runs before the first blocked one
            free = imap.segments_free(np.broadcast_to(node.xy, ends.shape), ends)
            k_map = int(np.argmin(free)) if not free.all() else len(grown)
            if k_map:
                gaps = new_runs_self_clearance_mm(prefix_pts, node.xy, ends[:k_map], width)
                touching = gaps <= EPS_MM
                k_self = int(np.argmax(touching)) if touching.any() else k_map
                if robust.on and k_self:
                    rr = runs_risk(robust.pieces, node.wpts, node.xy, ends[:k_self], robust.sigma,
                                   **robust.options)
                    run_risk[n_clear:n_clear + k_self] = rr.tolist()
                n_clear += k_self
        for ri, run in enumerate(runs[:n_clear]):
            risk = node.risk + run_risk[ri]
            if risk > robust.budget:
                robust.rejected += 1
                break   # longer runs contain this one: their risk is no smaller
            q = node.xy + run * u
            pts = np.vstack([prefix_pts, q[None, :]]) if run > EPS_MM else prefix_pts   # shared by the children
            wpts = np.vstack([node.wpts, q[None, :]])
            for side in (LEFT, RIGHT):
                prev_side, prev_count = node.streak
                streak = prev_count if side == prev_side else 0
                new_streak = (side, prev_count + 1) if side == prev_side else (side, 1)
                for nom in nominals:
                    angle = max(0.0, nom * tm.factor - tm.streak_decrement_deg * streak)
                    heading = node.heading + SIDE_SIGN[side] * angle
                    g = node.g + run + tw + sw * streak + cw * run_risk[ri]
                    key = (int(round(q[0] / cell)), int(round(q[1] / cell)), int(round(heading / head_q)),
                           side, min(new_streak[1], streak_cap))
                    if best_g.get(key, math.inf) <= g + 1e-9:
                        continue
                    best_g[key] = g
                    h = max(math.hypot(q[0] - goal[0], q[1] - goal[1]) - rho, 0.0) + \
                        tw * turns_needed(q, heading, problem, False)
                    if g + h >= best_cost * keep - 1e-9:
                        pruned_f = min(pruned_f, g + h)
                        continue
                    child = _Node(q, heading, new_streak, node.turns + 1, g, node, run, side, angle, pts, wpts, risk)
                    push(child, g + h)
    if bar is not None:
        bar.close()
    if few_wrinkles and FEW_WRINKLES >= 2 and time.perf_counter() < soft_deadline:
        known = (best_path, best_risk, best_cost) if best_path is not None else None
        few = sweep_few_wrinkles(problem, imap, robust, FEW_WRINKLES, soft_deadline, k_min=2, best=known)
        if few is not None and few[2] < best_cost - 1e-9:
            best_path, best_risk, best_cost = few

    lower = min(f_min(), pruned_f, best_cost)
    stats = {"expansions": expansions, "shots": shots, "geodesic_heuristic": heur.enabled,
             "search_ms": (time.perf_counter() - t_start) * 1e3, "stopped": stopped, "warm_start": warm,
             "risk_rejections": robust.rejected, "first_body_expansions": first_at}
    if best_path is None:
        tried = dict(stats, planner="optimal", max_turns=cap, max_ms=problem.max_ms, time_limit_s=time_limit_s,
                     max_expansions=max_expansions, clear_probability=problem.clear_probability,
                     spread_deg=tm.spread_deg, obstacles=len(imap.source.obstacles),
                     inflated_by_mm=round(imap.radius_mm, 3))
        tried["search_ms"] = round(tried["search_ms"], 3)
        if root_unreachable:
            try:
                plan_free_space(problem)   # raises the free-space reason (turn limit, heading, ...)
            except PlanInfeasible as exc:
                exc.tried.update(tried)
                raise
        why = ""
        if robust.rejected:
            why = (f"; {robust.rejected} bodies or runs were clear of the map but missed the obstacles with less than "
                   f"{problem.clear_probability:g} probability under the {tm.spread_deg:g} deg turn spread "
                   f"(lower --clear-probability or replan more often)")
        if stopped == "budget":
            raise PlanInfeasible("time_budget", f"no collision-free body found among the {len(imap.source.obstacles)} "
                                                f"obstacles within the search budget of {problem.max_ms:g} ms "
                                                f"({expansions} expansions){why}; valid: a larger --max-ms", tried)
        limit = {"converged": "", "expansion_limit": f" (stopped at the limit of {max_expansions} expansions)",
                 "time_limit": f" (stopped at the time limit of {time_limit_s:g} s)"}[stopped]
        raise PlanInfeasible("blocked", f"no collision-free body found among the {len(imap.source.obstacles)} "
                                        f"obstacles (inflated by {imap.radius_mm:.1f} mm) within {cap} wrinkles "
                                        f"after {expansions} expansions{limit}{why}", tried)
    if polish:
        # past the budget the line search is cut short (it only shortens a body already valid)
        late = time.perf_counter() > soft_deadline
        best_path, best_risk = polish_lengths(best_path, problem, imap, robust, best_risk, 4 if late else 14)
        best_cost = min(best_cost, total_cost(best_path, problem, best_risk))
    stats["optimality_gap"] = max(0.0, (best_cost - lower) / best_cost) if best_cost > 0 else 0.0
    stats["lower_bound_mm"] = lower
    if robust.on:
        stats["risk"] = best_risk   # otherwise the result measures it (the search did not)
    best_path.stats.update(stats)
    return best_path


def _cost(path: GrowthPath, tw: float, sw: float, initial_streak) -> float:
    return path.length_mm + tw * path.turns + sw * sum(streak_counts(path.sides, initial_streak))


def _join_runs(prefix_runs: list[float], shot_lengths: tuple[float, ...]) -> tuple[float, ...]:
    """Segment lengths of prefix runs (each ending in a wrinkle) followed by the shot's segments."""
    return tuple(float(v) for v in prefix_runs) + tuple(float(v) for v in shot_lengths)


def polish_lengths(path: GrowthPath, problem, imap: InflatedMap, robust: _Robust | None = None,
                   risk: float = 0.0, iterations: int = 14) -> tuple[GrowthPath, float]:
    """Lower the cost of a clear body with its heading sequence fixed (closure LP plus a line
    search); returns the body and its collision-risk bound.

    ``l(tau) = (1 - tau) l + tau l*`` with ``l*`` the closure LP optimum reaches the same goal for
    every ``tau`` and is shorter as ``tau`` grows; the largest ``tau`` whose body is clear (map,
    itself, chance constraint) is found by bisection, and the cheapest clear body tried (length
    plus the clearance term) is kept, so the result never costs more than the input.
    """
    robust = robust if robust is not None else _Robust(problem, imap)
    lb = segment_lower_bounds(path.turns, problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
    l0 = np.asarray(path.lengths_mm, dtype=float)
    target = np.asarray(problem.goal_xy, dtype=float) - path.start.xy
    l_star = solve_closure_region(target, path.headings_deg(), lb, planning_radius_mm(problem.goal_tolerance_mm))
    if l_star is None or l_star.sum() >= l0.sum() - 1e-6:
        return path, risk
    best = [path, risk, float(l0.sum()) + robust.weight * risk]

    def clear(lengths) -> bool:
        cand = path.with_lengths(lengths)
        pts = cand.points()
        if not (imap.path_free(pts) and body_clear_of_itself(pts, problem.body_width_mm, problem.spacing_mm)):
            return False
        r = robust.body_risk(pts)
        if r > robust.budget:
            return False
        c = float(np.sum(lengths)) + robust.weight * r
        if c < best[2] - 1e-9:
            best[:] = [cand, r, c]
        return True

    if clear(l_star):
        return best[0], best[1]
    lo, hi = 0.0, 1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if clear((1 - mid) * l0 + mid * l_star):
            lo = mid
        else:
            hi = mid
    return best[0], best[1]
