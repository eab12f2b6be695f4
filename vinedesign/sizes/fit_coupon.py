"""Sizes of the fit coupon part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.fit_coupon` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from vinedesign.design import Design

#: Radial clearances tried, mm (smallest first, from the notched end).
CLEARANCES_MM = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.40)


@dataclass(frozen=True)
class CouponDims:
    pin_diameter_mm: float
    hex_across_flats_mm: float
    pitch_mm: float
    width_mm: float
    wall_mm: float

    @property
    def length_mm(self) -> float:
        return self.pitch_mm * len(CLEARANCES_MM) + self.wall_mm

    def centre_x_mm(self, i: int) -> float:
        return self.wall_mm / 2 + self.pitch_mm * (i + 0.5)

    @property
    def hex_row_y_mm(self) -> float:
        return self.wall_mm + self.hex_corner_mm(CLEARANCES_MM[-1])

    @property
    def pin_row_y_mm(self) -> float:
        return self.width_mm - self.wall_mm - self.pin_diameter_mm / 2 - CLEARANCES_MM[-1] - 1.0

    def hex_corner_mm(self, c: float) -> float:
        return (self.hex_across_flats_mm + 2 * c) / math.sqrt(3.0)


def coupon_dims(design: Design) -> CouponDims:
    wall = max(design.print_fit.min_wall_mm, 2.0)
    af = design.rollers.hub_hex_across_flats_mm
    pin = design.frame.fastener_diameter_mm
    biggest = (af + 2 * CLEARANCES_MM[-1]) / math.sqrt(3.0)
    pitch = 2 * biggest + wall
    width = 2 * biggest + pin + 2 * CLEARANCES_MM[-1] + 3 * wall + 1.0
    return CouponDims(pin, af, pitch, width, wall)
