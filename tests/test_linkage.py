"""Kinematics of the crank-and-coupler linkage (vinedesign.model.linkage)."""

import math

import numpy as np
import pytest

from vinedesign.model import linkage

SUPPORT, BONDING = (-100.0, 0.0), (-24.0, -10.0)


def test_standby_is_the_zero_of_both_shafts():
    assert linkage.bonding_rotation_deg(0.0, SUPPORT, BONDING, 10.0, 10.0) == pytest.approx(0.0, abs=1e-12)


def test_coupler_length_is_kept_through_the_stroke():
    ell = linkage.coupler_length_mm(SUPPORT, BONDING, 10.0, 8.0)
    for delta in np.linspace(0, 30, 13):
        eps = linkage.bonding_rotation_deg(delta, SUPPORT, BONDING, 10.0, 8.0)
        a, b = linkage.crank_tips(SUPPORT, BONDING, 10.0, 8.0, delta, eps)
        assert math.dist(a, b) == pytest.approx(ell, abs=1e-9)


def test_small_angles_follow_the_crank_ratio_and_turn_the_other_way():
    for c_s, c_b in ((10.0, 10.0), (10.0, 5.0), (6.0, 12.0)):
        eps = linkage.bonding_rotation_deg(0.01, SUPPORT, BONDING, c_s, c_b)
        # clockwise bonding rotation (positive eps) for a counter-clockwise support rotation
        assert eps == pytest.approx(0.01 * c_s / c_b, rel=2e-2)


def test_solving_the_crank_inverts_the_stroke():
    for target in (8.0, 15.0, 25.0):
        c_b = linkage.solve_bonding_crank_mm(SUPPORT, BONDING, 10.0, 15.0, target)
        assert linkage.bonding_rotation_deg(15.0, SUPPORT, BONDING, 10.0, c_b) == pytest.approx(target, abs=1e-8)


def test_a_coupler_that_cannot_reach_is_refused():
    with pytest.raises(ValueError, match="locks"):
        linkage.bonding_rotation_deg(120.0, SUPPORT, BONDING, 30.0, 2.0)
    with pytest.raises(ValueError, match="no bonding crank"):
        linkage.solve_bonding_crank_mm(SUPPORT, BONDING, 10.0, 15.0, 170.0)
