"""3D free-space planning with a choice of bend at every wrinkle (issue 22), exact for a grid.

Each wrinkle takes one tape of the device and one nominal planar level of ``levels_deg`` (the
grid of :func:`vinedesign.model.angle.planar_levels_deg`); its bend is the turn model's
``max(0, level x factor - decrement x s)`` carried to 3D (:func:`vinedesign.model.bend3d.calibrated_bend_deg`,
``s`` the wrinkles just before it on the same tape), as the fixed planner's bend table is. For
``K`` wrinkles every (tape, level) sequence fixes the segment headings
(:func:`vinedesign.model.bend3d.wrinkle_rotation_body`, frames without twist) and its lengths are
the exact LP optimum (:func:`vinedesign.plan3d.freespace._solve_bases`, one LP per sequence,
vectorised). As in the planar planner (:mod:`vinedesign.plan.angles`), any body of ``K``
wrinkles costs at least ``LB(K) = max(|goal - start|, first + (K - 1) spacing + last) + turn_weight K``,
so the best found is proven optimal over the grid once it is at most ``LB`` of the next count;
the enumeration stops after ``exact_sequences`` LPs and the result then says so with its gap
against that bound (no local search in 3D: the fixed-angle 3D planner's body is the incumbent).
Station offsets (bottom tapes) lengthen the segment before their wrinkle as in the fixed planner.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from vinedesign.document_hash import seal
from vinedesign.errors import InputError
from vinedesign.model import bend3d
from vinedesign.model.angle import rotation_for_planar_deg
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.plan3d.freespace import _angle_between_deg, _solve_bases, lower_bounds_mm, plan_free_space3d
from vinedesign.plan3d.path import Path3D, Problem3D, heading_of
from vinedesign.plan3d.scene import self_clearance_mm

#: Exact LPs the 3D enumeration solves at most per query.
EXACT_SEQUENCES_3D = 20_000
CHUNK_3D = 8192


def lower_bound_3d_mm(problem: Problem3D, k: int) -> float:
    """No 3D body of ``k`` wrinkles costs less (mm): the planar ``LB`` (:func:`vinedesign.plan.angles.lower_bound_mm`)."""
    d = float(np.linalg.norm(np.asarray(problem.goal_xyz, float) - problem.start.xyz))
    if k == 0:
        return max(d, max(problem.first_mm, problem.last_mm))
    dev = problem.device
    return max(d, problem.first_mm + (k - 1) * dev.spacing_mm + problem.last_mm) + problem.turn_weight_mm * k


def bends_of(codes: np.ndarray, n_tapes: int, levels_deg, turn_model, tape_angle_deg, projection,
             initial_streak=(None, 0), names=()) -> tuple[np.ndarray, np.ndarray]:
    """Tape index and bend (deg) of each wrinkle of (tape, level) sequences ``codes`` (``(n, K)``:
    ``c = level x n_tapes + tape``)."""
    tape = codes % n_tapes
    level = np.asarray(levels_deg, float)[codes // n_tapes]
    n, K = codes.shape
    streak = np.zeros((n, K), dtype=np.int64)
    t0, c0 = initial_streak
    i0 = names.index(t0) if t0 in names else -1
    for j in range(K):
        if j == 0:
            streak[:, 0] = np.where(tape[:, 0] == i0, c0, 0)
        else:
            streak[:, j] = np.where(tape[:, j] == tape[:, j - 1], streak[:, j - 1] + 1, 0)
    planar = np.maximum(0.0, level * turn_model.factor - turn_model.streak_decrement_deg * streak)
    bend = np.nan_to_num(bend3d.calibrated_bend_deg(planar, tape_angle_deg, projection), nan=0.0)
    return tape, bend


def solve_sequences_3d(problem: Problem3D, levels_deg, codes, turn_model, tape_angle_deg, projection):
    """Exact LP cost (length + turn weight; inf where infeasible) and lengths of each sequence."""
    dev = problem.device
    T = len(dev.names)
    n, K = codes.shape
    tape, bend = bends_of(codes, T, levels_deg, turn_model, tape_angle_deg, projection, problem.initial_streak,
                          dev.names)
    F0 = problem.start.frame()
    R = np.broadcast_to(F0, (n, 3, 3)).copy()
    heads = [R[:, :, 0]]
    psi = dev.psi_deg
    for j in range(K):
        R = R @ bend3d.wrinkle_rotation_body(psi[tape[:, j]], bend[:, j])
        heads.append(R[:, :, 0])
    U = np.stack(heads, axis=2)                        # (n, 3, K + 1)
    lb = lower_bounds_mm(K, dev.spacing_mm, problem.first_mm, problem.last_mm,
                         dev.station_offsets[tape] if K else None)
    lb = np.broadcast_to(lb, (n, K + 1))
    d = np.asarray(problem.goal_xyz, float) - problem.start.xyz
    r = d[None, :] - np.einsum("nki,ni->nk", U, lb)
    cost, t = _solve_bases(np.transpose(U, (0, 2, 1)), r)
    cost = cost + lb.sum(axis=1) + problem.turn_weight_mm * K
    if problem.goal_heading is not None:
        off = _angle_between_deg(U[:, :, -1], heading_of(*problem.goal_heading))
        cost = np.where(off <= problem.heading_tol_deg + 1e-9, cost, np.inf)
    return cost, lb + t, tape, bend


def plan_free_space3d_angles(problem: Problem3D, levels_deg: Sequence[float], turn_model, tape_angle_deg: float,
                             projection: str, *, exact_sequences: int = EXACT_SEQUENCES_3D,
                             fixed_incumbent: bool = True) -> Path3D:
    """Cheapest 3D body whose every wrinkle takes a tape and a level of ``levels_deg``, in free space.

    ``path.stats``: ``sequences``, ``enumerated_turns``, ``proven``, ``optimality_gap``, ``cost_mm``,
    ``incumbent`` and ``levels_deg`` (each wrinkle's nominal level, deg). Raises :class:`PlanInfeasible`.
    """
    lv = tuple(float(x) for x in levels_deg)
    if not lv:
        raise InputError("angle levels = (): valid: a grid inside the device's range")
    dev = problem.device
    options = len(dev.names) * len(lv)
    best = None   # (cost, K, codes, lengths, tapes, bends)
    solved, K, proven = 0, 0, False
    while True:
        bound = lower_bound_3d_mm(problem, K)
        if best is not None and best[0] <= bound + 1e-9:
            proven = True
            break
        if K > problem.max_turns:
            proven = best is not None
            break
        count = options ** K
        if solved + count > exact_sequences:
            break
        for start in range(0, count, CHUNK_3D):
            idx = np.arange(start, min(start + CHUNK_3D, count), dtype=np.int64)
            codes = np.zeros((idx.size, K), dtype=np.int64)
            rest = idx.copy()
            for j in range(K - 1, -1, -1):
                codes[:, j] = rest % options
                rest //= options
            cost, lengths, tape, bend = solve_sequences_3d(problem, lv, codes, turn_model, tape_angle_deg, projection)
            solved += idx.size
            for i in np.argsort(cost, kind="stable")[:16]:
                if not np.isfinite(cost[i]) or (best is not None and cost[i] >= best[0] - 1e-9):
                    break
                path = _path(problem, tape[i], bend[i], lengths[i])
                if self_clearance_mm(path.points(), dev.body_width_mm) > 0.0:
                    best = (float(cost[i]), K, tuple(codes[i].tolist()), lengths[i], tape[i], bend[i])
                    break
        K += 1
    path, cost, origin, levels = None, math.inf, "enumeration", []
    if best is not None:
        path, cost = _path(problem, best[4], best[5], best[3]), best[0]
        levels = [lv[c // len(dev.names)] for c in best[2]]
    if not proven and fixed_incumbent:
        try:
            fp = plan_free_space3d(problem)
        except PlanInfeasible:
            fp = None
        if fp is not None:
            fcost = fp.length_mm + problem.turn_weight_mm * fp.turns
            if fcost < cost - 1e-9:
                path, cost, origin, levels = fp, fcost, "fixed", [max(lv)] * fp.turns
    if path is None:
        raise PlanInfeasible("no_path", f"no 3D body at the {len(lv)} levels reaches the goal within "
                                        f"{exact_sequences} LPs, and the fixed-angle planner found none")
    gap = 0.0 if proven else max(0.0, (cost - min(bound, cost)) / cost) if cost > 0 else 0.0
    path.stats.update({"sequences": solved, "enumerated_turns": K - 1, "proven": proven, "optimality_gap": gap,
                       "cost_mm": cost, "incumbent": origin, "levels_deg": levels})
    return path


def _path(problem: Problem3D, tape, bend, lengths) -> Path3D:
    dev = problem.device
    names = tuple(dev.names[int(j)] for j in tape)
    return Path3D(problem.start, names, tuple(float(b) for b in bend), tuple(float(v) for v in lengths),
                  tuple(dev.psi_of(n) for n in names), "angles3d")


def annotate_angles3d(doc: dict, path: Path3D, design) -> dict:
    """Each wrinkle step of a 3D plan document with ``bend_deg``, ``nominal_turn_deg`` (its level) and
    ``rotation_deg`` (:func:`vinedesign.model.angle.rotation_for_planar_deg` of the level)."""
    levels = path.stats["levels_deg"]
    rots = np.atleast_1d(rotation_for_planar_deg(design, np.array(levels, dtype=float)))
    if not np.all(np.isfinite(rots)):
        raise InputError("a planned wrinkle's level is outside the design's rotation range; valid: levels inside it")
    k = 0
    for st in doc["steps"]:
        if st.get("op") == "wrinkle":
            st.update(bend_deg=round(float(path.bends_deg[k]), 6), nominal_turn_deg=round(float(levels[k]), 6),
                      rotation_deg=round(float(rots[k]), 6))
            k += 1
    doc["angle_levels"] = {k2: v for k2, v in path.stats.items()
                           if k2 in ("sequences", "enumerated_turns", "proven", "optimality_gap", "incumbent")}
    return seal(doc)  # the annotations are part of the document: seal it again (issue 20)
