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
from typing import TYPE_CHECKING

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid
from vinedesign.model.linkage import coupler_length_mm
from vinedesign.parts.pivot_bar import build_link_plate

if TYPE_CHECKING:
    from vinedesign.device import Device
    from vinedesign.device.layout import Layout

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


def _crank(device: "Device", part: str, length: float) -> Solid:
    d = device.link
    k = Kernel(part, device.chord_error_mm)
    plate = build_link_plate(k, length, d.hub_radius_mm, d.thickness_mm, (d.pin_bore_radius_mm, 0.0), "crank plate")
    pin_len = d.clearance_mm + d.thickness_mm + 0.5  # through the coupler, 0.5 mm proud
    pin = k.cylinder(d.pin_radius_mm, pin_len + 0.1, step="crank pin").rotate((0, 90, 0)).translate(
        (d.thickness_mm - 0.1, length, 0.0))
    return plate.union(pin, step="join crank pin")


def build_support_crank(device: "Device") -> Solid:
    return _crank(device, SUPPORT_CRANK, device.link.support_crank_mm)


def build_bonding_crank(device: "Device") -> Solid:
    return _crank(device, BONDING_CRANK, device.link.bonding_crank_mm)


def build_coupler(device: "Device") -> Solid:
    d = device.link
    k = Kernel(COUPLER, device.chord_error_mm)
    return build_link_plate(k, d.coupler_mm, d.hub_radius_mm, d.thickness_mm,
                            (d.pin_bore_radius_mm, d.pin_bore_radius_mm), "coupler plate")
