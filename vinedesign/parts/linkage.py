"""The linkage that turns the bonding arm opposite to the support arms from one servo.

Three parts (kinematics in :mod:`vinedesign.model.linkage`): the support crank, fixed on the
support-arm pin and pointing down in standby; the bonding crank, fixed on the bonding-arm pin and
pointing up; and the coupler link between their tips. Each crank carries a printed crank pin at
its tip that passes through the coupler's hole (pin plus the fit clearance).

Local frames: a crank's ``pivot`` frame has the pivot axis along x, the crank along +y, the plate
in x in [0, t]; the coupler's frame has its first hole at the origin and runs along +y.
"""

from __future__ import annotations

from dataclasses import dataclass

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.pivot_bar import build_link_plate

SUPPORT_CRANK = "support_crank"
BONDING_CRANK = "bonding_crank"
COUPLER = "coupler_link"


@dataclass(frozen=True)
class LinkDims:
    thickness_mm: float
    hub_radius_mm: float
    pin_radius_mm: float
    pin_bore_radius_mm: float
    clearance_mm: float


def link_dims(design: Design) -> LinkDims:
    from vinedesign.assembly.layout import layout

    lay = layout(design)
    pin_r = design.frame.fastener_diameter_mm / 2.0
    c = design.print_fit.clearance_mm
    return LinkDims(lay.link_thickness_mm, pin_r + c + max(design.print_fit.min_wall_mm, 1.5), pin_r, pin_r + c, c)


def _crank(design: Design, part: str, length: float) -> Solid:
    d = link_dims(design)
    k = Kernel(part, design.print_fit.chord_error_mm)
    plate = build_link_plate(k, length, d.hub_radius_mm, d.thickness_mm, (d.pin_bore_radius_mm, 0.0), "crank plate")
    pin_len = d.clearance_mm + d.thickness_mm + 0.5  # through the coupler, 0.5 mm proud
    pin = k.cylinder(d.pin_radius_mm, pin_len + 0.1, step="crank pin").rotate((0, 90, 0)).translate(
        (d.thickness_mm - 0.1, length, 0.0))
    return plate.union(pin, step="join crank pin")


def build_support_crank(design: Design) -> Solid:
    return _crank(design, SUPPORT_CRANK, design.bonding_arm.support_crank_mm)


def build_bonding_crank(design: Design) -> Solid:
    return _crank(design, BONDING_CRANK, design.bonding_arm.bonding_crank_mm)


def build_coupler(design: Design) -> Solid:
    from vinedesign.assembly.layout import layout
    from vinedesign.model.linkage import coupler_length_mm

    lay = layout(design)
    d = link_dims(design)
    length = coupler_length_mm(lay.support_pivot, lay.bonding_pivot, lay.support_crank_mm, lay.bonding_crank_mm)
    k = Kernel(COUPLER, design.print_fit.chord_error_mm)
    return build_link_plate(k, length, d.hub_radius_mm, d.thickness_mm,
                            (d.pin_bore_radius_mm, d.pin_bore_radius_mm), "coupler plate")
