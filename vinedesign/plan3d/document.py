"""A 3D plan as the document ``vinedesign plan3d --json`` prints and ``config --plan`` reads,
bound to the design it was made for and netted of the wrinkle cycle (as the planar
:func:`vinedesign.plan.document.plan_document`).

The document carries the design hash, the turn model (None when ``--bend`` replaced it, so
``config`` refuses the plan without ``--allow-mismatch``), the wrinkle cycle, the device's tapes
(``tape_layers``, ``tape_positions_deg``) and the bend per same-tape streak the plan used
(``bend_by_streak_deg``) and its own content hash (:mod:`vinedesign.document_hash`); ``segments_mm`` are the body's straight segments and ``steps`` the
board program of :meth:`vinedesign.model.cycle.WrinkleCycle.program_steps_tapes`: the grows are
net of the advance the firmware feeds after each wrinkle, so the program feeds exactly
``length_mm`` and the tip ends where the plan says. :func:`replay_plan3d` turns a board's log
back into the 3D body with the document's own tapes and bends.
"""

from __future__ import annotations

from typing import Sequence

from vinedesign.device import Device
from vinedesign.document_hash import seal
from vinedesign.model.binding import PLAN_KEYS, bound_values
from vinedesign.model.cycle import Replay3D, WrinkleCycle, replay3d
from vinedesign.plan.document import netted_program

PLAN3D_FORMAT = "vinedesign-plan3d"
PLAN3D_VERSION = 1


def plan3d_document(result, dev: Device, turn_model=None) -> dict:
    """The 3D plan as the JSON object ``plan3d --json`` prints; ``turn_model`` the design's
    (calibrated) turn model the bends came from, or None when they did not (``--bend``).

    Raises InputError when the body cannot be grown with the design's wrinkle cycle (a segment
    shorter than the advance, e.g. with ``--spacing`` below it)."""
    doc = result.to_json()
    path, problem = result.path, result.problem
    cycle = dev.cycle
    steps = netted_program(cycle, problem.device.spacing_mm,
                           lambda: cycle.program_steps_tapes(path.lengths_mm, path.tapes))
    doc.update({
        "format": PLAN3D_FORMAT,
        "version": PLAN3D_VERSION,
        "design_hash": dev.hash,
        "design_keys": bound_values(dev.design, PLAN_KEYS),
        "turn_model": None if turn_model is None else turn_model.as_dict(),
        "wrinkle_cycle": cycle.as_dict(),
        "tape_layers": dev.design.tape.layers,
        "tape_positions_deg": {n: round(float(p), 9) for n, p in problem.device.tapes},
        "bend_by_streak_deg": [round(float(b), 9) for b in problem.device.bend_by_streak_deg],
        "goal_tolerance_mm": problem.goal_tolerance_mm,
        "steps": steps,
        "segments_mm": [round(float(v), 6) for v in path.lengths_mm],
    })
    return seal(doc)


def replay_plan3d(plan: dict, wrinkles_at_fed_mm: Sequence[float], tapes: Sequence[str], fed_mm: float,
                  cycle: WrinkleCycle) -> Replay3D:
    """The 3D body a board grew running ``plan``'s program: its log (the fed length at each
    wrinkle, each wrinkle's tape, the total fed) replayed from the plan's start pose with the
    plan's tapes and bends (:func:`vinedesign.model.cycle.replay3d`)."""
    st = plan["start"]
    return replay3d(wrinkles_at_fed_mm, tapes, fed_mm, cycle, plan["tape_positions_deg"], plan["bend_by_streak_deg"],
                    start_xyz=(st["x_mm"], st["y_mm"], st["z_mm"]), start_yaw_deg=st["yaw_deg"],
                    start_pitch_deg=st.get("pitch_deg", 0.0), start_roll_deg=st.get("roll_deg", 0.0))
