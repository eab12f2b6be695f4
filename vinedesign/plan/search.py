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
import time

import numpy as np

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
    segment_lower_bounds,
    solve_closure,
)
from vinedesign.plan.maps import InflatedMap
from vinedesign.plan.visibility import GeodesicBound

#: Run lengths tried at each expansion, in units of the spacing, added to the run's lower bound.
LENGTH_STEPS = (0.0, 1.0, 2.5, 5.0, 9.0)
#: Duplicate states are merged on a grid of this many spacings (with the heading to 0.01 deg).
MERGE_CELL = 0.25
#: Weight w of the expansion order g + (1 + w) h (the stopping rule does not depend on it).
ORDER_WEIGHT = 0.05


class _Node:
    __slots__ = ("xy", "heading", "streak", "turns", "g", "parent", "run_mm", "side", "angle", "points", "stage",
                 "f", "open")

    def __init__(self, xy, heading, streak, turns, g, parent, run_mm, side, angle, points):
        self.xy, self.heading, self.streak, self.turns, self.g = xy, heading, streak, turns, g
        self.parent, self.run_mm, self.side, self.angle, self.points = parent, run_mm, side, angle, points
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


def _first_run_bound(node: _Node, heur: GeodesicBound, imap: InflatedMap, goal: np.ndarray, lb_run: float,
                     cap: int, last_mm: float) -> tuple[float, bool | None]:
    """Admissible bound (mm) of the rest of the body from ``node``, looking one run ahead, and
    whether the goal is visible from the node (``None`` when that was not tested on the way).

    Unless the goal lies straight ahead (then the body may end in one straight run), the body
    first grows a run of length ``L >= lb_run`` on the node's heading and then wrinkles; the
    rest is at least the geodesic distance ``D`` from there, and ``D`` drops by at most ``L -
    lb_run`` along the (free) run, so the rest is at least ``lb_run + D(node + lb_run u)``.
    ``inf`` when that first run is blocked (or no wrinkle is left) and the goal is not ahead.
    """
    hr = math.radians(node.heading)
    ux, uy = math.cos(hr), math.sin(hr)
    gx, gy = goal[0] - node.xy[0], goal[1] - node.xy[1]
    straight = math.hypot(gx, gy)
    # goal on the heading ray (1e-6 deg, looser than the closure's own test) and far enough
    ahead = straight >= last_mm - EPS_MM and abs(ux * gy - uy * gx) <= straight * 1e-8 and ux * gx + uy * gy >= 0
    bound = math.inf
    sees_goal = None
    if node.turns < cap:
        if lb_run > EPS_MM:
            end = np.array([node.xy[0] + lb_run * ux, node.xy[1] + lb_run * uy])
            blocker = imap.blocked_region
            run_free, d_end, sees_goal = heur.look_ahead(node.xy, end, blocker)
            if run_free:
                bound = lb_run + d_end
        else:
            bound = heur(node.xy)
    return (min(bound, straight) if ahead else bound), sees_goal


def _shoot(node: _Node, problem, imap: InflatedMap, goal, lb_run: float, is_root: bool, shot_tries: int):
    """Free-space closure from ``node``: ``(free-space optimum cost, clear shot or None)``, or
    ``None`` if no word reaches the goal at all from this state."""
    width, s = problem.body_width_mm, problem.spacing_mm
    prefix_pts = node.points

    def accept(path: GrowthPath) -> bool:
        pts = path.points()
        if not imap.path_free(pts):
            return False
        return body_clear_of_itself(np.vstack([prefix_pts, pts[1:]]), width, s)

    shot, info = closure_paths(
        Pose(float(node.xy[0]), float(node.xy[1]), float(node.heading)), goal,
        turn_model=problem.turn_model, nominals=problem.nominal_angles_deg, spacing_mm=s, first_lb_mm=lb_run,
        single_lb_mm=max(problem.first_mm, problem.last_mm) if is_root else problem.last_mm,
        last_mm=problem.last_mm, max_turns=problem.turn_cap - node.turns, goal_heading_deg=problem.goal_heading_deg,
        heading_tol_deg=problem.heading_tolerance_deg, initial_streak=node.streak,
        turn_weight_mm=problem.turn_weight_mm, streak_weight_mm=problem.streak_weight_mm,
        accept=accept, max_accept_calls=shot_tries)
    if "free_cost" not in info:
        return None
    return info["free_cost"], shot


def plan_search(problem, imap: InflatedMap, *, max_expansions: int = 4000, shot_tries: int = 4,
                time_limit_s: float = 20.0, use_geodesic: bool = True, polish: bool = True,
                suboptimality: float = 0.02, order_weight: float = ORDER_WEIGHT,
                merge_cell: float = MERGE_CELL) -> GrowthPath:
    """Shortest collision-free body from the start to the goal among ``imap``'s obstacles.

    ``suboptimality`` (default 2 %) stops the search once no open node can beat the best body by
    more than that fraction. ``order_weight`` ``w`` picks the next node by ``g + (1 + w) h``; the
    stopping rule uses the plain bounds, so ``w`` changes the speed and which body within the
    tolerance is found, not the guarantee. Raises :class:`PlanInfeasible`: ``blocked`` when the search exhausts its budget without a
    clear body, ``turn_limit`` / ``heading_unreachable`` when even free space would not do.
    """
    t_start = time.perf_counter()
    tm = problem.turn_model
    s = problem.spacing_mm
    width = problem.body_width_mm
    cap = problem.turn_cap
    goal = np.asarray(problem.goal_xy, dtype=float)
    nominals = problem.nominal_angles_deg
    heur = GeodesicBound(imap.visibility_graph() if use_geodesic and imap.source.obstacles else None, goal)
    cell = merge_cell * s
    head_q = 0.01
    streak_cap = 4 if tm.streak_decrement_deg > 0 else 1
    tw, sw = problem.turn_weight_mm, problem.streak_weight_mm

    start = problem.start
    root = _Node(start.xy, start.heading_deg, problem.initial_streak, 0, 0.0, None, 0.0, None, 0.0,
                 start.xy[None, :])
    # Two heaps over the same open nodes (stale entries skipped): ``by_f`` keeps the smallest
    # lower bound, which decides when to stop; ``by_key`` chooses the next node by g + (1 + w) h,
    # which goes deeper along the near-optimal band instead of widening it. The stopping rule only
    # uses ``by_f``, so the result keeps the same guarantee (within ``suboptimality`` of the best
    # open bound) whatever the order.
    counter = 0
    by_f: list = []
    by_key: list = []
    w1 = 1.0 + order_weight

    def push(nd: _Node, f_new: float) -> None:
        nonlocal counter
        counter += 1
        nd.f, nd.open = f_new, True
        heapq.heappush(by_f, (f_new, counter, nd))
        heapq.heappush(by_key, (nd.g + w1 * (f_new - nd.g), -nd.turns, counter, nd, f_new))

    def f_min() -> float:
        while by_f and (not by_f[0][2].open or by_f[0][2].f != by_f[0][0]):
            heapq.heappop(by_f)
        return by_f[0][0] if by_f else math.inf

    push(root, heur(start.xy))
    best_g: dict = {}
    best_cost = math.inf
    best_path: GrowthPath | None = None
    expansions = 0
    shots = 0
    root_unreachable = False

    while by_key:
        _, _, _, node, f = heapq.heappop(by_key)
        if not node.open or node.f != f:
            continue   # stale entry
        if f_min() >= best_cost / (1.0 + suboptimality) - 1e-9:
            break
        node.open = False
        if f >= best_cost / (1.0 + suboptimality) - 1e-9:
            continue   # cannot improve the best body by more than the tolerance
        if expansions >= max_expansions or time.perf_counter() - t_start > time_limit_s:
            break
        is_root = node.parent is None
        lb_run = problem.first_mm if is_root else s

        if node.stage == 0:
            # lazy heuristic: the geodesic bound is computed only for nodes that reach the front
            node.stage = 1
            h_geo, sees_goal = _first_run_bound(node, heur, imap, goal, lb_run, cap, problem.last_mm)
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
            refined = _shoot(node, problem, imap, goal, lb_run, is_root, shot_tries)
            if refined is None:
                if is_root:
                    root_unreachable = True
                continue   # not even free space reaches the goal from here
            free_cost, shot = refined
            if shot is not None:
                cost = node.g + _cost(shot, tw, sw, node.streak)
                if cost < best_cost - 1e-9:
                    sides, angles, runs = _prefix(node)
                    best_cost = cost
                    best_path = GrowthPath(start, tuple(sides) + shot.sides, tuple(angles) + shot.turn_angles_deg,
                                           _join_runs(runs, shot.lengths_mm), "optimal")
            f_new = max(f, node.g + free_cost)
            if f_new > f + 1e-9:
                if f_new < best_cost / (1.0 + suboptimality) - 1e-9:
                    push(node, f_new)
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
        if grown:
            ends = node.xy[None, :] + np.asarray(grown)[:, None] * u[None, :]
            # a longer run contains the shorter ones: keep the runs before the first blocked one
            free = imap.segments_free(np.broadcast_to(node.xy, ends.shape), ends)
            k_map = int(np.argmin(free)) if not free.all() else len(grown)
            if k_map:
                gaps = new_runs_self_clearance_mm(prefix_pts, node.xy, ends[:k_map], width)
                touching = gaps <= EPS_MM
                n_clear += int(np.argmax(touching)) if touching.any() else k_map
        for run in runs[:n_clear]:
            q = node.xy + run * u
            pts = np.vstack([prefix_pts, q[None, :]]) if run > EPS_MM else prefix_pts   # shared by the children
            for side in (LEFT, RIGHT):
                prev_side, prev_count = node.streak
                streak = prev_count if side == prev_side else 0
                new_streak = (side, prev_count + 1) if side == prev_side else (side, 1)
                for nom in nominals:
                    angle = max(0.0, nom * tm.factor - tm.streak_decrement_deg * streak)
                    heading = node.heading + SIDE_SIGN[side] * angle
                    g = node.g + run + tw + sw * streak
                    key = (int(round(q[0] / cell)), int(round(q[1] / cell)), int(round(heading / head_q)),
                           side, min(new_streak[1], streak_cap))
                    if best_g.get(key, math.inf) <= g + 1e-9:
                        continue
                    best_g[key] = g
                    h = math.hypot(q[0] - goal[0], q[1] - goal[1])
                    if g + h >= best_cost / (1.0 + suboptimality) - 1e-9:
                        continue
                    child = _Node(q, heading, new_streak, node.turns + 1, g, node, run, side, angle, pts)
                    push(child, g + h)

    stats = {"expansions": expansions, "shots": shots, "geodesic_heuristic": heur.enabled,
             "search_ms": (time.perf_counter() - t_start) * 1e3}
    if best_path is None:
        if root_unreachable:
            from vinedesign.plan.freespace import plan_free_space  # noqa: PLC0415
            plan_free_space(problem)   # raises the free-space reason (turn limit, heading, ...)
        raise PlanInfeasible("blocked", f"no collision-free body found among the {len(imap.source.obstacles)} "
                                        f"obstacles (inflated by {imap.radius_mm:.1f} mm) within {cap} wrinkles "
                                        f"after {expansions} expansions")
    if polish:
        best_path = polish_lengths(best_path, problem, imap)
    best_path.stats.update(stats)
    return best_path


def _cost(path: GrowthPath, tw: float, sw: float, initial_streak) -> float:
    from vinedesign.plan.geometry import streak_counts  # noqa: PLC0415
    return path.length_mm + tw * path.turns + sw * sum(streak_counts(path.sides, initial_streak))


def _join_runs(prefix_runs: list[float], shot_lengths: tuple[float, ...]) -> tuple[float, ...]:
    """Segment lengths of prefix runs (each ending in a wrinkle) followed by the shot's segments."""
    return tuple(float(v) for v in prefix_runs) + tuple(float(v) for v in shot_lengths)


def polish_lengths(path: GrowthPath, problem, imap: InflatedMap, iterations: int = 14) -> GrowthPath:
    """Shorten a clear body with its heading sequence fixed (closure LP plus a line search).

    ``l(tau) = (1 - tau) l + tau l*`` with ``l*`` the closure LP optimum reaches the same goal for
    every ``tau`` and is shorter as ``tau`` grows; the largest clear ``tau`` found by bisection
    is kept (clearance is checked, not assumed monotone, so the result is always clear).
    """
    lb = segment_lower_bounds(path.turns, problem.spacing_mm, problem.first_mm, problem.last_mm)
    l0 = np.asarray(path.lengths_mm, dtype=float)
    target = np.asarray(problem.goal_xy, dtype=float) - path.start.xy
    l_star = solve_closure(target, path.headings_deg(), lb)
    if l_star is None or l_star.sum() >= l0.sum() - 1e-6:
        return path

    def clear(lengths) -> bool:
        cand = path.with_lengths(lengths)
        pts = cand.points()
        return imap.path_free(pts) and body_clear_of_itself(pts, problem.body_width_mm, problem.spacing_mm)

    if clear(l_star):
        return path.with_lengths(l_star)
    lo, hi = 0.0, 1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if clear((1 - mid) * l0 + mid * l_star):
            lo = mid
        else:
            hi = mid
    if lo <= 0.0:
        return path
    return path.with_lengths((1 - lo) * l0 + lo * l_star)
