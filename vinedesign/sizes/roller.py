"""Sizes of the roller part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.roller` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinedesign.design import Design


@dataclass(frozen=True)
class RollerDims:
    """Derived sizes of a roller (mm), in the roller's own frame."""

    core_diameter_mm: float
    shoulder_diameter_mm: float
    shoulder_width_mm: float
    seat_length_mm: float
    hub_across_flats_mm: float
    hub_length_mm: float
    shaft_bore_diameter_mm: float
    motor_bore_diameter_mm: float
    motor_bore_flat_mm: float
    motor_bore_depth_mm: float
    centre_distance_mm: float
    rubber_outer_diameter_mm: float

    @property
    def body_length_mm(self) -> float:
        """Shoulder + seat + shoulder."""
        return self.seat_length_mm + 2.0 * self.shoulder_width_mm

    @property
    def total_length_mm(self) -> float:
        return self.body_length_mm + self.hub_length_mm

    @property
    def seat_z_mm(self) -> tuple[float, float]:
        """Axial span of the rubber seat."""
        return self.shoulder_width_mm, self.shoulder_width_mm + self.seat_length_mm

    @property
    def hub_z_mm(self) -> tuple[float, float]:
        return self.body_length_mm, self.total_length_mm

    @property
    def driven_shaft_bore_depth_mm(self) -> float:
        """Blind shaft bore in the driven roller, from the hub end to the body's middle."""
        return self.total_length_mm - self.body_length_mm / 2.0

    def frames(self) -> dict[str, np.ndarray]:
        """Named frames (4x4, roller coordinates): the shaft axis at the motor end, and the gear seat."""
        shaft = np.eye(4)
        gear_seat = np.eye(4)
        gear_seat[2, 3] = self.hub_z_mm[0]
        return {"shaft_axis": shaft, "gear_seat": gear_seat}


def roller_dims(design: Design) -> RollerDims:
    r, fit, motor = design.rollers, design.print_fit, design.roller_motor
    c = fit.clearance_mm
    return RollerDims(
        core_diameter_mm=r.core_diameter_mm,
        shoulder_diameter_mm=r.core_diameter_mm + r.rubber_thickness_mm,
        shoulder_width_mm=r.shoulder_width_mm,
        seat_length_mm=r.length_mm,
        hub_across_flats_mm=r.hub_hex_across_flats_mm,
        hub_length_mm=r.gear_face_width_mm,
        shaft_bore_diameter_mm=r.shaft_diameter_mm + 2.0 * c,
        motor_bore_diameter_mm=motor.shaft_diameter_mm + 2.0 * c,
        motor_bore_flat_mm=motor.shaft_flat_mm + 2.0 * c,
        motor_bore_depth_mm=r.motor_coupling_depth_mm,
        centre_distance_mm=r.centre_distance_mm,
        rubber_outer_diameter_mm=r.core_diameter_mm + 2.0 * r.rubber_thickness_mm,
    )
