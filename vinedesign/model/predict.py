"""Predicting a design: fold, bend, planar turn, spread, wrinkle spacing and the builder's checks.

:func:`predict_arrays` is the vectorised core (arrays of designs keyed by ``"section.key"``,
one call for a whole sweep); :func:`predict_design` runs it on one validated design and
returns plain Python numbers and words, the dict the planner, the controller export and the
``predict`` command use. Pure numpy: nothing here imports the mesh kernel.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from vinedesign.errors import InputError
from vinedesign.model import checks as _checks
from vinedesign.model.fold import (
    fold_length_mm,
    max_fold_length_mm,
    support_arm_max_tip_y_mm,
    support_arm_tip_lift_mm,
    support_arm_x_mm,
)
from vinedesign.model.turn import bend_angle_deg, planar_turn_angle_deg
from vinedesign.model.variability import MAX_SAME_SIDE_TURNS, UNCALIBRATED_SPREAD_DEG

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
    "roller_motor.stall_torque_n_mm",
    "roller_motor.no_load_speed_rpm",
    "operation.growth_speed_mm_per_s",
    "print_fit.clearance_mm",
    "model.planar_projection",
)

CHECK_NAMES = ("seal", "torque", "spacing", "roller_clearance")


def _turn_parameters(calibration):
    """(factor, streak decrement deg, spread deg, calibrated?) from a calibration or the uncalibrated defaults."""
    if calibration is None:
        return 1.0, 0.0, UNCALIBRATED_SPREAD_DEG, False
    return calibration.factor, calibration.streak_decrement_deg, calibration.spread_deg, True


def predict_arrays(values: Mapping[str, object], base=None, calibration=None) -> dict:
    """Predict many designs at once.

    ``values`` maps ``"section.key"`` (see :data:`PREDICTION_KEYS`) to numbers or arrays, all
    broadcast together; keys it lacks come from ``base`` (a :class:`~vinedesign.design.Design`),
    or are an error if there is none. ``model.planar_projection`` may be a string or an array
    of ``"paper"``/``"exact"``. The values are not validated: ``valid`` marks the designs whose
    fold the model can describe (arm tipped up within (0, 90] deg, fold in (0, L/2), arm tip
    upstream of the nip); the numbers are computed for every design regardless.

    Returns arrays: ``fold_length_mm``, ``support_arm_tip_lift_mm``, ``support_arm_x_mm``,
    ``bend_angle_deg``, ``nominal_planar_turn_angle_deg`` (the geometry's),
    ``planar_turn_angle_deg`` (nominal x calibration factor, the first turn of a streak),
    ``planar_turn_spread_deg``, ``min_wrinkle_spacing_mm``, ``valid``, and ``checks``:
    ``{"seal" | "torque" | "spacing" | "roller_clearance": {"status": int codes, ...numbers}}``.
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
    proj = v.pop("model.planar_projection")
    arr = {k: np.asarray(x, dtype=float) for k, x in v.items()}
    shape = np.broadcast_shapes(*(a.shape for a in arr.values()), np.shape(proj))
    g = lambda k: arr[k]  # noqa: E731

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
    factor, decrement, spread, _ = _turn_parameters(calibration)
    total = rest + rot
    valid = ((total > 0.0) & (total <= 90.0) & (D > 0.0) & (D < max_fold_length_mm(L))
             & (support_arm_max_tip_y_mm(arm, py, rest, rot) < 0.0))

    seal = _checks.seal_check(w, g("tape.thickness_mm"), g("rollers.core_diameter_mm"),
                              g("rollers.rubber_thickness_mm"), g("rollers.centre_distance_mm"),
                              g("rollers.rubber_allowed_compression_pct"), g("print_fit.clearance_mm"))
    torque = _checks.torque_check(g("tube.pressure_kpa"), L, w, g("rollers.centre_distance_mm"),
                                  g("roller_motor.stall_torque_n_mm"), g("roller_motor.no_load_speed_rpm"),
                                  g("operation.growth_speed_mm_per_s"))
    spacing = _checks.spacing_check(py, arm, rest, rot, D, L)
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
        "planar_turn_angle_deg": full(nominal * factor),
        "planar_turn_spread_deg": full(np.asarray(spread, dtype=float)),
        "min_wrinkle_spacing_mm": full(spacing["min_wrinkle_spacing_mm"]),
        "valid": full(valid),
        "checks": {name: {k: full(x) for k, x in c.items()}
                   for name, c in (("seal", seal), ("torque", torque), ("spacing", spacing),
                                   ("roller_clearance", clearance))},
    }


def _scalar(x):
    x = np.asarray(x)
    if x.dtype == bool:
        return bool(x)
    return float(x)


def _check_summary(name: str, c: dict) -> str:
    """One line of words and numbers for a check (what the ``predict`` command prints)."""
    if name == "seal":
        return (f"flat tube {c['flat_stack_mm']:.2f} mm compresses each sleeve {c['flat_compression_pct']:.1f} %, "
                f"a taped wrinkle {c['wrinkle_stack_mm']:.2f} mm compresses it {c['wrinkle_compression_pct']:.1f} % "
                f"(allowed {c['allowed_compression_pct']:.1f} %)")
    if name == "torque":
        return (f"tip force {c['tip_force_n']:.2f} N at radius {c['rolling_radius_mm']:.2f} mm needs "
                f"{c['hold_torque_n_mm']:.1f} N mm; motor gives {c['stall_torque_n_mm']:.1f} N mm at stall, "
                f"{c['torque_at_speed_n_mm']:.1f} N mm at {c['roller_speed_rpm']:.2f} rpm "
                f"(no-load {c['no_load_speed_rpm']:.1f} rpm); margin {c['margin']:.2f}")
    if name == "roller_clearance":
        return (f"arm tip with the tube passes {c['upper_roller_gap_mm']:.2f} mm from the upper roller and "
                f"{c['lower_roller_gap_mm']:.2f} mm from the lower one (rubber radius {c['roller_radius_mm']:.2f} mm; "
                "negative: it runs into the roller)")
    return (f"lifted span {c['lifted_span_mm']:.1f} mm + fold = {c['min_wrinkle_spacing_mm']:.1f} mm of growth "
            f"between wrinkles (tube diameter {c['tube_diameter_mm']:.1f} mm; arm tip reaches "
            f"y = {c['max_tip_y_mm']:.1f} mm)")


def predict_design(design, calibration=None) -> dict:
    """Predict one validated design; optionally with a calibration from :func:`load_calibration`.

    Returns plain Python values: ``fold_length_mm``, ``support_arm_tip_lift_mm``,
    ``support_arm_x_mm``, ``bend_angle_deg``, ``nominal_planar_turn_angle_deg``,
    ``planar_turn_angle_deg``, ``planar_turn_spread_deg``, ``min_wrinkle_spacing_mm``,
    ``planar_projection``, ``design_hash``, ``checks`` (each ``{"status": "pass" | "warn" |
    "fail", "summary": str, ...numbers}``), ``turn_model`` (``nominal_deg``, ``factor``,
    ``streak_decrement_deg``, ``spread_deg``, ``calibrated``, ``max_same_side_turns`` and the
    standard errors when calibrated: the model of :mod:`vinedesign.model.variability`) and
    ``calibration`` (where it came from, or None).
    """
    out = predict_arrays({}, base=design, calibration=calibration)
    result = {k: _scalar(out[k]) for k in out if k != "checks"}
    checks = {}
    for name in CHECK_NAMES:
        c = {k: _scalar(x) for k, x in out["checks"][name].items() if k != "status"}
        checks[name] = {"status": _checks.status_name(out["checks"][name]["status"]),
                        "summary": _check_summary(name, c), **c}
    factor, decrement, spread, calibrated = _turn_parameters(calibration)
    turn_model = {
        "nominal_deg": result["nominal_planar_turn_angle_deg"],
        "factor": float(factor),
        "streak_decrement_deg": float(decrement),
        "spread_deg": float(spread),
        "calibrated": calibrated,
        "max_same_side_turns": MAX_SAME_SIDE_TURNS,
    }
    if calibrated:
        turn_model.update(factor_std=calibration.factor_std,
                          streak_decrement_std_deg=calibration.streak_decrement_std_deg,
                          spread_std_deg=calibration.spread_std_deg)
        nominal = result["nominal_planar_turn_angle_deg"]
        result["planar_turn_mean_std_deg"] = float(abs(nominal) * calibration.factor_std)
    result.pop("valid")
    result.update(
        planar_projection=design.model.planar_projection,
        design_hash=design.hash,
        checks=checks,
        turn_model=turn_model,
        calibration=None if calibration is None else {
            "source": calibration.source, "design_hash": calibration.design_hash,
            "same_design": calibration.design_hash == design.hash, "n_turns": calibration.n_turns,
        },
    )
    return result
