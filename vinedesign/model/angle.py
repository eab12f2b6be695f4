"""Any angle from the same servo: the turn of one wrinkle as a function of the commanded rotation.

The paper: "this Vine robot can only turn at a fixed angle ... adding two servos to control the
folding length of each wrinkle can enable arbitrary angle control". The end-device already has
a servo on the wrinkle inducer, and how far it turns the support arms sets the fold lift, so the
fold length and the turn (issue 22). A design declares the range its servo may command per
wrinkle: ``wrinkle_inducer.rotation_min_deg`` (optional; absent, it reads as ``rotation_deg``,
one fixed angle) to ``wrinkle_inducer.rotation_deg`` (the largest).

Per commanded rotation ``rho`` (deg), every equation the fixed angle used, unchanged:

    D(rho)      = pivot_z + L_arm sin(rest + rho) + w                (vinedesign.model.fold)
    theta(rho)  = D pi / L                                           (paper, Eq. 1)
    theta'(rho) = theta cos(phi)  or  atan(tan(theta) cos(phi))      (vinedesign.model.turn)

and the calibrated mean turn of a wrinkle with ``k`` same-side predecessors is
``max(0, factor theta'(rho) - decrement k)`` (vinedesign.model.turns), with the calibration's
spread. A calibration with measurements at several rotations fits one factor over all of them
(vinedesign.model.calibration); without one, the paper's measured band is the check at the
reference rotation only.

Servo: the controller's linear pulse model (vinedesign.controller.config), ``pulse = mid +
angle / travel (pulse_max - pulse_min)`` with the inducer's angle ``rest + rho``: one
microsecond of pulse is ``travel / |pulse_max - pulse_min|`` deg of rotation, and the turn's
resolution is that times ``d theta' / d rho``:

    d theta / d rho  = L_arm cos(rest + rho) pi / L                   (deg per deg)
    d theta' / d theta = cos(phi)   or   cos(phi) sec^2(theta) / (1 + tan^2(theta) cos^2(phi))

Assumptions: the bonding arm follows each rotation through the linkage (one servo,
:mod:`vinedesign.model.linkage`), so its stroke at ``rho`` is ``bonding_rotation_deg(rho)``;
the compensation arm's press does not depend on the fold (it pre-bonds the other tape); the
wrinkle cycle's minimum spacing is the one of the largest rotation (a smaller fold lifts a
shorter span, so it is conservative). Pure numpy; no mesh kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.errors import InputError
from vinedesign.model.fold import fold_length_mm, support_arm_tip_lift_mm
from vinedesign.model.inverse import rotation_for_fold_deg
from vinedesign.model.linkage import bonding_rotation_deg_arrays
from vinedesign.model.turns import same_side_streaks
from vinedesign.model.turn import bend_angle_deg, bend_for_planar_turn_deg, fold_for_bend_mm, planar_turn_angle_deg

#: The hobby servo's pulse resolution the device states its turn resolution from (us): a
#: Pico's PWM sets a pulse to 8 ns, but an SG90's dead band is about 1 us.
PULSE_RESOLUTION_US = 1.0


def _a(x):
    return np.asarray(x, dtype=float)


def rotation_range_deg(design) -> tuple[float, float]:
    """The range ``(rotation_min_deg, rotation_deg)`` the design's inducer servo may command (deg).

    Raises :class:`InputError` when ``rotation_min_deg`` exceeds ``rotation_deg``.
    """
    hi = float(design.value("wrinkle_inducer.rotation_deg"))
    lo = float(design.value("wrinkle_inducer.rotation_min_deg"))
    if lo > hi:
        raise InputError(f"wrinkle_inducer.rotation_min_deg = {lo:g}: the range's smallest rotation exceeds its "
                         f"largest (wrinkle_inducer.rotation_deg = {hi:g}); valid: 0 < rotation_min_deg <= {hi:g}")
    return lo, hi


def _terms(design) -> dict:
    v = design.value
    return {"L": v("tube.flat_width_mm"), "w": v("tube.wall_thickness_mm"), "phi": v("tape.angle_deg"),
            "projection": v("model.planar_projection"), "arm": v("wrinkle_inducer.support_arm_length_mm"),
            "pz": v("wrinkle_inducer.pivot_z_mm"), "rest": v("wrinkle_inducer.rest_angle_deg")}


def fold_at_rotation_mm(design, rotation_deg):
    """Fold length D (mm) the commanded rotation ``rotation_deg`` (deg, array) lifts."""
    d = _terms(design)
    return fold_length_mm(d["arm"], d["pz"], d["rest"], rotation_deg, d["w"])


def tip_lift_at_rotation_mm(design, rotation_deg):
    """Support-arm tip lift (mm) at the commanded rotation: the number ``check`` measures on the mesh."""
    d = _terms(design)
    return support_arm_tip_lift_mm(d["arm"], d["pz"], d["rest"], rotation_deg)


def bend_at_rotation_deg(design, rotation_deg):
    """Bend angle theta (deg) of one wrinkle at the commanded rotation (the 3D model's angle)."""
    return bend_angle_deg(fold_at_rotation_mm(design, rotation_deg), _terms(design)["L"])


def planar_at_rotation_deg(design, rotation_deg):
    """Nominal (uncalibrated) planar turn (deg) of one wrinkle at the commanded rotation."""
    d = _terms(design)
    return planar_turn_angle_deg(bend_at_rotation_deg(design, rotation_deg), d["phi"], d["projection"])


def rotation_for_planar_deg(design, nominal_planar_deg):
    """Commanded rotation (deg) whose nominal planar turn is ``nominal_planar_deg``; NaN out of the range.

    The inverse chain of :mod:`vinedesign.model.inverse`; the range is :func:`rotation_range_deg`
    (a rotation within 1e-9 deg of an end counts as that end).
    """
    d = _terms(design)
    lo, hi = rotation_range_deg(design)
    D = fold_for_bend_mm(bend_for_planar_turn_deg(nominal_planar_deg, d["phi"], d["projection"]), d["L"])
    rot = _a(rotation_for_fold_deg(D, d["arm"], d["pz"], d["rest"], d["w"]))
    rot = np.where((rot > lo - 1e-9) & (rot < lo), lo, np.where((rot < hi + 1e-9) & (rot > hi), hi, rot))
    return np.where((rot >= lo) & (rot <= hi), rot, np.nan)


def rotation_for_bend_deg(design, bend_deg):
    """Commanded rotation (deg) whose bend is ``bend_deg`` (3D); NaN out of the range."""
    d = _terms(design)
    lo, hi = rotation_range_deg(design)
    rot = _a(rotation_for_fold_deg(fold_for_bend_mm(bend_deg, d["L"]), d["arm"], d["pz"], d["rest"], d["w"]))
    rot = np.where((rot > lo - 1e-9) & (rot < lo), lo, np.where((rot < hi + 1e-9) & (rot > hi), hi, rot))
    return np.where((rot >= lo) & (rot <= hi), rot, np.nan)


def pulse_per_deg_us(design) -> float:
    """Servo pulse per degree of rotation (us/deg, signed): ``(pulse_max - pulse_min) / travel``."""
    v = design.value
    return (v("servo.pulse_max_us") - v("servo.pulse_min_us")) / v("servo.travel_deg")


def inducer_pulse_us(design, rotation_deg, trim_us: float = 0.0):
    """The inducer servo's pulse (us, rounded to 0.1 us as controller.json's) at the commanded rotation.

    The controller's linear servo model, angle ``rest + rotation`` from the middle of travel.
    """
    v = design.value
    mid = (v("servo.pulse_min_us") + v("servo.pulse_max_us")) / 2.0
    angle = v("wrinkle_inducer.rest_angle_deg") + _a(rotation_deg)
    return np.round(mid + angle * pulse_per_deg_us(design) + trim_us, 1)


def planar_per_rotation(design, rotation_deg):
    """``d theta' / d rho`` (deg of planar turn per deg of rotation) at the commanded rotation (module docstring)."""
    d = _terms(design)
    rho = _a(rotation_deg)
    dtheta = d["arm"] * np.cos(np.radians(d["rest"] + rho)) * math.pi / d["L"]
    cphi = math.cos(math.radians(d["phi"]))
    if d["projection"] == "exact":
        th = np.radians(bend_at_rotation_deg(design, rho))
        t = np.tan(th)
        return dtheta * cphi / np.cos(th) ** 2 / (1.0 + t * t * cphi * cphi)
    return dtheta * cphi


@dataclass(frozen=True)
class AngleRange:
    """What the inducer's rotation range gives (deg, mm, us): the ``predict`` section ``angle_range``."""

    rotation_deg: tuple[float, float]
    fold_mm: tuple[float, float]
    bend_deg: tuple[float, float]
    planar_turn_deg: tuple[float, float]
    bonding_rotation_deg: tuple[float, float]
    inducer_pulse_us: tuple[float, float]
    rotation_per_us_deg: float
    planar_resolution_deg: float
    bend_resolution_deg: float
    variable: bool

    def as_dict(self) -> dict:
        return {"variable": self.variable, "rotation_deg": list(self.rotation_deg), "fold_mm": list(self.fold_mm),
                "bend_deg": list(self.bend_deg), "planar_turn_deg": list(self.planar_turn_deg),
                "bonding_rotation_deg": list(self.bonding_rotation_deg),
                "inducer_pulse_us": list(self.inducer_pulse_us),
                "pulse_resolution_us": PULSE_RESOLUTION_US, "rotation_per_us_deg": self.rotation_per_us_deg,
                "planar_resolution_deg": self.planar_resolution_deg, "bend_resolution_deg": self.bend_resolution_deg}


def angle_range(design, support_pivot=None, bonding_pivot=None, support_crank_mm=None,
                bonding_crank_mm=None) -> AngleRange:
    """The device's turn-angle range (planar and 3D bend) over its rotation range, and its resolution.

    The resolution is the largest turn one :data:`PULSE_RESOLUTION_US` of pulse makes anywhere in
    the range (``d theta'/d rho`` is largest at the smallest rotation). The bonding arm's stroke at
    each end comes from the linkage when its pivots and cranks are given (the device's layout).
    """
    lo, hi = rotation_range_deg(design)
    rots = np.array([lo, hi])
    per_us = PULSE_RESOLUTION_US / abs(pulse_per_deg_us(design))
    grid = np.linspace(lo, hi, 33)
    d = _terms(design)
    dbend = d["arm"] * np.cos(np.radians(d["rest"] + grid)) * math.pi / d["L"]
    if support_pivot is not None:
        eps = bonding_rotation_deg_arrays(rots, support_pivot, bonding_pivot, support_crank_mm, bonding_crank_mm)
        bond = (float(eps[0]), float(eps[1]))
    else:
        bond = (float("nan"), float("nan"))
    pulses = inducer_pulse_us(design, rots)
    return AngleRange(
        rotation_deg=(lo, hi), fold_mm=tuple(float(x) for x in fold_at_rotation_mm(design, rots)),
        bend_deg=tuple(float(x) for x in bend_at_rotation_deg(design, rots)),
        planar_turn_deg=tuple(float(x) for x in planar_at_rotation_deg(design, rots)),
        bonding_rotation_deg=bond, inducer_pulse_us=(float(pulses[0]), float(pulses[1])),
        rotation_per_us_deg=per_us,
        planar_resolution_deg=float(np.max(planar_per_rotation(design, grid)) * per_us),
        bend_resolution_deg=float(np.max(dbend) * per_us), variable=hi > lo)


def planar_levels_deg(design, step_deg: float, count_limit: int = 200) -> tuple[float, ...]:
    """Nominal planar turns (deg) on a uniform grid over the device's range, both ends included.

    ``step_deg`` is the largest spacing between levels (deg of planar turn, > 0); the grid is the
    fewest equal steps no longer than it, so any angle of the range is within ``step / 2`` of a
    level. Raises :class:`InputError` past ``count_limit`` levels.
    """
    if not (isinstance(step_deg, (int, float)) and math.isfinite(step_deg) and step_deg > 0):
        raise InputError(f"--angle-step-deg = {step_deg!r}: must be a positive number of degrees; valid: e.g. 1")
    lo, hi = (float(x) for x in planar_at_rotation_deg(design, np.array(rotation_range_deg(design))))
    if hi - lo <= 1e-12:
        return (hi,)
    n = int(math.ceil((hi - lo) / step_deg - 1e-9))
    if n + 1 > count_limit:
        raise InputError(f"--angle-step-deg = {step_deg:g}: {n + 1} levels over the range {lo:.3f}..{hi:.3f} deg, "
                         f"more than {count_limit}; valid: a step >= {(hi - lo) / (count_limit - 1):.3g} deg")
    return tuple(float(x) for x in np.linspace(lo, hi, n + 1))


def rotation_of_pulse_deg(design, pulse_us, trim_us: float = 0.0):
    """The commanded rotation (deg) an inducer pulse (us) stands for: the inverse of :func:`inducer_pulse_us`."""
    v = design.value
    mid = (v("servo.pulse_min_us") + v("servo.pulse_max_us")) / 2.0
    return (_a(pulse_us) - trim_us - mid) / pulse_per_deg_us(design) - v("wrinkle_inducer.rest_angle_deg")


def turns_of_rotations_deg(design, turn_model, sides, rotations_deg, initial_streak=(None, 0)):
    """Mean (unsigned) planar turn (deg) of each wrinkle of ``sides`` made at ``rotations_deg``:
    ``max(0, factor x planar(rotation) - decrement x streak)`` (the module docstring)."""
    streak = same_side_streaks(list(sides), initial_streak)
    nominal = planar_at_rotation_deg(design, _a(rotations_deg))
    return np.maximum(0.0, nominal * turn_model.factor - turn_model.streak_decrement_deg * _a(streak))
