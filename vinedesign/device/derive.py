"""Derive a design once: the :class:`Device` every part of the tool reads.

The order of derivation is the order of dependence:

1. the model's numbers (:func:`vinedesign.device.predict.model_arrays`): fold, bend, planar
   turn, the pressed bonding arm's angle, the wrinkle cycle's fold offset and advance, checks;
2. the sizes of the parts that depend only on the design (rollers, gears, sleeve, mould, the
   three pivoted arms);
3. the layout (:mod:`vinedesign.device.layout`): axes, pivots, cheeks, servo mounts;
4. the sizes of the parts placed against the layout (linkage, horn adapters, tape guides,
   motor clamp, the tracking marker's mount with the marker height and offset it states);
5. what the controller needs: the servos' angles in each pose and the roller drive's feed per
   encoder count; and the wrinkle cycle.

:func:`derive` caches devices by design hash (the hash covers every value), so deriving the
same design again is a dictionary look-up; :data:`DERIVATIONS` counts the real derivations
(a test checks that one ``build`` derives once).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from vinedesign.design import Design
from vinedesign.device.layout import Layout, layout
from vinedesign.device.predict import PREDICTION_KEYS, model_arrays
from vinedesign.model import checks
from vinedesign.model.bend3d import BOTTOM_TAPES
from vinedesign.model.cycle import WrinkleCycle
from vinedesign.model.turns import UNCALIBRATED_SPREAD_DEG, TurnModel
from vinedesign.sizes.bonding_arm import bonding_arm_dims
from vinedesign.sizes.compensation_arm import compensation_arm_dims
from vinedesign.sizes.gear import GearDims, gear_dims
from vinedesign.sizes.horn_adapter import HornAdapterDims, horn_adapter_dims
from vinedesign.sizes.linkage import LinkDims, link_dims
from vinedesign.sizes.marker_mount import MarkerMountDims, marker_mount_dims
from vinedesign.sizes.motor_clamp import MotorClampDims, motor_clamp_dims
from vinedesign.sizes.mould import MouldDims, mould_dims
from vinedesign.sizes.pivot_bar import PivotBarDims
from vinedesign.sizes.roller import RollerDims, roller_dims
from vinedesign.sizes.sleeve import SleeveDims, sleeve_dims
from vinedesign.sizes.support_arm import support_arm_dims
from vinedesign.sizes.tape_guide import TapeGuideDims, tape_guide_dims

#: The thinnest wall vinedesign prints around a loaded pin eye or bore (mm), whatever
#: ``print_fit.min_wall_mm`` allows: four 0.4 mm perimeters less overlap. Every eye reads
#: :attr:`Device.eye_wall_mm`, which is the larger of the two.
EYE_WALL_FLOOR_MM = 1.5
#: Devices kept in the cache (a sweep's geometry worker sees one design at a time).
CACHE_SIZE = 64

#: Real (uncached) derivations since the process started, for tests and benchmarks.
DERIVATIONS = {"count": 0}
_CACHE: "OrderedDict[str, Device]" = OrderedDict()


@dataclass(frozen=True)
class ServoAngles:
    """Each servo's angle (deg) from the middle of its travel in each pose (the one servo rule:
    a servo's middle of travel is its arm's standby reference, so an arm turns at most half the travel).

    The inducer servo sits on the support-arm pivot with its middle at the arms parallel to the
    nip plane; the compensation servos' middles are their arms level, and the right arm is
    mounted mirrored, so its pressed angle is negative.
    """

    half_travel_deg: float
    inducer_standby_deg: float
    inducer_induced_deg: float
    compensation_pressed_deg: float

    def compensation_deg(self, arm: str, pressed: bool) -> float:
        """Angle of ``compensation_left`` or ``compensation_right`` pressed or in standby."""
        if not pressed:
            return 0.0
        return self.compensation_pressed_deg if arm == "compensation_left" else -self.compensation_pressed_deg


@dataclass(frozen=True)
class RollerDrive:
    """The roller drive: how encoder counts become fed tube (mm).

    The motor (through its gearbox) drives one roller directly and the side gears are 1:1, so one
    output revolution feeds one rolling circumference ``2 pi R``, with ``R = (C - 2 w) / 2`` the
    radius at which the compressed rubber grips the walls (:func:`vinedesign.model.checks.rolling_radius_mm`).
    """

    rolling_radius_mm: float
    counts_per_roller_rev: float
    no_load_speed_rpm: float

    @property
    def mm_per_count(self) -> float:
        """Tube fed per encoder count (mm): ``2 pi R / (counts per motor rev x gear ratio)``."""
        return 2.0 * math.pi * self.rolling_radius_mm / self.counts_per_roller_rev

    @property
    def no_load_feed_mm_per_s(self) -> float:
        """Feed speed at the motor's no-load speed (mm/s)."""
        return self.no_load_speed_rpm / 60.0 * 2.0 * math.pi * self.rolling_radius_mm


@dataclass(frozen=True)
class Device:
    """Everything derived from one design (mm, deg). Build it with :func:`derive`."""

    design: Design
    eye_wall_mm: float
    prediction: dict  # model_arrays of this design, as plain floats (checks as dicts of floats)
    roller: RollerDims
    gear: GearDims
    sleeve: SleeveDims
    mould: MouldDims
    support_arm: PivotBarDims
    bonding_arm: PivotBarDims
    compensation_arm: PivotBarDims
    layout: Layout
    link: LinkDims
    horn_adapter: HornAdapterDims
    tape_guide: TapeGuideDims
    motor_clamp: MotorClampDims
    marker_mount: MarkerMountDims
    servos: ServoAngles
    drive: RollerDrive
    cycle: WrinkleCycle

    @property
    def hash(self) -> str:
        return self.design.hash

    @property
    def chord_error_mm(self) -> float:
        return self.design.print_fit.chord_error_mm

    @property
    def body_width_mm(self) -> float:
        """Width of the inflated body on the table (mm): its diameter ``2 L / pi``."""
        return self.prediction["tube_diameter_mm"]

    @property
    def fold_length_mm(self) -> float:
        return self.prediction["fold_length_mm"]

    @property
    def nominal_planar_turn_deg(self) -> float:
        return self.prediction["nominal_planar_turn_angle_deg"]

    def turn_model(self, calibration: Any = None) -> TurnModel:
        """The turn model of this design: uncalibrated, or with a
        :class:`~vinedesign.model.calibration.Calibration`'s parameters."""
        nominal = self.nominal_planar_turn_deg
        if calibration is None:
            return TurnModel(nominal, 1.0, 0.0, UNCALIBRATED_SPREAD_DEG, False, design_hash=self.hash)
        return TurnModel(nominal, float(calibration.factor), float(calibration.streak_decrement_deg),
                         float(calibration.spread_deg), True, design_hash=self.hash,
                         factor_std=calibration.factor_std,
                         streak_decrement_std_deg=calibration.streak_decrement_std_deg,
                         spread_std_deg=calibration.spread_std_deg)


class _ArraySection:
    __slots__ = ("_name", "_view")

    def __init__(self, name: str, view: "ArrayDesign"):
        self._name, self._view = name, view

    def __getattr__(self, key: str):
        return self._view.value(f"{self._name}.{key}")


class ArrayDesign:
    """A design whose values may be arrays (a sweep's grid): ``d.rollers.core_diameter_mm``
    gives the array of that key, or the base design's value where the key is not varied.
    Not validated: it is what the rules evaluate to say which rows are valid."""

    def __init__(self, arrays: dict, base: Design):
        self._arrays, self._base = dict(arrays), base
        self.source, self.hash = base.source, None

    def value(self, dotted: str):
        if dotted in self._arrays:
            return self._arrays[dotted]
        return self._base.value(dotted)

    def __getattr__(self, section: str):
        if section.startswith("_"):
            raise AttributeError(section)
        return _ArraySection(section, self)


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    return bool(x) if getattr(x, "dtype", None) == bool else float(x)


def _derive(design: Design | ArrayDesign, arrays: bool = False) -> Device:
    fit = design.print_fit
    eye_wall = np.maximum(fit.min_wall_mm, EYE_WALL_FLOOR_MM)
    pred = model_arrays({k: design.value(k) for k in PREDICTION_KEYS})
    if not arrays:
        pred = _plain(pred)
    roller = roller_dims(design)
    sleeve = sleeve_dims(design)
    bars = {"support_arm": support_arm_dims(design, eye_wall), "bonding_arm": bonding_arm_dims(design, eye_wall),
            "compensation_arm": compensation_arm_dims(design, eye_wall)}
    lay = layout(design, roller, pred["support_arm_x_mm"], pred["bonding_pressed_psi_deg"], bars, eye_wall)
    wi, op, servo, motor = design.wrinkle_inducer, design.operation, design.servo, design.roller_motor
    servos = ServoAngles(servo.travel_deg / 2.0, wi.rest_angle_deg, wi.rest_angle_deg + wi.rotation_deg,
                         design.compensation_arm.rotation_deg)
    drive = RollerDrive(checks.rolling_radius_mm(design.rollers.centre_distance_mm, design.tube.wall_thickness_mm),
                        motor.encoder_counts_per_motor_rev * motor.gear_ratio, motor.no_load_speed_rpm)
    # the bottom set's tapes have their station lower_station_offset_mm upstream (a scalar design only:
    # the sweeps' array devices read the offset from the layout)
    stations = () if arrays or design.tape.layers != "both" else \
        tuple((t, float(lay.lower_station_offset_mm)) for t in BOTTOM_TAPES)
    cycle = WrinkleCycle(pred["advance_mm"], pred["fold_offset_mm"],
                         (op.compensate_ms, op.induce_ms, op.bond_ms, op.retract_ms), stations)
    return Device(
        design=design, eye_wall_mm=eye_wall, prediction=pred,
        roller=roller, gear=gear_dims(design), sleeve=sleeve, mould=mould_dims(design, sleeve),
        support_arm=bars["support_arm"], bonding_arm=bars["bonding_arm"], compensation_arm=bars["compensation_arm"],
        layout=lay, link=link_dims(design, lay, eye_wall), horn_adapter=horn_adapter_dims(design, lay, eye_wall),
        tape_guide=tape_guide_dims(design, lay, eye_wall), motor_clamp=motor_clamp_dims(design, lay),
        marker_mount=marker_mount_dims(design, lay),
        servos=servos, drive=drive, cycle=cycle,
    )


def derive(design: Design | Device) -> Device:
    """The device of a validated design (cached by design hash). A :class:`Device` is returned as it is."""
    if isinstance(design, Device):
        return design
    dev = _CACHE.get(design.hash)
    if dev is None:
        DERIVATIONS["count"] += 1
        dev = _derive(design)
        _CACHE[design.hash] = dev
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(design.hash)
    return dev


def derive_arrays(arrays: dict, base: Design) -> Device:
    """The device of many designs at once: ``arrays`` maps ``"section.key"`` to arrays (broadcast
    together), every other value comes from ``base``. Every field is an array (or a number where it
    does not vary); the same derivation as :func:`derive`, not cached, not validated."""
    with np.errstate(all="ignore"):
        return _derive(ArrayDesign(arrays, base), arrays=True)


def forget(design_hash: str) -> None:
    """Drop one design's device from the cache (the loader does, for a design that breaks a rule)."""
    _CACHE.pop(design_hash, None)


def clear_cache() -> None:
    """Forget every cached device (tests that count derivations start from here)."""
    _CACHE.clear()
