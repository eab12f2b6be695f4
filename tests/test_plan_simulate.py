"""Turn-model execution, Monte Carlo, closed-loop replanning and the paper's sequences."""

import math

import numpy as np
import pytest

from vinedesign.plan import PlanProblem, Pose, TurnModel, plan
from vinedesign.plan.simulate import (
    PAPER_SEQUENCES,
    compare_open_closed,
    execute,
    monte_carlo,
    paper_sequence_runs,
    plot_paper_sequences,
    program_of,
    sides_of,
)


def test_program_round_trip_and_deterministic_execution():
    problem = PlanProblem(Pose(0, 0, 0), (2500.0, 1500.0))
    path = plan(problem).path
    sides, lengths = program_of(path.steps(decimals=9))
    assert sides == path.sides
    assert lengths == pytest.approx(path.lengths_mm, abs=1e-6)
    tip = execute(problem.start, sides, lengths, problem.turn_model)[-1]
    assert tip == pytest.approx(path.points()[-1], abs=1e-6)
    assert math.dist(tip, [2500.0, 1500.0]) <= problem.goal_tolerance_mm   # inside the goal region


def test_monte_carlo_error_grows_with_spread_and_matches_linearisation():
    """Small-angle check: one wrinkle of spread s at distance D from the goal -> error ~ D s |N(0,1)|."""
    problem = PlanProblem(Pose(0, 0, 0), (2000.0 * math.cos(math.radians(21.44)), 2000.0 * math.sin(math.radians(21.44))))
    path = plan(problem).path
    assert path.turns == 1 and path.lengths_mm[0] == pytest.approx(0.0, abs=1e-9)
    mc = monte_carlo(path, TurnModel(21.44, spread_deg=1.5), problem.goal_xy, runs=4000, seed=2)
    expected_mean = 2000.0 * math.radians(1.5) * math.sqrt(2 / math.pi)
    assert mc.summary["mean_mm"] == pytest.approx(expected_mean, rel=0.05)
    tight = monte_carlo(path, TurnModel(21.44, spread_deg=0.5), problem.goal_xy, runs=4000, seed=2)
    assert tight.summary["mean_mm"] < mc.summary["mean_mm"] / 2.5


def test_seeded_runs_are_reproducible():
    tm = TurnModel(21.44, spread_deg=2.0)
    a = paper_sequence_runs("RLRLL", tm, runs=3, seed=7)
    b = paper_sequence_runs("RLRLL", tm, runs=3, seed=7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert sides_of("RL") == ("right", "left")


def test_streak_decrement_bends_same_side_run_less():
    biased = TurnModel(21.44, streak_decrement_deg=0.5)
    same = execute(Pose(0, 0, 90), sides_of(PAPER_SEQUENCES["10 same-side"]), [150.0] * 11, biased)
    heading = math.degrees(math.atan2(*(same[-1] - same[-2])[::-1]))
    assert heading == pytest.approx(90 - (10 * 21.44 - 0.5 * 45), abs=1e-9)
    alt = execute(Pose(0, 0, 90), sides_of(PAPER_SEQUENCES["10 alternating"]), [150.0] * 11, biased)
    assert math.degrees(math.atan2(*(alt[-1] - alt[-2])[::-1])) == pytest.approx(90.0, abs=1e-9)


def test_closed_loop_reduces_tip_error():
    problem = PlanProblem(Pose(0, 0, 0), (2500.0, 1500.0))
    stats = compare_open_closed(problem, TurnModel(21.44, spread_deg=1.5), runs=25, seed=3)
    assert stats["closed_loop"]["median_mm"] < 0.5 * stats["open_loop"]["median_mm"]
    assert stats["reduction_median"] > 0.5


def test_plot_paper_sequences(tmp_path):
    out = tmp_path / "seq.png"
    plot_paper_sequences(TurnModel(21.44, spread_deg=1.5, streak_decrement_deg=0.3), str(out), runs=5)
    assert out.stat().st_size > 10_000


def test_closed_loop_reports_replanning_per_wrinkle_and_reuses_the_previous_plan():
    """On a map, each replan after a wrinkle is timed; with reuse the rest of the previous plan,
    re-closed from the measured pose, is the search's incumbent (a valid warm start), and the
    run reaches the goal as well as the cold one."""
    from vinedesign.plan.maps import load_map, shipped_maps
    from vinedesign.plan.simulate import closed_loop_run, reclose_rest
    wmap = load_map(shipped_maps()["clutter5"])
    spread = TurnModel(21.44, spread_deg=1.5)
    problem = PlanProblem(Pose(300, 400, 10), (3700, 1600), 90.0, turn_model=spread, max_ms=300.0)
    warm = closed_loop_run(problem, spread, seed=1, wmap=wmap)
    cold = closed_loop_run(problem, spread, seed=1, wmap=wmap, reuse=False)
    wrinkles = len(warm.points) - 2
    assert len(warm.replan_ms) == len(warm.replan_expansions) == len(warm.warm_start) == wrinkles >= 3
    assert all(t > 0 for t in warm.replan_ms)
    assert any(warm.warm_start) and not any(cold.warm_start)
    assert warm.tip_error_mm <= max(cold.tip_error_mm, 10.0)
    # the re-closed rest ends inside the goal region from a perturbed pose
    path = plan(problem, wmap).path
    rest = reclose_rest(Pose(320.0, 410.0, 11.0), path.sides, path.turn_angles_deg, problem)
    assert math.hypot(rest.tip().x_mm - 3700.0, rest.tip().y_mm - 1600.0) <= problem.goal_tolerance_mm
