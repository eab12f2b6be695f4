"""Tape guides (one per tape): lay each tape at its quarter point, adhesive side up, under the arms.

The paper: "Two strips of tape are positioned with their non-adhesive sides facing downward and
adhesive sides facing upward on the bottom rollers." Each guide stands on the frame's base plate
upstream of the mechanism, centred on its tape's line x = +/- L/4 (from ``tape.angle_deg``; see
:func:`vinedesign.model.fold.support_arm_x_mm`), with an eye (a slot along y, tape width and
thickness plus the fit clearance on each side) at the tape's level below the support arms. A foot
with two fastener holes screws it to the plate.

Local frame: the foot's underside is z = 0 (the plate's top), the guide centred on x = y = 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "tape_guide"


def build(device: "Device") -> Solid:
    d = device.tape_guide
    k = Kernel(PART, device.chord_error_mm)
    post = k.box((d.post_width_mm, d.post_depth_mm, d.height_mm), step="post").translate(
        (-d.post_width_mm / 2, -d.post_depth_mm / 2, 0.0))
    foot = k.box((d.post_width_mm, d.foot_depth_mm, d.foot_thickness_mm), step="foot").translate(
        (-d.post_width_mm / 2, -d.foot_depth_mm / 2, 0.0))
    slot = k.box((d.slot_width_mm, d.post_depth_mm + 2.0, d.slot_height_mm), step="eye").translate(
        (-d.slot_width_mm / 2, -d.post_depth_mm / 2 - 1.0, d.slot_centre_z_mm - d.slot_height_mm / 2))
    holes = [k.hole(d.hole_radius_mm, d.foot_thickness_mm + 2.0, step="foot hole").translate((0, s * d.hole_offset_y_mm, -1.0))
             for s in (-1, 1)]
    return post.union(foot, step="join foot").difference(slot, *holes, step="cut eye and holes")
