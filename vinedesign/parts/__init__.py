"""End-device parts. Each part module holds its parameters, its derived sizes and a build function.

:data:`PARTS` lists every part the build writes, in order: name, build function, and how many of
it the device needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from vinedesign.design import Design
from vinedesign.kernel import Solid
from vinedesign.parts import (
    bonding_arm,
    compensation_arm,
    frame_split,
    gear,
    horn_adapter,
    linkage,
    motor_clamp,
    mould,
    roller,
    sleeve,
    support_arm,
    tape_guide,
)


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
    PartSpec(support_arm.PART, support_arm.build, 2, "wrinkle_inducer", "support arm, left and right, lifts the fold"),
    PartSpec(bonding_arm.PART, bonding_arm.build, 2, "wrinkle_inducer", "bonding arm, one under each tape"),
    PartSpec(linkage.SUPPORT_CRANK, linkage.build_support_crank, 1, "wrinkle_inducer", "crank on the support-arm pin"),
    PartSpec(linkage.BONDING_CRANK, linkage.build_bonding_crank, 1, "wrinkle_inducer", "crank on the bonding-arm pin"),
    PartSpec(linkage.COUPLER, linkage.build_coupler, 1, "wrinkle_inducer",
             "coupler link: bonding arm turns opposite to the support arms"),
    PartSpec(compensation_arm.PART, compensation_arm.build, 2, "compensation", "compensation arm, one per tape"),
    PartSpec(horn_adapter.PART, horn_adapter.build, 3, "servos", "servo spline to pin adapter, one per servo"),
    PartSpec(tape_guide.PART, tape_guide.build, 2, "tape", "tape guide at each quarter point"),
    PartSpec(motor_clamp.PART, motor_clamp.build, 1, "frame", "clamp for the roller gear motor"),
    # issue 11: the frame (parts/frame.py) is printed as two pieces that fit a 220 mm bed (parts/frame_split.py)
    PartSpec(frame_split.FRONT, frame_split.build_front, 1, "frame",
             "front piece of the frame (rollers' end): cheeks and base plate, screwed to the rear piece"),
    PartSpec(frame_split.REAR, frame_split.build_rear, 1, "frame",
             "rear piece of the frame (arms' end): cheeks and base plate, screwed to the front piece"),
]
