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

from dataclasses import dataclass
from typing import TYPE_CHECKING

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device
    from vinedesign.device.layout import Layout

PART = "tape_guide"


@dataclass(frozen=True)
class TapeGuideDims:
    slot_width_mm: float
    slot_height_mm: float
    slot_centre_z_mm: float
    post_width_mm: float
    post_depth_mm: float
    height_mm: float
    foot_depth_mm: float
    foot_thickness_mm: float
    hole_radius_mm: float
    hole_offset_y_mm: float


def post_depth_mm(eye_wall_mm: float) -> float:
    """Depth of the guide's post along the feed (mm): the eye's walls and 4 mm of bearing for the tape."""
    return 2 * eye_wall_mm + 4.0


def tape_guide_dims(design: Design, lay: "Layout", eye_wall_mm: float) -> TapeGuideDims:
    t, fit, fr = design.tape, design.print_fit, design.frame
    c, wall = fit.clearance_mm, eye_wall_mm
    slot_w = t.width_mm + 2 * c
    slot_h = t.thickness_mm + 2 * c + 0.5
    centre = lay.tape_level_z_mm - t.thickness_mm / 2 - lay.plate_top_z_mm
    hole_r = fr.fastener_diameter_mm / 2 + c
    head_r = fr.fastener_head_diameter_mm / 2
    post_d = post_depth_mm(wall)
    return TapeGuideDims(slot_w, slot_h, centre, slot_w + 2 * wall, post_d, centre + slot_h / 2 + wall,
                         post_d + 4 * (head_r + c) + 2 * wall, fr.wall_mm, hole_r, post_d / 2 + head_r + c + wall / 2)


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
