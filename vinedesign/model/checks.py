"""The builder's physical checks: seal at the nip, roller motor torque, minimum wrinkle spacing.

Each check is pure numpy on floats or arrays and returns a dict of its numbers plus
``status``: an integer array of :data:`PASS`, :data:`WARN` or :data:`FAIL` (names in
:data:`STATUS_NAMES`) so a sweep of a million designs stays vectorised. :func:`status_name`
turns codes into words. Lengths in mm, forces in N, torques in N mm, pressures in kPa.

The thresholds between pass and warn are vinedesign's choices (the paper gives no numbers);
each is documented where it is used and in docs/model.md.
"""

from __future__ import annotations

import numpy as np

from vinedesign.model import nip
from vinedesign.model.turn import inflated_radius_mm

PASS, WARN, FAIL = 0, 1, 2
STATUS_NAMES = ("pass", "warn", "fail")

#: Warn when a taped wrinkle uses more than this share of the rubber's allowed compression.
SEAL_WARN_SHARE = 0.8
#: Warn when the motor's torque is less than this multiple of the modelled need: the margin
#: covers what the model leaves out (rubber rolling resistance, source-roll drag, gear friction).
TORQUE_WARN_MARGIN = 2.0


def _a(x):
    return np.asarray(x, dtype=float)


def status_name(code):
    """``"pass"``, ``"warn"`` or ``"fail"`` for a status code (a str for a scalar, else an array of str)."""
    names = np.asarray(STATUS_NAMES)[np.asarray(code, dtype=int)]
    return str(names) if names.ndim == 0 else names


def _grade(fail, warn):
    return np.where(fail, FAIL, np.where(warn, WARN, PASS)).astype(np.int8)


def seal_check(wall_thickness_mm, tape_thickness_mm, core_diameter_mm, rubber_thickness_mm,
               centre_distance_mm, rubber_allowed_compression_pct, clearance_mm):
    """Seal at the nip: flat tube must compress the rubber, a taped wrinkle must not over-compress it.

    Stacks from :mod:`vinedesign.model.nip`: flat tube ``2 w``, taped wrinkle ``6 w + 3 t``.

    * fail: the flat tube leaves the sleeves uncompressed (air leaks; the paper's leakage
      problem), or a taped wrinkle compresses each sleeve beyond
      ``rubber_allowed_compression_pct``;
    * warn: the wrinkle uses more than ``SEAL_WARN_SHARE`` (80 %) of the allowed compression,
      or the total preload on flat tube is less than ``2 x clearance_mm`` (each roller shaft can
      sit one fit clearance off in its printed bore, so printing tolerance alone could open the
      nip);
    * pass otherwise.
    """
    flat = nip.flat_stack_mm(wall_thickness_mm)
    wrinkle = nip.wrinkle_stack_mm(wall_thickness_mm, tape_thickness_mm)
    c_flat = nip.rubber_compression_mm(flat, core_diameter_mm, rubber_thickness_mm, centre_distance_mm)
    c_wrinkle = nip.rubber_compression_mm(wrinkle, core_diameter_mm, rubber_thickness_mm, centre_distance_mm)
    T2 = 2.0 * _a(rubber_thickness_mm)
    pct_flat = 100.0 * c_flat / T2
    pct_wrinkle = 100.0 * c_wrinkle / T2
    allowed = _a(rubber_allowed_compression_pct)
    fail = (c_flat <= 0.0) | (pct_wrinkle > allowed)
    warn = (pct_wrinkle > SEAL_WARN_SHARE * allowed) | (c_flat < 2.0 * _a(clearance_mm))
    return {
        "status": _grade(fail, warn),
        "flat_stack_mm": flat,
        "wrinkle_stack_mm": wrinkle,
        "flat_compression_mm": c_flat,
        "wrinkle_compression_mm": c_wrinkle,
        "flat_compression_pct": pct_flat,
        "wrinkle_compression_pct": pct_wrinkle,
        "allowed_compression_pct": allowed + 0.0 * pct_flat,
    }


def tip_force_n(pressure_kpa, flat_width_mm):
    """Force of the inflation pressure on the nip (N): ``p x pi r^2 = p L^2 / pi``.

    The inflated tube ends at the nip, so the pressure acts on the tube's whole cross-section
    there and pulls the walls through the rollers (1 kPa = 1e-3 N/mm^2).
    """
    L = _a(flat_width_mm)
    return _a(pressure_kpa) * 1e-3 * L * L / np.pi


def rolling_radius_mm(centre_distance_mm, wall_thickness_mm):
    """Radius at which the rollers grip the tube walls (mm): ``(C - 2 w) / 2``, the compressed surface."""
    return (_a(centre_distance_mm) - nip.flat_stack_mm(wall_thickness_mm)) / 2.0


def torque_check(pressure_kpa, flat_width_mm, wall_thickness_mm, centre_distance_mm,
                 stall_torque_n_mm, no_load_speed_rpm, growth_speed_mm_per_s):
    """Roller motor torque: hold the nip against the pressure, and let the tube grow under control.

    The side gears are 1:1 and the motor (through its own gearbox; its stall torque and
    no-load speed are given at the gearbox output) drives one roller directly, so the torque
    at the motor output is the torque on the roller pair:

    * hold: ``T_hold = F R`` with ``F`` = :func:`tip_force_n` and ``R`` = :func:`rolling_radius_mm`,
      at standstill (the rollers stop while a wrinkle is made), against the stall torque;
    * grow: the rollers turn at ``n = 60 v / (2 pi R)`` rpm while still holding ``F``; the
      motor's torque at that speed, from its linear torque-speed line
      ``T_stall (1 - n / n_0)``, must cover ``T_hold``.

    fail: either need exceeds what the motor gives, or ``n >= n_0``; warn: a margin below
    ``TORQUE_WARN_MARGIN`` (2); pass otherwise.
    """
    F = tip_force_n(pressure_kpa, flat_width_mm)
    R = rolling_radius_mm(centre_distance_mm, wall_thickness_mm)
    hold = F * R
    rpm = 60.0 * _a(growth_speed_mm_per_s) / (2.0 * np.pi * R)
    stall = _a(stall_torque_n_mm)
    n0 = _a(no_load_speed_rpm)
    at_speed = stall * np.clip(1.0 - rpm / n0, 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = np.minimum(stall, at_speed) / hold
    fail = (hold > stall) | (hold > at_speed) | (rpm >= n0)
    warn = margin < TORQUE_WARN_MARGIN
    return {
        "status": _grade(fail, warn),
        "tip_force_n": F,
        "rolling_radius_mm": R,
        "hold_torque_n_mm": hold,
        "stall_torque_n_mm": stall + 0.0 * hold,
        "roller_speed_rpm": rpm,
        "no_load_speed_rpm": n0 + 0.0 * hold,
        "torque_at_speed_n_mm": at_speed,
        "margin": margin,
    }


def spacing_check(min_wrinkle_spacing_mm_, lifted_span_mm, max_tip_y_mm, flat_width_mm):
    """Minimum wrinkle spacing (the wrinkle cycle's advance, :mod:`vinedesign.model.cycle`) against
    the tube's diameter.

    * fail: the support-arm tip reaches the nip line at some point of its stroke
      (``max_tip_y_mm >= 0``: the lifted span would include material already in the nip);
    * warn: the minimum spacing is shorter than the inflated diameter ``2 r = 2 L / pi``: at that
      spacing consecutive bends overlap (each kink shortens its side over about one diameter),
      so the independent-wrinkle turn model is optimistic there; plan wider spacing;
    * pass otherwise.
    """
    spacing = _a(min_wrinkle_spacing_mm_)
    tip_y = _a(max_tip_y_mm)
    diameter = 2.0 * inflated_radius_mm(flat_width_mm)
    fail = (tip_y >= 0.0) | ~np.isfinite(spacing)
    warn = spacing < diameter
    return {
        "status": _grade(fail, warn),
        "min_wrinkle_spacing_mm": spacing + 0.0 * tip_y,
        "lifted_span_mm": _a(lifted_span_mm) + 0.0 * spacing,
        "max_tip_y_mm": tip_y + 0.0 * spacing,
        "tube_diameter_mm": diameter + 0.0 * spacing,
    }


def roller_clearance_check(support_arm_length_mm, pivot_y_mm, pivot_z_mm, rest_angle_deg, rotation_deg,
                           core_diameter_mm, rubber_thickness_mm, centre_distance_mm, wall_thickness_mm,
                           clearance_mm):
    """Clearance between the support-arm tip (carrying the tube) and the rollers over the whole stroke (mm).

    Not one of the issue's three checks, but the same geometry: the top-face tip corner moves on
    a circle of radius ``L_arm`` about the pivot, and the rollers' rubber surfaces are circles of
    radius ``R = d_core / 2 + T`` about axes at ``y = 0``, ``z = +/- C / 2``. The squared distance
    from a roller axis to the tip, ``|P - O|^2 + L_arm^2 - 2 L_arm |P - O| cos(a - b)``, grows with
    ``|a - b|``, so the closest stroke angle is the direction ``b`` from the pivot to the axis,
    clipped to ``[rest, rest + rotation]``. The tube lies over the tip (two walls, ``2 w``).

    fail: the tip (with the tube on it) enters a roller; warn: less than ``clearance_mm`` gap;
    pass otherwise. Only the tip is checked, not the whole bar.
    """
    arm, py, pz = _a(support_arm_length_mm), _a(pivot_y_mm), _a(pivot_z_mm)
    rest = _a(rest_angle_deg)
    radius = _a(core_diameter_mm) / 2.0 + _a(rubber_thickness_mm)
    gaps = []
    for axis_z in (_a(centre_distance_mm) / 2.0, -_a(centre_distance_mm) / 2.0):
        dy, dz = 0.0 - py, axis_z - pz
        b = np.degrees(np.arctan2(dz, dy))
        a = np.radians(np.clip(b, rest, rest + _a(rotation_deg)))
        ty, tz = py + arm * np.cos(a), pz + arm * np.sin(a)
        gaps.append(np.hypot(ty, tz - axis_z) - radius - nip.flat_stack_mm(wall_thickness_mm))
    gap = np.minimum(gaps[0], gaps[1])
    return {
        "status": _grade(gap < 0.0, gap < _a(clearance_mm)),
        "min_gap_mm": gap,
        "upper_roller_gap_mm": gaps[0],
        "lower_roller_gap_mm": gaps[1],
        "roller_radius_mm": radius + 0.0 * gap,
    }
