"""Servo horn adapters (one per servo): couple a servo's output spline to an arm's pin.

A round boss along the servo axis, local +z from the servo's top face: a blind spline bore
(spline plus the fit clearance) from z = 0, a blind pin bore from the far end, and a web of
``print_fit.min_wall_mm`` between them. It sits in the servo pocket of the frame's cheek and
reaches past the cheek's inner face by ``PIN_ENGAGEMENT_MM`` so the pin can enter it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device
    from vinedesign.device.layout import Layout

PART = "servo_horn_adapter"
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


def build(device: "Device") -> Solid:
    d = device.horn_adapter
    k = Kernel(PART, device.chord_error_mm)
    boss = k.cylinder(d.radius_mm, d.length_mm, step="boss")
    spline = k.hole(d.spline_bore_radius_mm, d.spline_depth_mm + 0.1, step="spline bore").translate((0, 0, -0.1))
    pin = k.hole(d.pin_bore_radius_mm, d.pin_depth_mm + 0.1, step="pin bore").translate(
        (0, 0, d.length_mm - d.pin_depth_mm))
    return boss.difference(spline, pin, step="cut bores")
