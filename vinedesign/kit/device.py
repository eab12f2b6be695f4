"""The one adapter through which the kit reads the rest of vinedesign.

Issue 10 (one derived ``Device`` per design) moves part builds and positions; the kit only needs
what is named here, so re-pointing it is a change to this module alone.
"""

from __future__ import annotations

from vinedesign.assembly import STATES, assemble, check_assembly, layout, state  # noqa: F401
from vinedesign.assembly.assemble import Assembly, Instance  # noqa: F401
from vinedesign.controller.config import DEFAULT_PINS  # noqa: F401
from vinedesign.design import Design, load_design  # noqa: F401
from vinedesign.parts import PARTS, PartSpec  # noqa: F401
from vinedesign.assembly.export import colour_of  # noqa: F401
from vinedesign.parts import fit_coupon  # noqa: F401
from vinedesign.parts.frame import servo_pocket_bounds  # noqa: F401
from vinedesign.parts.frame_split import PIECES as FRAME_PIECES  # noqa: F401
from vinedesign.parts.frame_split import clamp_nut_traps, frame_joint, joint_hardware  # noqa: F401
from vinedesign.parts.motor_clamp import motor_clamp_dims  # noqa: F401
from vinedesign.parts.sleeve import sleeve_dims  # noqa: F401
from vinedesign.parts.tape_guide import tape_guide_dims  # noqa: F401

#: Parts that are cast rather than printed (they get an STL for reference and the mould is printed).
CAST_PARTS = {"rubber_sleeve"}


def part_specs() -> dict[str, PartSpec]:
    return {p.name: p for p in PARTS}


def build_solids(design: Design) -> dict:
    """Every part's solid in its build frame, by name."""
    from vinedesign.build import build_parts

    return {b.name: b.solid for b in build_parts(design)}
