"""The two rollers: printed cores that carry the rubber sleeves, feed the tube and seal the nip.

The paper: "two adjacent 3D-printed rollers with an intermediate rubber layer. A DC motor drives
these rollers, with side-mounted gears to prevent relative slippage between them."

Each roller, in its own frame (axis along +z, printed standing on its motor end at z = 0):

* a shoulder of diameter ``core + rubber thickness`` and width ``shoulder_width_mm`` at each end,
  holding the sleeve axially; the far shoulder's face toward the seat is a cone at
  :data:`~vinedesign.parts.printable.PEAK_DEG` from the axis (from the core's radius out to the
  shoulder's, over at most the shoulder's width) so that the roller prints without supports
  (issue 24);
* between them the seat: the core, diameter ``core_diameter_mm``, length ``rollers.length_mm``,
  on which the rubber sleeve sits;
* a hexagon hub of length ``gear_face_width_mm`` beyond the far shoulder, on which the side gear
  slides.

The *idler*'s hub is turned about the axis by the lower gear's mesh phase
(:attr:`~vinedesign.parts.gear.GearDims.lower_mesh_phase_deg`), so the one side-gear part sits on
both hubs with its teeth in mesh.

The *driven* roller (upper, on the motor) has a D-bore of depth ``motor_coupling_depth_mm`` at
z = 0 for the motor's D-shaft and a blind shaft bore from the hub end down to the roller's
middle (genus 0). The *idler* roller has a shaft bore right through (genus 1). Every bore gets
the fit clearance on its radius and is circumscribed, so it never prints undersized.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.printable import ledge_cone
from vinedesign.sizes.gear import hexagon
from vinedesign.sizes.roller import RollerDims

if TYPE_CHECKING:
    from vinedesign.device import Device

DRIVEN = "roller_driven"
IDLER = "roller_idler"


def _body(d: RollerDims, k: Kernel, hub_phase_deg: float = 0.0) -> Solid:
    """Shoulders, seat and hexagon hub as one solid (revolved profile plus extruded hub).

    The hub is turned ``hub_phase_deg`` about the axis (the idler's, to match its gear's mesh phase)."""
    rs, rc = d.shoulder_diameter_mm / 2.0, d.core_diameter_mm / 2.0
    z0, z1 = d.seat_z_mm
    zb = d.body_length_mm
    # issue 24: the far shoulder's face toward the seat is a cone, not a flat ledge, so the
    # roller prints standing on its motor end without supports; the seat keeps its length and the
    # cone still stops the sleeve's end (it starts at the core's radius)
    h, run = ledge_cone(rs - rc, d.shoulder_width_mm)
    far = [[rc, z1], [rc + run, z1 + h]] + ([[rs, z1 + h]] if rc + run < rs - 1e-9 else []) + \
        ([[rs, zb]] if z1 + h < zb - 1e-9 else [])
    profile = np.array([[0.0, 0.0], [rs, 0.0], [rs, z0], [rc, z0], *far, [0.0, zb]])
    body = k.revolve(profile, step="revolve core and shoulders", radius_for_segments=rs)
    # the hub overlaps the body by 0.1 mm so the union is one solid, never two touching faces
    hub = k.extrude([hexagon(d.hub_across_flats_mm)], d.hub_length_mm + 0.1, step="hexagon hub").rotate(
        (0, 0, float(hub_phase_deg))).translate((0, 0, zb - 0.1))
    return body.union(hub, step="join hub to core")


def _d_bore(d: RollerDims, k: Kernel, depth: float) -> Solid:
    """Cutter for the motor D-shaft: a circumscribed round bore cut by the flat (with clearance)."""
    r = d.motor_bore_diameter_mm / 2.0
    round_bore = k.hole(r, depth + 0.1, step="motor bore").translate((0, 0, -0.1))
    # the flat lies at (flat - radius) from the axis; keep everything on the round side of it
    keep_to = d.motor_bore_flat_mm - r
    side = k.box((4 * r, 2 * r + keep_to + 1.0, depth + 0.4), step="motor bore flat").translate(
        (-2 * r, -2 * r - 1.0, -0.2))
    return round_bore.intersection(side, step="motor D-bore")


def build_driven(device: "Device") -> Solid:
    """The driven roller: D-bore for the motor shaft at z = 0, blind shaft bore from the hub end."""
    d = device.roller
    k = Kernel(DRIVEN, device.chord_error_mm)
    body = _body(d, k)
    depth = d.driven_shaft_bore_depth_mm
    shaft = k.hole(d.shaft_bore_diameter_mm / 2.0, depth + 0.1, step="shaft bore").translate(
        (0, 0, d.total_length_mm - depth))
    return body.difference(_d_bore(d, k, d.motor_bore_depth_mm), shaft, step="cut bores")


def build_idler(device: "Device") -> Solid:
    """The idler roller: a shaft bore right through."""
    d = device.roller
    k = Kernel(IDLER, device.chord_error_mm)
    body = _body(d, k, device.gear.lower_mesh_phase_deg)
    shaft = k.hole(d.shaft_bore_diameter_mm / 2.0, d.total_length_mm + 2.0, step="shaft bore").translate((0, 0, -1.0))
    return body.difference(shaft, step="cut shaft bore")
