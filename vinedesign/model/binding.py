"""Which design keys each artifact depends on, so that it is bound to those and not to the whole design.

A turn calibration (``vinedesign calibrate``) fits a factor, a streak decrement and a spread to
the design's nominal planar turn angle, which the fold model computes from the fold geometry alone
(vinedesign.device.predict.model_arrays: the support arms and their pivot, the bonding arm, the
tube's flat width and wall, the tapes' angle and layers, the planar projection). A plan
(``plan``, ``plan3d``) reads that turn model and the wrinkle cycle, whose advance and fold offset
come from the same geometry and whose state durations are ``operation.*_ms``. Neither reads the
printer, the fit clearance (which only the seal and roller-clearance checks and the parts read),
the rollers, the servos, the motor or the growth speed, so changing those -- ``--printer
prusa-mini``, ``print_fit.clearance_mm`` after the fit coupon -- keeps both valid.

:data:`TURN_MODEL_KEYS` and :data:`PLAN_KEYS` list them; :func:`bound_values` is what an
artifact stores (``design_keys``), :func:`changed_keys` what its reader compares. A plan also
stores the wrinkle cycle it was netted of; its reader compares that too, which covers what the
keys do not (the four-tape bottom station's offset, set by the layout).
``tests/test_documents.py`` checks that every key outside these leaves the turn model and the
wrinkle cycle unchanged on the reference design.
"""

from __future__ import annotations

from typing import Any, Iterable

#: Design keys the turn model (nominal planar turn angle, the 3D bends) reads.
TURN_MODEL_KEYS = (
    "tube.flat_width_mm",
    "tube.wall_thickness_mm",
    "tape.angle_deg",
    "tape.layers",
    "wrinkle_inducer.support_arm_length_mm",
    "wrinkle_inducer.pivot_y_mm",
    "wrinkle_inducer.pivot_z_mm",
    "wrinkle_inducer.rest_angle_deg",
    "wrinkle_inducer.rotation_deg",
    "bonding_arm.length_mm",
    "bonding_arm.pivot_y_mm",
    "bonding_arm.pivot_z_mm",
    "model.planar_projection",
)
#: Design keys a plan reads: the turn model's and the wrinkle cycle's state durations.
PLAN_KEYS = TURN_MODEL_KEYS + ("operation.compensate_ms", "operation.induce_ms", "operation.bond_ms",
                               "operation.retract_ms")


def bound_values(design, keys: Iterable[str]) -> dict[str, Any]:
    """``{key: value}`` of ``design`` for ``keys`` (floats as they are, strings as they are)."""
    out = {}
    for k in keys:
        v = design.value(k)
        out[k] = v if isinstance(v, str) else float(v)
    return out


def changed_keys(stored: Any, design, required: Iterable[str] = ()) -> list[str]:
    """The keys of ``stored`` (an artifact's ``design_keys``) whose value differs in ``design``, each as
    ``"key: was -> now"``; a key the design does not have, or one of ``required`` that ``stored``
    lacks, is listed as changed."""
    if not isinstance(stored, dict):
        return ["design_keys: not an object"]
    out = [f"{k}: (not recorded) -> {design.value(k)!r}" for k in required if k not in stored]
    for k, was in sorted(stored.items()):
        try:
            now = design.value(k)
        except (KeyError, AttributeError, ValueError):
            out.append(f"{k}: {was!r} -> (no such key)")
            continue
        same = now == was if isinstance(now, str) or isinstance(was, str) else \
            isinstance(was, (int, float)) and not isinstance(was, bool) and float(now) == float(was)
        if not same:
            out.append(f"{k}: {was!r} -> {now!r}")
    return out


__all__ = ["PLAN_KEYS", "TURN_MODEL_KEYS", "bound_values", "changed_keys"]
