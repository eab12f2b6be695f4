"""Servo horn adapters (one per servo): couple a servo's output spline to an arm's pin.

A round boss along the servo axis, local +z from the servo's top face: a blind spline bore
(spline plus the fit clearance) from z = 0, a blind pin bore from the far end, and a web of
``print_fit.min_wall_mm`` between them. It sits in the servo pocket of the frame's cheek and
reaches past the cheek's inner face by ``PIN_ENGAGEMENT_MM`` so the pin can enter it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "servo_horn_adapter"


def build(device: "Device") -> Solid:
    d = device.horn_adapter
    k = Kernel(PART, device.chord_error_mm)
    boss = k.cylinder(d.radius_mm, d.length_mm, step="boss")
    spline = k.hole(d.spline_bore_radius_mm, d.spline_depth_mm + 0.1, step="spline bore").translate((0, 0, -0.1))
    pin = k.hole(d.pin_bore_radius_mm, d.pin_depth_mm + 0.1, step="pin bore").translate(
        (0, 0, d.length_mm - d.pin_depth_mm))
    return boss.difference(spline, pin, step="cut bores")
