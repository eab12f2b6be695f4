"""Bought parts ("vitamins"): servos, the roller motor, pins and shafts.

They are not printed and get no STL, but they take part in the assembly, its picture and its
collision check, built from the design's catalogue dimensions at nominal size (no clearance:
the printed parts around them carry it).
"""

from __future__ import annotations

import numpy as np

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid


def servo_body(design: Design) -> Solid:
    """A servo in its own frame: output axis = local z through the origin, body bottom at z = 0,
    body length along +x with the output ``shaft_offset_mm`` from the body's -x end."""
    s = design.servo
    k = Kernel("servo", design.print_fit.chord_error_mm)
    x0 = -s.shaft_offset_mm
    body = k.box((s.body_length_mm, s.body_width_mm, s.body_height_mm), step="servo body").translate(
        (x0, -s.body_width_mm / 2, 0.0))
    overhang = (s.tab_span_mm - s.body_length_mm) / 2
    tabs = k.box((s.tab_span_mm, s.body_width_mm, s.tab_thickness_mm), step="servo tabs").translate(
        (x0 - overhang, -s.body_width_mm / 2, s.tab_height_mm))
    spline = k.cylinder(s.spline_diameter_mm / 2, s.spline_length_mm + 0.1, step="servo spline").translate(
        (0, 0, s.body_height_mm - 0.1))
    return k.union_all([body, tabs, spline], step="servo")


def roller_motor(design: Design) -> Solid:
    """The gear motor in its own frame: output axis = local +z, gearbox face at z = 0, body at z < 0
    (width along x, height along y), D-shaft at z in [0, shaft_length] with its flat on the local +x side."""
    m = design.roller_motor
    k = Kernel("roller_motor", design.print_fit.chord_error_mm)
    length = m.body_length_mm + m.encoder_length_mm
    body = k.box((m.body_width_mm, m.body_height_mm, length), step="motor body").translate(
        (-m.body_width_mm / 2, -m.body_height_mm / 2, -length))
    r = m.shaft_diameter_mm / 2
    shaft = k.cylinder(r, m.shaft_length_mm + 0.1, step="motor shaft").translate((0, 0, -0.1))
    keep = m.shaft_flat_mm - r
    side = k.box((2 * r + keep + 1.0, 4 * r, m.shaft_length_mm + 1.0), step="shaft flat").translate(
        (-2 * r - 1.0, -2 * r, -0.5))
    return body.union(shaft.intersection(side, step="D-shaft"), step="motor")


def rod(design: Design, name: str, diameter: float, x0: float, x1: float, y: float, z: float) -> Solid:
    """A steel pin or shaft along x, from x0 to x1, on the axis (y, z)."""
    k = Kernel(name, design.print_fit.chord_error_mm)
    return k.cylinder(diameter / 2, x1 - x0, step="rod").rotate((0, 90, 0)).translate((x0, y, z))


def frame_from_columns(x_axis, y_axis, z_axis, origin) -> np.ndarray:
    """A 4x4 placement whose local axes map onto the given world directions."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x_axis, y_axis, z_axis, origin
    return m
