"""The goal as a region the planners plan to: the closure LP to a disc against scipy's linprog over
polygons inside and around the disc, the free-space planner against a brute force over every
wrinkle sequence, the straight word's closed form, short straight grows, honest messages, and
the progress bar only on a terminal."""

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from vinedesign.plan import PlanProblem, Pose, TurnModel, plan
from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    headings_from_turns,
    planning_radius_mm,
    segment_lower_bounds,
    solve_closure_region,
)
from vinedesign.plan.maps import load_map, shipped_maps
from vinedesign.cli import main

ALPHA = 21.44
ROOT = Path(__file__).resolve().parents[1]


def _disc_lp(d, headings_deg, lower, rho, k=720):
    """min sum l s.t. l >= lower and the tip within the regular k-gon inscribed in (``inner``) or
    circumscribed about (``outer``) the disc of radius ``rho`` about ``d``: (inner cost, outer
    cost); the disc's optimum lies between them."""
    h = np.radians(np.asarray(headings_deg, dtype=float))
    u = np.column_stack([np.cos(h), np.sin(h)])
    ang = np.arange(k) * 2 * np.pi / k
    normals = np.column_stack([np.cos(ang), np.sin(ang)])
    a = normals @ u.T
    out = []
    for radius in (rho * math.cos(math.pi / k), rho):   # inscribed k-gon: apothem rho cos(pi/k)
        res = linprog(np.ones(len(h)), A_ub=a, b_ub=radius + normals @ np.asarray(d, dtype=float),
                      bounds=[(float(b), None) for b in lower], method="highs")
        out.append(res.fun if res.status == 0 else math.inf)
    return out[0], out[1]


def test_closure_to_a_disc_matches_linprog_on_random_queries():
    rng = np.random.default_rng(19)
    reached = 0
    for _ in range(120):
        n = int(rng.integers(0, 5))
        sides = tuple(rng.choice([LEFT, RIGHT], n))
        h = headings_from_turns(float(rng.uniform(-180, 180)), sides, [ALPHA] * n)
        d = rng.uniform(-900, 900, 2)
        rho = float(rng.uniform(0.5, 200.0))
        lb = segment_lower_bounds(n, 150.0, float(rng.uniform(0, 80)), float(rng.uniform(0, 60)))
        ours = solve_closure_region(d, h, lb, rho)
        inner, outer = _disc_lp(d, h, lb, rho)
        if ours is None:
            assert math.isinf(outer)   # not even the polygon around the disc is reachable
            continue
        reached += 1
        u = np.column_stack([np.cos(np.radians(h)), np.sin(np.radians(h))])
        assert np.all(ours >= lb - 1e-9)
        assert math.dist(u.T @ ours, d) <= rho + 1e-6   # the tip ends inside the disc
        assert outer - 1e-6 <= ours.sum() <= inner + 1e-6
    assert reached >= 10


def test_straight_word_reaches_the_disc_iff_the_ray_passes_within_rho():
    """The zero-wrinkle body: length = projection - sqrt(rho^2 - d^2) when the ray passes within
    rho of the goal, else no body (closed form)."""
    rng = np.random.default_rng(5)
    for _ in range(60):
        along, off, rho = rng.uniform(50, 2000), rng.uniform(0, 60), rng.uniform(1, 50)
        ours = solve_closure_region([along, off], [0.0], [0.0], rho)
        if off > rho:
            assert ours is None
        else:
            assert ours[0] == pytest.approx(along - math.sqrt(rho * rho - off * off), abs=1e-9)


def _brute_force_region(problem, max_turns):
    """Cheapest length + turn weight over every left/right sequence of up to ``max_turns``
    wrinkles, each closed by linprog to the polygons inside and around the goal disc."""
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    d = np.asarray(problem.goal_xy, dtype=float) - problem.start.xy
    best_in = best_out = math.inf
    for n in range(max_turns + 1):
        lb = segment_lower_bounds(n, problem.spacing_mm, problem.first_mm, problem.last_mm, problem.single_mm)
        for sides in itertools.product((LEFT, RIGHT), repeat=n):
            h = headings_from_turns(problem.start.heading_deg, sides, problem.turn_model.angles_deg(sides))
            if problem.goal_heading_deg is not None and \
                    abs((h[-1] - problem.goal_heading_deg + 180) % 360 - 180) > problem.heading_tolerance_deg + 1e-9:
                continue
            inner, outer = _disc_lp(d, h, lb, rho, k=360)
            best_in = min(best_in, inner + problem.turn_weight_mm * n)
            best_out = min(best_out, outer + problem.turn_weight_mm * n)
    return best_in, best_out


@pytest.mark.parametrize("seed", range(6))
def test_free_space_plan_to_a_region_matches_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    while True:   # goals ahead, within reach of four wrinkles
        g = np.array([rng.uniform(700, 2000), rng.uniform(-900, 900)])
        if abs(math.degrees(math.atan2(g[1], g[0]))) < 60:
            break
    p = PlanProblem(Pose(0.0, 0.0, 0.0), (float(g[0]), float(g[1])),
                    goal_heading_deg=None if seed % 2 else float(rng.integers(-2, 3) * ALPHA + rng.uniform(-5, 5)),
                    goal_heading_tolerance_deg=15.0,
                    goal_tolerance_mm=float(rng.uniform(5, 120)), max_turns=4, turn_weight_mm=150.0,
                    first_mm=60.0, last_mm=50.0)
    inner, outer = _brute_force_region(p, 4)
    path = plan_free_space(p)
    cost = path.length_mm + p.turn_weight_mm * path.turns
    assert math.dist(path.points()[-1], p.goal_xy) <= p.goal_tolerance_mm
    assert outer - 1e-6 <= cost <= inner + 1e-6


def test_region_plans_are_never_dearer_than_point_plans_among_obstacles():
    wmap = load_map(shipped_maps()["clutter5"])
    spread = TurnModel(ALPHA, spread_deg=1.5)
    base = dict(turn_model=spread, max_ms=None)
    point = plan(PlanProblem(Pose(300, 400, 10), (3700, 1600), goal_tolerance_mm=1e-6, **base), wmap)
    region = plan(PlanProblem(Pose(300, 400, 10), (3700, 1600), goal_tolerance_mm=40.0, **base), wmap)
    assert math.dist(region.path.points()[-1], (3700, 1600)) <= 40.0
    assert region.cost["total_mm"] <= point.cost["total_mm"] * 1.02 + 1e-6   # both within the search's 2 %
    assert region.cost["length_mm"] < point.cost["length_mm"]


def _plan_json(argv, capsys):
    code = main(["plan", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_goal_tolerance_changes_the_plan(capsys):
    """The issue's example: a 15 mm region 10 mm beside a straight 300 mm grow is reached straight."""
    code, doc = _plan_json(["--start", "0,0,90", "--goal", "10,300", "--goal-tolerance", "15"], capsys)
    assert code == 0 and doc["turns"] == 0
    assert doc["length_mm"] == pytest.approx(300.0 - math.sqrt(15 ** 2 - 10 ** 2), abs=1e-3)


@pytest.mark.parametrize("distance", [5.0, 40.0, 50.0, 60.0])
def test_short_straight_grows_are_planned(distance, capsys):
    code, doc = _plan_json(["--start", "0,0,90", "--goal", f"0,{distance}"], capsys)
    assert code == 0 and doc["turns"] == 0
    assert doc["length_mm"] == pytest.approx(distance - 1.0, abs=1e-3)   # the 1 mm goal disc's near edge


def test_goal_too_close_to_wrinkle_to_says_why(capsys):
    code = main(["plan", "--start", "0,0,90", "--goal", "20,20", "--json"])
    err = json.loads(capsys.readouterr().out)["error"]
    assert code == 1 and err["reason"] == "no_path"
    assert "must wrinkle" in err["message"] and "before its first wrinkle" in err["message"]


def test_progress_bar_only_on_a_terminal():
    """A search of more than 0.5 s with stderr on a pipe: no progress lines (tqdm wrote one per
    refresh into logs before)."""
    cmd = [sys.executable, "-m", "vinedesign", "plan", "--map", str(shipped_maps()["clutter15"]), "--start",
           "200,1000,0", "--goal", "3800,1000", "--open-loop", "--max-ms", "900", "--json"]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert proc.returncode in (0, 1)
    doc = json.loads(proc.stdout)
    searched = doc.get("search", doc.get("error", {}).get("tried", {})).get("search_ms", 0.0)
    assert searched > 500.0   # long enough for the bar to have started on a terminal
    assert len(proc.stderr) < 1000 and "plan search" not in proc.stderr and "\r" not in proc.stderr
