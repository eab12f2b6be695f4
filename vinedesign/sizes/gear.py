"""Sizes of the gear part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.gear` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.design import Design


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


def hexagon(across_flats_mm: float) -> np.ndarray:
    """A regular hexagon with the given across-flats size, flats parallel to x; (6, 2)."""
    rc = across_flats_mm / math.sqrt(3.0)
    t = np.radians(np.arange(6) * 60.0)
    return np.column_stack([rc * np.cos(t), rc * np.sin(t)])
