"""Sizes of the linkage part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.linkage` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from vinedesign.design import Design
from vinedesign.model.linkage import coupler_length_mm

if TYPE_CHECKING:
    from vinedesign.device.layout import Layout


@dataclass(frozen=True)
class LinkDims:
    thickness_mm: float
    hub_radius_mm: float
    pin_radius_mm: float
    pin_bore_radius_mm: float
    clearance_mm: float
    support_crank_mm: float
    bonding_crank_mm: float
    coupler_mm: float  # hole to hole, the standby distance between the crank tips


def link_dims(design: Design, lay: "Layout", eye_wall_mm: float) -> LinkDims:
    """Sizes of the cranks and the coupler: pin eyes of ``eye_wall_mm`` around the pin bore."""
    pin_r = design.frame.fastener_diameter_mm / 2.0
    c = design.print_fit.clearance_mm
    b = design.bonding_arm
    coupler = coupler_length_mm(lay.support_pivot, lay.bonding_pivot, b.support_crank_mm, b.bonding_crank_mm)
    return LinkDims(lay.link_thickness_mm, pin_r + c + eye_wall_mm, pin_r, pin_r + c, c,
                    b.support_crank_mm, b.bonding_crank_mm, coupler)
