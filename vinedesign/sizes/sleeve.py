"""Sizes of the sleeve part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.sleeve` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass

from vinedesign.design import Design


@dataclass(frozen=True)
class SleeveDims:
    inner_diameter_mm: float
    outer_diameter_mm: float
    length_mm: float


def sleeve_dims(design: Design) -> SleeveDims:
    r = design.rollers
    return SleeveDims(r.core_diameter_mm, r.core_diameter_mm + 2.0 * r.rubber_thickness_mm, r.length_mm)
