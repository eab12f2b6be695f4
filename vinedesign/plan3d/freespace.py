"""Exact shortest 3D bodies in free space: every tape sequence up to a limit, one linear program each.

For a fixed sequence of tapes the headings ``u_i`` of the ``n + 1`` segments are fixed
(:mod:`vinedesign.model.bend3d`, streaks included), and the tip is

    p_end = p_0 + sum_i l_i u_i,

linear in the lengths. The shortest body to the goal g is the LP

    min sum_i l_i   s.t.   sum_i l_i u_i = g - p_0   (three equality rows),   l_i >= b_i

(b_i: the minimum spacing between wrinkles, ``first_mm`` before the first, ``last_mm`` after the
last). With ``l_i = b_i + t_i`` and ``r = g - p_0 - sum_i b_i u_i`` it is ``min sum t_i`` s.t.
``U t = r``, ``t >= 0``. Its cost is bounded below by 0, so when feasible it has an optimal
*basic* solution: at most three segments longer than their bound, with linearly independent
headings. :func:`_solve_bases` enumerates every such basis (singles, pairs, triples) in one
vectorised pass and keeps the cheapest feasible one: the LP's exact optimum, without an LP
solver. :func:`plan_exhaustive` solves the same LPs one by one with scipy's HiGHS
(``linprog``), as the reference the tests compare with.

Sequences are visited in order of the admissible bound ``sum b_i + |r| / max_i (r^ . u_i)``
(:func:`gauge_bound_mm`),
so only a few are solved exactly: the result is optimal over every sequence of at most
``max_turns`` wrinkles. A body that touches itself is refused and the next cheapest is taken.
"""

from __future__ import annotations

import math
from functools import lru_cache
from itertools import combinations, product
from typing import Callable

import numpy as np
from scipy.optimize import linprog

from vinedesign.model import bend3d
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.plan3d.device import Device3D
from vinedesign.plan3d.path import Path3D, Problem3D, heading_of
from vinedesign.plan3d.scene import self_clearance_mm

#: Cheapest bodies refused for touching themselves before free-space planning gives up.
MAX_SELF_CONTACT_REJECTIONS = 64
_BATCH = 64


def lower_bounds_mm(n: int, spacing_mm: float, first_mm: float, last_mm: float, dy_mm=None) -> np.ndarray:
    """Lower bound of each of the ``n + 1`` segment lengths (the planar planner's rule), plus, for
    the segment before each wrinkle, the station offset ``dy`` of its tape (``dy_mm``: ``(..., n)``,
    a bottom-station wrinkle is made dy further upstream: :meth:`WrinkleCycle.segment_bounds_mm`).
    Shape ``(n + 1,)``, or ``(..., n + 1)`` with ``dy_mm``."""
    if n == 0:
        b = np.array([max(first_mm, last_mm)])
    else:
        b = np.full(n + 1, float(spacing_mm))
        b[0], b[-1] = first_mm, last_mm
    if dy_mm is None:
        return b
    dy = np.asarray(dy_mm, float)
    return b + np.concatenate([dy, np.zeros(dy.shape[:-1] + (1,))], axis=-1)


@lru_cache(maxsize=64)
def sequence_tables(device: Device3D, max_turns: int, initial_streak: tuple[str | None, int], first_mm: float,
                    last_mm: float) -> list[dict]:
    """Per number of wrinkles n = 0 .. max_turns: every tape sequence (``digits``, indices into
    ``device.tapes``), its segment headings in the start's body frame (``heads``, ``(M, n + 1, 3)``),
    its bends, and the displacement of all segments at their lower bounds (``fixed``, body frame).
    Independent of the start pose and the goal, so cached across queries."""
    names = device.names
    T = len(names)
    init_tape, init_count = initial_streak
    last0 = names.index(init_tape) if init_tape in names else -1
    S = max_turns + init_count + 1
    bends = np.array([device.bend_deg(s) for s in range(S)])
    Btab = bend3d.wrinkle_rotation_body(device.psi_deg[:, None], bends[None, :])     # (T, S, 3, 3)
    R = np.eye(3)[None]
    last = np.array([last0])
    run = np.array([init_count if last0 >= 0 else 0])
    heads = np.array([[[1.0, 0.0, 0.0]]])
    digits = np.zeros((1, 0), dtype=np.int64)
    bend_seq = np.zeros((1, 0))
    out = []
    for n in range(max_turns + 1):
        # per sequence (M, n + 1): the segment before a bottom-station wrinkle needs its station offset more
        b = lower_bounds_mm(n, device.spacing_mm, first_mm, last_mm, device.station_offsets[digits])
        out.append({"n": n, "digits": digits, "heads": heads, "bends": bend_seq, "lb": b,
                    "fixed": np.einsum("mi,mik->mk", b, heads), "sum_lb": b.sum(axis=1)})
        if n == max_turns:
            break
        M = digits.shape[0]
        j = np.tile(np.arange(T), M)                   # child tape, parent-major order
        parent = np.repeat(np.arange(M), T)
        s = np.where(last[parent] == j, run[parent], 0)
        Rn = R[parent] @ Btab[j, s]
        heads = np.concatenate([heads[parent], Rn[:, None, :, 0]], axis=1)
        digits = np.concatenate([digits[parent], j[:, None]], axis=1)
        bend_seq = np.concatenate([bend_seq[parent], bends[s][:, None]], axis=1)
        R, last, run = Rn, j, s + 1
    return out


@lru_cache(maxsize=16)
def _combos(m: int, k: int) -> np.ndarray:
    return np.array(list(combinations(range(m), k)), dtype=np.int64).reshape(-1, k)


def basis_table(U: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every basic solution of ``sum_i t_i U[:, i] = r``, ``t >= 0`` for a batch: ``U`` is
    ``(B, m, 3)`` (rows are the unit headings), ``r`` ``(B, 3)``. Returns ``cost`` ``(B, K)`` (inf
    where the basis is singular or infeasible) and ``t`` ``(B, K, m)`` over the ``K`` bases of one,
    two or three headings (module docstring): each finite entry is a vertex of the sequence's
    feasible lengths, the cheapest is the LP optimum."""
    Bn, m, _ = U.shape
    rn = np.linalg.norm(r, axis=1)
    tol = (1e-9 * np.maximum(1.0, rn))[:, None]
    costs, ts = [], []

    def add(ok, cols, vals):
        vals = np.maximum(vals, 0.0)
        t = np.zeros(vals.shape[:2] + (m,))
        for q in range(cols.shape[1]):
            t[:, np.arange(cols.shape[0]), cols[:, q]] = vals[..., q]
        costs.append(np.where(ok, vals.sum(-1), np.inf))
        ts.append(t)

    # singles: r along one heading
    proj = np.einsum("bmk,bk->bm", U, r)
    res = np.linalg.norm(r[:, None, :] - proj[..., None] * U, axis=-1)
    add((res <= tol) & (proj >= -tol), _combos(m, 1), proj[..., None])
    if m >= 2:
        P = _combos(m, 2)
        ui, uj = U[:, P[:, 0]], U[:, P[:, 1]]
        c = np.einsum("bpk,bpk->bp", ui, uj)
        det = 1.0 - c * c
        a = np.einsum("bpk,bk->bp", ui, r)
        bb = np.einsum("bpk,bk->bp", uj, r)
        good = det > 1e-12
        dd = np.where(good, det, 1.0)
        ti, tj = (a - c * bb) / dd, (bb - c * a) / dd
        resid = np.linalg.norm(r[:, None, :] - ti[..., None] * ui - tj[..., None] * uj, axis=-1)
        add(good & (resid <= tol) & (ti >= -tol) & (tj >= -tol), P, np.stack([ti, tj], axis=-1))
    if m >= 3:
        C = _combos(m, 3)
        Mx = np.stack([U[:, C[:, 0]], U[:, C[:, 1]], U[:, C[:, 2]]], axis=-1)    # (B, K, 3, 3), columns
        good = np.abs(np.linalg.det(Mx)) > 1e-9
        Ms = np.where(good[..., None, None], Mx, np.eye(3))
        sol = np.linalg.solve(Ms, np.broadcast_to(r[:, None, :, None], Ms.shape[:-1] + (1,)))[..., 0]
        add(good & np.all(sol >= -tol[..., None], axis=-1), C, sol)
    cost, t = np.concatenate(costs, axis=1), np.concatenate(ts, axis=1)
    zero = rn < 1e-12
    cost[zero] = np.inf
    cost[zero, 0] = 0.0
    t[zero] = 0.0
    return cost, t


def _solve_bases(U: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact LP optimum for a batch (:func:`basis_table`'s cheapest vertex): costs (inf where
    infeasible) ``(B,)`` and the optimal ``t`` ``(B, m)``."""
    cost, t = basis_table(U, r)
    k = np.argmin(cost, axis=1)
    rows = np.arange(len(k))
    return cost[rows, k], t[rows, k]


def _angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) between unit vectors ``a`` (..., 3) and ``b`` (3,), robust near 0 and 180."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, a @ b))


def gauge_bound_mm(U: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Lower bound of ``min sum t`` s.t. ``U t = r``, ``t >= 0`` per sequence: ``|r| / max_i (r^ . u_i)``
    (inf when no heading has a positive component along r), since
    ``|r| = r^ . sum t_i u_i <= max_i (r^ . u_i) sum t_i``. At least ``|r|``: tighter than the plain
    distance, so fewer sequences are solved exactly."""
    rn = np.linalg.norm(r, axis=1)
    rh = r / np.maximum(rn, 1e-300)[:, None]
    best = np.einsum("bmk,bk->bm", U, rh).max(axis=1)
    with np.errstate(divide="ignore"):
        return np.where(rn < 1e-12, 0.0, np.where(best > 1e-12, rn / np.maximum(best, 1e-300), np.inf))


def closure_candidates(problem: Problem3D, *, start_frame: np.ndarray | None = None, start_xyz=None,
                       first_mm: float | None = None, initial_streak=None, max_turns: int | None = None):
    """Bodies from the start to the goal in increasing exact cost (length + turn weight): a
    generator of ``(cost, digits, lengths, bends)``, every sequence of at most ``max_turns``
    wrinkles considered. Optional arguments override the problem's start (used by the search)."""
    dev = problem.device
    F0 = problem.start.frame() if start_frame is None else start_frame
    p0 = problem.start.xyz if start_xyz is None else np.asarray(start_xyz, float)
    tabs = sequence_tables(dev, problem.max_turns if max_turns is None else max_turns,
                           problem.initial_streak if initial_streak is None else initial_streak,
                           float(problem.first_mm if first_mm is None else first_mm), float(problem.last_mm))
    d = np.asarray(problem.goal_xyz, float) - p0
    goal_h = None if problem.goal_heading is None else heading_of(*problem.goal_heading)
    groups = []
    for tab in tabs:
        r = d - tab["fixed"] @ F0.T
        lb = tab["sum_lb"] + problem.turn_weight_mm * tab["n"] + gauge_bound_mm(tab["heads"] @ F0.T, r)
        if goal_h is not None:
            final = tab["heads"][:, -1] @ F0.T
            lb = np.where(_angle_between_deg(final, goal_h) <= problem.heading_tol_deg + 1e-9, lb, np.inf)
        groups.append((tab, r, lb))
    lb_all = np.concatenate([g[2] for g in groups])
    which = np.concatenate([np.full(g[2].size, k) for k, g in enumerate(groups)])
    local = np.concatenate([np.arange(g[2].size) for g in groups])
    pending = np.isfinite(lb_all)
    solved: list[tuple[float, int, int]] = []      # (cost, n, flat index), kept sorted
    exact: dict[int, tuple[float, np.ndarray]] = {}
    while True:
        if solved:
            batch = np.flatnonzero(pending & (lb_all <= solved[0][0] + 1e-9))
        else:
            n_pending = int(np.count_nonzero(pending))
            if n_pending == 0:
                return
            batch = (np.flatnonzero(pending) if n_pending <= _BATCH else
                     np.argpartition(np.where(pending, lb_all, np.inf), _BATCH - 1)[:_BATCH])
        if batch.size:
            pending[batch] = False
            for k in np.unique(which[batch]):
                sel = batch[which[batch] == k]
                tab, r, _ = groups[k]
                idx = local[sel]
                U = tab["heads"][idx] @ F0.T
                cost, t = _solve_bases(U, r[idx])
                cost = cost + tab["sum_lb"][idx] + problem.turn_weight_mm * tab["n"]
                for flat, i, c, tt in zip(sel.tolist(), idx.tolist(), cost.tolist(), t):
                    if math.isfinite(c):
                        exact[flat] = (c, tab["lb"][i] + tt)
                        solved.append((round(c, 9), tab["n"], flat))
            solved.sort()
            continue
        c, _, flat = solved.pop(0)
        tab = groups[which[flat]][0]
        i = local[flat]
        cost, lengths = exact.pop(flat)
        yield cost, tab["digits"][i], lengths, tab["bends"][i]


def make_path(problem: Problem3D, digits, lengths, bends, *, start=None, planner: str = "optimal3d") -> Path3D:
    """The :class:`Path3D` of a tape sequence (``digits`` index ``problem.device.tapes``) from the start."""
    dev = problem.device
    names = [dev.names[j] for j in digits]
    return Path3D(problem.start if start is None else start, tuple(names), tuple(float(b) for b in bends),
                  tuple(float(v) for v in lengths), tuple(dev.psi_of(n) for n in names), planner)


def one_sided_reason(problem: Problem3D) -> str | None:
    """Why a goal on the far side of the start's plane is out of reach of one-sided tapes, or None.

    Every wrinkle turns the heading toward its tape's radial direction ``rho(psi) = cos(psi) l +
    sin(psi) u`` (:mod:`vinedesign.model.bend3d`). When every tape lies above the device's
    horizontal (``sin psi > 0``, the two top tapes of ``tape.layers = "top"``), every wrinkle turns
    the tube toward the device's up: from a level start the tip rises before it can fall, and the
    only bodies that end below the start's plane loop up and over the top (as many wrinkles as a
    half turn and more). Likewise below the horizontal. Used to say so instead of "raise --max-turns".
    """
    sin_psi = np.sin(np.radians(problem.device.psi_deg))
    if not len(sin_psi) or not (np.all(sin_psi > 1e-9) or np.all(sin_psi < -1e-9)):
        return None
    side = 1.0 if sin_psi[0] > 0 else -1.0
    up = problem.start.frame()[:, 2]
    offset = float((np.asarray(problem.goal_xyz, float) - problem.start.xyz) @ up)
    if offset * side >= -problem.goal_tolerance_mm:
        return None
    names = ", ".join(problem.device.names)
    where, toward, loop = ("below", "up", "up and over the top") if side > 0 else ("above", "down", "down and under")
    return (f"the goal is {abs(offset):.0f} mm {where} the start's plane, and every wrinkle on the tapes {names} "
            f"bends the tube {toward} (all of them lie on that side of the tube; docs/model.md, 'Turns in 3D'), so "
            f"the tip rises before it can fall: no body of at most {problem.max_turns} wrinkles reaches it, and a "
            f"larger --max-turns finds only loops {loop}. Valid: tapes on both layers (--tapes both, with the "
            f"four-tape end-device), a start pitched {'down' if side > 0 else 'up'} (PITCH in --start), or a goal "
            f"at or {'above' if side > 0 else 'below'} the start's plane")


def turn_limit_reason(problem: Problem3D, scene_note: str = "") -> str:
    """The message of a ``turn_limit`` failure: the one-sided-tapes reason when it applies."""
    return one_sided_reason(problem) or (
        f"no sequence of at most {problem.max_turns} wrinkles on the tapes {', '.join(problem.device.names)} "
        f"reaches the goal{scene_note} (raise --max-turns)")


def plan_free_space3d(problem: Problem3D, *, accept: Callable[[Path3D], bool] | None = None,
                      self_clear: bool = True) -> Path3D:
    """Shortest body (length plus turn weight) from the start to the goal in free space.

    ``self_clear``: refuse bodies that touch themselves (:func:`vinedesign.plan3d.scene.self_clearance_mm`).
    Raises :class:`PlanInfeasible` with the reason when nothing of at most ``max_turns`` wrinkles reaches.
    """
    problem.validate()
    rejected = 0
    solved = 0
    for cost, digits, lengths, bends in closure_candidates(problem):
        solved += 1
        path = make_path(problem, digits, lengths, bends)
        ok = (not self_clear or self_clearance_mm(path.points(), problem.device.body_width_mm) > 0.0)
        if ok and (accept is None or accept(path)):
            path.stats.update({"cost_mm": cost, "rejected": rejected})
            return path
        rejected += 1
        if rejected >= MAX_SELF_CONTACT_REJECTIONS:
            break
    if solved == 0:
        if problem.goal_heading is not None:
            raise PlanInfeasible("heading_unreachable", f"no sequence of at most {problem.max_turns} wrinkles ends "
                                 f"within {problem.heading_tol_deg:.3g} deg of the goal heading (raise --max-turns or "
                                 f"widen --heading-tolerance)")
        raise PlanInfeasible("turn_limit", turn_limit_reason(problem))
    raise PlanInfeasible("no_path", f"the {rejected} cheapest bodies of at most {problem.max_turns} wrinkles touch "
                         f"themselves")


def plan_exhaustive(problem: Problem3D) -> tuple[float, Path3D | None]:
    """Brute force reference: every tape sequence of at most ``max_turns`` wrinkles, headings from
    :func:`vinedesign.model.bend3d.frames_along`, one HiGHS LP (``scipy.optimize.linprog``) each.

    Returns the cheapest cost (length + turn weight; inf if none) and its body. No self-contact
    rule (compare with ``plan_free_space3d(..., self_clear=False)``). For tests: slow.
    """
    dev = problem.device
    F0 = problem.start.frame()
    d = np.asarray(problem.goal_xyz, float) - problem.start.xyz
    goal_h = None if problem.goal_heading is None else heading_of(*problem.goal_heading)
    best, best_path = math.inf, None
    for n in range(problem.max_turns + 1):
        for seq in product(dev.names, repeat=n):
            b = lower_bounds_mm(n, dev.spacing_mm, problem.first_mm, problem.last_mm,
                                [dev.station_offset_of(t) for t in seq])
            streaks = bend3d.same_tape_streaks(seq, problem.initial_streak)
            bends = [dev.bend_deg(s) for s in streaks]
            F = bend3d.frames_along(F0, [dev.psi_of(t) for t in seq], bends)
            U = F[:, :, 0].T                                  # (3, n + 1)
            if goal_h is not None and _angle_between_deg(U[:, -1], goal_h) > problem.heading_tol_deg + 1e-9:
                continue
            res = linprog(np.ones(n + 1), A_eq=U, b_eq=d, bounds=list(zip(b, [None] * (n + 1))), method="highs")
            if res.status != 0:
                continue
            cost = float(res.fun) + problem.turn_weight_mm * n
            if cost < best - 1e-9:
                best = cost
                best_path = Path3D(problem.start, tuple(seq), tuple(bends), tuple(float(v) for v in res.x),
                                   tuple(dev.psi_of(t) for t in seq), "exhaustive")
    return best, best_path


def sequence_costs(problem: Problem3D, max_cost_mm: float = math.inf, chunk: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Exact LP cost (mm, inf if unreachable) of every tape sequence of at most ``max_turns``
    wrinkles, and its number of wrinkles: the whole free-space landscape of one query (no
    self-contact rule, no goal heading). Sequences whose bound ``sum b + |r|`` exceeds
    ``max_cost_mm`` are not solved (inf). For workspace studies."""
    F0 = problem.start.frame()
    d = np.asarray(problem.goal_xyz, float) - problem.start.xyz
    costs, ns = [], []
    for tab in sequence_tables(problem.device, problem.max_turns, problem.initial_streak, float(problem.first_mm),
                               float(problem.last_mm)):
        r = d - tab["fixed"] @ F0.T
        out = np.full(len(r), np.inf)
        todo = np.flatnonzero(tab["sum_lb"] + np.linalg.norm(r, axis=1) <= max_cost_mm + 1e-9)
        for k in range(0, todo.size, chunk):
            idx = todo[k:k + chunk]
            c, _ = _solve_bases(tab["heads"][idx] @ F0.T, r[idx])
            out[idx] = c + tab["sum_lb"][idx]
        costs.append(out)
        ns.append(np.full(out.size, tab["n"]))
    return np.concatenate(costs), np.concatenate(ns)
