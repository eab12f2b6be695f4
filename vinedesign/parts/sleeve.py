"""The rubber sleeve: the elastic layer on each roller core that seals the nip.

The paper: "a rubber layer that provides elasticity between the rollers effectively
accommodating thickness variations while maintaining an air-tight seal." One sleeve per
roller, cast in the mould of :mod:`vinedesign.parts.mould`.

A tube of inner diameter ``rollers.core_diameter_mm`` (it is stretched onto the seat; no fit
clearance, since rubber grips by being the same size or smaller), outer diameter
``core + 2 x rubber_thickness_mm`` and length ``rollers.length_mm`` (the seat between the
shoulders). Casting shrinkage is not compensated: cast silicones shrink well under 1 %.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid, arc_points

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "rubber_sleeve"


def annulus(k: Kernel, inner_r: float, outer_r: float):
    """Outlines of a ring: outer circle and inner circle, each at its own chord-error resolution."""
    outer = arc_points(outer_r, 0.0, 2 * math.pi, k.chord_error_mm, endpoint=False)
    inner = arc_points(inner_r, 0.0, 2 * math.pi, k.chord_error_mm, endpoint=False)
    return [outer, inner]


def build(device: "Device") -> Solid:
    """The sleeve in print (and cast) orientation: axis along +z from z = 0."""
    d = device.sleeve
    k = Kernel(PART, device.chord_error_mm)
    return k.extrude(annulus(k, d.inner_diameter_mm / 2, d.outer_diameter_mm / 2), d.length_mm, step="extrude ring")
