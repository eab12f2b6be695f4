"""Kinematics of the wrinkle-inducer linkage: one servo, support arms and bonding arm turning in
opposite senses.

The paper: "The support arms and bonding arms are synchronized but move in opposite directions
and can be driven by one servo." vinedesign's mechanism (its own choice; the paper shows no
drawing): the servo turns the support-arm shaft; a crank of length ``c_s``
(``bonding_arm.support_crank_mm``) on that shaft points down in standby, a crank of length
``c_b`` on the bonding-arm shaft points up, and a coupler link joins their tips. When the
support shaft turns counter-clockwise (seen from +x; the support-arm tips rise), the coupler
pushes the bonding crank's tip the same way, so the bonding shaft turns clockwise: the bonding
arm, which points upstream from its pivot, lifts its pad into the fold.

Angles are in the (y, z) plane, counter-clockwise from +y, in degrees.

* support crank: ``theta_s = -90 + delta`` (``delta``: support-shaft rotation from standby);
* bonding crank: ``theta_b = 90 - eps`` (``eps``: bonding-shaft rotation, clockwise);
* tips ``A = P_s + c_s u(theta_s)``, ``B = P_b + c_b u(theta_b)``; the coupler keeps
  ``|B - A| = l``, its standby length. ``B`` is the intersection of the circle about ``P_b``
  (radius ``c_b``) with the circle about ``A`` (radius ``l``) on the branch of the standby pose.

For small angles the tips move by ``c_s delta`` and ``c_b eps`` along y, so
``eps ~= (c_s / c_b) delta``: the design sets the two crank lengths
(``bonding_arm.support_crank_mm``, ``bonding_arm.bonding_crank_mm``) and the bonding arm's stroke
follows from the support arms' ``wrinkle_inducer.rotation_deg``. :func:`solve_bonding_crank_mm`
gives the bonding crank for a wanted bonding stroke (Brent's method), for inverse design.

Pure math, no mesh kernel.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq


def _u(deg: float) -> np.ndarray:
    r = math.radians(deg)
    return np.array([math.cos(r), math.sin(r)])


def crank_tips(support_pivot, bonding_pivot, c_s: float, c_b: float, delta_deg: float, eps_deg: float):
    """Tips (A, B) of the support and bonding cranks for the given shaft rotations."""
    a = np.asarray(support_pivot, float) + c_s * _u(-90.0 + delta_deg)
    b = np.asarray(bonding_pivot, float) + c_b * _u(90.0 - eps_deg)
    return a, b


def coupler_length_mm(support_pivot, bonding_pivot, c_s: float, c_b: float) -> float:
    a, b = crank_tips(support_pivot, bonding_pivot, c_s, c_b, 0.0, 0.0)
    return float(np.linalg.norm(b - a))


def bonding_rotation_deg(delta_deg: float, support_pivot, bonding_pivot, c_s: float, c_b: float) -> float:
    """Bonding-shaft rotation ``eps`` (clockwise, deg) for a support-shaft rotation ``delta`` (deg).

    Raises ValueError when the coupler cannot reach (the linkage locks).
    """
    pb = np.asarray(bonding_pivot, float)
    ell = coupler_length_mm(support_pivot, bonding_pivot, c_s, c_b)
    a, _ = crank_tips(support_pivot, bonding_pivot, c_s, c_b, delta_deg, 0.0)
    d = float(np.linalg.norm(a - pb))
    if d > c_b + ell or d < abs(c_b - ell) or d == 0.0:
        raise ValueError("the coupler link cannot reach: the linkage locks")
    # circle-circle intersection: circle (pb, c_b) and circle (a, ell)
    along = (c_b**2 - ell**2 + d**2) / (2 * d)
    h = math.sqrt(max(c_b**2 - along**2, 0.0))
    e = (a - pb) / d
    mid = pb + along * e
    perp = np.array([-e[1], e[0]])
    best = None
    for cand in (mid + h * perp, mid - h * perp):
        theta = math.degrees(math.atan2(cand[1] - pb[1], cand[0] - pb[0]))
        eps = 90.0 - theta
        eps = (eps + 180.0) % 360.0 - 180.0
        # the standby branch: the crank stays on the upper side, nearest its standby angle
        if best is None or abs(eps - delta_deg * c_s / c_b) < abs(best - delta_deg * c_s / c_b):
            best = eps
    return float(best)


def solve_bonding_crank_mm(support_pivot, bonding_pivot, c_s: float, support_rotation_deg: float,
                           bonding_rotation_target_deg: float) -> float:
    """The bonding crank length ``c_b`` that turns the bonding arm by the target at full stroke.

    Crank lengths from 0.2 to 5 times ``c_s`` are scanned (the coupler locks for some); the root
    nearest the small-angle guess ``c_s x support / bonding`` is polished with Brent's method.
    Raises ValueError when none does it.
    """
    def err(c_b: float) -> float:
        return bonding_rotation_deg(support_rotation_deg, support_pivot, bonding_pivot, c_s, c_b) - \
            bonding_rotation_target_deg

    guess = c_s * support_rotation_deg / bonding_rotation_target_deg
    # scan crank lengths (the coupler locks for some), then bracket the sign change nearest the guess
    grid = np.geomspace(0.2 * c_s, 5.0 * c_s, 97)
    values = []
    for c_b in grid:
        try:
            values.append((c_b, err(c_b)))
        except ValueError:
            values.append((c_b, None))
    brackets = [(a, b) for (a, fa), (b, fb) in zip(values, values[1:])
                if fa is not None and fb is not None and fa * fb <= 0]
    if not brackets:
        raise ValueError(f"no bonding crank between {grid[0]:.3g} and {grid[-1]:.3g} mm turns the bonding arm "
                         f"{bonding_rotation_target_deg:g} deg")
    lo, hi = min(brackets, key=lambda ab: abs(math.log(ab[0] / guess)))
    return float(brentq(err, lo, hi, xtol=1e-10))
