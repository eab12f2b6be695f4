"""The model's numbers of a design, vectorised: fold, bend, planar turn, wrinkle cycle and checks.

:func:`model_arrays` is the one derivation of every model quantity (arrays of designs keyed by
``"section.key"``); :func:`vinedesign.device.derive` calls it on one design's scalars, the
sweep on whole grids through :func:`predict_arrays`. Pure numpy: nothing here imports the
mesh kernel. Equations and sources: docs/model.md and the modules of :mod:`vinedesign.model`.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from vinedesign.errors import InputError
from vinedesign.model import checks as _checks
from vinedesign.model import cycle as _cycle
from vinedesign.model.fold import (
    fold_length_mm,
    max_fold_length_mm,
    support_arm_max_tip_y_mm,
    support_arm_tip_lift_mm,
    support_arm_x_mm,
)
from vinedesign.model.turn import bend_angle_deg, inflated_radius_mm, planar_turn_angle_deg
from vinedesign.model.turns import UNCALIBRATED_SPREAD_DEG

#: Every design value the prediction reads, as ``"section.key"``.
PREDICTION_KEYS = (
    "tube.flat_width_mm",
    "tube.wall_thickness_mm",
    "tube.pressure_kpa",
    "tape.thickness_mm",
    "tape.angle_deg",
    "rollers.core_diameter_mm",
    "rollers.rubber_thickness_mm",
    "rollers.rubber_allowed_compression_pct",
    "rollers.centre_distance_mm",
    "wrinkle_inducer.support_arm_length_mm",
    "wrinkle_inducer.pivot_y_mm",
    "wrinkle_inducer.pivot_z_mm",
    "wrinkle_inducer.rest_angle_deg",
    "wrinkle_inducer.rotation_deg",
    "bonding_arm.length_mm",
    "bonding_arm.pivot_y_mm",
    "bonding_arm.pivot_z_mm",
    "roller_motor.stall_torque_n_mm",
    "roller_motor.no_load_speed_rpm",
    "operation.growth_speed_mm_per_s",
    "print_fit.clearance_mm",
    "model.planar_projection",
)

CHECK_NAMES = ("seal", "torque", "spacing", "roller_clearance")


def bonding_pressed_psi_deg(bonding_pivot_z_mm, bonding_length_mm):
    """Angle (deg) of the pressed bonding arm above the horizontal, its pad tip on the nip plane:
    ``asin(-pivot_z / length)``. NaN where the arm cannot reach the plane (a design rule refuses it)."""
    with np.errstate(invalid="ignore"):
        return np.degrees(np.arcsin(-np.asarray(bonding_pivot_z_mm, float) / np.asarray(bonding_length_mm, float)))


def model_arrays(v: Mapping[str, object]) -> dict:
    """Every model quantity of the designs whose values ``v`` holds (every key of :data:`PREDICTION_KEYS`).

    Numbers or arrays, broadcast together; ``model.planar_projection`` a string or an array of
    ``"paper"``/``"exact"``. Returns arrays: ``fold_length_mm``, ``support_arm_tip_lift_mm``,
    ``support_arm_x_mm``, ``bend_angle_deg``, ``nominal_planar_turn_angle_deg``,
    ``bonding_pressed_psi_deg``, ``fold_offset_mm``, ``advance_mm``, ``min_wrinkle_spacing_mm``
    (= the advance, :mod:`vinedesign.model.cycle`), ``tube_diameter_mm``, ``valid`` (the fold
    model describes the design) and ``checks`` ({name: {"status": codes, ...numbers}}).
    """
    proj = v["model.planar_projection"]
    arr = {k: np.asarray(x, dtype=float) for k, x in v.items() if k != "model.planar_projection"}
    shape = np.broadcast_shapes(*(a.shape for a in arr.values()), np.shape(proj))
    g = arr.__getitem__

    L = g("tube.flat_width_mm")
    w = g("tube.wall_thickness_mm")
    arm, py, pz = (g("wrinkle_inducer.support_arm_length_mm"), g("wrinkle_inducer.pivot_y_mm"),
                   g("wrinkle_inducer.pivot_z_mm"))
    rest, rot = g("wrinkle_inducer.rest_angle_deg"), g("wrinkle_inducer.rotation_deg")
    phi = g("tape.angle_deg")

    lift = support_arm_tip_lift_mm(arm, pz, rest, rot)
    D = fold_length_mm(arm, pz, rest, rot, w)
    theta = bend_angle_deg(D, L)
    nominal = planar_turn_angle_deg(theta, phi, proj)
    psi = bonding_pressed_psi_deg(g("bonding_arm.pivot_z_mm"), g("bonding_arm.length_mm"))
    offset = _cycle.fold_offset_mm(g("bonding_arm.pivot_y_mm"), g("bonding_arm.length_mm"), psi)
    advance = _cycle.advance_mm(py, offset, D)
    total = rest + rot
    max_tip_y = support_arm_max_tip_y_mm(arm, py, rest, rot)
    valid = ((total > 0.0) & (total <= 90.0) & (D > 0.0) & (D < max_fold_length_mm(L)) & (max_tip_y < 0.0))

    seal = _checks.seal_check(w, g("tape.thickness_mm"), g("rollers.core_diameter_mm"),
                              g("rollers.rubber_thickness_mm"), g("rollers.centre_distance_mm"),
                              g("rollers.rubber_allowed_compression_pct"), g("print_fit.clearance_mm"))
    torque = _checks.torque_check(g("tube.pressure_kpa"), L, w, g("rollers.centre_distance_mm"),
                                  g("roller_motor.stall_torque_n_mm"), g("roller_motor.no_load_speed_rpm"),
                                  g("operation.growth_speed_mm_per_s"))
    spacing = _checks.spacing_check(advance, -py, max_tip_y, L)
    clearance = _checks.roller_clearance_check(arm, py, pz, rest, rot, g("rollers.core_diameter_mm"),
                                               g("rollers.rubber_thickness_mm"), g("rollers.centre_distance_mm"),
                                               w, g("print_fit.clearance_mm"))

    def full(x):
        return np.broadcast_to(x, shape)

    return {
        "fold_length_mm": full(D),
        "support_arm_tip_lift_mm": full(lift),
        "support_arm_x_mm": full(support_arm_x_mm(L, phi)),
        "bend_angle_deg": full(theta),
        "nominal_planar_turn_angle_deg": full(nominal),
        "bonding_pressed_psi_deg": full(psi),
        "fold_offset_mm": full(offset),
        "advance_mm": full(advance),
        "min_wrinkle_spacing_mm": full(advance),
        "tube_diameter_mm": full(2.0 * inflated_radius_mm(L)),
        "valid": full(valid),
        "checks": {name: {k: full(x) for k, x in c.items()}
                   for name, c in (("seal", seal), ("torque", torque), ("spacing", spacing),
                                   ("roller_clearance", clearance))},
    }


def predict_arrays(values: Mapping[str, object], base=None, calibration=None) -> dict:
    """Predict many designs at once (the sweep's entry point).

    ``values`` maps ``"section.key"`` (see :data:`PREDICTION_KEYS`) to numbers or arrays, all
    broadcast together; keys it lacks come from ``base`` (a :class:`~vinedesign.design.Design`),
    or are an error if there is none. The values are not validated: ``valid`` marks the designs
    whose fold the model can describe; the numbers are computed for every design regardless.

    Returns :func:`model_arrays` plus ``planar_turn_angle_deg`` (nominal x the calibration's
    factor: the first turn of a streak) and ``planar_turn_spread_deg``.
    """
    unknown = [k for k in values if k not in PREDICTION_KEYS]
    if unknown:
        raise InputError(f"predict_arrays: unknown key(s) {', '.join(unknown)}; valid: {', '.join(PREDICTION_KEYS)}")
    v = {}
    missing = []
    for key in PREDICTION_KEYS:
        if key in values:
            v[key] = values[key]
        elif base is not None:
            v[key] = base.value(key)
        else:
            missing.append(key)
    if missing:
        raise InputError(f"predict_arrays: no value for {', '.join(missing)} and no base design to take it from")
    out = model_arrays(v)
    factor = 1.0 if calibration is None else calibration.factor
    spread = UNCALIBRATED_SPREAD_DEG if calibration is None else calibration.spread_deg
    nominal = out["nominal_planar_turn_angle_deg"]
    out["planar_turn_angle_deg"] = nominal * factor
    out["planar_turn_spread_deg"] = np.broadcast_to(np.asarray(spread, dtype=float), nominal.shape)
    return out
