"""The model: pure numpy math, never the mesh kernel.

Every function here works on floats or numpy arrays alike, so a sweep evaluates a whole grid
of designs in one call. The model's numbers of one design are derived once, with the part sizes,
by :func:`vinedesign.device.derive` (:mod:`vinedesign.device.predict` holds the vectorised
derivation and :func:`~vinedesign.device.predict_design` the report).

Layers, each with its equations, assumptions and sources in its docstring and in docs/model.md:

* :mod:`~vinedesign.model.fold`: fold length D from the support arms' geometry;
* :mod:`~vinedesign.model.turn`: bend angle ``theta = D pi / L`` and its turn on the table;
* :mod:`~vinedesign.model.turns`: the one turn model: each wrinkle of a left/right sequence
  (factor, same-side streak decrement, spread), its sides and its id;
* :mod:`~vinedesign.model.cycle`: the one wrinkle cycle: what each step feeds, where each
  wrinkle lands, plans to board programs and a board's log back to a body;
* :mod:`~vinedesign.model.bend3d`: each wrinkle as a 3D rotation toward its tape, body frame without twist;
* :mod:`~vinedesign.model.calibration`: measured turns in, fitted parameters with standard errors out;
* :mod:`~vinedesign.model.inverse`: the rotation or arm length for a wanted turn, or the reach;
* :mod:`~vinedesign.model.angle`: a variable-angle range: fold, bend, turn and pulse per commanded rotation;
* :mod:`~vinedesign.model.checks`: seal at the nip, roller motor torque, wrinkle spacing;
* :mod:`~vinedesign.model.nip`: material stacks through the nip and the rubber's compression;
* :mod:`~vinedesign.model.linkage`: the crank-and-coupler linkage of the inducer servo.
"""

from vinedesign.model.calibration import (
    Calibration,
    Measurements,
    calibrate,
    fit_turn_model,
    load_calibration,
    read_measurements,
    write_calibration,
)
from vinedesign.model.checks import STATUS_NAMES, status_name
from vinedesign.model.cycle import WrinkleCycle, replay
from vinedesign.model.fold import fold_length_mm, support_arm_tip_lift_mm, support_arm_x_mm
from vinedesign.model.inverse import OutOfReachError, inverse_design
from vinedesign.model.turn import bend_angle_deg, planar_turn_angle_deg
from vinedesign.model.turns import SIDES, TurnModel, parse_side, same_side_streaks

__all__ = [
    "Calibration",
    "Measurements",
    "OutOfReachError",
    "SIDES",
    "STATUS_NAMES",
    "TurnModel",
    "WrinkleCycle",
    "bend_angle_deg",
    "calibrate",
    "fit_turn_model",
    "fold_length_mm",
    "inverse_design",
    "load_calibration",
    "parse_side",
    "planar_turn_angle_deg",
    "read_measurements",
    "replay",
    "same_side_streaks",
    "status_name",
    "support_arm_tip_lift_mm",
    "support_arm_x_mm",
    "write_calibration",
]
