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

from typing import TYPE_CHECKING

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.design import Design
from vinedesign.errors import GeometryError
from vinedesign.kernel import Kernel, Solid, arc_points

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "side_gear"


def involute(t):
    """The involute function ``inv(t) = tan(t) - t`` (t in radians)."""
    return np.tan(t) - t


@dataclass(frozen=True)
class GearDims:
    """Derived sizes of one side gear (mm, radians where named)."""

    module_mm: float
    teeth: int
    pressure_angle_rad: float
    backlash_mm: float
    face_width_mm: float
    bore_hex_across_flats_mm: float

    @property
    def pitch_radius_mm(self) -> float:
        return self.module_mm * self.teeth / 2.0

    @property
    def base_radius_mm(self) -> float:
        return self.pitch_radius_mm * np.cos(self.pressure_angle_rad)

    @property
    def tip_radius_mm(self) -> float:
        return self.pitch_radius_mm + self.module_mm

    @property
    def root_radius_mm(self) -> float:
        return self.pitch_radius_mm - 1.25 * self.module_mm

    @property
    def pitch_thickness_mm(self) -> float:
        """Tooth thickness along the pitch circle, thinned for backlash."""
        return math.pi * self.module_mm / 2.0 - self.backlash_mm / 2.0

    def half_thickness_angle(self, rho):
        """``psi(rho)``: half the angle a tooth subtends at radius ``rho`` (>= base radius)."""
        rho = np.asarray(rho, dtype=float)
        a_rho = np.arccos(np.clip(self.base_radius_mm / rho, -1.0, 1.0))
        psi_p = self.pitch_thickness_mm / (2.0 * self.pitch_radius_mm)
        return psi_p + involute(self.pressure_angle_rad) - involute(a_rho)

    @property
    def lower_mesh_phase_deg(self):
        """Turn of the lower gear about its axis (deg) so that a tooth gap faces the upper gear's tooth.

        The upper gear's tooth 0 points down at the mesh (180 deg in its frame); the lower gear turns
        ``(180 - pitch / 2) mod pitch``, ``pitch = 360 / teeth``. The idler roller's hexagon hub is
        turned by the same angle, so the one gear part fits both hubs (docs/end-device.md).
        """
        pitch = 360.0 / np.asarray(self.teeth, dtype=float)
        return (180.0 - pitch / 2.0) % pitch

    @property
    def tip_half_angle(self) -> float:
        """Half the angle a tooth subtends at the tip circle (rad); not positive: the teeth come to a point."""
        return self.half_thickness_angle(self.tip_radius_mm)


def gear_dims(design: Design) -> GearDims:
    r = design.rollers
    return GearDims(
        module_mm=r.gear_module_mm,
        teeth=r.gear_teeth,
        pressure_angle_rad=np.radians(r.gear_pressure_angle_deg),
        backlash_mm=design.print_fit.clearance_mm,
        face_width_mm=r.gear_face_width_mm,
        bore_hex_across_flats_mm=r.hub_hex_across_flats_mm + 2.0 * design.print_fit.clearance_mm,
    )


def flank_radii(g: GearDims, chord_error_mm: float) -> np.ndarray:
    """Radii at which one involute flank is sampled, from max(base, root) to tip.

    The involute's tangent turns by ``dt`` per unit roll angle ``t`` and its radius of curvature
    is ``r_b t``; a facet spanning ``dt`` deviates by about ``r_b t dt^2 / 8``, so
    ``dt = sqrt(8 e / (r_b t_tip))`` keeps every facet within the chord error ``e``.
    """
    rb = g.base_radius_mm
    r0 = max(rb, g.root_radius_mm)
    t0 = math.sqrt(max((r0 / rb) ** 2 - 1.0, 0.0))
    t1 = math.sqrt((g.tip_radius_mm / rb) ** 2 - 1.0)
    dt = math.sqrt(8.0 * chord_error_mm / (rb * max(t1, 1e-9)))
    n = max(4, math.ceil((t1 - t0) / dt))
    t = np.linspace(t0, t1, n + 1)
    return rb * np.sqrt(1.0 + t * t)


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


def hexagon(across_flats_mm: float) -> np.ndarray:
    """A regular hexagon with the given across-flats size, flats parallel to x; (6, 2)."""
    rc = across_flats_mm / math.sqrt(3.0)
    t = np.radians(np.arange(6) * 60.0)
    return np.column_stack([rc * np.cos(t), rc * np.sin(t)])


def build(device: "Device", part: str = PART) -> Solid:
    """One side gear in print orientation: axis along +z, faces at z = 0 and z = face width."""
    g = device.gear
    k = Kernel(part, device.chord_error_mm)
    outline = gear_outline(g, k.chord_error_mm)
    return k.extrude([outline, hexagon(g.bore_hex_across_flats_mm)], g.face_width_mm, step="extrude tooth outline")
