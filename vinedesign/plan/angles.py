"""Planar planning with a choice of angle at every wrinkle (issue 22): the device's rotation range
on a grid, exact in free space for that grid.

Each wrinkle takes one nominal planar angle of ``levels_deg`` (a grid over the device's range,
:func:`vinedesign.model.angle.planar_levels_deg`) on either side; its planned angle is the turn
model's ``max(0, level x factor - streak_decrement x streak)`` (vinedesign.model.turns), so a
level is a commanded rotation (:func:`vinedesign.model.angle.rotation_for_planar_deg`).

Free space (:func:`plan_free_space_angles`). For a body of ``K`` wrinkles every sequence of
signed levels (``(2 A)^K`` of them for ``A`` levels) fixes the headings, and its segment lengths
are the exact optimum of the closure LP to the goal disc
(:func:`vinedesign.plan.geometry.region_closure_batch`, one LP per sequence, vectorised in
chunks). ``K`` rises from 0 while a body of ``K + 1`` wrinkles could still be cheaper than the
best found: any body of ``K`` wrinkles costs at least

    LB(K) = max(|goal - start| - radius, first + (K - 1) spacing + last) + turn_weight K

(its length is at least the straight distance and at least its segments' lower bounds), so once
``best <= LB(K + 1)`` the best is the optimum over every sequence of the grid, of any length.
A count whose headings cannot point at the goal (:func:`cone_reaches`) is skipped without an
LP. The enumeration is bounded (``exact_sequences`` LPs, ``chunk`` rows at a time); when the
bound stops it first, a local search (:func:`_improve`: another level for one wrinkle on its
side, the other side at its level, or one wrinkle dropped, while the exact cost falls; at most
``max_sequences`` LPs) starts from the best enumerated body and from the fixed-angle planner's
body at the largest level (:mod:`vinedesign.plan.freespace`), and the result carries
``optimality_gap = (best - LB) / best`` with the ``LB`` of the first count not enumerated. The
grid's own gap (any angle of the range within half a step of a level) is stated, not closed.

Among obstacles (:func:`plan_with_angles`) the grid is thinned to :data:`OBSTACLE_LEVELS`
levels (both ends kept) and the existing search plans with them as angle options: obstacles,
the chance constraint and the per-wrinkle price as today, but not the whole grid (stated in the
plan's stats).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Sequence

import numpy as np

from vinedesign.document_hash import seal
from vinedesign.errors import InputError
from vinedesign.model.angle import rotation_for_planar_deg
from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    GrowthPath,
    PlanInfeasible,
    body_clear_of_itself,
    planning_radius_mm,
    region_closure_batch,
    wrap_deg,
)
from vinedesign.plan.planner import PlanResult, plan
from vinedesign.plan.problem import MAX_ANGLE_OPTIONS

#: Closure LPs the free-space enumeration solves at most per query (memory and time bound).
MAX_SEQUENCES = 400_000
#: Sequences the exact enumeration may solve before it hands over to the local search (time bound).
EXACT_SEQUENCES = 20_000
#: Local-search moves at most.
MAX_MOVES = 60
#: Sequences per numpy chunk (rows of the LP batch).
CHUNK = 65_536
#: Best sequences kept per wrinkle count for the self-contact check.
KEEP = 16
#: Levels the search among obstacles plans with (its word table grows with the cube of their number).
OBSTACLE_LEVELS = 2


def lower_bound_mm(problem, k: int) -> float:
    """``LB(k)`` (module docstring): no body of ``k`` wrinkles costs less (mm)."""
    d = math.hypot(problem.goal_xy[0] - problem.start.x_mm, problem.goal_xy[1] - problem.start.y_mm)
    d = max(d - planning_radius_mm(problem.goal_tolerance_mm), 0.0)
    if k == 0:
        return max(d, problem.single_mm)
    return max(d, problem.first_mm + (k - 1) * problem.spacing_mm + problem.last_mm) + problem.turn_weight_mm * k


def cone_reaches(problem, largest_level_deg: float, k: int) -> bool:
    """Whether a body of ``k`` wrinkles can point at the goal disc at all (a necessary condition).

    Every segment's heading lies within ``k x largest x factor`` of the start heading (a streak
    only lowers an angle), and the tip's displacement is a sum of non-negative lengths along those
    headings, so its direction must lie in that cone; the disc of radius ``rho`` at distance
    ``d`` widens it by ``asin(rho / d)``. A cone of 180 deg or more reaches every direction."""
    half = k * largest_level_deg * problem.turn_model.factor
    if half >= 180.0:
        return True
    dx, dy = problem.goal_xy[0] - problem.start.x_mm, problem.goal_xy[1] - problem.start.y_mm
    d = math.hypot(dx, dy)
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    if d <= rho:
        return True
    bearing = abs(float(wrap_deg(math.degrees(math.atan2(dy, dx)) - problem.start.heading_deg)))
    return bearing <= half + math.degrees(math.asin(min(1.0, rho / d))) + 1e-9


def sequence_angles(problem, levels_deg: Sequence[float], codes: np.ndarray):
    """Sides and planned angles of signed-level sequences ``codes`` (``(n, K)`` ints; ``c < A`` left at
    level ``c``, else right at level ``c - A``): ``(left, angles_deg, streak, ok)``.

    ``ok`` is False where a sequence has more same-side wrinkles in a row than the turn model allows."""
    tm = problem.turn_model
    lv = np.asarray(levels_deg, dtype=float)
    A = lv.size
    left = codes < A
    level = lv[codes % A]
    n, K = codes.shape
    streak = np.zeros((n, K), dtype=np.int64)
    side0, count0 = problem.initial_streak
    if K:
        streak[:, 0] = np.where(left[:, 0] == (side0 == LEFT), count0, 0) if side0 is not None else 0
        for j in range(1, K):
            streak[:, j] = np.where(left[:, j] == left[:, j - 1], streak[:, j - 1] + 1, 0)
    angles = np.maximum(0.0, level * tm.factor - tm.streak_decrement_deg * streak)
    ok = np.all(streak + 1 <= tm.max_same_side_turns, axis=1) if K else np.ones(n, dtype=bool)
    return left, angles, streak, ok


def _lower_bounds(problem, K: int) -> np.ndarray:
    if K == 0:
        return np.array([problem.single_mm])
    lb = np.full(K + 1, float(problem.spacing_mm))
    lb[0], lb[-1] = problem.first_mm, problem.last_mm
    return lb


def solve_sequences(problem, levels_deg: Sequence[float], codes: np.ndarray):
    """Exact closure-LP cost and lengths of each sequence of ``codes`` (``(n, K)``); ``inf`` where
    the goal disc is out of reach, the goal heading missed or the streak cap broken."""
    n, K = codes.shape
    left, angles, streak, ok = sequence_angles(problem, levels_deg, codes)
    sign = np.where(left, 1.0, -1.0)
    h0 = float(problem.start.heading_deg)
    heads = h0 + np.concatenate([np.zeros((n, 1)), np.cumsum(sign * angles, axis=1)], axis=1)
    lb = _lower_bounds(problem, K)
    e = np.exp(1j * np.radians(heads))
    d = complex(problem.goal_xy[0] - problem.start.x_mm, problem.goal_xy[1] - problem.start.y_mm)
    r0 = d - e @ lb
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    valid = np.ones(heads.shape, dtype=bool)
    extra, i_a, t_a, i_b, t_b = region_closure_batch(r0, heads, valid, rho)
    fixed = lb.sum() + problem.turn_weight_mm * K + problem.streak_weight_mm * streak.sum(axis=1)
    cost = np.where(ok & np.isfinite(extra), fixed + extra, np.inf)
    if problem.goal_heading_deg is not None:
        off = np.abs(wrap_deg(heads[:, -1] - problem.goal_heading_deg))
        cost = np.where(off <= problem.heading_tolerance_deg + 1e-12, cost, np.inf)
    rows = np.arange(n)
    lengths = np.broadcast_to(lb, heads.shape).copy()
    fin = np.isfinite(cost)
    np.add.at(lengths, (rows, i_a), np.where(fin, t_a, 0.0))
    np.add.at(lengths, (rows, i_b), np.where(fin, t_b, 0.0))
    return cost, lengths, left, angles


def _path(problem, levels_deg, code_row, lengths_row) -> GrowthPath:
    codes = np.asarray(code_row, dtype=np.int64)[None, :]
    left, angles, _, _ = sequence_angles(problem, levels_deg, codes)
    sides = tuple(LEFT if x else RIGHT for x in left[0])
    return GrowthPath(problem.start, sides, tuple(float(a) for a in angles[0]),
                      tuple(float(v) for v in lengths_row), "angles")


def plan_free_space_angles(problem, levels_deg: Sequence[float], *, exact_sequences: int = EXACT_SEQUENCES,
                           max_sequences: int = MAX_SEQUENCES, chunk: int = CHUNK,
                           fixed_incumbent: bool = True) -> GrowthPath:
    """Cheapest body to the goal whose every wrinkle takes a level of ``levels_deg`` (nominal deg), in free space.

    Exact over the grid within the bound (module docstring); ``path.stats`` says ``sequences``
    (LPs solved), ``enumerated_turns`` (every count up to it done), ``optimality_gap`` (0 when
    proven), ``levels``, ``level_step_deg`` and ``incumbent`` (``"enumeration"`` or ``"fixed"``).
    Raises :class:`PlanInfeasible` when no body is found.
    """
    lv = tuple(float(x) for x in levels_deg)
    if not lv or any(not (0.0 < x * problem.turn_model.factor < 90.0) for x in lv):
        raise InputError(f"angle levels = {lv!r}: each must give a turn in (0, 90) deg; valid: a grid inside the "
                         "device's range (vinedesign.model.angle.planar_levels_deg)")
    width = problem.body_width_mm
    options = 2 * len(lv)
    best: list[tuple[float, int, tuple, np.ndarray]] = []   # (cost, K, codes, lengths)
    solved, K, proven, bound = 0, 0, False, lower_bound_mm(problem, 0)
    while True:
        bound = lower_bound_mm(problem, K)
        if best and best[0][0] <= bound + 1e-9:
            proven = True   # LB grows with K: no body of K or more wrinkles is cheaper
            break
        if K > problem.turn_cap:
            proven = bool(best)   # every count the query allows was enumerated or ruled out
            break
        if not cone_reaches(problem, max(lv), K):
            K += 1          # no sequence of K wrinkles points at the goal: ruled out without an LP
            continue
        count = options ** K
        if solved + count > exact_sequences:
            break
        kept: list[tuple[float, int, tuple, np.ndarray]] = []
        for start in range(0, count, chunk):
            idx = np.arange(start, min(start + chunk, count), dtype=np.int64)
            codes = np.zeros((idx.size, K), dtype=np.int64)
            rest = idx.copy()
            for j in range(K - 1, -1, -1):
                codes[:, j] = rest % options
                rest //= options
            cost, lengths, _, _ = solve_sequences(problem, lv, codes)
            solved += idx.size
            top = np.argsort(cost, kind="stable")[:KEEP]
            kept.extend((float(cost[i]), K, tuple(codes[i].tolist()), lengths[i]) for i in top if np.isfinite(cost[i]))
        kept.sort(key=lambda c: c[0])
        for c in kept:
            if body_clear_of_itself(_path(problem, lv, c[2], c[3]).points(), width, problem.spacing_mm):
                best.append(c)
                break
        best.sort(key=lambda c: (round(c[0], 6), c[1]))
        K += 1
    seeds: list[tuple[float, tuple, str]] = [(best[0][0], best[0][2], "enumeration")] if best else []
    if not proven and fixed_incumbent:
        fixed = replace(problem, turn_model=replace(problem.turn_model, nominal_deg=max(lv)), angle_options_deg=())
        try:
            fp = plan_free_space(fixed)
        except PlanInfeasible:
            fp = None
        if fp is not None:
            top = lv.index(max(lv))
            seeds.append((math.inf, tuple(top if s == LEFT else len(lv) + top for s in fp.sides), "fixed"))
    found = []
    for _, codes, origin in seeds:
        c, codes, lengths, n = _improve(problem, lv, codes, max_sequences)
        solved += n
        if codes is not None:
            found.append((c, len(codes), codes, lengths, origin))
    if not found:
        raise PlanInfeasible("no_path", f"no body with at most {K - 1} wrinkles at the {len(lv)} angle levels reaches "
                                        f"the goal within the enumeration bound ({max_sequences} LPs)")
    found.sort(key=lambda f: (round(f[0], 6), f[1]))
    cost, _, codes, lengths, origin = found[0]
    path = _path(problem, lv, codes, lengths)
    gap = 0.0 if proven else max(0.0, (cost - min(bound, cost)) / cost) if cost > 0 else 0.0
    step = (max(lv) - min(lv)) / (len(lv) - 1) if len(lv) > 1 else 0.0
    path.stats.update({"sequences": solved, "enumerated_turns": K - 1, "optimality_gap": gap, "proven": proven,
                       "levels": len(lv), "level_step_deg": step, "incumbent": origin, "cost_mm": cost})
    return path


def _improve(problem, lv, codes, budget: int):
    """Local search from a sequence: change one wrinkle's signed level or drop one wrinkle, the
    best move while it lowers the exact cost (each move's cost is its closure LP). Returns
    ``(cost, codes, lengths, LPs solved)``; codes None when no body of the neighbourhood is valid."""
    options = 2 * len(lv)
    width = problem.body_width_mm
    cur = tuple(codes)
    cost, lengths = _solve_one(problem, lv, cur)
    if not (np.isfinite(cost) and _clear(problem, lv, cur, lengths, width)):
        cost = math.inf
    solved = 1
    for _ in range(MAX_MOVES):
        K = len(cur)
        # another level on the same side, or the same level on the other side (a side flip with a
        # level change is two moves): K x A candidates rather than K x 2A
        A = options // 2
        moves = [cur[:i] + (c,) + cur[i + 1:] for i in range(K)
                 for c in list(range((cur[i] // A) * A, (cur[i] // A) * A + A)) + [(cur[i] + A) % options]
                 if c != cur[i]]
        drops = list(dict.fromkeys(cur[:i] + cur[i + 1:] for i in range(K)))
        cand = []
        for group in (moves, drops):
            if not group or solved + len(group) > budget:
                continue
            arr = np.array(group, dtype=np.int64).reshape(len(group), -1)
            c, ln, _, _ = solve_sequences(problem, lv, arr)
            solved += len(group)
            for i in np.argsort(c, kind="stable")[:KEEP]:
                if np.isfinite(c[i]):
                    cand.append((float(c[i]), len(group[i]), group[i], ln[i]))
        cand.sort(key=lambda x: (round(x[0], 6), x[1]))
        step = next((x for x in cand if x[0] < cost - 1e-6 and _clear(problem, lv, x[2], x[3], width)), None)
        if step is None:
            break
        cost, _, cur, lengths = step
    if not np.isfinite(cost):
        return math.inf, None, None, solved
    return cost, cur, lengths, solved


def _solve_one(problem, lv, codes):
    arr = np.array([codes], dtype=np.int64).reshape(1, len(codes))
    c, ln, _, _ = solve_sequences(problem, lv, arr)
    return float(c[0]), ln[0]


def _clear(problem, lv, codes, lengths, width) -> bool:
    return body_clear_of_itself(_path(problem, lv, codes, lengths).points(), width, problem.spacing_mm)


def _streak_sum(path: GrowthPath, problem) -> int:
    from_sides = np.array([[0 if s == LEFT else 1 for s in path.sides]], dtype=np.int64) if path.sides else \
        np.zeros((1, 0), dtype=np.int64)
    return int(sequence_angles(problem, (1.0,), from_sides)[2].sum())


def thin_levels(levels_deg: Sequence[float], count: int = OBSTACLE_LEVELS) -> tuple[float, ...]:
    """At most ``count`` levels of the grid, evenly spread, both ends kept (the largest first)."""
    lv = sorted(float(x) for x in levels_deg)
    if len(lv) <= count:
        return tuple(reversed(lv))
    idx = np.unique(np.round(np.linspace(0, len(lv) - 1, count)).astype(int))
    return tuple(reversed([lv[i] for i in idx]))


def plan_with_angles(problem, levels_deg: Sequence[float], wmap=None, **options) -> PlanResult:
    """Plan with a choice of angle per wrinkle: :func:`plan_free_space_angles` in free space; among
    obstacles the search of :func:`vinedesign.plan.planner.plan` with the grid thinned to
    :data:`OBSTACLE_LEVELS` levels (the largest as the model's nominal, the others as options)."""
    problem.validate()
    if wmap is not None and (wmap.obstacles or wmap.bounds is not None):
        thin = thin_levels(levels_deg, min(OBSTACLE_LEVELS, MAX_ANGLE_OPTIONS))
        sub = replace(problem, turn_model=replace(problem.turn_model, nominal_deg=thin[0]), angle_options_deg=thin[1:])
        result = plan(sub, wmap)
        result.path.stats.update({"levels": len(thin), "grid_levels": len(tuple(levels_deg)),
                                  "note": "among obstacles the grid is thinned to the levels listed"})
        return replace(result, problem=problem) if hasattr(result, "__dataclass_fields__") else result
    t0 = time.perf_counter()
    path = plan_free_space_angles(problem, levels_deg, **options)
    return PlanResult(problem, path, (time.perf_counter() - t0) * 1e3, None)


def wrinkle_levels(path: GrowthPath, problem) -> list[float]:
    """The nominal level (deg) of each wrinkle of a planned body: ``(angle + decrement x streak) / factor``."""
    tm = problem.turn_model
    codes = np.array([[0 if s == LEFT else 1 for s in path.sides]], dtype=np.int64) if path.sides else \
        np.zeros((1, 0), dtype=np.int64)
    streak = sequence_angles(problem, (1.0,), codes)[2][0]
    return [float((a + tm.streak_decrement_deg * k) / tm.factor) for a, k in zip(path.turn_angles_deg, streak)]


def annotate_angles(doc: dict, path: GrowthPath, problem, design, levels_deg: Sequence[float]) -> dict:
    """Each wrinkle step of a plan document with its angle: ``turn_angle_deg`` (planned, calibrated
    with the streak), ``nominal_turn_deg`` (its level) and ``rotation_deg`` (the commanded rotation,
    :func:`vinedesign.model.angle.rotation_for_planar_deg`); and the document's ``angle_levels``."""
    levels = wrinkle_levels(path, problem)
    rots = np.atleast_1d(rotation_for_planar_deg(design, np.array(levels, dtype=float)))
    if not np.all(np.isfinite(rots)):
        bad = [lv for lv, r in zip(levels, rots) if not np.isfinite(r)]
        raise InputError(f"a planned wrinkle's nominal turn {bad[0]:.4f} deg is outside the design's rotation range "
                         f"(wrinkle_inducer.rotation_min_deg..rotation_deg); valid: levels inside the range")
    k = 0
    for st in doc["steps"]:
        if st.get("op") == "wrinkle":
            st.update(turn_angle_deg=round(float(path.turn_angles_deg[k]), 6), nominal_turn_deg=round(levels[k], 6),
                      rotation_deg=round(float(rots[k]), 6))
            k += 1
    lv = [float(x) for x in levels_deg]
    doc["angle_levels"] = {"count": len(lv), "nominal_turn_deg": [min(lv), max(lv)],
                           "step_deg": (max(lv) - min(lv)) / (len(lv) - 1) if len(lv) > 1 else 0.0,
                           "stats": {k2: v for k2, v in path.stats.items()
                                     if k2 in ("sequences", "enumerated_turns", "optimality_gap", "proven",
                                               "incumbent", "levels", "note")}}
    return seal(doc)  # the annotations are part of the document: seal it again (issue 20)
