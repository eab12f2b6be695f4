"""End-device parts. Each part module holds its parameters, its derived sizes and a build function.

A part's derived sizes (``*_dims``) are computed once per design by
:func:`vinedesign.device.derive` and held by the :class:`~vinedesign.device.Device`; its build
function takes that device and reads its own sizes (and, for parts placed against the frame, the
device's layout) from it. :data:`PARTS` lists every part the build writes, in order: name,
build function, and how many of it one inducer station needs (parts of the station: ``per_station``)
or the device needs; :meth:`PartSpec.count` gives a device's number (with ``tape.layers = "both"``
the bottom station uses the same part files, as rotated copies: docs/four-tape-end-device.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from vinedesign.kernel import Solid
from vinedesign.parts import (
    bonding_arm,
    compensation_arm,
    frame_split,
    gear,
    horn_adapter,
    linkage,
    marker_mount,
    motor_clamp,
    mould,
    roller,
    sleeve,
    support_arm,
    tape_guide,
)

if TYPE_CHECKING:
    from vinedesign.device import Device


@dataclass(frozen=True)
class PartSpec:
    """One printed (or cast) part: its name (the STL's), build function, count, family (the design
    section it belongs to), what it is, whether each inducer station has its own, its ``kind`` (the
    colour and legend class of pictures and the page: :data:`KINDS`) and the design keys that size
    or move it (named in a geometry failure or a collision, so the user knows what to change)."""

    name: str
    build: Callable[["Device"], Solid]
    quantity: int
    family: str
    description: str
    per_station: bool = False
    kind: str = ""
    keys: tuple[str, ...] = ()

    def count(self, device: "Device") -> int:
        """How many of this part ``device`` needs: ``quantity`` per inducer station for a station's part."""
        return self.quantity * (len(device.layout.stations) if self.per_station else 1)



PARTS: list[PartSpec] = [
    PartSpec(roller.DRIVEN, roller.build_driven, 1, "rollers", "upper roller on the motor's D-shaft",
             kind='roller', keys=("rollers.*", "roller_motor.shaft_*", "print_fit.clearance_mm")),
    PartSpec(roller.IDLER, roller.build_idler, 1, "rollers", "lower roller on a through shaft",
             kind='roller', keys=("rollers.*", "print_fit.clearance_mm")),
    PartSpec(gear.PART, gear.build, 2, "rollers", "involute side gear, one on each roller's hexagon hub",
             kind='gear', keys=("rollers.gear_*", "rollers.hub_hex_across_flats_mm", "print_fit.clearance_mm")),
    PartSpec(sleeve.PART, sleeve.build, 2, "rollers", "rubber sleeve on each roller seat (cast, or for reference)",
             kind='rubber', keys=("rollers.core_diameter_mm", "rollers.rubber_thickness_mm", "rollers.length_mm")),
    PartSpec(mould.CUP, mould.build_cup, 1, "rollers", "casting mould for the sleeve: cup with core pin",
             kind='mould', keys=("rollers.core_diameter_mm", "rollers.rubber_thickness_mm", "frame.wall_mm")),
    PartSpec(mould.LID, mould.build_lid, 1, "rollers", "casting mould for the sleeve: lid with pour and vent holes",
             kind='mould', keys=("rollers.core_diameter_mm", "rollers.rubber_thickness_mm", "frame.wall_mm")),
    PartSpec(support_arm.PART, support_arm.build, 2, "wrinkle_inducer", "support arm, left and right, lifts the fold",
             per_station=True,
             kind='support_arm', keys=("wrinkle_inducer.*", "frame.fastener_diameter_mm")),
    PartSpec(bonding_arm.PART, bonding_arm.build, 2, "wrinkle_inducer", "bonding arm, one under each tape",
             per_station=True,
             kind='bonding_arm', keys=("bonding_arm.*", "frame.fastener_diameter_mm")),
    PartSpec(linkage.SUPPORT_CRANK, linkage.build_support_crank, 1, "wrinkle_inducer", "crank on the support-arm pin",
             per_station=True,
             kind='crank', keys=("bonding_arm.support_crank_mm", "wrinkle_inducer.pivot_*", "print_fit.min_wall_mm")),
    PartSpec(linkage.BONDING_CRANK, linkage.build_bonding_crank, 1, "wrinkle_inducer", "crank on the bonding-arm pin",
             per_station=True,
             kind='crank', keys=("bonding_arm.bonding_crank_mm", "bonding_arm.pivot_*", "print_fit.min_wall_mm")),
    PartSpec(linkage.COUPLER, linkage.build_coupler, 1, "wrinkle_inducer",
             "coupler link: bonding arm turns opposite to the support arms", per_station=True,
             kind='crank', keys=("bonding_arm.*_crank_mm", "bonding_arm.pivot_*", "wrinkle_inducer.pivot_*")),
    PartSpec(compensation_arm.PART, compensation_arm.build, 2, "compensation", "compensation arm, one per tape",
             per_station=True,
             kind='compensation_arm', keys=("compensation_arm.*", "frame.fastener_diameter_mm")),
    PartSpec(horn_adapter.PART, horn_adapter.build, 3, "servos", "servo spline to pin adapter, one per servo",
             per_station=True,
             kind='horn_adapter', keys=("servo.spline_*", "servo.body_height_mm", "servo.tab_*", "frame.wall_mm")),
    PartSpec(tape_guide.PART, tape_guide.build, 2, "tape", "tape guide at each quarter point", per_station=True,
             kind='tape_guide', keys=("tape.*", "frame.wall_mm", "wrinkle_inducer.pivot_z_mm", "wrinkle_inducer.support_arm_thickness_mm")),
    PartSpec(motor_clamp.PART, motor_clamp.build, 1, "frame", "clamp for the roller gear motor",
             kind='motor_clamp', keys=("roller_motor.body_*", "roller_motor.encoder_length_mm", "frame.*")),
    # issue 19: the camera tracker's ArUco marker rides on this plate on the cheeks' tops
    PartSpec(marker_mount.PART, marker_mount.build, 1, "tracking",
             "plate on the cheeks' tops with a pocket for the printed tracking marker",
             kind='marker_mount', keys=("tracking.*", "frame.*", "print_fit.clearance_mm", "print_fit.min_wall_mm")),
    # issue 11: the frame (parts/frame.py) is printed as two pieces that fit a 220 mm bed (parts/frame_split.py)
    PartSpec(frame_split.FRONT, frame_split.build_front, 1, "frame",
             "front piece of the frame (rollers' end): cheeks and base plate, screwed to the rear piece",
             kind='frame', keys=("frame.*", "servo.*", "roller_motor.*", "rollers.centre_distance_mm", "*.pivot_*", "tracking.*")),
    PartSpec(frame_split.REAR, frame_split.build_rear, 1, "frame",
             "rear piece of the frame (arms' end): cheeks and base plate, screwed to the front piece",
             kind='frame', keys=("frame.*", "servo.*", "roller_motor.*", "rollers.centre_distance_mm", "*.pivot_*", "tracking.*")),
]

#: Each part's spec by name.
SPECS: dict[str, PartSpec] = {p.name: p for p in PARTS}
#: The design keys of bought parts and of the whole frame (before its split), which no spec owns.
BOUGHT_KEYS: dict[str, tuple[str, ...]] = {
    "frame": ("frame.*", "servo.*", "roller_motor.*", "rollers.centre_distance_mm", "*.pivot_*", "tracking.*"),
    "frame_screw": ("frame.fastener_*",),
    "frame_nut": ("frame.fastener_*",),
    "servo": ("servo.*",),
    "roller_motor": ("roller_motor.*",),
    "pin": ("frame.fastener_diameter_mm", "*.pivot_*"),
    "shaft": ("rollers.shaft_diameter_mm",),
}
#: The design keys that size (or, for the arms, move) each part and bought part.
PART_KEYS: dict[str, tuple[str, ...]] = {**{p.name: p.keys for p in PARTS}, **BOUGHT_KEYS}
#: kind -> (colour, legend) of pictures and the page; bought parts are ``vitamin``.
KINDS: dict[str, tuple[str, str]] = {
    "frame": ("#c9c9c9", "frame"), "roller": ("#4f81bd", "roller"), "rubber": ("#333333", "rubber"),
    "gear": ("#9bbb59", "gear"), "support_arm": ("#f79646", "support arm"), "bonding_arm": ("#c0504d", "bonding arm"),
    "compensation_arm": ("#8064a2", "compensation arm"), "crank": ("#f2c314", "crank and coupler"),
    "tape_guide": ("#4bacc6", "tape guide"), "marker_mount": ("#1f3864", "marker mount"),
    "horn_adapter": ("#7f7f7f", "bought part"), "motor_clamp": ("#7f7f7f", "bought part"),
    "mould": ("#333333", "mould"), "vitamin": ("#7f7f7f", "bought part"),
}


def kind_of(part: str | None) -> str:
    """The kind of an instance's part (``vitamin`` for a bought part, or a name no spec has)."""
    spec = SPECS.get(part) if part else None
    return spec.kind if spec else "vitamin"
