"""The prediction of one design as plain numbers and words: what ``predict``, the planner's
defaults, ``config`` and the studies read.

It formats the device's model numbers (:attr:`vinedesign.device.Device.prediction`, derived once)
and the turn model (:meth:`vinedesign.device.Device.turn_model`), calibrated or not.
"""

from __future__ import annotations

from vinedesign.design import Design
from vinedesign.device.derive import Device, derive
from vinedesign.device.predict import CHECK_NAMES
from vinedesign.model import checks as _checks
from vinedesign.model.angle import angle_range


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
    return (f"the wrinkle cycle advances {c['min_wrinkle_spacing_mm']:.1f} mm after each wrinkle (lifted span "
            f"{c['lifted_span_mm']:.1f} mm, or the fold offset if longer, + fold): the least growth between "
            f"wrinkles (tube diameter {c['tube_diameter_mm']:.1f} mm; arm tip reaches y = {c['max_tip_y_mm']:.1f} mm)")


def device_angle_range(dev: Device, tm) -> dict:
    """The turn-angle range of the inducer's rotation range (:func:`vinedesign.model.angle.angle_range`),
    with the calibrated planar turns (``planar_turn_calibrated_deg``: nominal x factor)."""
    lay, link = dev.layout, dev.link
    r = angle_range(dev.design, lay.support_pivot, lay.bonding_pivot, link.support_crank_mm,
                    link.bonding_crank_mm).as_dict()
    r["planar_turn_calibrated_deg"] = [x * tm.factor for x in r["planar_turn_deg"]]
    return r


def predict_design(design: Design | Device, calibration=None) -> dict:
    """Predict one validated design; optionally with a calibration from :func:`vinedesign.model.load_calibration`.

    Returns plain Python values: ``fold_length_mm``, ``support_arm_tip_lift_mm``,
    ``support_arm_x_mm``, ``bend_angle_deg``, ``nominal_planar_turn_angle_deg``,
    ``planar_turn_angle_deg`` (nominal x factor), ``planar_turn_spread_deg``,
    ``min_wrinkle_spacing_mm``, ``wrinkle_cycle`` (advance, fold offset, first/last growth),
    ``planar_projection``, ``design_hash``, ``checks`` (each ``{"status": "pass" | "warn" |
    "fail", "summary": str, ...numbers}``), ``turn_model`` (:meth:`TurnModel.as_dict`),
    ``marker_mount`` (the tracking marker's ``marker_height_mm`` above the table, ``marker_offset_mm``
    from the nip line, size, id, centre and the table plane: :meth:`MarkerMountDims.stated`) and
    ``calibration`` (where it came from, or None).
    """
    dev = derive(design)
    p = dev.prediction
    tm = dev.turn_model(calibration)
    keys = ("fold_length_mm", "support_arm_tip_lift_mm", "support_arm_x_mm", "bend_angle_deg",
            "nominal_planar_turn_angle_deg", "min_wrinkle_spacing_mm", "tube_diameter_mm")
    result = {k: p[k] for k in keys}
    result["planar_turn_angle_deg"] = tm.base_deg
    result["planar_turn_spread_deg"] = tm.spread_deg
    if calibration is not None:
        result["planar_turn_mean_std_deg"] = float(abs(tm.nominal_deg) * calibration.factor_std)
    checks = {}
    for name in CHECK_NAMES:
        c = {k: x for k, x in p["checks"][name].items() if k != "status"}
        checks[name] = {"status": _checks.status_name(int(p["checks"][name]["status"])),
                        "summary": _check_summary(name, c), **c}
    result.update(
        wrinkle_cycle=dev.cycle.as_dict(),
        planar_projection=dev.design.model.planar_projection,
        design_hash=dev.hash,
        checks=checks,
        turn_model=tm.as_dict(),
        marker_mount=dev.marker_mount.stated(),
        angle_range=device_angle_range(dev, tm),
        calibration=None if calibration is None else {
            "source": calibration.source, "design_hash": calibration.design_hash,
            "same_design": calibration.design_hash == dev.hash, "n_turns": calibration.n_turns,
        },
    )
    return result
