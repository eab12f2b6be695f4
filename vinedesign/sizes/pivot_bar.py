"""Sizes of the pivot bar part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.pivot_bar` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PivotBarDims:
    length_mm: float
    width_mm: float
    thickness_mm: float
    body_side: int
    pin_bore_diameter_mm: float
    hub_radius_mm: float

    def frames(self) -> dict[str, np.ndarray]:
        tip = np.eye(4)
        tip[1, 3] = self.length_mm
        return {"pivot": np.eye(4), "tip": tip}


def pivot_bar_dims(length, width, thickness, body_side, pin_diameter, clearance, eye_wall) -> PivotBarDims:
    """A pivoted bar's sizes: the pin bore is the pin plus the clearance, the hub ``eye_wall`` around it."""
    bore = pin_diameter + 2.0 * clearance
    return PivotBarDims(length, width, thickness, body_side, bore, bore / 2.0 + eye_wall)
