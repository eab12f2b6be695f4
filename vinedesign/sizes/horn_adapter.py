"""Sizes of the horn adapter part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.horn_adapter` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vinedesign.design import Design

if TYPE_CHECKING:
    from vinedesign.device.layout import Layout

PIN_ENGAGEMENT_MM = 4.0


@dataclass(frozen=True)
class HornAdapterDims:
    radius_mm: float
    length_mm: float
    spline_bore_radius_mm: float
    spline_depth_mm: float
    pin_bore_radius_mm: float
    pin_depth_mm: float


def horn_adapter_dims(design: Design, lay: "Layout", eye_wall_mm: float) -> HornAdapterDims:
    s, fit = design.servo, design.print_fit
    c = fit.clearance_mm
    wall = eye_wall_mm
    spline_r = s.spline_diameter_mm / 2 + c
    pin_r = design.frame.fastener_diameter_mm / 2 + c
    # from the servo's top face, inside the cheek, to past the cheek's inner face
    inside = lay.cheek_thickness_mm - (s.body_height_mm - s.tab_height_mm - s.tab_thickness_mm)
    length = inside + PIN_ENGAGEMENT_MM
    spline_depth = s.spline_length_mm
    pin_depth = length - spline_depth - fit.min_wall_mm
    return HornAdapterDims(np.maximum(spline_r, pin_r) + wall, length, spline_r, spline_depth, pin_r, pin_depth)
