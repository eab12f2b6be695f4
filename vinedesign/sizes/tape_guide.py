"""Sizes of the tape guide part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.tape_guide` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from vinedesign.design import Design

if TYPE_CHECKING:
    from vinedesign.device.layout import Layout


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
