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
from vinedesign.model.inverse import OutOfReachError, inverse_design, rotation_reach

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


#: Bisection steps for each end of :func:`checked_rotation_reach` (the interval shrinks 2^-n).
REACH_BISECTIONS = 12


def _accepted(design: Design, key: str, value: float) -> Design | None:
    try:
        return design.with_values({key: value})
    except DesignError:
        return None


def checked_rotation_reach(design: Design, calibration=None, mesh_check: bool = False) -> dict:
    """The planar turns reachable by changing only ``wrinkle_inducer.rotation_deg`` *that the
    whole tool accepts*: the model's reach (:func:`~vinedesign.model.inverse.rotation_reach`)
    narrowed to the rotations the loader's rules accept, each end found by bisection from the
    design's own (accepted) rotation. With ``mesh_check`` the high end is also put through the
    assembly check in every state and walked back by bisection if it fails (seconds: the loader's
    printable-and-clear rules are conservative models of that check, docs/design-file.md, so
    the loader's reach is normally already inside it).

    Assumes the accepted rotations form one interval around the current one (each rule is
    monotonic in the rotation over the stroke: the arm only tips further up). Returns
    ``{"rotation_deg": (lo, hi), "planar_turn_deg": (lo, hi), "limit": words for the high end,
    "model_planar_turn_deg": the model's reach}``.
    """
    from_model = rotation_reach(design)
    key = "wrinkle_inducer.rotation_deg"
    current = float(design.value(key))
    lo_model, hi_model = from_model["rotation_deg"]
    limit = from_model["limit"]

    def furthest(good: float, bad: float, ok) -> float:
        if ok(bad):
            return bad
        for _ in range(REACH_BISECTIONS):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(mid) else (good, mid)
        return good

    loader_ok = lambda v: _accepted(design, key, v) is not None  # noqa: E731
    # the model's low end is exclusive (a rotation of 0 makes no fold): start just above it
    lo = furthest(current, lo_model + 1e-6 * max(current, 1.0), loader_ok)
    hi = furthest(current, hi_model, loader_ok)
    if hi < hi_model:
        try:
            design.with_values({key: hi + (hi_model - hi) * 1e-3})
        except DesignError as exc:
            limit = f"the design rule on {exc.problems[0].key}: {exc.problems[0].rule}"
    if mesh_check and hi != current:
        candidate, why = _verdict(design, key, hi)
        if candidate is None:
            hi = furthest(current, hi, lambda v: _verdict(design, key, v)[0] is not None)
            limit = why

    def turn(v: float) -> float:
        return derive(design.with_values({key: v}) if v != current else design).turn_model(calibration).base_deg

    return {"rotation_deg": (lo, hi), "planar_turn_deg": (turn(lo), turn(hi)), "limit": limit,
            "model_planar_turn_deg": tuple(from_model["planar_turn_deg"])}
