"""Free-space planner: exact closure LP, optimality against brute-force enumeration, baseline."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import linprog

from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    PlanInfeasible,
    Pose,
    TurnModel,
    headings_from_turns,
    segment_lower_bounds,
    self_clearance_mm,
    solve_closure,
    streak_counts,
    wrap_deg,
)
from vinedesign.plan.paper import plan_paper
from vinedesign.plan.problem import PlanProblem

ALPHA = 21.44


def brute_force_optimum(problem: PlanProblem, max_turns: int):
    """Shortest body over *every* left/right sequence of up to ``max_turns`` wrinkles.

    Independent of the planner: for each sequence the closure LP is solved by enumerating its
    basic solutions (one or two segments above their lower bound; vectorised 2x2 solves).
    Returns (length, sides, lengths) of the best sequence whose body does not touch itself.
    """
    d = np.asarray(problem.goal_xy, dtype=float) - problem.start.xy
    best = []
    for n in range(max_turns + 1):
        for sides in itertools.product((LEFT, RIGHT), repeat=n):
            ang = problem.turn_model.angles_deg(sides, problem.initial_streak)
            h = headings_from_turns(problem.start.heading_deg, sides, ang)
            if problem.goal_heading_deg is not None and \
                    abs(wrap_deg(h[-1] - problem.goal_heading_deg)) > problem.heading_tolerance_deg:
                continue
            lb = segment_lower_bounds(n, problem.spacing_mm, problem.first_mm, problem.last_mm)
            hr = np.radians(h)
            U = np.column_stack([np.cos(hr), np.sin(hr)])
            r = d - lb @ U
            i, j = np.triu_indices(n + 1, k=1)
            det = U[i, 0] * U[j, 1] - U[i, 1] * U[j, 0]
            ok = np.abs(det) > 1e-12
            ti = np.where(ok, (r[0] * U[j, 1] - r[1] * U[j, 0]) / np.where(ok, det, 1), -1)
            tj = np.where(ok, (U[i, 0] * r[1] - U[i, 1] * r[0]) / np.where(ok, det, 1), -1)
            good = ok & (ti >= -1e-9) & (tj >= -1e-9)
            cands = [(float(lb.sum() + ti[k] + tj[k]), i[k], j[k], ti[k], tj[k]) for k in np.flatnonzero(good)]
            for k in range(n + 1):  # a single segment carrying the whole residual
                t = float(r @ U[k])
                if t >= -1e-9 and np.linalg.norm(r - t * U[k]) < 1e-7:
                    cands.append((float(lb.sum() + t), k, k, t, 0.0))
            for cost, a, b, ta, tb in cands:
                lengths = lb.copy()
                lengths[a] += ta
                lengths[b] += tb
                best.append((cost, sides, lengths, h))
    best.sort(key=lambda x: x[0])
    for cost, sides, lengths, h in best:
        pts = np.vstack([problem.start.xy, problem.start.xy + np.cumsum(
            lengths[:, None] * np.column_stack([np.cos(np.radians(h)), np.sin(np.radians(h))]), axis=0)])
        if self_clearance_mm(pts, problem.body_width_mm) > 1e-6:
            return cost, sides, lengths
    return math.inf, None, None


def test_closure_matches_scipy_linprog():
    """Closed-form closure equals scipy's LP on the same heading sequence."""
    rng = np.random.default_rng(4)
    for _ in range(30):
        n = int(rng.integers(1, 7))
        h = np.cumsum(np.concatenate([[rng.uniform(-180, 180)], rng.choice([-ALPHA, ALPHA], n)]))
        lb = segment_lower_bounds(n, 150.0)
        d = rng.uniform(-2500, 2500, 2)
        U = np.column_stack([np.cos(np.radians(h)), np.sin(np.radians(h))])
        res = linprog(np.ones(n + 1), A_eq=U.T, b_eq=d, bounds=[(b, None) for b in lb], method="highs")
        ours = solve_closure(d, h, lb)
        if res.status == 0:
            assert ours is not None
            assert ours.sum() == pytest.approx(res.fun, rel=1e-9, abs=1e-6)
            assert U.T @ ours == pytest.approx(d, abs=1e-6)
            assert np.all(ours >= lb - 1e-9)
            assert np.sum(ours > lb + 1e-9) <= 2   # at most two segments above their bound
        else:
            assert ours is None


def test_bracketing_penalty_is_at_most_sec_half_alpha():
    """Reaching any direction with the two bracketing headings costs at most sec(alpha/2) x straight."""
    for phi in np.linspace(0, ALPHA, 41):
        d = 1000.0 * np.array([math.cos(math.radians(phi)), math.sin(math.radians(phi))])
        lengths = solve_closure(d, [0.0, ALPHA], [0.0, 0.0])
        assert lengths.sum() <= 1000.0 / math.cos(math.radians(ALPHA / 2)) + 1e-9
    mid = solve_closure(1000.0 * np.array([math.cos(math.radians(ALPHA / 2)), math.sin(math.radians(ALPHA / 2))]),
                        [0.0, ALPHA], [0.0, 0.0])
    assert mid.sum() == pytest.approx(1000.0 / math.cos(math.radians(ALPHA / 2)), rel=1e-12)


def test_straight_goal_and_single_bracket():
    p = PlanProblem(Pose(0, 0, 0), (2000.0, 0.0), goal_tolerance_mm=1e-6)   # a point goal: the exact closure
    path = plan_free_space(p)
    assert path.turns == 0 and path.length_mm == pytest.approx(2000.0)
    # a goal 10.72 deg off the heading: two segments on headings 0 and alpha, closed form
    phi = math.radians(ALPHA / 2)
    p = PlanProblem(Pose(0, 0, 0), (2000 * math.cos(phi), 2000 * math.sin(phi)))
    path = plan_free_space(p)
    # with the default 1 mm goal disc the cheapest target is 1 mm short along the bisector: the
    # gauge c.r with |c| = 1 / cos(phi) drops by rho |c| (docs/planning.md, "Goal region")
    assert path.length_mm == pytest.approx((2000 - (1.0 - 1e-7)) / math.cos(phi), rel=1e-9)
    assert path.sides == (LEFT,)


def test_streak_model_turn_angles():
    tm = TurnModel(21.44, factor=0.95, streak_decrement_deg=0.4)
    sides = [RIGHT, RIGHT, RIGHT, LEFT, RIGHT, LEFT, LEFT]
    assert streak_counts(sides) == [0, 1, 2, 0, 0, 0, 1]
    assert tm.angles_deg(sides) == pytest.approx([20.368, 19.968, 19.568, 20.368, 20.368, 20.368, 19.968])
    assert streak_counts([RIGHT], (RIGHT, 3)) == [3]


queries = st.tuples(
    st.floats(-1500, 1500), st.floats(-1500, 1500), st.floats(-180, 180),
    st.one_of(st.none(), st.floats(-180, 180)), st.sampled_from([0.0, 0.6]), st.sampled_from([None, LEFT, RIGHT]))


@settings(max_examples=25, deadline=None)
@given(queries)
def test_optimal_matches_brute_force_enumeration(q):
    """Within 0.1 % of (in fact equal to) the exact LP minimum over all sequences of <= 7 wrinkles."""
    gx, gy, h0, gh, dec, streak_side = q
    if math.hypot(gx, gy) < 50:
        return
    # a point goal (tolerance 1 um: the exact closure); the goal region has its own brute force
    p = PlanProblem(Pose(0, 0, h0), (gx, gy), gh, goal_heading_tolerance_deg=15.0, max_turns=7, goal_tolerance_mm=1e-6,
                    turn_model=TurnModel(ALPHA, streak_decrement_deg=dec),
                    initial_streak=(streak_side, 2 if streak_side else 0))
    exact, _, _ = brute_force_optimum(p, 7)
    try:
        ours = plan_free_space(p).length_mm
    except PlanInfeasible:
        ours = math.inf
    if math.isinf(exact):
        return
    assert ours <= exact * 1.001 + 1e-6
    assert ours >= exact - 1e-6


@settings(max_examples=60, deadline=None)
@given(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(-180, 180), st.one_of(st.none(), st.floats(-180, 180)))
def test_paths_reach_goal_respect_spacing_and_never_lose_to_paper(gx, gy, h0, gh):
    # goals closer than about the chain's turning radius (403 mm) off-axis need a loop that can
    # cross the body; those are covered by the brute-force test
    if math.hypot(gx - 10, gy + 20) < 800:
        return
    p = PlanProblem(Pose(10, -20, h0), (gx, gy), gh, goal_heading_tolerance_deg=ALPHA)
    path = plan_free_space(p)
    tip = path.tip()
    assert math.hypot(tip.x_mm - gx, tip.y_mm - gy) <= p.goal_tolerance_mm
    if gh is not None:
        assert abs(wrap_deg(tip.heading_deg - gh)) <= ALPHA + 1e-9
    assert all(v >= 150.0 - 1e-9 for v in path.lengths_mm[1:-1])
    assert all(v >= -1e-9 for v in path.lengths_mm)
    assert self_clearance_mm(path.points(), p.body_width_mm) > 0
    try:
        paper = plan_paper(p)
    except PlanInfeasible:
        return
    assert path.length_mm <= paper.length_mm + 1e-6
    assert paper.tip().x_mm == pytest.approx(gx, abs=1e-6) and paper.tip().y_mm == pytest.approx(gy, abs=1e-6)
    assert all(v >= 150.0 - 1e-9 for v in paper.lengths_mm[1:-1])


def test_paper_overrotation_reading():
    """70 deg goal heading: the paper over-rotates to four turns (85.76 deg), one being the correction."""
    p = PlanProblem(Pose(0, 0, 0), (1500.0, 1500.0), 70.0, goal_heading_tolerance_deg=ALPHA)
    path = plan_paper(p)
    assert path.tip().heading_deg == pytest.approx(4 * ALPHA)
    assert path.turns == 4


def test_turn_limit_and_unreachable_heading_reasons():
    with pytest.raises(PlanInfeasible) as exc:
        plan_free_space(PlanProblem(Pose(0, 0, 0), (100.0, 800.0), max_turns=2))
    assert exc.value.reason == "turn_limit"
    with pytest.raises(PlanInfeasible) as exc:
        plan_free_space(PlanProblem(Pose(0, 0, 0), (1500.0, 800.0), 10.0, goal_heading_tolerance_deg=0.5))
    assert exc.value.reason == "heading_unreachable"
    assert "4.48" in str(exc.value)


def test_segment_distance_matches_shapely():
    """The stacked segment-segment distance equals shapely's, including crossings and points."""
    from shapely.geometry import LineString

    from vinedesign.plan.geometry import segment_segment_distance
    rng = np.random.default_rng(8)
    a0, a1, b0, b1 = (rng.uniform(-200, 200, (300, 2)) for _ in range(4))
    a1[:30] = a0[:30]   # degenerate segments (points)
    ours = segment_segment_distance(a0, a1, b0, b1)
    for k in range(300):
        sa = LineString([a0[k], a1[k]]) if k >= 30 else LineString([a0[k], a0[k] + 1e-12])
        assert ours[k] == pytest.approx(sa.distance(LineString([b0[k], b1[k]])), abs=1e-6)


def test_self_clearance_ignores_the_repeated_start_of_a_wrinkle_first_body():
    """Regression (issue 16): a body that starts with a wrinkle repeats its start vertex; counted as
    a segment, that point made short first runs look like a separate part of the body (-0.9 mm here)."""
    h = headings_from_turns(0.0, (RIGHT, LEFT, RIGHT, LEFT, RIGHT, RIGHT), [ALPHA] * 6)
    lengths = np.array([0.0, 33.0, 34.0, 37.0, 350.0, 147.0, 141.0])
    pts = np.vstack([[0.0, 0.0], np.cumsum(lengths[:, None] * np.column_stack(
        [np.cos(np.radians(h)), np.sin(np.radians(h))]), axis=0)])
    assert self_clearance_mm(pts, 66.8) == pytest.approx(self_clearance_mm(pts[1:], 66.8))
    assert self_clearance_mm(pts, 66.8) > 0


def test_word_table_cache_is_bounded_by_bytes():
    from vinedesign.plan import freespace
    from vinedesign.plan.problem import word_count
    assert word_count(24, 1) == len(freespace._words(24, 1)[0]) == 4649
    assert word_count(9, 3) == len(freespace._words(9, 3)[0])
    for k in range(40):   # many distinct tables: the cache evicts instead of growing
        freespace._word_geometry(12, TurnModel(ALPHA + 0.01 * k), (ALPHA + 0.01 * k,), 0, 0, 150.0, 0.0, 0.0, 0.0,
                                 0.0, 0.0)
    assert freespace._word_geometry.cache_bytes() <= freespace.CACHE_BYTES


@settings(max_examples=15, deadline=None)
@given(queries, st.sampled_from([150.0, 500.0]))
def test_weighted_cost_matches_brute_force(q, weight):
    """With a turn weight the free-space planner minimises length + weight x wrinkles exactly
    (brute force over every sequence of <= 6 wrinkles, same cost)."""
    gx, gy, h0, gh, dec, streak_side = q
    if math.hypot(gx, gy) < 50:
        return
    p = PlanProblem(Pose(0, 0, h0), (gx, gy), gh, goal_heading_tolerance_deg=15.0, max_turns=6, goal_tolerance_mm=1e-6,
                    turn_model=TurnModel(ALPHA, streak_decrement_deg=dec), turn_weight_mm=weight)
    best = brute_force_weighted(p, 6, weight)
    try:
        ours = plan_free_space(p)
    except PlanInfeasible:
        assert math.isinf(best)
        return
    assert ours.length_mm + weight * ours.turns == pytest.approx(best, rel=1e-9, abs=1e-6)


def brute_force_weighted(problem, max_turns, weight):
    best = math.inf
    for n in range(max_turns + 1):
        sub = PlanProblem(problem.start, problem.goal_xy, problem.goal_heading_deg,
                          goal_heading_tolerance_deg=problem.goal_heading_tolerance_deg, max_turns=n,
                          turn_model=problem.turn_model)
        cost = _exactly_n(sub, n)
        best = min(best, cost + weight * n)
    return best


def _exactly_n(problem, n):
    """Shortest clear body with exactly ``n`` wrinkles (brute_force_optimum restricted to n)."""
    length, sides, _ = brute_force_optimum(problem, n)
    if sides is None:
        return math.inf
    if len(sides) == n:
        return length
    # the unrestricted brute force returned fewer wrinkles; enumerate exactly n
    d = np.asarray(problem.goal_xy, dtype=float) - problem.start.xy
    out = math.inf
    for seq in itertools.product((LEFT, RIGHT), repeat=n):
        ang = problem.turn_model.angles_deg(seq)
        h = headings_from_turns(problem.start.heading_deg, seq, ang)
        if problem.goal_heading_deg is not None and \
                abs(wrap_deg(h[-1] - problem.goal_heading_deg)) > problem.heading_tolerance_deg:
            continue
        lb = segment_lower_bounds(n, problem.spacing_mm)
        U = np.column_stack([np.cos(np.radians(h)), np.sin(np.radians(h))])
        res = linprog(np.ones(n + 1), A_eq=U.T, b_eq=d, bounds=[(b, None) for b in lb], method="highs")
        if res.status == 0:
            pts = np.vstack([problem.start.xy, problem.start.xy + np.cumsum(res.x[:, None] * U, axis=0)])
            if self_clearance_mm(pts, problem.body_width_mm) > 1e-6:
                out = min(out, float(res.fun))
    return out
