"""A plan as the document ``vinedesign plan --json`` prints and ``config --plan`` reads, bound to
the design it was made for.

The query's defaults come from the design's derived device (:func:`problem_from_device`): its
turn model, its wrinkle cycle's spacing and least first and last growth, its body width. The
document (:func:`plan_document`) carries the design hash, the turn model (with its id), the
wrinkle cycle and its own content hash (:mod:`vinedesign.document_hash`, which ``config --plan``
verifies); its ``steps`` are the board program of
:meth:`vinedesign.model.cycle.WrinkleCycle.program_steps`, which feeds exactly ``length_mm``.
"""

from __future__ import annotations

from vinedesign.device import Device
from vinedesign.document_hash import seal
from vinedesign.model.binding import PLAN_KEYS, bound_values
from vinedesign.errors import InputError
from vinedesign.plan.geometry import Pose
from vinedesign.plan.problem import PlanProblem

PLAN_FORMAT = "vinedesign-plan"
PLAN_VERSION = 2


def problem_from_device(device: Device, start: Pose, goal_xy, goal_heading_deg=None, calibration=None,
                        **fields) -> PlanProblem:
    """A planning query with the device's defaults (turn model, spacing, first/last growth, body
    width); ``fields`` set any other :class:`PlanProblem` field."""
    cycle = device.cycle
    defaults = dict(turn_model=device.turn_model(calibration), spacing_mm=cycle.min_spacing_mm,
                    body_width_mm=device.body_width_mm, first_mm=cycle.first_mm, last_mm=cycle.last_mm)
    defaults.update(fields)
    return PlanProblem(start=start, goal_xy=tuple(goal_xy), goal_heading_deg=goal_heading_deg, **defaults).validate()



def netted_program(cycle, spacing_mm: float, steps_of) -> list[dict]:
    """The board program of a planned body (``steps_of()``, a ``WrinkleCycle.program_steps*`` call),
    or InputError when the design's wrinkle cycle cannot grow it: a planning spacing below the
    cycle's advance, or a segment shorter than the cycle needs. Shared by the planar and 3D documents."""
    if spacing_mm + 1e-9 < cycle.min_spacing_mm:
        raise InputError(f"spacing_mm = {spacing_mm:g}: shorter than the design's wrinkle-cycle advance "
                         f"({cycle.min_spacing_mm:.3f} mm), which the board feeds after every wrinkle; "
                         f"valid: --spacing >= {cycle.min_spacing_mm:.3f}")
    try:
        return steps_of()
    except ValueError as exc:
        raise InputError(f"the planned body cannot be grown with this design's wrinkle cycle: {exc}") from None


def plan_document(result, device: Device) -> dict:
    """The plan as the JSON object ``plan --json`` prints and ``config --plan`` reads.

    ``steps`` is the board program of :meth:`vinedesign.model.cycle.WrinkleCycle.program_steps`
    (it feeds exactly ``length_mm``); ``segments_mm`` are the body's straight segments between bends.
    """
    doc = result.to_json()
    path = result.path
    cycle = device.cycle
    steps = netted_program(cycle, result.problem.spacing_mm, lambda: cycle.program_steps(path.lengths_mm, path.sides))
    doc.update({
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "design_hash": device.hash,
        "design_keys": bound_values(device.design, PLAN_KEYS),
        "turn_model": result.problem.turn_model.as_dict(),
        "wrinkle_cycle": cycle.as_dict(),
        "steps": steps,
        "segments_mm": [round(float(v), 6) for v in path.lengths_mm],
    })
    return seal(doc)


