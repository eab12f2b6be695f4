"""Sizes of the mould part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.mould` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinedesign.design import Design
from vinedesign.sizes.sleeve import SleeveDims


@dataclass(frozen=True)
class MouldDims:
    well_inner_radius_mm: float
    well_outer_radius_mm: float
    well_depth_mm: float
    wall_mm: float
    clearance_mm: float

    @property
    def cup_radius_mm(self) -> float:
        return self.well_outer_radius_mm + self.wall_mm

    @property
    def cup_height_mm(self) -> float:
        return self.wall_mm + self.well_depth_mm

    @property
    def skirt_inner_radius_mm(self) -> float:
        return self.cup_radius_mm + self.clearance_mm

    @property
    def lid_radius_mm(self) -> float:
        return self.skirt_inner_radius_mm + self.wall_mm

    @property
    def skirt_height_mm(self) -> float:
        return 2.0 * self.wall_mm

    @property
    def port_radius_mm(self) -> float:
        """Pour and vent holes: centred over the well, leaving a rim of a tenth of its width."""
        return 0.4 * (self.well_outer_radius_mm - self.well_inner_radius_mm)

    @property
    def port_circle_radius_mm(self) -> float:
        return 0.5 * (self.well_outer_radius_mm + self.well_inner_radius_mm)


def mould_dims(design: Design, s: SleeveDims) -> MouldDims:
    return MouldDims(s.inner_diameter_mm / 2.0, s.outer_diameter_mm / 2.0, s.length_mm,
                     np.maximum(design.frame.wall_mm, 2.0 * design.print_fit.min_wall_mm), design.print_fit.clearance_mm)
