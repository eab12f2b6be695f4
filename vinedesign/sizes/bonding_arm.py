"""Sizes of the bonding arm part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.bonding_arm` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations


from vinedesign.design import Design
from vinedesign.sizes.pivot_bar import PivotBarDims, pivot_bar_dims


def bonding_arm_dims(design: Design, eye_wall_mm: float) -> PivotBarDims:
    b = design.bonding_arm
    # body on local +z: placed pointing upstream (turned ~180 deg about x) the body hangs below the pad face
    return pivot_bar_dims(b.length_mm, b.width_mm, b.thickness_mm, +1, design.frame.fastener_diameter_mm,
                          design.print_fit.clearance_mm, eye_wall_mm)
