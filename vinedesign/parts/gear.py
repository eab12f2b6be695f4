"""Side gears: the involute spur gear pair that keeps the two rollers from slipping.

The paper: "A DC motor drives these rollers, with side-mounted gears to prevent relative
slippage between them." Both gears are equal, so for them to mesh their pitch diameter equals
the roller centre distance (a design rule, :func:`vinedesign.design.rules.side_gears_mesh`).

Layers, as in bd_warehouse: the tooth profile (1D flank curves) -> the gear outline (2D) -> the
gear (3D extrusion with a hexagon bore that fits the roller's hub).

Standard involute geometry (ISO 21771 / any gear text, e.g. Dudley's *Handbook of Practical Gear
Design*), module ``m``, teeth ``z``, pressure angle ``a``:

* pitch radius ``r_p = m z / 2``, base radius ``r_b = r_p cos a``;
* addendum ``m``: tip radius ``r_a = r_p + m``; dedendum ``1.25 m``: root radius ``r_f = r_p - 1.25 m``;
* involute function ``inv(t) = tan t - t``; at radius ``rho >= r_b`` the profile's pressure angle is
  ``a_rho = acos(r_b / rho)``;
* tooth half-thickness angle at radius ``rho``: ``psi(rho) = psi_p + inv(a) - inv(a_rho)`` with
  ``psi_p = s_p / (2 r_p)`` and ``s_p`` the tooth thickness on the pitch circle.

Backlash from the fit clearance (vinedesign's choice): the gap between the non-working flanks of
the meshing pair, measured along the pitch circle, equals ``print_fit.clearance_mm``; each gear's
tooth is thinned by half of it, ``s_p = pi m / 2 - clearance / 2``. Below the base circle (when
``r_f < r_b``) the flank continues radially down to the root circle.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from vinedesign.errors import GeometryError
from vinedesign.kernel import Kernel, Solid, arc_points
from vinedesign.sizes.gear import GearDims, flank_radii, hexagon

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "side_gear"


def gear_outline(g: GearDims, chord_error_mm: float) -> np.ndarray:
    """The closed, counter-clockwise outline of the gear (k, 2), tooth 0 centred on +x."""
    if g.tip_half_angle <= 0.0:
        raise GeometryError(PART, "tooth profile", "the teeth come to a point below the tip circle",
                            "use more teeth or a larger pressure angle")
    rho = flank_radii(g, chord_error_mm)
    psi = g.half_thickness_angle(rho)
    radial = g.root_radius_mm < g.base_radius_mm
    pitch = 2.0 * math.pi / g.teeth
    pts: list[np.ndarray] = []
    for k in range(g.teeth):
        c = k * pitch
        # flank on the clockwise side of the tooth, going out (angle c - psi)
        right = np.column_stack([rho * np.cos(c - psi), rho * np.sin(c - psi)])
        left = np.column_stack([rho * np.cos(c + psi), rho * np.sin(c + psi)])[::-1]
        if radial:
            a0 = c - psi[0]
            pts.append(np.array([[g.root_radius_mm * math.cos(a0), g.root_radius_mm * math.sin(a0)]]))
        pts.append(right)
        tip = arc_points(g.tip_radius_mm, c - psi[-1], c + psi[-1], chord_error_mm)[1:-1]
        pts.append(tip)
        pts.append(left)
        a1 = c + psi[0]
        if radial:
            pts.append(np.array([[g.root_radius_mm * math.cos(a1), g.root_radius_mm * math.sin(a1)]]))
        # root arc to the next tooth's first flank point
        a2 = (k + 1) * pitch - psi[0]
        root = arc_points(g.root_radius_mm, a1, a2, chord_error_mm)[1:-1]
        pts.append(root)
    return np.vstack(pts)


def build(device: "Device", part: str = PART) -> Solid:
    """One side gear in print orientation: axis along +z, faces at z = 0 and z = face width."""
    g = device.gear
    k = Kernel(part, device.chord_error_mm)
    outline = gear_outline(g, k.chord_error_mm)
    return k.extrude([outline, hexagon(g.bore_hex_across_flats_mm)], g.face_width_mm, step="extrude tooth outline")
