"""Fold length from the support-arm geometry: exact values, monotonicity, agreement with the arm geometry."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinedesign.model import fold


def posed_arm_corners(length_mm, thickness_mm, width_mm, pivot_y_mm, pivot_z_mm, angle_deg):
    """The eight corners of a support-arm bar, built at rest and rotated as a rigid body.

    Independent of the model's sin/cos formula: the bar is built flat (top face in z = 0, from
    the pivot axis at the origin to +y, thickness below), rotated about x by a rotation matrix
    and translated to the pivot, as the end-device mesh will be posed.
    """
    x = np.array([-width_mm / 2, width_mm / 2])
    y = np.array([0.0, length_mm])
    z = np.array([-thickness_mm, 0.0])
    corners = np.array([[a, b, c] for a in x for b in y for c in z])
    t = math.radians(angle_deg)
    rot = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return corners @ rot.T + np.array([0.0, pivot_y_mm, pivot_z_mm])


def measured_tip_lift(corners, length_mm, pivot_y_mm, angle_deg):
    """z of the top-face tip corner, picked from the posed corners (the corner farthest along the arm, on top)."""
    axis = np.array([0.0, math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))])
    along = (corners - np.array([0.0, pivot_y_mm, 0.0])) @ axis
    tip = corners[np.isclose(along, along.max())]
    return tip[:, 2].max()


def test_reference_fold_is_the_papers_18_mm():
    lift = fold.support_arm_tip_lift_mm(70.0, 0.0, 0.0, 15.0)
    assert lift == pytest.approx(70.0 * math.sin(math.radians(15.0)), abs=1e-12)
    assert lift == pytest.approx(18.1173, abs=1e-4)
    assert fold.fold_length_mm(70.0, 0.0, 0.0, 15.0, 0.1) == pytest.approx(18.2173, abs=1e-4)


def test_exact_values_with_pivot_height_and_rest_angle():
    # pivot 5 mm up, arm 50 mm at 10 + 20 = 30 deg: 5 + 50 x 0.5 = 30 mm lift, + 0.2 mm wall
    assert fold.support_arm_tip_lift_mm(50.0, 5.0, 10.0, 20.0) == pytest.approx(30.0)
    assert fold.fold_length_mm(50.0, 5.0, 10.0, 20.0, 0.2) == pytest.approx(30.2)
    assert fold.support_arm_tip_lift_mm(50.0, 5.0, 10.0, 20.0, induced=False) == pytest.approx(
        5.0 + 50.0 * math.sin(math.radians(10.0)))
    assert fold.support_arm_tip_y_mm(50.0, -80.0, 10.0, 20.0) == pytest.approx(-80.0 + 50.0 * math.cos(math.radians(30)))


def test_max_tip_y_is_at_the_stroke_angle_nearest_zero():
    assert fold.support_arm_max_tip_y_mm(70.0, -80.0, -10.0, 25.0) == pytest.approx(-10.0)  # passes 0 deg
    assert fold.support_arm_max_tip_y_mm(70.0, -80.0, 5.0, 25.0) == pytest.approx(-80 + 70 * math.cos(math.radians(5)))
    assert fold.support_arm_max_tip_y_mm(70.0, -80.0, -30.0, 10.0) == pytest.approx(-80 + 70 * math.cos(math.radians(20)))


def test_support_arms_sit_at_the_tapes():
    assert fold.support_arm_x_mm(105.0, 45.0) == pytest.approx(105.0 / 4)
    assert fold.support_arm_x_mm(105.0, 0.0) == pytest.approx(105.0 / 2)   # tape at the flat edge
    assert fold.support_arm_x_mm(105.0, 90.0) == pytest.approx(0.0)        # tape on top: centre line
    # arc r phi from the edge, r = L / pi
    assert fold.support_arm_x_mm(120.0, 30.0) == pytest.approx(60.0 - (120.0 / math.pi) * math.radians(30.0))


arm_lengths = st.floats(5.0, 200.0)
rests = st.floats(-20.0, 30.0)
rotations = st.floats(1.0, 50.0)


@settings(max_examples=200, deadline=None)
@given(arm_lengths, st.floats(-20.0, 20.0), rests, rotations, st.floats(0.01, 1.0), st.floats(0.1, 10.0))
def test_more_rotation_or_a_longer_arm_gives_a_bigger_fold(arm, pz, rest, rot, w, step):
    base = fold.fold_length_mm(arm, pz, rest, rot, w)
    if rest + rot + step <= 90.0:
        assert fold.fold_length_mm(arm, pz, rest, rot + step, w) > base
    if rest + rot > 0.0:
        assert fold.fold_length_mm(arm + step, pz, rest, rot, w) > base


@settings(max_examples=300, deadline=None)
@given(st.floats(10.0, 500.0), st.floats(0.5, 50.0), st.floats(1.0, 50.0), st.floats(-300.0, -1.0),
       st.floats(-50.0, 50.0), st.floats(-45.0, 45.0), st.floats(0.1, 45.0))
def test_model_agrees_with_the_posed_arm_geometry(arm, thickness, width, py, pz, rest, rot):
    """The kinematic tip lift matches the top-face tip corner of the rigidly posed bar within 0.1 mm.

    Stands in for the posed end-device mesh until that issue lands (same corner, same convention).
    """
    angle = rest + rot
    corners = posed_arm_corners(arm, thickness, width, py, pz, angle)
    measured = measured_tip_lift(corners, arm, py, angle)
    assert abs(fold.support_arm_tip_lift_mm(arm, pz, rest, rot) - measured) < 0.1
    # and when tipped up, the top-face tip corner is the arm's highest point: thickness does not enter D
    if angle > 0.0:
        assert measured == pytest.approx(corners[:, 2].max(), abs=1e-9)


def test_vectorised_over_arrays():
    arm = np.linspace(40.0, 90.0, 6)
    rot = np.array([[10.0], [15.0], [20.0]])
    D = fold.fold_length_mm(arm, 0.0, 0.0, rot, 0.1)
    assert D.shape == (3, 6)
    assert D[1, 3] == pytest.approx(fold.fold_length_mm(arm[3], 0.0, 0.0, 15.0, 0.1))
    assert np.all(np.diff(D, axis=0) > 0) and np.all(np.diff(D, axis=1) > 0)
