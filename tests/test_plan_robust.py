"""Clearance under the turn spread: the linearised deviation, the probability bound against Monte
Carlo (10 000 runs per plan, exact rotations), and default plans against a brute-force
minimum-wrinkle search."""

import itertools
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from vinedesign.plan import PlanInfeasible, PlanProblem, Pose, TurnModel, plan
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    body_clear_of_itself,
    headings_from_turns,
    polyline,
    segment_lower_bounds,
)
from vinedesign.plan.maps import WorkspaceMap, load_map, random_map, shipped_maps
from vinedesign.plan.robust import (
    ObstaclePieces,
    monte_carlo_clear_rate,
    path_segment_risks,
    runs_risk,
    worst_std,
)

SPREAD = TurnModel(21.44, spread_deg=1.5)
SIGMA = math.radians(1.5)


def test_linearised_deviation_is_sigma_times_distance():
    """One wrinkle at w: a point D beyond it moves by e * D across the body (std sigma D); two
    wrinkles add their variances."""
    w = np.array([[100.0, 0.0]])
    x = np.array([[1100.0, 0.0], [100.0, 0.0]])
    assert worst_std(x, w, SIGMA) == pytest.approx([1000.0 * SIGMA, 0.0])
    two = worst_std(np.array([[2000.0, 0.0]]), np.array([[0.0, 0.0], [1000.0, 0.0]]), SIGMA)
    assert two[0] == pytest.approx(SIGMA * math.hypot(2000.0, 1000.0))


def test_wall_beside_a_run_risk_matches_closed_form():
    """A run grown D = 1000 mm after one wrinkle, parallel to a wall at clearance c: the far end's
    deviation across the run is N(0, (sigma D)^2), so the bound is Q(c / sigma D) (the near end
    adds Q(c / 0) = 0), and the Monte Carlo rate of that body is at least 1 - bound."""
    r = 33.4
    c = 40.0
    wall = box(0, 300 + r + c, 3000, 400)   # its lower face 300 + r + c: clearance c from y = 300
    wmap = WorkspaceMap((wall,), None)
    pieces = ObstaclePieces(wmap, r)
    risk = runs_risk(pieces, np.array([[500.0, 300.0]]), np.array([500.0, 300.0]), np.array([[1500.0, 300.0]]), SIGMA)
    q = 0.5 * math.erfc(c / (SIGMA * 1000.0) / math.sqrt(2))
    assert risk[0] == pytest.approx(q, rel=1e-9)
    prob = PlanProblem(Pose(0.0, 300.0, 0.0), (1500.0, 300.0), turn_model=SPREAD)
    from vinedesign.plan.geometry import GrowthPath
    body = GrowthPath(prob.start, (LEFT, RIGHT), (21.44, 21.44), (500.0, 0.0, 1000.0))
    # the straight part after two opposite wrinkles at one point: errors add, sigma * sqrt(2) * D
    two = path_segment_risks(pieces, body.points(), SIGMA).sum()
    assert two == pytest.approx(0.5 * math.erfc(c / (SIGMA * 1000.0 * math.sqrt(2)) / math.sqrt(2)), rel=1e-9)
    rate = monte_carlo_clear_rate(body, SPREAD, wmap, r, runs=10_000, seed=3)
    assert rate >= 1.0 - two
    assert rate <= 1.0 - 0.5 * two   # the one-sided bound is not loose here: a single critical end


def _queries(wmap, n, seed, start_x=(150, 700), goal_x=(3300, 3850), y=(150, 1850)):
    imap = wmap.inflate(PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        s = np.array([rng.uniform(*start_x), rng.uniform(*y)])
        g = np.array([rng.uniform(*goal_x), rng.uniform(*y)])
        if imap.point_free(s) and imap.point_free(g):
            out.append((Pose(float(s[0]), float(s[1]), float(rng.uniform(-30, 30))), (float(g[0]), float(g[1]))))
    return out


def _plans(wmap, queries, **kw):
    found = []
    for start, goal in queries:
        p = PlanProblem(start, goal, turn_model=SPREAD, max_ms=None, risk_model="open_loop", **kw)
        try:
            found.append(plan(p, wmap, search_options={"time_limit_s": 6.0, "max_expansions": 600}))
        except PlanInfeasible:
            continue
    return found


@pytest.mark.parametrize("probability", [0.95, 0.8])
def test_monte_carlo_rate_is_at_least_the_reported_probability(probability):
    """10 000 open-loop runs per plan with the 1.5 deg spread (exact rotations, shapely distances
    to the raw polygons): the collision-free share is never below the plan's reported bound,
    which itself meets the target."""
    checked = 0
    maps = [load_map(shipped_maps()["clutter5"])]
    rng = np.random.default_rng(7)
    maps += [random_map(rng, 3, keep_clear=((300.0, 1000.0), (3700.0, 1000.0))) for _ in range(2)]
    for k, wmap in enumerate(maps):
        for res in _plans(wmap, _queries(wmap, 3, seed=10 + k), clear_probability=probability):
            assert res.clear_probability >= probability - 1e-12
            rate = monte_carlo_clear_rate(res.path, SPREAD, wmap, res.problem.body_radius_mm, runs=10_000, seed=k)
            assert rate >= res.clear_probability, (res.path.sides, res.path.lengths_mm)
            checked += 1
    assert checked >= 4


def test_nominal_plan_near_a_corner_is_refused():
    """The shortest body to (3000, 600) grows straight, wrinkles at x = 1472 and passes a box corner
    8 mm away 1 m after the wrinkle: it collides in a large share of runs. With one wrinkle the
    order of the two headings is fixed, so the default plan takes the second wrinkle it needs
    (the brute force agrees: no one-wrinkle body keeps 95 %), turns first, keeps the box far away
    and keeps its reported probability in 10 000 runs."""
    alpha = math.radians(21.44)
    r = PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm
    top = (2450.0 - 1472.0) * math.tan(alpha) - r / math.cos(alpha) - 8.0
    wmap = WorkspaceMap((box(2450.0, top - 300.0, 2650.0, top),), None)
    start, goal = Pose(0.0, 0.0, 0.0), (3000.0, 600.0)
    nominal = plan(PlanProblem(start, goal, turn_model=SPREAD, clear_probability=0.0, clearance_weight_mm=0.0,
                               max_ms=None), wmap)
    rate_nominal = monte_carlo_clear_rate(nominal.path, SPREAD, wmap, r, runs=10_000)
    assert 0.0 < nominal.min_clearance_mm < 10.0
    assert nominal.clear_probability < 0.95 and rate_nominal < 0.8
    robust = plan(PlanProblem(start, goal, turn_model=SPREAD, max_ms=None, risk_model="open_loop"), wmap)
    rate = monte_carlo_clear_rate(robust.path, SPREAD, wmap, r, runs=10_000, seed=1)
    assert nominal.path.turns == 1 and robust.path.turns == 2
    assert brute_force_min_wrinkles(robust.problem, wmap)[0] == 2
    assert rate >= robust.clear_probability >= 0.95
    assert robust.cost["wrinkles_mm"] == pytest.approx(2 * robust.problem.turn_weight_mm)


# ---------------------------------------------------------------------------------------------
# Brute-force minimum number of wrinkles


def brute_force_min_wrinkles(problem: PlanProblem, wmap, max_turns: int = 3, grid: int = 25):
    """Fewest wrinkles of any body (every left/right sequence, segment lengths on a grid over the
    closure's null space) that reaches the goal, keeps the map and itself clear and meets the
    chance constraint. A body found is a certificate; the grid may miss narrow windows, so the
    result is an upper bound of the true minimum."""
    imap = wmap.inflate(problem.body_radius_mm, problem.margin_mm)
    pieces = imap.obstacle_pieces()
    d = np.asarray(problem.goal_xy) - problem.start.xy
    for n in range(max_turns + 1):
        for sides in itertools.product((LEFT, RIGHT), repeat=n):
            ang = problem.turn_model.angles_deg(sides)
            h = headings_from_turns(problem.start.heading_deg, sides, ang)
            if problem.goal_heading_deg is not None and \
                    abs((h[-1] - problem.goal_heading_deg + 180) % 360 - 180) > problem.heading_tolerance_deg:
                continue
            U = np.column_stack([np.cos(np.radians(h)), np.sin(np.radians(h))]).T   # 2 x (n+1)
            lb = segment_lower_bounds(n, problem.spacing_mm, problem.first_mm, problem.last_mm)
            base, *_ = np.linalg.lstsq(U, d, rcond=None)
            if np.linalg.norm(U @ base - d) > 1e-6:
                continue
            null = np.linalg.svd(U)[2][2:].T if n >= 2 else np.zeros((n + 1, 0))
            span = 4000.0
            axes = [np.linspace(-span, span, grid * (2 if null.shape[1] == 1 else 1))] * null.shape[1]
            ts = np.array(list(itertools.product(*axes))) if null.shape[1] else np.zeros((1, 0))
            cand = base[None, :] + ts @ null.T
            cand = cand[np.all(cand >= lb - 1e-9, axis=1)]
            if cand.size == 0:
                continue
            pts = np.array([polyline(problem.start.xy, h, c) for c in cand])
            lines = shapely.linestrings(pts)
            free = ~shapely.intersects(imap.blocked_region, lines)
            for c, p in zip(cand[free], pts[free]):
                if not body_clear_of_itself(p, problem.body_width_mm, problem.spacing_mm):
                    continue
                if path_segment_risks(pieces, p, problem.spread_rad, **problem.risk_options()).sum() <= problem.risk_budget:
                    return n, sides, c
    return None


def _small_cases(n_cases: int, seed: int):
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < n_cases:
        start_xy = (200.0, float(rng.uniform(500, 1000)))
        goal_xy = (float(rng.uniform(1800, 2300)), float(rng.uniform(300, 1200)))
        wmap = random_map(rng, int(rng.integers(1, 4)), bounds=(0, 0, 2500, 1500), keep_clear=(start_xy, goal_xy),
                          clear_radius_mm=200.0)
        cases.append((wmap, PlanProblem(Pose(*start_xy, float(rng.uniform(-30, 30))), goal_xy, turn_model=SPREAD,
                                        max_ms=None, max_turns=6)))
    return cases


@pytest.mark.parametrize("case", range(6))
def test_default_plans_use_no_more_wrinkles_than_a_brute_force_search(case):
    """Small random maps: whenever the brute force finds a body with k wrinkles meeting the 95 %
    clearance probability, the default plan has at most k (and meets the probability too)."""
    wmap, problem = _small_cases(6, seed=21)[case]
    brute = brute_force_min_wrinkles(problem, wmap)
    try:
        res = plan(problem, wmap, search_options={"time_limit_s": 10.0})
    except PlanInfeasible:
        assert brute is None, f"the brute force found a body with {brute[0]} wrinkles"
        return
    assert res.clear_probability >= 0.95
    if brute is not None:
        assert res.path.turns <= brute[0], (res.path.sides, brute[1])


@pytest.mark.parametrize("name, start, goal", [
    ("empty", (200.0, 300.0, 0.0), (3500.0, 1600.0)),
    ("clutter5", (300.0, 1500.0, -10.0), (3600.0, 800.0)),
    ("clutter5", (300.0, 400.0, 10.0), (3700.0, 1600.0)),
    ("clutter15", (300.0, 400.0, 10.0), (3700.0, 1600.0)),
])
def test_shipped_maps_min_wrinkles(name, start, goal):
    """Shipped maps: the default plan has no more wrinkles than the brute force's; where the
    planner finds no body keeping 95 % (clutter15 across the table), neither does the brute force."""
    wmap = load_map(shipped_maps()[name])
    problem = PlanProblem(Pose(*start), goal, turn_model=SPREAD, max_ms=None, max_turns=8, risk_model="open_loop")
    try:
        res = plan(problem, wmap, search_options={"time_limit_s": 5.0, "max_expansions": 400})
    except PlanInfeasible:
        assert brute_force_min_wrinkles(problem, wmap) is None
        return
    brute = brute_force_min_wrinkles(problem, wmap)
    assert res.clear_probability >= 0.95
    if brute is not None:
        assert res.path.turns <= brute[0]


def test_non_convex_obstacle_is_bounded_through_its_edges():
    """An L-shaped obstacle is split into its boundary edges (a body that comes within r of it
    comes within r of an edge); the plans around it keep their reported probability in 10 000 runs."""
    from shapely.geometry import Polygon
    ell = Polygon([(1200, 300), (1600, 300), (1600, 900), (1450, 900), (1450, 450), (1200, 450)])
    wmap = WorkspaceMap((ell,), box(0, 0, 3000, 1500))
    assert len(ObstaclePieces(wmap, 33.4).geoms) == 6 + 4   # six edges of the L, four walls
    for goal in [(2600.0, 1100.0), (2700.0, 300.0)]:
        res = plan(PlanProblem(Pose(200.0, 600.0, 0.0), goal, turn_model=SPREAD, max_ms=None, risk_model="open_loop"), wmap)
        rate = monte_carlo_clear_rate(res.path, SPREAD, wmap, res.problem.body_radius_mm, runs=10_000, seed=5)
        assert rate >= res.clear_probability >= 0.95
