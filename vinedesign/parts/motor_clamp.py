"""The roller motor clamp: holds the N20-style gear motor against the frame's left cheek.

The motor's gearbox passes through a pocket in the left cheek on the driven roller's axis, its
output face flush with the cheek's inner face, so its D-shaft reaches into the driven roller's
D-bore. The clamp is a cap over the part of the motor (gearbox, motor, encoder) that sticks out
of the cheek: a pocket of the motor's cross-section plus the fit clearance, open towards the
cheek, and a flange with two fastener holes.

Local frame: the motor axis is local +z pointing into the cheek; z = 0 is the cheek's outer face;
the cap extends to negative z.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "motor_clamp"


def build(device: "Device") -> Solid:
    d = device.motor_clamp
    k = Kernel(PART, device.chord_error_mm)
    outer_w, outer_h = d.pocket_w_mm + 2 * d.wall_mm, d.pocket_h_mm + 2 * d.wall_mm
    cap = k.box((outer_w, outer_h, d.pocket_depth_mm + d.wall_mm), step="cap").translate(
        (-outer_w / 2, -outer_h / 2, -(d.pocket_depth_mm + d.wall_mm)))
    flange = k.box((d.flange_span_mm, outer_h, d.wall_mm), step="flange").translate(
        (-d.flange_span_mm / 2, -outer_h / 2, -d.wall_mm))
    pocket = k.box((d.pocket_w_mm, d.pocket_h_mm, d.pocket_depth_mm + 1.0), step="motor pocket").translate(
        (-d.pocket_w_mm / 2, -d.pocket_h_mm / 2, -d.pocket_depth_mm))
    holes = [k.hole(d.hole_radius_mm, d.wall_mm + 2.0, step="flange hole").translate((s * d.hole_offset_mm, 0, -d.wall_mm - 1.0))
             for s in (-1, 1)]
    return cap.union(flange, step="join flange").difference(pocket, *holes, step="cut pocket and holes")
