"""Issue 22: the inducer's rotation range, the model per rotation, and the variable-angle planar planner.

The planner is checked against an independent exact enumeration: every side x level sequence
solved with its own closure LP (vinedesign.plan.geometry.solve_closure_region, one call each).
"""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest

from vinedesign.device import derive, load_design
from vinedesign.errors import DesignError, InputError
from vinedesign.model import angle
from vinedesign.plan.angles import lower_bound_mm, plan_free_space_angles, sequence_angles
from vinedesign.plan.document import problem_from_device
from vinedesign.plan.freespace import plan_free_space
from vinedesign.plan.geometry import LEFT, Pose, body_clear_of_itself, planning_radius_mm, solve_closure_region

RANGE = ["wrinkle_inducer.rotation_min_deg=5"]


@pytest.fixture(scope="module")
def ranged():
    return load_design(overrides=RANGE)


def test_absent_minimum_is_the_fixed_angle_and_keeps_the_hash():
    ref = load_design()
    same = load_design(overrides=["wrinkle_inducer.rotation_min_deg=15"])
    assert ref.wrinkle_inducer.rotation_min_deg == ref.wrinkle_inducer.rotation_deg == 15.0
    assert "rotation_min_deg" not in ref.section("wrinkle_inducer")
    assert same.hash != ref.hash   # the hash covers every value given
    r = angle.angle_range(ref)
    assert not r.variable and r.planar_turn_deg[0] == r.planar_turn_deg[1] == pytest.approx(derive(ref).nominal_planar_turn_deg)


def test_minimum_above_maximum_is_refused_with_the_rule():
    with pytest.raises(DesignError, match=r"rotation_min_deg = 20.*rotation_deg = 15"):
        load_design(overrides=["wrinkle_inducer.rotation_min_deg=20"])


def test_turn_per_rotation_closed_forms(ranged):
    rots = np.array([5.0, 7.5, 15.0])
    D = 70.0 * np.sin(np.radians(rots)) + 0.1
    assert np.allclose(angle.fold_at_rotation_mm(ranged, rots), D)
    assert np.allclose(angle.planar_at_rotation_deg(ranged, rots), np.degrees(D * math.pi / 105.0) * math.cos(math.pi / 4))
    back = angle.rotation_for_planar_deg(ranged, angle.planar_at_rotation_deg(ranged, rots))
    assert np.allclose(back, rots)
    assert np.isnan(angle.rotation_for_planar_deg(ranged, 2.0)) and np.isnan(angle.rotation_for_planar_deg(ranged, 30.0))
    # the derivative against a central difference, and the resolution from 1 us of pulse
    h = 1e-5
    num = (angle.planar_at_rotation_deg(ranged, rots + h) - angle.planar_at_rotation_deg(ranged, rots - h)) / (2 * h)
    assert np.allclose(angle.planar_per_rotation(ranged, rots), num, rtol=1e-6)
    r = angle.angle_range(ranged)
    assert r.rotation_per_us_deg == pytest.approx(180.0 / 1900.0)
    assert r.planar_resolution_deg == pytest.approx(float(num[0]) * 180.0 / 1900.0, rel=1e-6)
    # pulses: the controller's linear servo model at rest + rotation
    assert r.inducer_pulse_us == (round(1450.0 + 5.0 * 1900.0 / 180.0, 1), round(1450.0 + 15.0 * 1900.0 / 180.0, 1))


def test_levels_cover_the_range_within_half_a_step(ranged):
    lv = angle.planar_levels_deg(ranged, 1.0)
    lo, hi = angle.angle_range(ranged).planar_turn_deg
    assert lv[0] == pytest.approx(lo) and lv[-1] == pytest.approx(hi)
    assert np.max(np.diff(lv)) <= 1.0 + 1e-12
    with pytest.raises(InputError, match="angle-step"):
        angle.planar_levels_deg(ranged, 0.01)


def brute_force(problem, levels, max_k):
    """Every sequence of at most max_k wrinkles, each side x level, one closure LP each."""
    rho = planning_radius_mm(problem.goal_tolerance_mm)
    best = (math.inf, None)
    d = (problem.goal_xy[0] - problem.start.x_mm, problem.goal_xy[1] - problem.start.y_mm)
    for k in range(max_k + 1):
        for seq in product(range(2 * len(levels)), repeat=k):
            codes = np.array([seq], dtype=np.int64).reshape(1, k)
            left, ang, streak, ok = sequence_angles(problem, levels, codes)
            heads = problem.start.heading_deg + np.concatenate([[0.0], np.cumsum(np.where(left[0], 1, -1) * ang[0])])
            lb = [problem.single_mm] if k == 0 else [problem.first_mm] + [problem.spacing_mm] * (k - 1) + [problem.last_mm]
            lengths = solve_closure_region(d, heads, lb, rho)
            if lengths is None or not ok[0]:
                continue
            pts = np.vstack([[problem.start.x_mm, problem.start.y_mm],
                             np.cumsum(np.column_stack([lengths * np.cos(np.radians(heads)),
                                                        lengths * np.sin(np.radians(heads))]), axis=0)
                             + [problem.start.x_mm, problem.start.y_mm]])
            if not body_clear_of_itself(pts, problem.body_width_mm, problem.spacing_mm):
                continue
            cost = float(np.sum(lengths)) + problem.turn_weight_mm * k + problem.streak_weight_mm * int(streak.sum())
            if cost < best[0] - 1e-9:
                best = (cost, seq)
    return best


@pytest.mark.parametrize("goal, weight", [((300.0, 10.0), 500.0), ((900.0, 700.0), 500.0), ((700.0, -900.0), 150.0),
                                          ((1200.0, 200.0), 40.0)])
def test_variable_angle_optimum_equals_exact_enumeration(ranged, goal, weight):
    dev = derive(ranged)
    problem = problem_from_device(dev, Pose(0.0, 0.0, 0.0), goal, turn_weight_mm=weight)
    levels = angle.planar_levels_deg(ranged, 6.0)   # 4 levels: 8 signed options
    path = plan_free_space_angles(problem, levels, exact_sequences=10_000, fixed_incumbent=False)
    assert path.stats["proven"], path.stats
    k_max = path.stats["enumerated_turns"]
    cost, seq = brute_force(problem, levels, k_max)
    assert path.stats["cost_mm"] == pytest.approx(cost, abs=1e-6)
    assert path.turns == len(seq)
    # and no body of more wrinkles can be cheaper: the bound the proof uses
    assert cost <= lower_bound_mm(problem, k_max + 1) + 1e-9
    tip = path.points()[-1]
    assert math.hypot(tip[0] - goal[0], tip[1] - goal[1]) <= problem.goal_tolerance_mm


def test_variable_angle_beats_the_fixed_angle_beside_a_straight_run(ranged):
    """The issue's case: a goal 10 mm to the side of a straight 300 mm run."""
    dev = derive(ranged)
    problem = problem_from_device(dev, Pose(0.0, 0.0, 0.0), (300.0, 10.0))
    fixed = plan_free_space(problem)
    var = plan_free_space_angles(problem, angle.planar_levels_deg(ranged, 1.0))
    assert fixed.turns >= 5 and fixed.length_mm > 2000.0
    assert var.turns <= 2 and var.length_mm < 310.0
    lv = sequence_angles(problem, angle.planar_levels_deg(ranged, 1.0), np.zeros((1, 0), dtype=np.int64))
    assert lv[1].shape == (1, 0)
    assert var.sides[0] == LEFT


def test_every_rule_is_checked_over_the_range():
    """At 3 deg the reference's bonding pads would meet the support arms (a rule at that rotation's
    pose); the range rule names the rotation and the smallest valid minimum, which loads."""
    with pytest.raises(DesignError, match=r"rotation_min_deg = 3.*at rotation 3 deg.*support_arm_thickness_mm.*>= 5"):
        load_design(overrides=["wrinkle_inducer.rotation_min_deg=3"])
    # the same rule fails for the fixed design at that rotation: the range check is that rule, not a new one
    with pytest.raises(DesignError, match="support_arm_thickness_mm"):
        load_design(overrides=["wrinkle_inducer.rotation_deg=3"])
    load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])


@pytest.mark.slow
def test_check_over_the_range_mesh_lift_equals_the_model():
    """The mesh referee at both ends and the middle: no collision, the fold lift measured on the
    posed support arm equals the model's at each rotation."""
    from vinedesign.assembly.check_range import check_range
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    result = check_range(design, 3)
    assert result["ok"]
    assert [r["rotation_deg"] for r in result["rotations"]] == [5.0, 10.0, 15.0]
    for row in result["rotations"]:
        assert row["support_arm_tip_lift_mm"] == pytest.approx(row["model_tip_lift_mm"], abs=0.01)
        assert row["model_tip_lift_mm"] == pytest.approx(70.0 * math.sin(math.radians(row["rotation_deg"])))
        assert row["min_gap_mm"] > 0.0


def test_check_range_refuses_a_bad_count():
    from vinedesign.assembly.check_range import range_rotations_deg
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    for bad in (0, 26, "x", True):
        with pytest.raises(InputError, match="--range"):
            range_rotations_deg(design, bad)
    assert range_rotations_deg(load_design(), 5) == [15.0]


def test_calibration_over_several_rotations_recovers_the_curve():
    """SYNTHETIC measurements: turns at rotations 6, 10 and 15 deg drawn from factor 0.93, decrement
    0.6 deg, spread 0.8 deg; the one fit over all rotations recovers them within its standard errors."""
    from vinedesign.model.calibration import calibrate, parse_measurements
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    rng = np.random.default_rng(11)
    lines = ["# SYNTHETIC: generated in tests/test_angle_range.py", "sequence_id,turn_index,side,planar_angle_deg,rotation_deg"]
    for seq in range(30):
        rot = (6.0, 10.0, 15.0)[seq % 3]
        nominal = float(angle.planar_at_rotation_deg(design, rot))
        for k in range(4):
            side = "L" if seq % 2 == 0 or k < 2 else "R"
            streak = k if side == "L" else k - 2
            a = 0.93 * nominal - 0.6 * streak + rng.normal(0.0, 0.8)
            lines.append(f"s{seq},{k + 1},{side},{a:.4f},{rot:g}")
    m = parse_measurements("\n".join(lines) + "\n", "synthetic")
    assert set(np.unique(m.rotation_deg)) == {6.0, 10.0, 15.0}
    cal = calibrate(m, design, derive(design).nominal_planar_turn_deg)
    assert abs(cal.factor - 0.93) <= 3 * cal.factor_std
    assert abs(cal.streak_decrement_deg - 0.6) <= 3 * cal.streak_decrement_std_deg
    assert abs(cal.spread_deg - 0.8) <= 3 * cal.spread_std_deg
    # without the column every turn would be taken at the reference rotation: a far worse fit
    flat = parse_measurements("\n".join(l.rsplit(",", 1)[0] if not l.startswith("#") else l for l in lines) + "\n")
    assert calibrate(flat, design, derive(design).nominal_planar_turn_deg).spread_deg > 2 * cal.spread_deg
    bad = parse_measurements  # a rotation out of (0, 90] is refused with its line and column
    with pytest.raises(InputError, match="line 3, column rotation_deg"):
        bad("sequence_id,turn_index,side,planar_angle_deg,rotation_deg\n# c\ns,1,L,10,95\n")


def test_plan_angle_step_refusals_name_the_option(capsys):
    from vinedesign.cli import main
    assert main(["plan", "--start", "0,0,0", "--goal", "300,10", "--angle-step", "1"]) == 2
    assert "one fixed angle" in capsys.readouterr().err
    ranged_args = ["--set", "wrinkle_inducer.rotation_min_deg=5", "--start", "0,0,0", "--goal", "300,10"]
    for extra, words in ((["--angle-step", "0"], "must be positive"), (["--angle-step", "0.001"], "levels over the range"),
                         (["--angle-step", "1", "--angles", "10"], "conflicts with --angle-step")):
        assert main(["plan", *ranged_args, *extra]) == 2
        assert words in capsys.readouterr().err


def test_a_count_ruled_out_by_the_heading_cone_has_no_feasible_sequence(ranged):
    """cone_reaches is a necessary condition: where it says no, the brute force finds no body."""
    from vinedesign.plan.angles import cone_reaches
    dev = derive(ranged)
    problem = problem_from_device(dev, Pose(0.0, 0.0, 0.0), (-200.0, 900.0), turn_weight_mm=0.0)   # 102.5 deg off
    levels = angle.planar_levels_deg(ranged, 7.0)
    assert not cone_reaches(problem, max(levels), 4) and cone_reaches(problem, max(levels), 5)
    assert brute_force(problem, levels, 3)[1] is None


def test_a_sweep_of_rotation_deg_reads_the_absent_minimum_as_each_row_s_rotation():
    """An absent rotation_min_deg reads as rotation_deg in a sweep's array design too, so a fixed-angle
    design swept over rotation_deg stays fixed-angle on every row (and breaks no range rule)."""
    from vinedesign.device.derive import derive_arrays
    from vinedesign.device.rules import rule_failures
    grid = np.array([8.0, 11.0, 15.0])
    dev = derive_arrays({"wrinkle_inducer.rotation_deg": grid}, load_design())
    assert np.array_equal(dev.design.wrinkle_inducer.rotation_min_deg, grid)
    bad = [name for name, f in rule_failures(dev) if name == "rotation_range_is_ordered" and np.any(f.bad)]
    assert bad == []
    given = derive_arrays({"wrinkle_inducer.rotation_deg": grid}, load_design(overrides=["wrinkle_inducer.rotation_min_deg=10"]))
    assert np.array_equal(np.broadcast_to(given.design.wrinkle_inducer.rotation_min_deg, grid.shape), [10.0] * 3)
    ordered = [f for name, f in rule_failures(given) if name == "rotation_range_is_ordered"][0]
    assert ordered.bad.tolist() == [True, False, False]   # 10 > 8 on the first row only
