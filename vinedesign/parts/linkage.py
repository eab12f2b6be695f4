"""The linkage that turns the bonding arm opposite to the support arms from one servo.

Three parts (kinematics in :mod:`vinedesign.model.linkage`): the support crank, fixed on the
support-arm pin and pointing down in standby; the bonding crank, fixed on the bonding-arm pin and
pointing up; and the coupler link between their tips. Each crank carries a printed crank pin at
its tip that passes through the coupler's hole (pin plus the fit clearance).

Local frames: a crank's ``pivot`` frame has the pivot axis along x, the crank along +y, the plate
in x in [0, t]; the coupler's frame has its first hole at the origin and runs along +y.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.pivot_bar import build_link_plate

if TYPE_CHECKING:
    from vinedesign.device import Device

SUPPORT_CRANK = "support_crank"
BONDING_CRANK = "bonding_crank"
COUPLER = "coupler_link"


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
