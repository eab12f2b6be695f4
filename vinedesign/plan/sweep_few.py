"""Bodies with few wrinkles, swept exhaustively: every left/right sequence of up to ``k_max``
wrinkles, with the segment lengths on a grid over the closure's null space.

For a fixed heading sequence the lengths that reach the goal form an affine set ``l = l0 + N t``
(``U l = goal - start`` has two rows, so ``N`` has ``n - 1`` columns for ``n`` wrinkles). The
search's lattice of run lengths plus exact closures (``search.py``) can miss a body whose
lengths all lie off the closure's vertex, which is where obstacles and the chance constraint
push the few-wrinkle bodies a builder wants. This sweep tests them directly, vectorised (one
GEOS call per sequence), and its cheapest clear body is the search's first incumbent: the
default plan never has more wrinkles than a clear body this sweep finds.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import shapely

from vinedesign.plan.cost import total_cost
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    GrowthPath,
    body_clear_of_itself,
    headings_from_turns,
    planning_radius_mm,
    solve_closure_region,
    segment_lower_bounds,
    wrap_deg,
)

#: Grid points along a one-dimensional null space (two wrinkles) and per dimension of a
#: two-dimensional one (three wrinkles).
GRID_1D = 50
GRID_2D = 13
#: Clear candidates whose chance constraint is evaluated per sequence, cheapest first.
TRIES = 6


def sweep_few_wrinkles(problem, imap, robust, k_max: int = 3, deadline: float = math.inf, k_min: int = 0,
                       best=None):
    """Cheapest clear body (map, itself, chance constraint) with ``k_min`` to ``k_max`` wrinkles on
    the grid, as ``(path, risk, cost)``, or ``best`` (a body already known, same form, or
    ``None``) if none is cheaper. Stops raising ``k`` once a body costs less than any body with
    more wrinkles can (its length bound plus the turn weight)."""
    import time  # noqa: PLC0415

    tm = problem.turn_model
    d = np.asarray(problem.goal_xy, dtype=float) - problem.start.xy
    dist = float(np.hypot(*d))
    span = 2.0 * dist + 2.0 * problem.spacing_mm
    tw = problem.turn_weight_mm
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    for n in range(k_min, min(k_max, problem.turn_cap) + 1):
        if best is not None and best[2] <= max(dist - rho, 0.0) + tw * n:
            break   # no body with n or more wrinkles can be cheaper
        if time.perf_counter() > deadline:
            break
        lb = segment_lower_bounds(n, problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
        for sides in itertools.product((LEFT, RIGHT), repeat=n):
            if n >= 2 and time.perf_counter() > deadline:
                break
            angles = tm.angles_deg(sides, problem.initial_streak)
            h = headings_from_turns(problem.start.heading_deg, sides, angles)
            if problem.goal_heading_deg is not None and \
                    abs(float(wrap_deg(h[-1] - problem.goal_heading_deg))) > problem.heading_tolerance_deg + 1e-9:
                continue
            U = np.vstack([np.cos(np.radians(h)), np.sin(np.radians(h))])
            # the grid aims at the tip of the closure optimum to the goal disc (the cheapest point of
            # the region for this sequence; the goal itself when rho = 0)
            target = d
            if rho > 0.0:
                opt = solve_closure_region(d, h, lb, rho)
                if opt is None:
                    continue
                target = U @ opt
            base, *_ = np.linalg.lstsq(U, target, rcond=None)
            if np.hypot(*(U @ base - target)) > 1e-6:
                continue
            dim = max(n - 1, 0)
            if dim == 0:
                cand = base[None, :]
            else:
                null = np.linalg.svd(U)[2][2:].T
                axis = np.linspace(-span, span, (GRID_1D if dim == 1 else GRID_2D) + 1)
                ts = np.array(list(itertools.product(*([axis] * dim))))
                cand = base[None, :] + ts @ null.T
            cand = cand[np.all(cand >= lb - 1e-9, axis=1)]
            if cand.size == 0:
                continue
            cand = cand[np.argsort(cand.sum(axis=1))]
            if best is not None:
                cand = cand[cand.sum(axis=1) + tw * n < best[2] - 1e-9]
                if cand.size == 0:
                    continue
            hr = np.radians(h)
            steps = cand[:, :, None] * np.stack([np.cos(hr), np.sin(hr)], axis=-1)[None, :, :]
            pts = problem.start.xy[None, None, :] + np.concatenate([np.zeros((len(cand), 1, 2)),
                                                                    np.cumsum(steps, axis=1)], axis=1)
            blocked = imap.blocked_region
            free = np.ones(len(cand), dtype=bool) if blocked is None else \
                ~shapely.intersects(blocked, shapely.linestrings(pts))
            tried = 0
            for k in np.flatnonzero(free):
                if tried >= TRIES:
                    break
                length = float(cand[k].sum())
                if best is not None and length + tw * n >= best[2] - 1e-9:
                    break
                if not body_clear_of_itself(pts[k], problem.body_width_mm, problem.spacing_mm):
                    continue
                tried += 1
                risk = robust.body_risk(pts[k])
                if risk > robust.budget:
                    robust.rejected += 1
                    continue
                path = GrowthPath(problem.start, tuple(sides), tuple(float(a) for a in angles),
                                  tuple(float(v) for v in cand[k]), "optimal")
                cost = total_cost(path, problem, risk)
                if best is None or cost < best[2] - 1e-9:
                    best = (path, risk, cost)
    return best

