"""Inverse design that only proposes designs the whole tool accepts.

:func:`vinedesign.model.inverse.inverse_design` solves the fold model for the rotation (or arm
length) that gives a wanted turn, within the model's reach (servo travel, the arm reaching the
vertical, the largest fold). That value is then put through everything a design must pass:

1. the loader's rules (:mod:`vinedesign.design.rules`), with the proposed value;
2. the assembly check in every state of the wrinkle cycle (:func:`check_assembly`).

If the proposal fails either, the solver walks back towards the design's current value
(bisection on the key, ``BISECTIONS`` steps) to the furthest value that passes, and raises
:class:`~vinedesign.model.inverse.OutOfReachError` naming the binding limit (the rule or the
colliding pair) and the largest turn that can be had; otherwise it returns the proposal with
``checked`` describing what it passed.
"""

from __future__ import annotations

from vinedesign.assembly.check import check_assembly
from vinedesign.design import Design
from vinedesign.device import derive
from vinedesign.errors import DesignError
from vinedesign.model.inverse import OutOfReachError, inverse_design

BISECTIONS = 8


def _verdict(design: Design, key: str, value: float) -> tuple[Design | None, str | None]:
    """(the design with ``key = value``, None) if it passes the loader and the check; else (None, why)."""
    try:
        candidate = design.with_values({key: value})
    except DesignError as exc:
        return None, "the design rule: " + "; ".join(str(p) for p in exc.problems)
    report = check_assembly(candidate)
    if not report.ok:
        c = report.collisions[0]
        return None, (f"a collision of {c.a} x {c.b} in state '{c.state}' ({c.volume_mm3:.1f} mm^3; "
                      f"{len(report.collisions)} in all)")
    return candidate, None


def checked_inverse_design(design: Design, planar_turn_angle_deg: float, solve_for: str = "rotation_deg",
                           calibration=None) -> dict:
    """The value of ``wrinkle_inducer.<solve_for>`` that gives the wanted turn, checked by the
    loader and by the assembly check (see the module docstring); raises OutOfReachError."""
    result = inverse_design(design, planar_turn_angle_deg, solve_for, calibration)
    key, value = result["key"], result["value"]
    candidate, why = _verdict(design, key, value)
    if candidate is not None:
        result["checked"] = "loader rules and assembly check in every state: pass"
        result["design_hash"] = candidate.hash
        return result
    current = design.value(key)
    good, bad = current, value
    for _ in range(BISECTIONS):
        mid = 0.5 * (good + bad)
        ok, _ = _verdict(design, key, mid)
        if ok is not None:
            good = mid
        else:
            bad = mid
    best = design.with_values({key: good}) if good != current else design
    turn = derive(best).turn_model(calibration).base_deg
    raise OutOfReachError(
        f"a planar turn of {planar_turn_angle_deg:g} deg needs {key} = {value:.4g}, which fails {why}; "
        f"the furthest value towards it that passes is {key} = {good:.4g} (turn {turn:.2f} deg); "
        "valid: a turn up to that, or change another key to make room")
