"""Sizes of the support arm part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.support_arm` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations


from vinedesign.design import Design
from vinedesign.sizes.pivot_bar import PivotBarDims, pivot_bar_dims


def support_arm_dims(design: Design, eye_wall_mm: float) -> PivotBarDims:
    wi = design.wrinkle_inducer
    return pivot_bar_dims(wi.support_arm_length_mm, wi.support_arm_width_mm, wi.support_arm_thickness_mm, -1,
                          design.frame.fastener_diameter_mm, design.print_fit.clearance_mm, eye_wall_mm)
