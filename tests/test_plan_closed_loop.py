"""The closed-loop chance constraint (a segment carries the error of the wrinkle at its start and the
measurement's) against closed forms, its meaning by a Monte Carlo of replanned runs, and the
warm-started :class:`~vinedesign.plan.replan.Replanner` (warm start, fallbacks, goal region)."""

import math

import numpy as np
import pytest
from shapely.geometry import box

from vinedesign.plan import PlanProblem, Pose, TurnModel, plan
from vinedesign.plan.geometry import LEFT, RIGHT, GrowthPath
from vinedesign.plan.maps import WorkspaceMap, load_map, shipped_maps
from vinedesign.plan.replan import Replanner, in_goal_region, straight_finish_mm
from vinedesign.plan.robust import ObstaclePieces, path_segment_risks, runs_risk
from vinedesign.plan.simulate import body_clear_of_map, closed_loop_run

SIGMA = math.radians(1.5)
R = 33.4
C = 40.0


def q(z: float) -> float:
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def _wall_pieces():
    """A wall whose lower face is at clearance C (beyond the radius R) from the line y = 300."""
    wmap = WorkspaceMap((box(0, 300 + R + C, 3000, 400),), None)
    return ObstaclePieces(wmap, R)


def test_one_wrinkle_closed_loop_equals_open_loop_and_the_closed_form():
    """One wrinkle at (500, 300), then 1000 mm parallel to the wall: Q(c / (sigma D)) in both
    models without measurement error (the only wrinkle is the last one)."""
    pieces = _wall_pieces()
    body = GrowthPath(Pose(0.0, 300.0, 0.0), (LEFT,), (0.0,), (500.0, 1000.0))   # a 0 deg wrinkle: same line
    closed = path_segment_risks(pieces, body.points(), SIGMA, closed_loop=True).sum()
    opened = path_segment_risks(pieces, body.points(), SIGMA).sum()
    assert closed == pytest.approx(q(C / (SIGMA * 1000.0)), rel=1e-9)
    assert opened == pytest.approx(closed, rel=1e-12)


def test_later_segments_carry_only_their_own_wrinkle():
    """Two wrinkles at one point (errors add open loop: sigma sqrt 2 D) against only the last one
    closed loop (sigma D); a third segment after a second wrinkle point is lower still."""
    pieces = _wall_pieces()
    body = GrowthPath(Pose(0.0, 300.0, 0.0), (LEFT, RIGHT), (21.44, 21.44), (500.0, 0.0, 1000.0))
    opened = path_segment_risks(pieces, body.points(), SIGMA)
    closed = path_segment_risks(pieces, body.points(), SIGMA, closed_loop=True)
    assert opened.sum() == pytest.approx(q(C / (SIGMA * 1000.0 * math.sqrt(2))), rel=1e-9)
    assert closed.sum() == pytest.approx(q(C / (SIGMA * 1000.0)), rel=1e-9)
    assert closed.sum() < opened.sum()
    # three straight segments on one line with 0-degree wrinkles at 500 and 1000: open loop the
    # last segment's far end (x = 2000) moves with both wrinkles, closed loop with the one at 1000
    line = GrowthPath(Pose(0.0, 300.0, 0.0), (LEFT, LEFT), (0.0, 0.0), (500.0, 500.0, 1000.0))
    o = path_segment_risks(pieces, line.points(), SIGMA)
    c = path_segment_risks(pieces, line.points(), SIGMA, closed_loop=True)
    # (its near end, x = 1000, moves with the first wrinkle open loop and not at all closed loop)
    assert o[2] == pytest.approx(q(C / (SIGMA * math.hypot(1500.0, 1000.0))) + q(C / (SIGMA * 500.0)), rel=1e-9)
    assert c[2] == pytest.approx(q(C / (SIGMA * 1000.0)), rel=1e-9)
    assert c[1] == pytest.approx(o[1], rel=1e-12)   # the second segment has one wrinkle before it either way


def test_measurement_errors_add_in_quadrature():
    """Closed loop with a measured start: the first segment's far end (D = 1000) has std
    sqrt(sigma_m^2 D^2 + sigma_p^2); after a wrinkle sqrt((sigma^2 + sigma_m^2) D^2 + sigma_p^2)."""
    pieces = _wall_pieces()
    sm, sp = math.radians(0.5), 2.0
    straight = np.array([[500.0, 300.0], [1500.0, 300.0]])
    first = path_segment_risks(pieces, straight, SIGMA, closed_loop=True, measurement_std_mm=sp,
                               measurement_std_rad=sm)
    near = q(C / sp)   # the start itself is known only to sigma_p
    assert first[0] == pytest.approx(near + q(C / math.hypot(sm * 1000.0, sp)), rel=1e-9)
    run = runs_risk(pieces, np.array([[500.0, 300.0]]), np.array([500.0, 300.0]), np.array([[1500.0, 300.0]]),
                    SIGMA, closed_loop=True, measurement_std_mm=sp, measurement_std_rad=sm)
    assert run[0] == pytest.approx(near + q(C / math.sqrt((SIGMA ** 2 + sm ** 2) * 1000.0 ** 2 + sp ** 2)), rel=1e-9)
    # the search's runs and the whole-body sum agree on the same segment
    body = np.array([[0.0, 300.0], [500.0, 300.0], [1500.0, 300.0]])
    seg = path_segment_risks(pieces, body, SIGMA, 1, closed_loop=True, measurement_std_mm=sp, measurement_std_rad=sm)
    assert seg[0] == pytest.approx(run[0], rel=1e-12)


def test_closed_loop_meaning_by_monte_carlo():
    """SYNTHETIC corridor: the plan's closed-loop bound against the measured collision-free rate of
    runs that replan after every wrinkle (exact measurements, 3 deg spread, shapely distances to
    the raw polygons). The open-loop bound of the same body is far lower."""
    tm = TurnModel(21.44, spread_deg=3.0)
    wmap = WorkspaceMap((box(600, 300 + R + 110, 2600, 900), box(600, -300, 2600, 300 - R - 110)),
                        box(-100, -600, 3200, 1300))
    p = PlanProblem(Pose(0, 300, 20), (2900, 300), turn_model=tm, clear_probability=0.5, measurement_std_mm=0.0,
                    measurement_std_deg=0.0, max_ms=None, goal_tolerance_mm=20.0)
    res = plan(p, wmap)
    assert res.path.turns >= 1
    bound = res.clear_probability
    assert 0.5 <= bound < 0.95 and res.open_loop_clear_probability < bound
    runs = 25
    clear = sum(body_clear_of_map(closed_loop_run(p, tm, seed=s, wmap=wmap).points, wmap, R) for s in range(runs))
    assert clear / runs >= bound


def test_shipped_clutter15_query_is_feasible_closed_loop_and_not_open_loop():
    wmap = load_map(shipped_maps()["clutter15"])
    tm = TurnModel(21.44, spread_deg=1.5)
    res = plan(PlanProblem(Pose(200, 1000, 0), (3800, 1000), turn_model=tm, max_ms=None), wmap,
               search_options={"time_limit_s": 10.0})
    assert res.clear_probability >= 0.95
    assert res.open_loop_clear_probability < 0.95   # the same body grown blind does not keep the target


def _clutter5():
    wmap = load_map(shipped_maps()["clutter5"])
    tm = TurnModel(21.44, spread_deg=1.5)
    return wmap, tm, PlanProblem(Pose(300, 400, 10), (3700, 1600), turn_model=tm, max_ms=None, goal_tolerance_mm=5.0)


def test_replanner_warm_starts_from_the_re_closed_rest():
    wmap, tm, p = _clutter5()
    rp = Replanner(p, wmap, replan_ms=2000.0)
    first = rp.first()
    assert first.path.turns >= 1
    # the first wrinkle made as planned, measured 3 mm and 0.4 deg off
    w = first.path.points()[1]
    h = first.path.headings_deg()[1]
    out = rp.after_wrinkle(Pose(float(w[0]) + 3.0, float(w[1]), float(h) + 0.4), streak=(first.path.sides[0], 1),
                           turn_model=tm, wrinkles_done=1)
    assert out.result is not None and out.source in ("search", "reclosed") and out.warm_start
    assert out.ms > 0 and not out.in_goal
    tip = out.result.path.points()[-1]
    assert math.dist(tip, p.goal_xy) <= p.goal_tolerance_mm
    assert out.result.path.lengths_mm[0] >= p.spacing_mm - 1e-9 or out.result.path.turns == 0
    assert out.result.clear_probability >= p.clear_probability


def test_replanner_budget_falls_back_to_the_re_closed_rest():
    """A budget too short for any search step: the valid incumbent (the re-closed rest) comes back."""
    wmap, tm, p = _clutter5()
    rp = Replanner(p, wmap, replan_ms=1e-6)
    first = Replanner(p, wmap).first()
    rp.current = first.path
    w, h = first.path.points()[1], first.path.headings_deg()[1]
    out = rp.after_wrinkle(Pose(float(w[0]), float(w[1]), float(h)), streak=(first.path.sides[0], 1),
                           turn_model=tm, wrinkles_done=1)
    assert out.source == "reclosed" and out.result is not None
    assert out.result.path.sides == first.path.sides[1:]


def test_replanner_reports_no_plan_and_keeps_the_previous_rest():
    """A measured pose inside an obstacle: no plan, the reason, and the previous rest kept."""
    wmap, tm, p = _clutter5()
    rp = Replanner(p, wmap)
    first = rp.first()
    inside = wmap.obstacles[0].representative_point()
    out = rp.after_wrinkle(Pose(inside.x, inside.y, 0.0), streak=(first.path.sides[0], 1), turn_model=tm,
                           wrinkles_done=1)
    assert out.result is None and out.source == "previous" and "obstacle" in out.reason
    assert rp.current.sides == first.path.sides[1:]


def test_replanner_in_goal_region_and_straight_finish():
    wmap, tm, p = _clutter5()
    rp = Replanner(p, wmap)
    rp.first()
    out = rp.after_wrinkle(Pose(3698.0, 1601.0, 0.0), streak=(LEFT, 1), turn_model=tm, wrinkles_done=1)
    assert out.in_goal and out.source == "in_goal" and out.steps == []
    assert in_goal_region(Pose(3703.0, 1601.0, 0.0), p) and not in_goal_region(Pose(3706.0, 1600.0, 0.0), p)
    # a tip 300 mm before the goal, aimed 2 mm beside it: projection - sqrt(rho^2 - d^2)
    rho = p.goal_tolerance_mm - 1e-7
    length = straight_finish_mm(Pose(3400.0, 1602.0, 0.0), p, wmap)
    assert length == pytest.approx(300.0 - math.sqrt(rho ** 2 - 4.0), abs=1e-6)
    assert straight_finish_mm(Pose(3400.0, 1610.0, 0.0), p, wmap) is None   # the ray misses the disc
    assert rp.straight_finish(Pose(3400.0, 1602.0, 0.0), grown_since_wrinkle_mm=0.0) == pytest.approx(length)
    # from x = 3000 the same aim runs through the obstacle at (3036..3282, 1418..1690)
    assert straight_finish_mm(Pose(3000.0, 1602.0, 0.0), p, None) is not None
    assert straight_finish_mm(Pose(3000.0, 1602.0, 0.0), p, wmap) is None


def test_least_change_re_closure_is_the_minimum_norm_correction():
    """Without binding bounds the re-closed lengths are l_prev + the minimum-norm solution of
    U dl = residual (numpy's lstsq), end on the goal, and change less than the closure LP's."""
    from vinedesign.plan.geometry import headings_from_turns
    from vinedesign.plan.replan import reclose_nearest, reclose_rest
    _, tm, p = _clutter5()
    path = plan(p).path   # free space
    pose = Pose(path.start.x_mm + 4.0, path.start.y_mm - 3.0, path.start.heading_deg + 1.0)
    near = reclose_nearest(pose, path.sides, path.turn_angles_deg, path.lengths_mm, p)
    h = np.radians(headings_from_turns(pose.heading_deg, path.sides, path.turn_angles_deg))
    U = np.vstack([np.cos(h), np.sin(h)])
    res = np.asarray(p.goal_xy) - pose.xy - U @ np.asarray(path.lengths_mm)
    dl, *_ = np.linalg.lstsq(U, res, rcond=None)
    assert np.asarray(near.lengths_mm) == pytest.approx(np.asarray(path.lengths_mm) + dl, abs=1e-6)
    assert near.tip().x_mm == pytest.approx(p.goal_xy[0], abs=1e-6)
    lp = reclose_rest(pose, path.sides, path.turn_angles_deg, p)
    change = lambda c: np.linalg.norm(np.asarray(c.lengths_mm) - np.asarray(path.lengths_mm))   # noqa: E731
    assert change(near) <= change(lp) + 1e-9


def test_relaxed_replan_when_no_body_keeps_the_constraint():
    """clutter15: after a 1.5 deg error at the first wrinkle of a nominal plan, neither re-closed
    rest keeps 95 % and a zero budget leaves the search nothing: 'previous' with the reason and
    the over-budget re-closed rest; relax=True adds a body with the constraint off (here the
    over-budget rest as its incumbent), its risk reported."""
    wmap = load_map(shipped_maps()["clutter15"])
    tm = TurnModel(21.44, spread_deg=1.5)
    nominal = plan(PlanProblem(Pose(200, 1000, 0), (3800, 1000), turn_model=tm, clear_probability=0.0, max_ms=None,
                               goal_tolerance_mm=10.0), wmap).path
    strict = PlanProblem(Pose(200, 1000, 0), (3800, 1000), turn_model=tm, max_ms=None, goal_tolerance_mm=10.0)
    w, h = nominal.points()[1], nominal.headings_deg()[1]
    out = []
    for relax in (False, True):
        rp = Replanner(strict, wmap, replan_ms=1e-6, relax=relax)
        rp.current = nominal
        out.append(rp.after_wrinkle(Pose(float(w[0]), float(w[1]), float(h) + 1.5), streak=(nominal.sides[0], 1),
                                    turn_model=tm, wrinkles_done=1))
    for o in out:
        assert o.source == "previous" and o.result is None and o.reason and o.over_budget_rest is not None
        assert o.over_budget_rest.sides == nominal.sides[1:]
    assert out[0].relaxed is None
    assert out[1].relaxed is not None and out[1].relaxed.clear_probability < 0.95
    assert math.dist(out[1].relaxed.path.points()[-1], strict.goal_xy) <= strict.goal_tolerance_mm
