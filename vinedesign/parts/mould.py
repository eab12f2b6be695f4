"""A two-part casting mould for the rubber sleeve: a cup with a core pin, and a lid.

The cup is a cylinder with an annular well whose walls are the sleeve's outer surface and whose
centre pin is the sleeve's inner surface, so the well *is* the sleeve: cavity volume equals
sleeve volume (tested). The well's circles use the same facets as the sleeve's. The builder
pours rubber into the well through the lid's pour hole; the vent hole lets air out. The lid's
skirt slides over the cup with the fit clearance and its plate closes the well flush with the
pin's top.

Both parts print without support: the cup on its floor, the lid on its plate.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid

if TYPE_CHECKING:
    from vinedesign.device import Device

CUP = "sleeve_mould_cup"
LID = "sleeve_mould_lid"


def build_cup(device: "Device") -> Solid:
    d = device.mould
    k = Kernel(CUP, device.chord_error_mm)
    body = k.cylinder(d.cup_radius_mm, d.cup_height_mm, step="cup body")
    well = k.cylinder(d.well_outer_radius_mm, d.well_depth_mm + 1.0, step="well").translate((0, 0, d.wall_mm))
    pin = k.cylinder(d.well_inner_radius_mm, d.well_depth_mm + 0.1, step="core pin").translate((0, 0, d.wall_mm - 0.1))
    return body.difference(well, step="cut well").union(pin, step="add core pin")


def build_lid(device: "Device") -> Solid:
    d = device.mould
    k = Kernel(LID, device.chord_error_mm)
    plate = k.cylinder(d.lid_radius_mm, d.wall_mm + d.skirt_height_mm, step="lid plate")
    skirt_cut = k.hole(d.skirt_inner_radius_mm, d.skirt_height_mm + 1.0, step="skirt bore").translate(
        (0, 0, d.wall_mm))
    ports = [
        k.hole(d.port_radius_mm, d.wall_mm + 2.0, step=f"{name} hole").translate(
            (d.port_circle_radius_mm * math.cos(a), d.port_circle_radius_mm * math.sin(a), -1.0))
        for name, a in (("pour", 0.0), ("vent", math.pi))
    ]
    return plate.difference(skirt_cut, *ports, step="cut skirt and ports")
