"""Planning among obstacles: every body is checked independently with shapely."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from shapely.geometry import LineString

from vinedesign.errors import InputError
from vinedesign.plan import PlanInfeasible, PlanProblem, Pose, plan
from vinedesign.plan.geometry import wrap_deg
from vinedesign.plan.maps import load_map, random_map, shipped_maps


def assert_body_clear(result, wmap):
    """Independent check: shapely distances from the centreline to the raw polygons."""
    p = result.problem
    r = p.body_radius_mm
    pts = result.path.points()
    line = LineString(pts)
    for k, obstacle in enumerate(wmap.obstacles):
        assert line.distance(obstacle) >= r - 1e-6, f"body hits obstacle {k}"
    if wmap.bounds is not None:
        assert wmap.bounds.buffer(-r + 1e-6).covers(line), "body leaves the workspace"
    # self: non-neighbouring segments at least one body width apart
    segs = [LineString(pts[i:i + 2]) for i in range(len(pts) - 1)]
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            if lengths[i + 1:j].sum() >= p.body_width_mm and lengths[i] > 0 and lengths[j] > 0:
                assert segs[i].distance(segs[j]) >= p.body_width_mm - 1e-6


def assert_program_valid(result):
    p, path = result.problem, result.path
    tip = path.tip()
    assert math.hypot(tip.x_mm - p.goal_xy[0], tip.y_mm - p.goal_xy[1]) <= p.goal_tolerance_mm
    if p.goal_heading_deg is not None:
        assert abs(wrap_deg(tip.heading_deg - p.goal_heading_deg)) <= p.heading_tolerance_deg + 1e-9
    assert all(v >= p.spacing_mm - 1e-9 for v in path.lengths_mm[1:-1])
    assert path.turns <= p.turn_cap


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.floats(-60, 60), st.booleans())
def test_random_maps_collision_free(seed, h0, with_heading):
    rng = np.random.default_rng(seed)
    start_xy, goal_xy = (200.0, 750.0), (2300.0, float(rng.uniform(300, 1200)))
    wmap = random_map(rng, int(rng.integers(2, 6)), bounds=(0, 0, 2500, 1500), keep_clear=(start_xy, goal_xy),
                      clear_radius_mm=180.0)
    goal_heading = float(rng.uniform(-40, 40)) if with_heading else None
    problem = PlanProblem(Pose(*start_xy, h0), goal_xy, goal_heading, goal_heading_tolerance_deg=21.44, max_ms=None)
    try:
        result = plan(problem, wmap, search_options={"time_limit_s": 8.0})
    except PlanInfeasible as exc:
        assert exc.reason in ("blocked", "no_path")
        return
    assert_program_valid(result)
    assert_body_clear(result, wmap)
    assert result.min_clearance_mm >= -1e-6


def test_shipped_map_detour_and_baseline():
    wmap = load_map(shipped_maps()["clutter5"])
    problem = PlanProblem(Pose(300, 300, 0), (3000, 1700), max_ms=None)
    best = plan(problem, wmap)
    assert_program_valid(best)
    assert_body_clear(best, wmap)
    paper = plan(problem, wmap, planner="paper")
    assert_body_clear(paper, wmap)
    assert best.path.length_mm <= paper.path.length_mm + 1e-6
    assert best.min_clearance_mm == pytest.approx(
        min(LineString(best.path.points()).distance(o) for o in list(wmap.obstacles) + [wmap.bounds.boundary])
        - problem.body_radius_mm, abs=1e-6)


def test_wall_across_workspace_is_blocked():
    from shapely.geometry import box

    from vinedesign.plan.maps import WorkspaceMap
    wmap = WorkspaceMap((box(900, -10, 1000, 1510),), box(0, 0, 2000, 1500))
    with pytest.raises(PlanInfeasible) as exc:
        plan(PlanProblem(Pose(200, 750, 0), (1800, 750), max_ms=None), wmap, search_options={"max_expansions": 300})
    assert exc.value.reason == "blocked"


def test_goal_or_start_inside_obstacle_is_input_error():
    from shapely.geometry import box

    from vinedesign.plan.maps import WorkspaceMap
    wmap = WorkspaceMap((box(900, 600, 1100, 900),), None)
    with pytest.raises(InputError, match="goal .* inside obstacle 0"):
        plan(PlanProblem(Pose(0, 750, 0), (1000, 750)), wmap)
    with pytest.raises(InputError, match="start .* inside obstacle 0"):
        plan(PlanProblem(Pose(1110, 750, 0), (2000, 750)), wmap)   # 10 mm from the face: body overlaps


def test_margin_increases_clearance():
    wmap = load_map(shipped_maps()["clutter5"])
    base = plan(PlanProblem(Pose(300, 300, 0), (3000, 1700), max_ms=None), wmap)
    wide = plan(PlanProblem(Pose(300, 300, 0), (3000, 1700), margin_mm=40.0, max_ms=None), wmap)
    assert wide.min_clearance_mm >= 40.0 - 1e-6
    assert base.min_clearance_mm >= 0.0


def test_geodesic_bound_matches_shapely_visibility_graph():
    """The reduced visibility graph gives the same distances as a full graph checked with shapely,
    and never exceeds the length of a planned body (admissible)."""
    from scipy.sparse.csgraph import dijkstra

    from vinedesign.plan.visibility import GeodesicBound, VisibilityGraph
    rng = np.random.default_rng(11)
    wmap = random_map(rng, 6, bounds=(0, 0, 2500, 1500), keep_clear=((200.0, 750.0), (2300.0, 750.0)),
                      clear_radius_mm=180.0)
    r = PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm
    polys = [o.buffer(r * 0.999, quad_segs=2) for o in wmap.obstacles]
    goal = np.array([2300.0, 750.0])
    bound = GeodesicBound(VisibilityGraph(wmap.obstacles, r), goal)
    verts = []
    for poly in polys:
        ring = np.asarray(poly.exterior.coords)[:-1]
        c = np.asarray(poly.centroid.coords)[0]
        verts.append(ring + 1e-3 * (ring - c) / np.linalg.norm(ring - c, axis=1, keepdims=True))
    nodes = np.vstack([np.concatenate(verts), goal])

    def clear(p, q):
        line = LineString([p, q])
        return all(line.intersection(poly).length < 1e-6 for poly in polys)

    n = len(nodes)
    w = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            if clear(nodes[i], nodes[j]):
                w[i, j] = w[j, i] = np.linalg.norm(nodes[i] - nodes[j])
    dist = dijkstra(w, indices=n - 1)
    imap = wmap.inflate(r)
    pts = [p for p in rng.uniform([0, 0], [2500, 1500], (40, 2)) if imap.point_free(p)]
    for p in pts:
        full = min([np.linalg.norm(p - goal)] if clear(p, goal) else
                   [np.linalg.norm(p - v) + d for v, d in zip(nodes[:-1], dist[:-1]) if clear(p, v)])
        assert bound(p) == pytest.approx(full, abs=1e-2)
    res = plan(PlanProblem(Pose(200, 750, 0), tuple(goal), max_ms=None), wmap)
    assert bound(np.array([200.0, 750.0])) <= res.path.length_mm + 1e-6


def test_search_result_does_not_depend_on_cached_map_preparation():
    """A second query on the same map object (cached inflation and visibility graph) plans the same body."""
    wmap = load_map(shipped_maps()["clutter5"])
    problem = PlanProblem(Pose(300, 300, 0), (3000, 1700), max_ms=None)
    first = plan(problem, wmap).path
    again = plan(problem, wmap).path
    fresh = plan(problem, load_map(shipped_maps()["clutter5"])).path
    assert first.sides == again.sides == fresh.sides
    assert first.lengths_mm == pytest.approx(fresh.lengths_mm, abs=1e-9)


def test_budget_returns_the_best_body_so_far_with_a_certified_gap():
    """A budget too small to converge returns the incumbent (here a valid warm start) with a gap
    between 0 and 1 that the converged search's cost respects."""
    from vinedesign.plan.search import plan_search
    wmap = load_map(shipped_maps()["clutter15"])
    problem = PlanProblem(Pose(300.0, 400.0, 10.0), (3700.0, 1600.0), max_ms=None)
    full = plan(problem, wmap, search_options={"time_limit_s": 10.0})
    imap = wmap.inflate(problem.body_radius_mm)
    warm = full.path.with_lengths(full.path.lengths_mm)   # the converged body as a warm start
    quick = plan_search(replace(problem, max_ms=1e-3), imap, incumbent=warm, few_wrinkles=False)
    assert quick.stats["stopped"] == "budget" and quick.stats["warm_start"]
    assert 0.0 <= quick.stats["optimality_gap"] < 1.0
    lower = quick.stats["lower_bound_mm"]
    assert lower <= full.cost["total_mm"] + 1e-6
    with pytest.raises(PlanInfeasible) as exc:
        plan_search(replace(problem, max_ms=1e-3), imap, few_wrinkles=False)
    assert exc.value.reason == "time_budget" and exc.value.tried["stopped"] == "budget"


def test_long_search_shows_progress_on_stderr(capsys, monkeypatch):
    from vinedesign.plan import search
    monkeypatch.setattr(search, "PROGRESS_AFTER_S", 0.0)
    wmap = load_map(shipped_maps()["clutter15"])
    plan(PlanProblem(Pose(300.0, 400.0, 10.0), (3700.0, 1600.0), max_ms=None), wmap,
         search_options={"progress": True, "few_wrinkles": False})
    assert "plan search" in capsys.readouterr().err


def test_wrinkles_still_needed_is_admissible():
    """The count added to every bound never exceeds the fewest wrinkles of any heading walk that
    brackets the goal's bearing and ends within the goal-heading tolerance (brute force)."""
    import itertools

    from vinedesign.plan.search import turns_needed
    rng = np.random.default_rng(0)
    for trial in range(150):
        h0 = float(rng.uniform(-180, 180))
        goal = tuple(rng.uniform(-2000, 2000, 2))
        gh = float(rng.uniform(-180, 180)) if trial % 2 else None
        p = PlanProblem(Pose(0, 0, h0), goal, gh, goal_heading_tolerance_deg=float(rng.choice([5.0, 10.72, 21.44])))
        bear = math.degrees(math.atan2(goal[1], goal[0]))
        fewest = None
        for n in range(10):
            for seq in itertools.product((1, -1), repeat=n):
                hs = h0 + 21.44 * np.concatenate([[0], np.cumsum(seq)])
                if gh is not None and abs(wrap_deg(hs[-1] - gh)) > p.heading_tolerance_deg + 1e-9:
                    continue
                d = wrap_deg(hs - bear)
                lo, up = d[d <= 1e-9], d[d >= -1e-9]
                if lo.size and up.size and up.min() - lo.max() < 180 - 1e-9:
                    fewest = n
                    break
            if fewest is not None:
                break
        if fewest is not None:
            assert turns_needed(np.zeros(2), h0, p, False) <= fewest
