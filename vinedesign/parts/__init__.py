"""End-device parts. Each part module holds its parameters, its derived sizes and a build function.

:data:`PARTS` lists every part the build writes, in order: name, build function, and how many of
it the device needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from vinedesign.design import Design
from vinedesign.kernel import Solid
from vinedesign.parts import gear, mould, roller, sleeve


@dataclass(frozen=True)
class PartSpec:
    name: str
    build: Callable[[Design], Solid]
    quantity: int
    family: str
    description: str


PARTS: list[PartSpec] = [
    PartSpec(roller.DRIVEN, roller.build_driven, 1, "rollers", "upper roller on the motor's D-shaft"),
    PartSpec(roller.IDLER, roller.build_idler, 1, "rollers", "lower roller on a through shaft"),
    PartSpec(gear.PART, gear.build, 2, "rollers", "involute side gear, one on each roller's hexagon hub"),
    PartSpec(sleeve.PART, sleeve.build, 2, "rollers", "rubber sleeve on each roller seat (cast, or for reference)"),
    PartSpec(mould.CUP, mould.build_cup, 1, "rollers", "casting mould for the sleeve: cup with core pin"),
    PartSpec(mould.LID, mould.build_lid, 1, "rollers", "casting mould for the sleeve: lid with pour and vent holes"),
]
