"""Sizes of the frame split part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.frame_split` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from vinedesign.errors import GeometryError
from vinedesign.sizes.frame import servo_pocket_bounds

if TYPE_CHECKING:
    from vinedesign.device import Device

SCREWS_PER_CHEEK = 2

#: ISO 4032 hex nuts: nominal diameter -> (across flats, thickness), mm.
HEX_NUTS = {2.0: (4.0, 1.6), 2.5: (5.0, 2.0), 3.0: (5.5, 2.4), 4.0: (7.0, 3.2), 5.0: (8.0, 4.7), 6.0: (10.0, 5.2)}

#: Stock lengths of ISO 4762 socket-head screws up to 30 mm.
SCREW_LENGTHS_MM = (4, 5, 6, 8, 10, 12, 14, 16, 20, 25, 30)


def hex_nut(diameter_mm: float) -> tuple[float, float]:
    """(across flats, thickness) of the hex nut for a screw: ISO 4032 where listed, else the
    standard's proportions (about 1.8 d across flats, 0.8 d thick)."""
    return HEX_NUTS.get(float(diameter_mm), (round(1.8 * diameter_mm, 1), round(0.8 * diameter_mm, 1)))


@dataclass(frozen=True)
class FrameJoint:
    """Where and how the frame pieces are joined (mm, world frame)."""

    split_y_mm: float
    screws: tuple[tuple[float, float, str], ...]  # (x, z, cheek) of each screw axis (along y)
    screw_diameter_mm: float
    screw_length_mm: float
    head_diameter_mm: float
    head_height_mm: float
    nut_across_flats_mm: float
    nut_thickness_mm: float
    clearance_mm: float
    grip_rear_mm: float
    grip_front_mm: float
    outer_x_mm: dict

    @property
    def head_seat_y_mm(self) -> float:
        """Where the screw head's underside bears: the head pocket's end nearest the cut."""
        return self.split_y_mm - self.grip_rear_mm

    @property
    def pocket_y_mm(self) -> tuple[float, float]:
        return self.head_seat_y_mm - (self.screw_length_mm + self.head_height_mm + 2 * self.clearance_mm), \
            self.head_seat_y_mm

    @property
    def nut_slot_y_mm(self) -> tuple[float, float]:
        y0 = self.split_y_mm + self.grip_front_mm
        return y0, y0 + self.nut_thickness_mm + 2 * self.clearance_mm

    @property
    def bore_y_mm(self) -> tuple[float, float]:
        """The clearance bore: from inside the head pocket to 1 mm beyond the screw's tip."""
        return self.head_seat_y_mm - 1.0, self.head_seat_y_mm + self.screw_length_mm + 1.0

    @property
    def extent_y_mm(self) -> tuple[float, float]:
        return self.pocket_y_mm[0], max(self.bore_y_mm[1], self.nut_slot_y_mm[1])


def _keep_clear(dev: "Device") -> list[tuple[float, float, float, float, frozenset]]:
    """Boxes the joint must keep clear of, as (y0, y1, z0, z1, cheeks): the frame's bores, pockets and
    holes (the marker mount's pilot holes too) and the bought parts on a cheek's outer face (servo tabs, the
    motor clamp), each grown by a wall."""
    design, lay = dev.design, dev.layout
    fr, s, fit = design.frame, design.servo, design.print_fit
    c, wall = fit.clearance_mm, dev.eye_wall_mm
    both, left = frozenset({"left", "right"}), frozenset({"left"})
    out = []
    seat_r = fr.bearing_outer_diameter_mm / 2 + c + wall
    for z in (lay.idler_axis_z_mm, lay.driven_axis_z_mm):
        out.append((-seat_r, seat_r, z - seat_r, z + seat_r, both))  # bearing seats and shaft bores
    clamp = dev.motor_clamp
    half_h = clamp.pocket_h_mm / 2 + clamp.wall_mm + wall
    out.append((-clamp.flange_span_mm / 2 - wall, clamp.flange_span_mm / 2 + wall, lay.driven_axis_z_mm - half_h,
                lay.driven_axis_z_mm + half_h, left))  # motor pocket, clamp flange, its holes and nut traps
    pin_r = lay.pin_diameter_mm / 2 + c + wall
    for station in lay.stations:
        for (y, z), cheeks in ((station.support_pivot, left), (station.bonding_pivot, both)):
            out.append((y - pin_r, y + pin_r, z - pin_r, z + pin_r, cheeks))
    for mount in lay.servo_mounts.values():
        y0, y1, z0, z1 = servo_pocket_bounds(design, mount["pivot"])
        over = (s.tab_span_mm - s.body_length_mm) / 2
        out.append((y0 - over - wall, y1 + over + wall, z0 - wall, z1 + wall, frozenset({mount["side"]})))
    mm = dev.marker_mount  # the marker mount's pilot holes in the cheeks' top edges (issue 19)
    for y in mm.screw_y_mm:
        r = mm.pilot_radius_mm + wall
        out.append((y - r, y + r, mm.underside_z_mm - mm.pilot_depth_mm - wall, mm.underside_z_mm, both))
    m = fr.fastener_head_diameter_mm
    y0, y1 = lay.frame_y_mm
    for y in (y0 + m, y1 - m):  # mounting holes in the base plate, under the cheeks
        out.append((y - m / 2 - wall, y + m / 2 + wall, lay.frame_z_mm[0], lay.plate_top_z_mm + m / 2, both))
    return out


def frame_joint(dev: "Device") -> FrameJoint:
    """The cut and its screws (pure math); raises GeometryError if no cut clears every feature."""
    design, lay = dev.design, dev.layout
    fr, fit = design.frame, design.print_fit
    c = fit.clearance_mm
    d = fr.fastener_diameter_mm
    af, nut_t = hex_nut(d)
    wall = dev.eye_wall_mm
    grip_rear, grip_front = 2 * wall, 2 * wall
    need = grip_rear + grip_front + nut_t + 1.0
    length = next((L for L in SCREW_LENGTHS_MM if L >= need), None)
    if length is None:
        raise GeometryError("frame", "frame joint", f"the joint needs a screw of {need:.1f} mm, longer than stock")
    head_d, head_h = fr.fastener_head_diameter_mm, d  # ISO 4762: head height = nominal diameter
    corner_r = af / math.sqrt(3.0)  # nut's corner radius
    # the screw axis sits far enough from the cheek's inner face for the nut trap and a wall
    inset = wall + corner_r + c
    if inset + d / 2 + c > lay.cheek_thickness_mm:
        raise GeometryError("frame", "frame joint", f"the cheeks ({lay.cheek_thickness_mm:.2f} mm) are too thin for "
                            f"an M{d:g} nut trap and a wall", f"frame cheeks at least {inset + d / 2 + c:.2f} mm")
    (z0, z1) = lay.frame_z_mm
    half = max(head_d / 2, af / 2) + c + wall
    zs = (lay.plate_top_z_mm + half, z1 - half)
    screws = []
    for cheek, inner, sgn in (("left", lay.left_cheek_inner_x_mm, -1.0), ("right", lay.right_cheek_inner_x_mm, 1.0)):
        for z in zs[:SCREWS_PER_CHEEK]:
            screws.append((inner + sgn * inset, z, cheek))
    proto = FrameJoint(0.0, tuple(screws), d, float(length), head_d, head_h, af, nut_t, c, grip_rear, grip_front,
                       {"left": lay.left_cheek_outer_x_mm, "right": lay.right_cheek_outer_x_mm})
    lo, hi = proto.extent_y_mm  # relative to the cut
    zhalf = half - wall
    every = _keep_clear(dev)
    in_the_way = [b for b in every
                  if any(cheek in b[4] and z + zhalf > b[2] and z - zhalf < b[3] for _, z, cheek in screws)]
    y0, y1 = lay.frame_y_mm
    mid = (y0 + y1) / 2

    def cuts(boxes):
        # candidates: the middle, and every place where the joint just clears a box
        candidates = [mid] + [a - hi - 0.01 for a, *_ in boxes] + [b - lo + 0.01 for _, b, *_ in boxes]
        return [y for y in candidates if y0 + wall < y + lo and y + hi < y1 - wall and
                all(y + hi <= b[0] or y + lo >= b[1] for b in boxes)]

    # a cut clear of every feature whatever its height (a clean joint face) if there is one, else one
    # clear of the features at the screws' heights
    ok = cuts(every) or cuts(in_the_way)
    if not ok:
        raise GeometryError("frame", "frame joint", "no cut across the frame clears every bore, pocket and hole",
                            "move the servos or pivots apart along y")
    split = min(ok, key=lambda y: (abs(y - mid), y))
    return FrameJoint(split, *[getattr(proto, f) for f in FrameJoint.__dataclass_fields__ if f != "split_y_mm"])


@dataclass(frozen=True)
class ClampNutTraps:
    """Nut traps for the motor clamp's two screws, in the left cheek (issue 11).

    The clamp's screws pass through the left cheek on the driven roller's axis height; inside the
    cheek there is no room for a nut (the roller's end is ``motor_gap_mm`` away), so each nut sits
    in a slot in the middle of the cheek's thickness that opens into the motor pocket: the nuts go
    in through the pocket before the motor does."""

    holes_y_mm: tuple[float, float]
    z_mm: float
    x_mm: tuple[float, float]  # the slot's faces along the screw
    reach_y_mm: float  # from the pocket's side wall to beyond the hole by a nut's corner
    pocket_half_mm: float
    screw_length_mm: float
    nut_across_flats_mm: float


def clamp_nut_traps(dev: "Device") -> ClampNutTraps:
    design, lay = dev.design, dev.layout
    c, d = design.print_fit.clearance_mm, design.frame.fastener_diameter_mm
    af, nut_t = hex_nut(d)
    clamp = dev.motor_clamp
    mid = (lay.left_cheek_outer_x_mm + lay.left_cheek_inner_x_mm) / 2
    x0, x1 = mid - nut_t / 2 - c, mid + nut_t / 2 + c
    need = clamp.wall_mm + (x1 - lay.left_cheek_outer_x_mm) + 1.0
    # the tip must stay 0.5 mm short of the driven roller's end
    room = clamp.wall_mm + lay.cheek_thickness_mm + lay.motor_gap_mm - 0.5
    length = next((L for L in SCREW_LENGTHS_MM if need <= L <= room), None)
    if length is None:  # no stock length fits: cut one to length (the BOM says so)
        length = math.floor(max(need, min(room, need + 1.0)) * 2) / 2
    half = design.roller_motor.body_width_mm / 2 + c
    corner = af / math.sqrt(3.0) + c
    return ClampNutTraps((-clamp.hole_offset_mm, clamp.hole_offset_mm), lay.driven_axis_z_mm, (x0, x1),
                         clamp.hole_offset_mm + corner, half, float(length), af)
