"""Sizes of the motor clamp part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.motor_clamp` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vinedesign.design import Design

if TYPE_CHECKING:
    from vinedesign.device.layout import Layout


@dataclass(frozen=True)
class MotorClampDims:
    pocket_w_mm: float
    pocket_h_mm: float
    pocket_depth_mm: float
    wall_mm: float
    flange_span_mm: float
    hole_radius_mm: float
    hole_offset_mm: float


def motor_clamp_dims(design: Design, lay: "Layout") -> MotorClampDims:
    m, fit, fr = design.roller_motor, design.print_fit, design.frame
    c = fit.clearance_mm
    wall = np.maximum(fr.wall_mm, 2 * fit.min_wall_mm)
    protrude = m.body_length_mm + m.encoder_length_mm - lay.cheek_thickness_mm
    hole_r = fr.fastener_diameter_mm / 2 + c
    offset = m.body_width_mm / 2 + c + wall + fr.fastener_head_diameter_mm / 2 + c
    return MotorClampDims(m.body_width_mm + 2 * c, m.body_height_mm + 2 * c, protrude + c, wall,
                          2 * (offset + fr.fastener_head_diameter_mm / 2 + wall), hole_r, offset)
