"""Baseline: the paper's "Generate Dubins Path" ray-intersection planner (section PATH PLANNING ALGORITHM).

Reproduction, with every reading of an ambiguous point (docs/planning.md, "The paper's planner"):

1. ``n = floor(360 / increment)`` rays per end (360/21.44 is not an integer; the paper writes
   ``n <- 360/increment``).
2. Ray ``i`` from the start has heading ``start + k_i * increment`` with the signed turn count
   ``k_i`` running 0, 1, ..., n//2, then -(n - n//2 - 1), ..., -1 (rays around the circle, each
   reached by the shorter chain: left for positive, right for negative ``k``). A chain of ``|k|``
   wrinkles is built the paper's way, "short straight segments connected by 21 deg turns", with
   the minimum spacing between wrinkles; the ray starts at the chain's last wrinkle.
3. Rays from the goal likewise: end ray ``j`` leaves the goal backwards through a chain of
   ``|m_j|`` wrinkles that ends at the goal on the end heading.
4. The end heading: the goal heading if given (else the bearing start -> goal) is *over-rotated*
   to the next heading reachable from the start, ``start + K * increment`` with ``|K|`` rounded
   up ("four 21 deg turns for 84 deg" for 70 deg); the wrinkle at the intersection is the
   "correction" that brings the body back onto the ray to the goal.
5. For ``i``, then ``j``, in loop order: intersect the two rays (forward parameters); accept when
   the angle between the rays is ``180 - increment`` within ``tolerance`` (1e-6 deg), i.e. the
   body turns by one increment at the intersection. Added checks the pseudo-code leaves out: the
   straight runs either side of the intersection respect the minimum spacing, and, with a map,
   the body is collision-free (``accept``). The first accepted pair is returned, as in the paper
   (it is not the shortest).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from vinedesign.plan.geometry import LEFT, RIGHT, GrowthPath, PlanInfeasible, Pose, wrap_deg

#: Tolerance of the paper's angle test in degrees (the paper does not give one).
ANGLE_TOLERANCE_DEG = 1e-6


def _chain_offset(heading_deg: float, count: int, increment_deg: float, spacing_mm: float) -> np.ndarray:
    """Displacement (mm) from the first to the last wrinkle of a chain of ``|count|`` wrinkles that
    starts on ``heading_deg``: ``|count| - 1`` straight runs of ``spacing_mm`` between them."""
    sign = 1.0 if count > 0 else -1.0
    off = np.zeros(2)
    for q in range(1, abs(count)):
        h = math.radians(heading_deg + sign * q * increment_deg)
        off += spacing_mm * np.array([math.cos(h), math.sin(h)])
    return off


def signed_turn_counts(n: int) -> list[int]:
    """Loop order of the paper's rays as signed wrinkle counts (docstring, step 2)."""
    half = n // 2
    return [k if k <= half else k - n for k in range(n)]


def plan_paper(problem, *, accept: Callable[[GrowthPath], bool] | None = None) -> GrowthPath:
    """The paper's planner for ``problem`` (uniform increment = the model's base angle).

    Raises :class:`PlanInfeasible` (reason ``no_path``) when no ray pair qualifies, as the paper
    returns NaN.
    """
    inc = problem.turn_model.base_deg
    s = problem.spacing_mm
    n = int(360.0 // inc)
    ks = signed_turn_counts(n)
    start = problem.start
    p0 = start.xy
    goal = np.asarray(problem.goal_xy, dtype=float)
    h0 = start.heading_deg
    if problem.goal_heading_deg is not None:
        wanted = problem.goal_heading_deg
    else:
        wanted = math.degrees(math.atan2(goal[1] - p0[1], goal[0] - p0[0]))
    dh = float(wrap_deg(wanted - h0))
    K = int(math.copysign(math.ceil(abs(dh) / inc - 1e-9), dh))   # over-rotation
    end_heading = h0 + K * inc

    start_rays = []
    for k in ks:
        lead = problem.first_mm * np.array([math.cos(math.radians(h0)), math.sin(math.radians(h0))])
        origin = p0 + (lead + _chain_offset(h0, k, inc, s) if k else 0.0)
        h = h0 + k * inc
        start_rays.append((k, origin, h))
    end_rays = []
    for m in ks:
        # the approach heading before the final chain of |m| wrinkles that ends on end_heading
        approach = end_heading - m * inc
        tail = problem.last_mm * np.array([math.cos(math.radians(end_heading)), math.sin(math.radians(end_heading))])
        origin = goal - (tail + _chain_offset(approach, m, inc, s) if m else 0.0)
        end_rays.append((m, origin, approach + 180.0))

    tried = 0
    for k, p_start, h_start in start_rays:
        a = np.array([math.cos(math.radians(h_start)), math.sin(math.radians(h_start))])
        for m, q_end, h_back in end_rays:
            b = np.array([math.cos(math.radians(h_back)), math.sin(math.radians(h_back))])
            det = a[0] * (-b[1]) - a[1] * (-b[0])
            if abs(det) < 1e-12:
                continue
            rhs = q_end - p_start
            t = (rhs[0] * (-b[1]) - rhs[1] * (-b[0])) / det
            u = (a[0] * rhs[1] - a[1] * rhs[0]) / det
            if t <= 0 or u <= 0:
                continue
            angle = math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))
            if abs(angle - (180.0 - inc)) >= ANGLE_TOLERANCE_DEG:
                continue
            turn = float(wrap_deg((h_back - 180.0) - h_start))      # +inc (left) or -inc (right)
            if k + (1 if turn > 0 else -1) + m != K:
                continue
            lb_t = s if k else problem.first_mm
            lb_u = s if m else problem.last_mm
            if t < lb_t - 1e-9 or u < lb_u - 1e-9:
                continue
            path = _assemble(start, k, m, turn, t, u, inc, s, problem)
            tried += 1
            if accept is None or accept(path):
                path.stats.update({"ray_pairs_accepted": tried, "end_heading_deg": end_heading})
                return path
    raise PlanInfeasible("no_path", f"the paper's planner found no ray pair (over {n} x {n} rays, "
                                    f"{tried} geometric candidates rejected)")


def _assemble(start: Pose, k: int, m: int, turn: float, t: float, u: float, inc: float, s: float,
              problem) -> GrowthPath:
    """Body of the accepted ray pair: start chain, run ``t`` to the intersection, one wrinkle, run
    ``u``, goal chain."""
    first = LEFT if k > 0 else RIGHT
    last = LEFT if m > 0 else RIGHT
    sides = [first] * abs(k) + [LEFT if turn > 0 else RIGHT] + [last] * abs(m)
    lengths = [problem.first_mm] + [s] * max(abs(k) - 1, 0)
    if k:
        lengths.append(t)
    else:
        lengths[0] = t
    lengths.append(u)
    if m:
        lengths += [s] * (abs(m) - 1) + [problem.last_mm]
    return GrowthPath(start, tuple(sides), tuple([inc] * len(sides)), tuple(float(v) for v in lengths), "paper")
