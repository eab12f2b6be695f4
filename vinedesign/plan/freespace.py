"""Optimal fixed-angle paths in free space: enumerate turn words, solve each closure LP in closed form.

A *word* is up to three chains of same-side wrinkles, ``sigma^a (-sigma)^b sigma^c``
(docs/planning.md, "Free-space planner"): the discrete analogue of Dubins' CSC / CCC words, with
the straight part carried by the two headings that bracket the residual direction. For each word
the closure LP (:func:`vinedesign.plan.geometry.solve_closure`) is solved exactly; words are
visited in order of an admissible lower bound ``sum(lower bounds) + |residual|`` so that only a
handful are solved exactly. All words of up to ``max_turns`` wrinkles are considered, so the
result is optimal over that family; tests compare it with brute-force enumeration over every
left/right sequence.

Everything here is vectorised over words with numpy; the turn angles follow the
:class:`~vinedesign.plan.geometry.TurnModel` exactly, including the same-side streak decrement.
"""

from __future__ import annotations

import math
from itertools import product
from typing import Callable

import numpy as np
from cachetools import LRUCache, cached

from vinedesign.plan.geometry import (
    DEFAULT_MAX_TURNS,
    EPS_MM,
    LEFT,
    RIGHT,
    GrowthPath,
    PlanInfeasible,
    Pose,
    TurnModel,
    body_clear_of_itself,
    planning_radius_mm,
    region_closure_batch,
    wrap_deg,
)

#: Free-space planning gives up (reason ``no_path``) after this many cheapest words all touch
#: themselves: such goals sit inside a loop of the body and are not worth the enumeration.
MAX_SELF_CONTACT_REJECTIONS = 64
#: Words whose exact cost is computed per numpy batch.
_BATCH = 48
#: Memory (bytes) the cached word tables may hold together; least recently used go first.
CACHE_BYTES = 256 * 2**20


def _nbytes(value) -> int:
    """Bytes held by a cached word table (its numpy arrays)."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, dict):
        return sum(_nbytes(v) for v in value.values())
    if isinstance(value, (tuple, list)):
        return sum(_nbytes(v) for v in value)
    return 8


def _byte_bounded_cache(max_bytes: int):
    """Memoise on the arguments in a ``cachetools.LRUCache`` sized in bytes (``getsizeof``), so
    least recently used tables are evicted once they hold ``max_bytes`` together (an
    ``lru_cache`` bounded by count let 64 tables of a many-angle query take gigabytes)."""
    def decorate(fn):
        store = LRUCache(maxsize=max_bytes, getsizeof=_nbytes)
        wrapper = cached(store)(fn)
        wrapper.cache_bytes = lambda: store.currsize
        return wrapper
    return decorate


@_byte_bounded_cache(CACHE_BYTES // 4)
def _words(max_turns: int, n_options: int) -> tuple[np.ndarray, ...]:
    """All words of at most ``max_turns`` wrinkles: arrays ``sigma, a, b, c, o1, o2, o3``.

    ``sigma = +1`` starts with left wrinkles. ``o1..o3`` index the nominal angle of each chain;
    unused chains keep option 0 so no word is listed twice.
    """
    rows = [(1, 0, 0, 0, 0, 0, 0)]
    opts = range(n_options)
    for sig in (1, -1):
        for a in range(1, max_turns + 1):
            for o1 in opts:
                rows.append((sig, a, 0, 0, o1, 0, 0))
            for b in range(1, max_turns - a + 1):
                for o1, o2 in product(opts, opts):
                    rows.append((sig, a, b, 0, o1, o2, 0))
                for c in range(1, max_turns - a - b + 1):
                    for o1, o2, o3 in product(opts, opts, opts):
                        rows.append((sig, a, b, c, o1, o2, o3))
    arr = np.array(rows, dtype=np.int64)
    return tuple(np.ascontiguousarray(arr[:, k]) for k in range(7))


def _chain_tables(turn_model: TurnModel, nominals: tuple[float, ...], start_streak: int, n: int):
    """Cumulative rotation ``S[o, j]`` (deg, j = 0..n) of a same-side chain of j wrinkles of
    nominal option ``o`` whose first wrinkle has ``start_streak`` same-side predecessors, and the
    sums ``Q[o, m] = sum_{j=1..m} exp(i S[o, j])`` (radians inside), with ``Q[o, 0] = 0``."""
    j = np.arange(n)
    nom = np.asarray(nominals, dtype=float)[:, None]
    ang = np.maximum(0.0, nom * turn_model.factor - turn_model.streak_decrement_deg * (start_streak + j)[None, :])
    S = np.concatenate([np.zeros((len(nominals), 1)), np.cumsum(ang, axis=1)], axis=1)
    E = np.exp(1j * np.radians(S))
    Q = np.concatenate([np.zeros((len(nominals), 1), dtype=complex), np.cumsum(E[:, 1:], axis=1)], axis=1)
    return S, Q


@_byte_bounded_cache(CACHE_BYTES)
def _word_geometry(max_turns: int, turn_model: TurnModel, nominals: tuple[float, ...], c_left: int, c_right: int,
                   spacing_mm: float, first_lb_mm: float, single_lb_mm: float, last_mm: float,
                   turn_weight_mm: float, streak_weight_mm: float) -> dict:
    """Everything about the words that does not depend on the start pose or the goal.

    Headings are relative to the start heading and the fixed displacement ``F`` (all segments at
    their lower bounds, as a complex number in mm) is for start heading 0; a query rotates ``F``
    by its start heading. Cached, so a replanning loop or a search pays for it once.
    """
    nopt = len(nominals)
    sig, a, b, c, o1, o2, o3 = _words(max_turns, nopt)
    s = float(spacing_mm)
    n_tab = max(max_turns, 1)
    S_l, Q_l = _chain_tables(turn_model, nominals, c_left, n_tab)   # first chain, left
    S_r, Q_r = _chain_tables(turn_model, nominals, c_right, n_tab)  # first chain, right
    S0, Q0 = _chain_tables(turn_model, nominals, 0, n_tab)          # later chains start fresh
    left = sig > 0
    H1 = sig * np.where(left, S_l[o1, a], S_r[o1, a])
    Q1 = np.where(left, Q_l[o1, a], np.conj(Q_r[o1, a]))
    H2 = H1 - sig * S0[o2, b]
    Q2 = np.where(left, np.conj(Q0[o2, b]), Q0[o2, b])
    H3 = H2 + sig * S0[o3, c]
    Q3 = np.where(left, Q0[o3, c], np.conj(Q0[o3, c]))
    n = a + b + c
    e1, e2, e3 = (np.exp(1j * np.radians(h)) for h in (H1, H2, H3))
    U = Q1 + e1 * Q2 + e2 * Q3            # sum of unit vectors of segments 1..n
    F = np.where(n > 0, first_lb_mm + s * (U - e3) + last_mm * e3, single_lb_mm + 0j)
    sum_lb = np.where(n > 0, first_lb_mm + (n - 1) * s + last_mm, single_lb_mm)
    c1 = np.where(left, c_left, c_right)
    streak_sum = a * c1 + a * (a - 1) // 2 + b * (b - 1) // 2 + c * (c - 1) // 2
    fixed = sum_lb + turn_weight_mm * n + streak_weight_mm * streak_sum
    # heading of every segment of every word relative to the start heading (rows padded past n)
    k = np.arange(max_turns + 1)[None, :]
    A, B, SG = a[:, None], b[:, None], sig[:, None]
    top = S0.shape[1] - 1
    h_first = SG * np.where(SG > 0, S_l[o1[:, None], np.minimum(k, A)], S_r[o1[:, None], np.minimum(k, A)])
    h_second = H1[:, None] - SG * S0[o2[:, None], np.clip(k - A, 0, top)]
    h_third = H2[:, None] + SG * S0[o3[:, None], np.clip(k - A - B, 0, top)]
    heads = np.where(k <= A, h_first, np.where(k <= A + B, h_second, h_third))
    return dict(sig=sig, a=a, b=b, c=c, o1=o1, o2=o2, o3=o3, n=n, H1=H1, H2=H2, H3=H3, F=F, fixed=fixed,
                heads=heads, n_list=n.tolist())


def closure_paths(start: Pose, goal_xy, *, turn_model: TurnModel, nominals: tuple[float, ...],
                  spacing_mm: float, first_lb_mm: float, single_lb_mm: float, last_mm: float,
                  max_turns: int, goal_heading_deg: float | None, heading_tol_deg: float,
                  initial_streak=(None, 0), turn_weight_mm: float = 0.0, streak_weight_mm: float = 0.0,
                  accept: Callable[[GrowthPath], bool] | None = None, max_accept_calls: int | None = None,
                  planner: str = "optimal", goal_radius_mm: float = 0.0) -> tuple[GrowthPath | None, dict]:
    """Cheapest word path from ``start`` to ``goal_xy`` that ``accept`` (if given) approves.

    With ``goal_radius_mm > 0`` the goal is the disc of that radius: each word's lengths are the
    exact optimum of the closure LP to the disc (:func:`~vinedesign.plan.geometry.region_closure_batch`).

    ``first_lb_mm`` bounds the first segment when a wrinkle follows it, ``single_lb_mm`` the only
    segment of a path without wrinkles, ``last_mm`` the segment after the last wrinkle. The cost
    is length plus the turn and streak weights. Returns the path (or ``None``) and counters:
    ``words`` (listed), ``heading_ok`` (final heading within tolerance), ``solved`` (exact LPs),
    ``rejected`` (refused by ``accept``) and ``free_cost``: the cheapest word's cost before any
    refusal (the free-space optimum, a lower bound for the search among obstacles).
    """
    side0, count0 = initial_streak
    c_left = count0 if side0 == LEFT else 0
    c_right = count0 if side0 == RIGHT else 0
    if turn_model.streak_decrement_deg == 0.0 and streak_weight_mm == 0.0:
        c_left = c_right = 0   # the streak changes neither angles nor cost: share one cached table
    W = _word_geometry(int(max_turns), turn_model, tuple(nominals), c_left, c_right, float(spacing_mm),
                       float(first_lb_mm), float(single_lb_mm), float(last_mm), float(turn_weight_mm),
                       float(streak_weight_mm))
    info = {"words": int(W["sig"].size), "heading_ok": 0, "solved": 0, "rejected": 0}
    h0 = float(start.heading_deg)
    d = complex(goal_xy[0] - start.x_mm, goal_xy[1] - start.y_mm)
    r_all = d - np.exp(1j * math.radians(h0)) * W["F"]
    rho = float(goal_radius_mm)
    lower = W["fixed"] + np.maximum(np.abs(r_all) - rho, 0.0)   # the gauge is at least the norm
    if goal_heading_deg is not None:
        ok = np.abs(wrap_deg(W["H3"] + (h0 - goal_heading_deg))) <= heading_tol_deg + 1e-12
        cand = np.flatnonzero(ok)
        info["heading_ok"] = int(cand.size)
        if cand.size == 0:
            return None, info
    else:
        cand = None
        info["heading_ok"] = info["words"]
    if cand is not None:
        mask = np.ones(lower.size, dtype=bool)
        mask[cand] = False
        lower = np.where(mask, np.inf, lower)
    pending = np.isfinite(lower)
    # solved words waiting to be tried, in the order (cost rounded to 1 um, wrinkles, solve order)
    order: list[tuple[float, int, int, int]] = []
    lengths_of: dict[int, np.ndarray] = {}
    n_list = W["n_list"]
    seq = 0
    calls = 0
    while True:
        if order:
            # every word whose lower bound is not above the best exact cost so far must be solved
            # (ties included, so that the fewest wrinkles win among equal lengths)
            batch = np.flatnonzero(pending & (lower <= order[0][0] + 1e-6))
        else:
            n_pending = int(np.count_nonzero(pending))
            if n_pending == 0:
                return None, info
            if n_pending <= _BATCH:
                batch = np.flatnonzero(pending)
            else:
                batch = np.argpartition(np.where(pending, lower, np.inf), _BATCH - 1)[:_BATCH]
        if batch.size:
            pending[batch] = False
            costs, lengths = _solve_batch(batch, h0, W, r_all, spacing_mm, first_lb_mm, single_lb_mm, last_mm, rho)
            info["solved"] += int(batch.size)
            ok = np.flatnonzero(np.isfinite(costs))
            if ok.size:
                for k, w, c in zip(ok.tolist(), batch[ok].tolist(), np.round(costs[ok], 6).tolist()):
                    order.append((c, n_list[w], seq, w))
                    lengths_of[w] = lengths[k, : n_list[w] + 1]
                    seq += 1
                order.sort()
            continue
        top_cost, _, _, w = order.pop(0)
        info.setdefault("free_cost", top_cost)
        path = _build(start, w, W, nominals, turn_model, c_left, c_right, lengths_of.pop(w), planner)
        if accept is None or accept(path):
            path.stats.update(info)
            return path, info
        info["rejected"] += 1
        calls += 1
        if max_accept_calls is not None and calls >= max_accept_calls:
            return None, info


def _solve_batch(batch, h0, W, r_all, s, first_lb, single_lb, last_mm, rho=0.0):
    """Exact closure LP (bracketing headings; to the goal disc of radius ``rho`` when positive)
    for the words ``batch``; returns costs and lengths."""
    nn = W["n"][batch]
    m = int(nn.max()) + 1
    k = np.arange(m)[None, :]
    rows = np.arange(batch.size)
    heads = h0 + W["heads"][batch, :m]
    valid = k <= nn[:, None]
    rr = r_all[batch]
    if rho > 0.0:
        extra, i_a, t_a, i_b, t_b = region_closure_batch(rr, heads, valid, rho)
        feasible = np.isfinite(extra)
        costs = np.where(feasible, W["fixed"][batch] + extra, np.inf)
        lengths = np.full((batch.size, m), s)
        lengths[:, 0] = np.where(nn > 0, first_lb, single_lb)
        lengths[rows, nn] = np.where(nn > 0, last_mm, single_lb)
        lengths = np.where(valid, lengths, 0.0)
        np.add.at(lengths, (rows, i_a), np.where(feasible, t_a, 0.0))
        np.add.at(lengths, (rows, i_b), np.where(feasible, t_b, 0.0))
        return costs, lengths
    theta = np.degrees(np.angle(rr))[:, None]
    delta = np.where(valid, wrap_deg(heads - theta), np.nan)
    # a heading counts on both sides of r when growing along it misses r's end by <= EPS_MM
    # (a goal 6e-8 mm off the start's heading line is reached by one straight run)
    tol = np.maximum(1e-9, np.degrees(EPS_MM / np.maximum(np.abs(rr), 1e-300)))[:, None]
    lo_vals = np.where(delta <= tol, delta, -np.inf)
    up_vals = np.where(delta >= -tol, delta, np.inf)
    i_lo = np.argmax(lo_vals, axis=1)
    i_up = np.argmin(up_vals, axis=1)
    lo = np.minimum(lo_vals[rows, i_lo], 0.0)
    up = np.maximum(up_vals[rows, i_up], 0.0)
    gap = up - lo
    rnb = np.abs(rr)
    feasible = np.isfinite(gap) & (gap < 180.0 - 1e-9)
    tiny = rnb < 1e-9
    feasible |= tiny
    sgap = np.sin(np.radians(np.where(feasible, gap, 90.0)))
    single = gap < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        t_lo = np.where(single, rnb, rnb * np.sin(np.radians(up)) / np.where(single, 1.0, sgap))
        t_up = np.where(single, 0.0, rnb * np.sin(np.radians(-lo)) / np.where(single, 1.0, sgap))
    t_lo = np.where(tiny, 0.0, t_lo)
    t_up = np.where(tiny, 0.0, t_up)
    costs = np.where(feasible, W["fixed"][batch] + t_lo + t_up, np.inf)
    lengths = np.full((batch.size, m), s)
    lengths[:, 0] = np.where(nn > 0, first_lb, single_lb)
    lengths[rows, nn] = np.where(nn > 0, last_mm, single_lb)
    lengths = np.where(valid, lengths, 0.0)
    # one row per word, so plain fancy-index updates do not collide (i_lo == i_up has t_up = 0)
    lengths[rows, i_lo] += np.where(feasible, t_lo, 0.0)
    lengths[rows, i_up] += np.where(feasible, t_up, 0.0)
    return costs, lengths


def _build(start, w, W, nominals, turn_model, c_left, c_right, lengths, planner):
    """The :class:`GrowthPath` of word ``w`` with the given segment lengths."""
    a, b, c = int(W["a"][w]), int(W["b"][w]), int(W["c"][w])
    first = LEFT if W["sig"][w] > 0 else RIGHT
    other = RIGHT if first == LEFT else LEFT
    sides = (first,) * a + (other,) * b + (first,) * c
    chains = ((a, nominals[W["o1"][w]], c_left if first == LEFT else c_right),
              (b, nominals[W["o2"][w]], 0), (c, nominals[W["o3"][w]], 0))
    angles = [max(0.0, nom * turn_model.factor - turn_model.streak_decrement_deg * (streak0 + j))
              for count, nom, streak0 in chains for j in range(count)]
    return GrowthPath(start, sides, tuple(angles), tuple(float(v) for v in lengths), planner)


def plan_free_space(problem, *, accept: Callable[[GrowthPath], bool] | None = None) -> GrowthPath:
    """Shortest body from ``problem.start`` to the goal in free space (no map).

    The body must not touch itself (:func:`~vinedesign.plan.geometry.self_clearance_mm`).
    Raises :class:`PlanInfeasible` naming the reason when no path exists within the turn limit.
    """
    width = problem.body_width_mm

    def no_self_contact(path: GrowthPath) -> bool:
        if not body_clear_of_itself(path.points(), width, problem.spacing_mm):
            return False
        return accept is None or accept(path)

    def attempt(max_turns: int):
        return closure_paths(
            problem.start, problem.goal_xy, turn_model=problem.turn_model, nominals=problem.nominal_angles_deg,
            spacing_mm=problem.spacing_mm, first_lb_mm=problem.first_mm,
            single_lb_mm=problem.single_mm, last_mm=problem.last_mm,
            max_turns=max_turns, goal_heading_deg=problem.goal_heading_deg,
            heading_tol_deg=problem.heading_tolerance_deg, initial_streak=problem.initial_streak,
            turn_weight_mm=problem.turn_weight_mm, streak_weight_mm=problem.streak_weight_mm,
            accept=no_self_contact, max_accept_calls=MAX_SELF_CONTACT_REJECTIONS,
            goal_radius_mm=planning_radius_mm(problem.goal_tolerance_mm))

    path, info = attempt(problem.turn_cap)
    if path is not None:
        return path
    raise explain_failure(problem, info, attempt)


def explain_failure(problem, info: dict, attempt) -> PlanInfeasible:
    """Turn an empty search into a :class:`PlanInfeasible` with the reason."""
    cap = problem.turn_cap
    if problem.max_turns is not None and cap < DEFAULT_MAX_TURNS * 2:
        wider, _ = attempt(max(DEFAULT_MAX_TURNS, 2 * cap, cap + 8))
        if wider is not None:
            return PlanInfeasible("turn_limit", f"the goal needs {wider.turns} wrinkles but the limit is {cap}")
    if info["heading_ok"] == 0 and problem.goal_heading_deg is not None:
        return PlanInfeasible("heading_unreachable", unreachable_heading_message(problem))
    gx, gy = problem.goal_xy[0] - problem.start.x_mm, problem.goal_xy[1] - problem.start.y_mm
    dist = math.hypot(gx, gy)
    bearing = abs(float(wrap_deg(math.degrees(math.atan2(gy, gx)) - problem.start.heading_deg))) if dist > 0 else 0.0
    needs = (f"the goal is {dist:.1f} mm from the start, {bearing:.1f} deg off its heading, so the body must wrinkle; "
             f"a body that wrinkles grows at least {problem.first_mm:.1f} mm before its first wrinkle, "
             f"{problem.spacing_mm:.1f} mm between wrinkles and {problem.last_mm:.1f} mm after its last (the wrinkle cycle)")
    if "free_cost" not in info:
        return PlanInfeasible("no_path", f"no body of at most {cap} wrinkles ends within "
                                         f"{problem.goal_tolerance_mm:g} mm of the goal: {needs}; valid: a goal farther "
                                         f"away, or a larger --goal-tolerance")
    if dist < problem.first_mm + problem.last_mm + problem.body_width_mm:
        return PlanInfeasible("no_path", f"no path of at most {cap} wrinkles reaches the goal without the body touching "
                                         f"itself: {needs}, and every such body that comes back to a goal this close "
                                         f"loops onto itself; valid: a goal farther away, or a larger --goal-tolerance")
    return PlanInfeasible("no_path", f"no path of at most {cap} wrinkles reaches the goal without the body touching itself")


def reachable_headings_deg(problem, max_turns: int | None = None) -> np.ndarray:
    """Final headings (deg, wrapped) reachable with up to ``max_turns`` uniform-angle wrinkles."""
    n = problem.turn_cap if max_turns is None else max_turns
    k = np.arange(-n, n + 1)
    out = []
    for nom in problem.nominal_angles_deg:
        out.append(wrap_deg(problem.start.heading_deg + k * nom * problem.turn_model.factor))
    return np.unique(np.round(np.concatenate(out), 6))


def unreachable_heading_message(problem) -> str:
    reach = reachable_headings_deg(problem)
    gap = np.abs(wrap_deg(reach - problem.goal_heading_deg))
    nearest = reach[np.argsort(gap)[:2]]
    return (f"goal heading {problem.goal_heading_deg:g} deg is not within {problem.heading_tolerance_deg:.3g} deg of "
            f"any heading reachable with at most {problem.turn_cap} wrinkles of {problem.turn_model.base_deg:g} deg; "
            f"nearest reachable: {', '.join(f'{v:.2f}' for v in nearest)} deg (widen the heading tolerance or "
            f"raise the turn limit)")
