"""Inverse design: the support-arm rotation (or arm length) that gives a wanted turn on the table.

The forward chain (:mod:`vinedesign.model.fold`, :mod:`vinedesign.model.turn`) is monotonic in
the rotation on ``rest + rotation`` in (0, 90] deg and in the arm length, so it inverts in
closed form:

    nominal  = wanted / factor                       (calibration factor, 1 without one)
    theta    = nominal / cos(phi)   or   atan(tan(nominal) / cos(phi))        (projection)
    D        = theta L / pi                                                    (paper, Eq. 1)
    rotation = asin((D - w - pivot_z) / L_arm) - rest                          (fold model)
    L_arm    = (D - w - pivot_z) / sin(rest + rotation)

The vectorised functions return NaN outside the mechanism's reach; :func:`inverse_design`
raises :class:`OutOfReachError` with the reach and what limits it.
"""

from __future__ import annotations

import numpy as np

from vinedesign.errors import InputError
from vinedesign.model.fold import fold_length_mm, max_fold_length_mm
from vinedesign.model.turn import bend_angle_deg, bend_for_planar_turn_deg, fold_for_bend_mm, planar_turn_angle_deg

#: Longest support arm the schema allows (``wrinkle_inducer.support_arm_length_mm``), mm.
MAX_SUPPORT_ARM_LENGTH_MM = 500.0


class OutOfReachError(InputError):
    """The wanted turn is beyond what the mechanism can make; says the reach and its limit."""


def _a(x):
    return np.asarray(x, dtype=float)


def fold_for_planar_turn_mm(planar_turn_angle_deg_, flat_width_mm, tape_angle_deg, projection="paper", factor=1.0):
    """Fold length D (mm) whose turn on the table, times ``factor``, is the wanted angle (deg)."""
    nominal = _a(planar_turn_angle_deg_) / _a(factor)
    return fold_for_bend_mm(bend_for_planar_turn_deg(nominal, tape_angle_deg, projection), flat_width_mm)


def rotation_for_fold_deg(fold_length_mm_, support_arm_length_mm, pivot_z_mm, rest_angle_deg, wall_thickness_mm):
    """Support-arm rotation (deg) giving fold D: ``asin((D - w - pivot_z) / L_arm) - rest``; NaN if out of reach.

    Out of reach: the arm would have to tip down (``rest + rotation <= 0``), pass the vertical,
    or rotate by nothing or backwards.
    """
    s = (_a(fold_length_mm_) - _a(wall_thickness_mm) - _a(pivot_z_mm)) / _a(support_arm_length_mm)
    with np.errstate(invalid="ignore"):
        total = np.degrees(np.arcsin(s))
    rot = total - _a(rest_angle_deg)
    return np.where((s > 0.0) & (s <= 1.0) & (rot > 0.0), rot, np.nan)


def arm_length_for_fold_mm(fold_length_mm_, pivot_z_mm, rest_angle_deg, rotation_deg, wall_thickness_mm):
    """Support-arm length (mm) giving fold D: ``(D - w - pivot_z) / sin(rest + rotation)``; NaN if none does."""
    rise = _a(fold_length_mm_) - _a(wall_thickness_mm) - _a(pivot_z_mm)
    sin_total = np.sin(np.radians(_a(rest_angle_deg) + _a(rotation_deg)))
    with np.errstate(divide="ignore", invalid="ignore"):
        length = rise / sin_total
    return np.where((rise > 0.0) & (sin_total > 0.0), length, np.nan)


def _planar(D, d):
    return planar_turn_angle_deg(bend_angle_deg(D, d["L"]), d["phi"], d["projection"])


def _design_terms(design):
    wi = design.wrinkle_inducer
    return {
        "L": design.tube.flat_width_mm, "w": design.tube.wall_thickness_mm, "phi": design.tape.angle_deg,
        "projection": design.model.planar_projection, "arm": wi.support_arm_length_mm,
        "py": wi.pivot_y_mm, "pz": wi.pivot_z_mm, "rest": wi.rest_angle_deg, "rot": wi.rotation_deg,
        "travel": design.servo.travel_deg,
    }


def rotation_reach(design) -> dict:
    """Range of folds and planar turns reachable by changing only ``wrinkle_inducer.rotation_deg``.

    Returns ``fold_mm`` and ``planar_turn_deg`` as (low, high) pairs (low exclusive: it is the
    limit as the rotation goes to 0, or as the arm just tips up), ``rotation_deg`` (0, high], and
    ``limit``, the words for what sets the high end: the servo travel, the arm reaching the
    vertical, or the largest fold the tube takes.
    """
    d = _design_terms(design)
    total_lo = max(d["rest"], 0.0)
    D_lo = max(float(fold_length_mm(d["arm"], d["pz"], total_lo, 0.0, d["w"])), 0.0)
    # the servo's middle of travel is the arms' rest (controller/config.py), so half the travel is left
    half = d["travel"] / 2.0 - d["rest"]
    candidates = [(half, f"the servo's travel (half of servo.travel_deg = {d['travel']:g} deg, from the rest angle)"),
                  (90.0 - d["rest"], "the support arm reaching the vertical (rest_angle_deg + rotation_deg = 90 deg)")]
    rot_tube = float(rotation_for_fold_deg(max_fold_length_mm(d["L"]), d["arm"], d["pz"], d["rest"], d["w"]))
    if np.isfinite(rot_tube):
        candidates.append((rot_tube, f"the largest fold the tube takes (D < L/2 = {d['L'] / 2:g} mm)"))
    rot_hi, limit = min(candidates, key=lambda c: c[0])
    D_hi = float(fold_length_mm(d["arm"], d["pz"], d["rest"], rot_hi, d["w"]))
    return {"fold_mm": (D_lo, D_hi), "rotation_deg": (0.0, rot_hi),
            "planar_turn_deg": (float(_planar(D_lo, d)), float(_planar(D_hi, d))), "limit": limit}


def arm_length_reach(design) -> dict:
    """Range of folds and planar turns reachable by changing only ``wrinkle_inducer.support_arm_length_mm``.

    The high end is set by the schema's longest arm, the arm tip reaching the nip line
    (``pivot_y + L_arm cos`` of the stroke angle closest to 0 must stay < 0) or the largest fold
    the tube takes. The low end (exclusive) is the arm of length 0.
    """
    d = _design_terms(design)
    total = d["rest"] + d["rot"]
    closest = min(max(0.0, d["rest"]), total)
    candidates = [(MAX_SUPPORT_ARM_LENGTH_MM, f"the longest support arm the design allows ({MAX_SUPPORT_ARM_LENGTH_MM:g} mm)"),
                  (-d["py"] / np.cos(np.radians(closest)),
                   f"the arm tip reaching the nip line (pivot_y_mm = {d['py']:g} mm)")]
    arm_tube = float(arm_length_for_fold_mm(max_fold_length_mm(d["L"]), d["pz"], d["rest"], d["rot"], d["w"]))
    if np.isfinite(arm_tube):
        candidates.append((arm_tube, f"the largest fold the tube takes (D < L/2 = {d['L'] / 2:g} mm)"))
    arm_hi, limit = min(candidates, key=lambda c: c[0])
    D_lo = max(float(fold_length_mm(0.0, d["pz"], d["rest"], d["rot"], d["w"])), 0.0)
    D_hi = float(fold_length_mm(arm_hi, d["pz"], d["rest"], d["rot"], d["w"]))
    return {"fold_mm": (D_lo, D_hi), "support_arm_length_mm": (0.0, float(arm_hi)),
            "planar_turn_deg": (float(_planar(D_lo, d)), float(_planar(D_hi, d))), "limit": limit}


def inverse_design(design, planar_turn_angle_deg_: float, solve_for: str = "rotation_deg", calibration=None) -> dict:
    """The rotation (``solve_for="rotation_deg"``) or arm length (``"support_arm_length_mm"``) for a wanted turn.

    ``planar_turn_angle_deg_`` is the wanted mean turn on the table (deg); with a calibration
    the geometry must give ``wanted / factor``. Every other value comes from ``design``.
    Returns ``{"key": "wrinkle_inducer.<solve_for>", "value", "fold_length_mm",
    "bend_angle_deg", "planar_turn_angle_deg", "reach"}``; raises :class:`OutOfReachError`
    (with the reach, in the same calibrated degrees) when no value in range gives the turn.
    """
    if solve_for not in ("rotation_deg", "support_arm_length_mm"):
        raise InputError(f"solve_for = {solve_for!r}: valid: 'rotation_deg' or 'support_arm_length_mm'")
    d = _design_terms(design)
    factor = 1.0 if calibration is None else calibration.factor
    reach = rotation_reach(design) if solve_for == "rotation_deg" else arm_length_reach(design)
    lo, hi = (factor * x for x in reach["planar_turn_deg"])
    wanted = float(planar_turn_angle_deg_)
    D = float(fold_for_planar_turn_mm(wanted, d["L"], d["phi"], d["projection"], factor))
    D_lo, D_hi = reach["fold_mm"]
    key = f"wrinkle_inducer.{solve_for}"
    if not (np.isfinite(D) and D_lo < D <= D_hi * (1.0 + 1e-12)):
        raise OutOfReachError(
            f"a planar turn of {wanted:g} deg is out of reach by changing {key}: the mechanism reaches "
            f"({lo:.2f}, {hi:.2f}] deg{' (calibrated)' if calibration is not None else ''}, limited by {reach['limit']}; "
            "valid: a turn inside that range, or change another key")
    if solve_for == "rotation_deg":
        value = float(rotation_for_fold_deg(D, d["arm"], d["pz"], d["rest"], d["w"]))
    else:
        value = float(arm_length_for_fold_mm(D, d["pz"], d["rest"], d["rot"], d["w"]))
    theta = float(bend_angle_deg(D, d["L"]))
    return {"key": key, "value": value, "fold_length_mm": D, "bend_angle_deg": theta,
            "planar_turn_angle_deg": wanted, "reach": {**reach, "planar_turn_deg": (lo, hi)}}
