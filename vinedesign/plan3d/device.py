"""The device as the 3D planner sees it, and the one place it reads a design (the adapter).

Everything the 3D planner takes from the rest of vinedesign goes through this module:
:func:`vinedesign.device.derive` (the design's device: its turn model, wrinkle cycle and body width) and its
``turn_model`` (the one turn model: its planar angle per same-tape streak,
:func:`vinedesign.model.turns.expected_turn_angle_deg`, is carried to a 3D bend by
:func:`vinedesign.model.bend3d.bend_by_streak_deg`). When the design and turn models are
unified, this is the file to re-point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.device import Device
from vinedesign.errors import InputError
from vinedesign.model import bend3d
from vinedesign.plan.geometry import DEFAULT_BODY_WIDTH_MM, DEFAULT_SPACING_MM

#: Streaks longer than this use the last entry of the bend table (the paper's failure limit is 10).
MAX_STREAK = 16
#: The paper's planar turn 21.44 deg carried to a bend with its projection (theta' / cos 45 deg).
PAPER_BEND_DEG = 21.44 / math.cos(math.radians(45.0))


@dataclass(frozen=True)
class Device3D:
    """Tapes and bends of a device: ``tapes`` are ``(name, psi_deg)`` round the tube (bend3d's
    convention); ``bend_by_streak_deg[s]`` is the bend (deg) of a wrinkle preceded by ``s``
    wrinkles on the same tape; ``spacing_mm`` the minimum growth between wrinkles; ``body_width_mm``
    the inflated diameter."""

    tapes: tuple[tuple[str, float], ...]
    bend_by_streak_deg: tuple[float, ...]
    spacing_mm: float = DEFAULT_SPACING_MM
    body_width_mm: float = DEFAULT_BODY_WIDTH_MM
    #: ``(tape, dy_mm)``: tapes whose station stands dy upstream of the top one (the wrinkle cycle's
    #: ``station_offsets_mm``): the segment before such a wrinkle needs dy more (``segment_bounds_mm``)
    station_offsets_mm: tuple[tuple[str, float], ...] = ()

    def station_offset_of(self, name: str) -> float:
        return float(dict(self.station_offsets_mm).get(name, 0.0))

    @property
    def station_offsets(self) -> np.ndarray:
        """dy of each tape, in the order of ``tapes`` (mm)."""
        return np.array([self.station_offset_of(n) for n in self.names], dtype=float)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.tapes)

    @property
    def psi_deg(self) -> np.ndarray:
        return np.array([p for _, p in self.tapes], dtype=float)

    def psi_of(self, name: str) -> float:
        return dict(self.tapes)[name]

    def bend_deg(self, streak: int) -> float:
        return self.bend_by_streak_deg[min(int(streak), len(self.bend_by_streak_deg) - 1)]

    @property
    def body_radius_mm(self) -> float:
        return 0.5 * self.body_width_mm

    def validate(self) -> "Device3D":
        if not self.tapes:
            raise InputError("tapes = (): a device needs at least one tape; valid: e.g. --tapes top or both")
        if len(set(self.names)) != len(self.names):
            raise InputError(f"tapes = {self.names}: tape names must differ; valid: distinct names")
        b = self.bend_by_streak_deg[0]
        if not (math.isfinite(b) and 0.0 < b < 90.0):
            raise InputError(f"bend_deg = {b!r}: the bend of one wrinkle must be in (0, 90) deg; valid: e.g. 31.2")
        for name, v in (("spacing_mm", self.spacing_mm), ("body_width_mm", self.body_width_mm)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r}: must be positive; valid: > 0 mm")
        return self


def make_device(layers: str = "top", tape_angle_deg: float = 45.0, bend_deg: float = PAPER_BEND_DEG,
                spacing_mm: float = DEFAULT_SPACING_MM, body_width_mm: float = DEFAULT_BODY_WIDTH_MM,
                station_offsets_mm: tuple[tuple[str, float], ...] = ()) -> Device3D:
    """A device with the tapes of ``layers`` at ``tape_angle_deg`` and one fixed bend (no streak decrement)."""
    if layers not in bend3d.TAPE_LAYERS:
        raise InputError(f"--tapes = {layers!r}: unknown tape layers; valid: {', '.join(bend3d.TAPE_LAYERS)}")
    tapes = tuple(bend3d.tape_positions_deg(tape_angle_deg, layers).items())
    return Device3D(tapes, (float(bend_deg),), float(spacing_mm), float(body_width_mm),
                    tuple(station_offsets_mm)).validate()


def device_from_design(dev: Device, calibration=None) -> Device3D:
    """The 3D device of a derived design (and calibration): its tapes (``tape.layers``), its bend per
    same-tape streak from its turn model (the one turn model, calibrated or not), its wrinkle cycle's
    minimum spacing and its inflated diameter."""
    design = dev.design
    tm = dev.turn_model(calibration)
    phi, projection = design.tape.angle_deg, design.model.planar_projection
    bends = bend3d.bend_by_streak_deg(abs(float(tm.nominal_deg)), float(tm.factor), float(tm.streak_decrement_deg),
                                      phi, projection, MAX_STREAK)
    tapes = tuple(bend3d.tape_positions_deg(phi, design.tape.layers).items())
    return Device3D(tapes, tuple(float(b) for b in bends), float(dev.cycle.min_spacing_mm),
                    float(dev.body_width_mm), dev.cycle.station_offsets_mm).validate()
