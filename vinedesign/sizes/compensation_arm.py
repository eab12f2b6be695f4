"""Sizes of the compensation arm part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.compensation_arm` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations


from vinedesign.design import Design
from vinedesign.sizes.pivot_bar import PivotBarDims, pivot_bar_dims


def compensation_arm_dims(design: Design, eye_wall_mm: float) -> PivotBarDims:
    c = design.compensation_arm
    return pivot_bar_dims(c.length_mm, c.pad_width_mm, c.thickness_mm, +1, design.frame.fastener_diameter_mm,
                          design.print_fit.clearance_mm, eye_wall_mm)
