"""Sizes of the frame part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.frame` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations


from vinedesign.design import Design


def servo_pocket_bounds(design: Design, pivot: tuple[float, float]) -> tuple[float, float, float, float]:
    """(y0, y1, z0, z1) of a servo pocket: the body's outline plus the clearance."""
    s, c = design.servo, design.print_fit.clearance_mm
    y0 = pivot[0] - s.shaft_offset_mm - c
    y1 = pivot[0] - s.shaft_offset_mm + s.body_length_mm + c
    return y0, y1, pivot[1] - s.body_width_mm / 2 - c, pivot[1] + s.body_width_mm / 2 + c
