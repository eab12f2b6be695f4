"""Fast collision and bound primitives of the obstacle search, checked against direct computations
(shapely, or the one-at-a-time functions they batch), and the search order's guarantee."""

import math

import numpy as np
import pytest
from shapely.geometry import LineString

from vinedesign.plan import PlanProblem, Pose, plan
from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import EPS_MM, new_runs_self_clearance_mm
from vinedesign.plan.maps import load_map, random_map, shipped_maps
from vinedesign.plan.visibility import GeodesicBound

R = PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm


def _one_new_segment_gap(pts, start, end, width):
    """The rule written out with shapely: the new segment's distance to every old segment that ends at
    least one body width of arc length before it, less the width (inf with fewer than three points)."""
    if len(pts) < 3:
        return math.inf
    lengths = [float(np.linalg.norm(pts[i + 1] - pts[i])) for i in range(len(pts) - 1)]
    new = LineString([start, end])
    gaps = [LineString([pts[i], pts[i + 1]]).distance(new) - width for i in range(len(pts) - 1)
            if sum(lengths[i + 1:]) >= width - EPS_MM]
    return min(gaps, default=math.inf)


def test_runs_self_clearance_matches_one_at_a_time():
    rng = np.random.default_rng(4)
    for _ in range(40):
        n = int(rng.integers(1, 9))
        pts = np.cumsum(np.vstack([[0, 0], rng.uniform(-300, 300, (n, 2))]), axis=0)
        heading = rng.uniform(0, 2 * math.pi)
        runs = np.sort(rng.uniform(1, 1500, int(rng.integers(1, 6))))
        ends = pts[-1] + runs[:, None] * np.array([math.cos(heading), math.sin(heading)])
        batched = new_runs_self_clearance_mm(pts, pts[-1], ends, 66.8)
        single = [_one_new_segment_gap(pts, pts[-1], e, 66.8) for e in ends]
        assert batched == pytest.approx(single, abs=1e-9)


def test_segments_free_agrees_with_shapely_distances():
    """A segment called free keeps the body radius from every raw obstacle and inside the bounds;
    one called blocked touches an inflated obstacle or leaves the eroded bounds."""
    wmap = load_map(shipped_maps()["clutter15"])
    imap = wmap.inflate(R)
    rng = np.random.default_rng(8)
    a = rng.uniform([0, 0], [4000, 2000], (400, 2))
    a = a[[imap.point_free(p) for p in a]]
    ang = rng.uniform(0, 2 * math.pi, len(a))
    b = a + rng.uniform(20, 1200, len(a))[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    free = imap.segments_free(a, b)
    assert 0 < free.sum() < len(a)
    inner = wmap.bounds.buffer(-R + 1e-6)
    for p, q, ok in zip(a, b, free):
        line = LineString([p, q])
        if ok:
            assert all(line.distance(o) >= R - 1e-6 for o in wmap.obstacles)
            assert inner.covers(line)
            assert imap.path_free(np.array([p, q]))
        else:
            assert any(line.intersects(o) for o in imap.inflated) or not imap.free_bounds.contains(line)
            assert not imap.path_free(np.array([p, (p + q) / 2, q]))


def test_look_ahead_equals_separate_calls():
    wmap = load_map(shipped_maps()["clutter50"])
    imap = wmap.inflate(R)
    bound = GeodesicBound(imap.visibility_graph(), np.array([3700.0, 900.0]))
    rng = np.random.default_rng(2)
    pts = [p for p in rng.uniform([0, 0], [4000, 2000], (200, 2)) if imap.point_free(p)]
    blocked = 0
    for p in pts:
        end = p + 150.0 * np.array([math.cos(p[0]), math.sin(p[0])])
        run_free = bool(imap.segments_free(p[None, :], end[None, :])[0])
        free, d_end, sees_goal = bound.look_ahead(p, end, imap.blocked_region)
        assert (free, sees_goal) == (run_free, bound.goal_visible(p))
        if free:
            assert d_end == pytest.approx(bound(end), abs=1e-9)
            assert bound.look_ahead(p, end)[1:] == (pytest.approx(bound(end), abs=1e-9), sees_goal)
        blocked += not free
    assert 0 < blocked < len(pts)


@pytest.mark.parametrize("query", [0, 3])
def test_search_order_keeps_the_suboptimality_guarantee(query):
    """The expansion order g + (1 + w) h changes which body is found, not the stopping rule: the
    unpolished body stays within the tolerance of the plain best-first (w = 0) one."""
    wmap = load_map(shipped_maps()["clutter15"])
    rng = np.random.default_rng(1)
    imap = wmap.inflate(R)
    problems = []
    while len(problems) <= query:
        s = np.array([rng.uniform(150, 700), rng.uniform(150, 1850)])
        g = np.array([rng.uniform(3300, 3850), rng.uniform(150, 1850)])
        if imap.point_free(s) and imap.point_free(g):
            problems.append(PlanProblem(Pose(float(s[0]), float(s[1]), float(rng.uniform(-45, 45))),
                                        (float(g[0]), float(g[1])), max_ms=None))
    p = problems[query]
    fast = plan(p, wmap, search_options={"polish": False})
    plain = plan(p, wmap, search_options={"polish": False, "order_weight": 0.0})
    assert fast.cost["total_mm"] <= plain.cost["total_mm"] * 1.02 + 1e-6
    assert fast.path.stats["expansions"] <= plain.path.stats["expansions"]
    # the certified gap is within the tolerance, and the other order's body does not beat it by more
    assert fast.optimality_gap <= 0.02 + 1e-9
    assert fast.cost["total_mm"] * (1 - fast.optimality_gap) <= plain.cost["total_mm"] + 1e-6


def test_body_keeps_radius_where_geos_buffer_simplifies():
    """Regression: GEOS simplifies the buffer input by 1 % of the distance; without the slack this
    body came 6 um too close to obstacle 1."""
    rng = np.random.default_rng(341)
    start_xy, goal_xy = (200.0, 750.0), (2300.0, float(rng.uniform(300, 1200)))
    wmap = random_map(rng, int(rng.integers(2, 6)), bounds=(0, 0, 2500, 1500), keep_clear=(start_xy, goal_xy),
                      clear_radius_mm=180.0)
    res = plan(PlanProblem(Pose(*start_xy, 0.0), goal_xy, None, goal_heading_tolerance_deg=21.44, max_ms=None), wmap)
    line = LineString(res.path.points())
    assert min(line.distance(o) for o in wmap.obstacles) >= R - 1e-6


def test_goal_a_rounding_error_off_the_heading_is_one_straight_run():
    p = PlanProblem(Pose(0, 0, 0), (50.0, 5.960464477539063e-08), None, goal_heading_tolerance_deg=15.0, max_turns=7,
                    goal_tolerance_mm=1e-6)   # the exact closure (a point goal)
    assert plan_free_space(p).lengths_mm == pytest.approx((50.0,))
