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


def _u(deg):
    r = np.radians(deg)
    return np.cos(r), np.sin(r)


def crank_tips(support_pivot, bonding_pivot, c_s, c_b, delta_deg, eps_deg):
    """Tips (A, B) of the support and bonding cranks for the given shaft rotations.

    Pivots are (y, z) pairs; every argument may be a number or an array (broadcast together);
    A and B are returned as arrays whose first axis is (y, z)."""
    uy, uz = _u(-90.0 + np.asarray(delta_deg, float))
    vy, vz = _u(90.0 - np.asarray(eps_deg, float))
    a = np.array(np.broadcast_arrays(support_pivot[0] + c_s * uy, support_pivot[1] + c_s * uz))
    b = np.array(np.broadcast_arrays(bonding_pivot[0] + c_b * vy, bonding_pivot[1] + c_b * vz))
    return a, b


def coupler_length_mm(support_pivot, bonding_pivot, c_s, c_b):
    """Length of the coupler link (mm): the distance between the crank tips in standby. Broadcasts."""
    a, b = crank_tips(support_pivot, bonding_pivot, c_s, c_b, 0.0, 0.0)
    return np.hypot(b[0] - a[0], b[1] - a[1])


def bonding_rotation_deg_arrays(delta_deg, support_pivot, bonding_pivot, c_s, c_b):
    """:func:`bonding_rotation_deg` on arrays: NaN where the coupler cannot reach (the linkage locks)."""
    pby, pbz = (np.asarray(x, float) for x in bonding_pivot)
    ell = coupler_length_mm(support_pivot, bonding_pivot, c_s, c_b)
    a, _ = crank_tips(support_pivot, bonding_pivot, c_s, c_b, delta_deg, 0.0)
    dy, dz = a[0] - pby, a[1] - pbz
    d = np.hypot(dy, dz)
    c_b = np.asarray(c_b, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = (d <= c_b + ell) & (d >= np.abs(c_b - ell)) & (d > 0.0)
        # circle-circle intersection: circle (pb, c_b) and circle (a, ell)
        along = (c_b**2 - ell**2 + d**2) / (2 * d)
        h = np.sqrt(np.maximum(c_b**2 - along**2, 0.0))
        ey, ez = dy / d, dz / d
        my, mz = pby + along * ey, pbz + along * ez
        guess = np.asarray(delta_deg, float) * np.asarray(c_s, float) / c_b
        best = None
        for sgn in (1.0, -1.0):
            cy, cz = my - sgn * h * ez, mz + sgn * h * ey
            theta = np.degrees(np.arctan2(cz - pbz, cy - pby))
            eps = (90.0 - theta + 180.0) % 360.0 - 180.0
            # the standby branch: the crank stays on the upper side, nearest its small-angle guess
            best = eps if best is None else np.where(np.abs(eps - guess) < np.abs(best - guess), eps, best)
    return np.where(ok, best, np.nan)


def bonding_rotation_deg(delta_deg: float, support_pivot, bonding_pivot, c_s: float, c_b: float) -> float:
    """Bonding-shaft rotation ``eps`` (clockwise, deg) for a support-shaft rotation ``delta`` (deg).

    Raises ValueError when the coupler cannot reach (the linkage locks).
    """
    eps = float(bonding_rotation_deg_arrays(delta_deg, support_pivot, bonding_pivot, c_s, c_b))
    if not math.isfinite(eps):
        raise ValueError("the coupler link cannot reach: the linkage locks")
    return eps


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
    from scipy.optimize import brentq  # deferred: scipy.optimize costs ~0.5 s at start-up, and only the solve needs it

    return float(brentq(err, lo, hi, xtol=1e-10))
