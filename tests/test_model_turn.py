"""Bend and planar turn angles: exact values, the paper's arithmetic, monotonicity, inverse round trips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinedesign.design import read_design
from vinedesign.device import predict_design
from vinedesign.model import inverse, turn
from vinedesign.model.inverse import OutOfReachError, inverse_design


def test_bend_angle_is_d_pi_over_l():
    assert turn.bend_angle_deg(105.0 / 2, 105.0) == pytest.approx(90.0)
    assert turn.bend_angle_deg(10.0, 100.0) == pytest.approx(math.degrees(10 * math.pi / 100))
    assert turn.inflated_radius_mm(105.0) == pytest.approx(105.0 / math.pi)


def test_the_papers_printed_numbers_do_not_follow_from_its_equation():
    # documented in docs/model.md: the paper prints 30.3 deg for D = 19, L = 105
    assert turn.bend_angle_deg(19.0, 105.0) == pytest.approx(32.571, abs=1e-3)
    assert turn.bend_angle_deg(18.0, 105.0) == pytest.approx(30.857, abs=1e-3)
    # its 21.44 deg on the table corresponds to D = 17.7 mm
    D = turn.fold_for_bend_mm(turn.bend_for_planar_turn_deg(21.44, 45.0, "paper"), 105.0)
    assert D == pytest.approx(17.69, abs=0.01)


def test_projections_exact_values():
    assert turn.planar_turn_angle_deg(30.0, 45.0, "paper") == pytest.approx(30.0 * math.cos(math.pi / 4))
    assert turn.planar_turn_angle_deg(30.0, 45.0, "exact") == pytest.approx(
        math.degrees(math.atan(math.tan(math.radians(30.0)) * math.cos(math.pi / 4))))
    assert turn.planar_turn_angle_deg(30.0, 0.0, "exact") == pytest.approx(30.0)
    assert turn.planar_turn_angle_deg(30.0, 90.0, "paper") == pytest.approx(0.0, abs=1e-12)
    mixed = turn.planar_turn_angle_deg(30.0, 45.0, np.array(["paper", "exact"]))
    assert mixed[0] == pytest.approx(21.2132, abs=1e-4) and mixed[1] == pytest.approx(22.2077, abs=1e-4)
    with pytest.raises(ValueError, match="paper"):
        turn.planar_turn_angle_deg(30.0, 45.0, "sideways")


def test_exact_projection_is_the_angle_of_the_projected_axis():
    """Rotate the tube axis by theta towards the tape direction (phi from horizontal) and project it."""
    for theta, phi in [(31.0, 45.0), (10.0, 20.0), (60.0, 70.0)]:
        t, p = math.radians(theta), math.radians(phi)
        axis = np.array([math.sin(t) * math.cos(p), math.cos(t), math.sin(t) * math.sin(p)])  # x, y, z
        on_table = math.degrees(math.atan2(axis[0], axis[1]))
        assert turn.planar_turn_angle_deg(theta, phi, "exact") == pytest.approx(on_table)


def test_reference_design_predicts_the_measured_turn(reference):
    r = predict_design(reference)
    assert r["fold_length_mm"] == pytest.approx(70 * math.sin(math.radians(15)) + 0.1)
    assert r["bend_angle_deg"] == pytest.approx(math.degrees(r["fold_length_mm"] * math.pi / 105.0))
    assert r["planar_turn_angle_deg"] == pytest.approx(r["bend_angle_deg"] * math.cos(math.pi / 4))
    assert 21.5 - 1.5 <= r["planar_turn_angle_deg"] <= 21.5 + 1.5
    assert r["planar_turn_angle_deg"] == pytest.approx(22.083, abs=1e-3)


@settings(max_examples=150, deadline=None)
@given(st.floats(1.0, 50.0), st.floats(30.0, 300.0), st.floats(0.0, 80.0), st.sampled_from(["paper", "exact"]),
       st.floats(1.0, 50.0))
def test_a_wider_tube_turns_less_and_a_bigger_fold_more(D, L, phi, proj, step):
    if D + step >= L / 2:
        return
    base = turn.planar_turn_angle_deg(turn.bend_angle_deg(D, L), phi, proj)
    assert turn.planar_turn_angle_deg(turn.bend_angle_deg(D, L + step), phi, proj) < base
    assert turn.planar_turn_angle_deg(turn.bend_angle_deg(D + step, L), phi, proj) > base


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 89.0), st.floats(0.0, 85.0), st.sampled_from(["paper", "exact"]))
def test_bend_projection_round_trip(theta, phi, proj):
    planar = turn.planar_turn_angle_deg(theta, phi, proj)
    assert turn.bend_for_planar_turn_deg(planar, phi, proj) == pytest.approx(theta, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.02, 0.98), st.sampled_from(["paper", "exact"]), st.sampled_from(["rotation_deg", "support_arm_length_mm"]))
def test_inverse_of_forward_is_identity(reference, frac, proj, solve_for):
    # the model's inverse, on the design layer alone (the loader's geometric rules refuse part of the reach)
    design = read_design(reference.source).with_values({"model.planar_projection": proj})
    reach = inverse.rotation_reach(design) if solve_for == "rotation_deg" else inverse.arm_length_reach(design)
    lo, hi = reach[solve_for if solve_for == "rotation_deg" else "support_arm_length_mm"]
    x = lo + frac * (hi - lo)
    forward = predict_design(design.with_values({f"wrinkle_inducer.{solve_for}": x}))
    back = inverse_design(design, forward["planar_turn_angle_deg"], solve_for)
    assert back["value"] == pytest.approx(x, rel=1e-9)
    assert back["fold_length_mm"] == pytest.approx(forward["fold_length_mm"], rel=1e-9)


def test_inverse_for_the_papers_turn(reference):
    r = inverse_design(reference, 21.5)
    D = turn.fold_for_bend_mm(21.5 / math.cos(math.pi / 4), 105.0)
    assert r["fold_length_mm"] == pytest.approx(D)
    assert r["value"] == pytest.approx(math.degrees(math.asin((D - 0.1) / 70.0)))


def test_inverse_out_of_reach_says_the_reach(reference):
    with pytest.raises(OutOfReachError, match=r"reaches \(0\.12, 63\.64\] deg.*largest fold the tube takes"):
        inverse_design(reference, 70.0)
    unchecked = read_design(reference.source)  # the model's reach, on the design layer alone
    small_servo = unchecked.with_values({"servo.travel_deg": 40.0, "compensation_arm.rotation_deg": 20.0})
    hi = 70 * math.sin(math.radians(20.0)) + 0.1  # half the travel from the rest angle
    hi_planar = math.degrees(hi * math.pi / 105) * math.cos(math.pi / 4)
    with pytest.raises(OutOfReachError, match=rf"{hi_planar:.2f}\] deg.*servo's travel"):
        inverse_design(small_servo, 30.0)
    with pytest.raises(OutOfReachError, match="arm tip reaching the nip line"):
        inverse_design(unchecked.with_values({"wrinkle_inducer.pivot_y_mm": -80.0}), 30.0, "support_arm_length_mm")


def test_inverse_with_a_calibration_divides_by_the_factor(reference):
    class Cal:
        factor = 0.9
    r = inverse_design(reference, 0.9 * 20.0, calibration=Cal())
    assert r["fold_length_mm"] == pytest.approx(turn.fold_for_bend_mm(20.0 / math.cos(math.pi / 4), 105.0))


def test_exact_projection_of_the_reference(reference):
    r = predict_design(reference.with_values({"model.planar_projection": "exact"}))
    theta = math.radians(r["bend_angle_deg"])
    assert r["planar_turn_angle_deg"] == pytest.approx(math.degrees(math.atan(math.tan(theta) * math.cos(math.pi / 4))))
    assert r["planar_turn_angle_deg"] == pytest.approx(23.207, abs=1e-3)
