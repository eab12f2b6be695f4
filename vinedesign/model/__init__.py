"""Prediction: pure numpy math, never the mesh kernel.

Every function here works on floats or numpy arrays alike, so a sweep evaluates a whole grid
of designs in one call.

Layers, each with its equations, assumptions and sources in its docstring and in docs/model.md:

* :mod:`~vinedesign.model.fold`: fold length D from the support arms' geometry;
* :mod:`~vinedesign.model.turn`: bend angle ``theta = D pi / L`` and its turn on the table;
* :mod:`~vinedesign.model.bend3d`: each wrinkle as a 3D rotation toward its tape, body frame without twist;
* :mod:`~vinedesign.model.variability`: each turn of a left/right sequence (factor, same-side
  streak decrement, spread);
* :mod:`~vinedesign.model.calibration`: measured turns in, fitted parameters with standard errors out;
* :mod:`~vinedesign.model.inverse`: the rotation or arm length for a wanted turn, or the reach;
* :mod:`~vinedesign.model.checks`: seal at the nip, roller motor torque, wrinkle spacing;
* :mod:`~vinedesign.model.nip`: material stacks through the nip and the rubber's compression;
* :mod:`~vinedesign.model.predict`: all of it for one design or for arrays of designs.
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
from vinedesign.model.fold import fold_length_mm, support_arm_tip_lift_mm, support_arm_x_mm
from vinedesign.model.inverse import OutOfReachError, inverse_design
from vinedesign.model.predict import PREDICTION_KEYS, predict_arrays, predict_design
from vinedesign.model.turn import bend_angle_deg, planar_turn_angle_deg
from vinedesign.model.variability import same_side_streaks, sequence_turn_angles_deg

__all__ = [
    "Calibration",
    "Measurements",
    "OutOfReachError",
    "PREDICTION_KEYS",
    "STATUS_NAMES",
    "bend_angle_deg",
    "calibrate",
    "fit_turn_model",
    "fold_length_mm",
    "inverse_design",
    "load_calibration",
    "planar_turn_angle_deg",
    "predict_arrays",
    "predict_design",
    "read_measurements",
    "same_side_streaks",
    "sequence_turn_angles_deg",
    "status_name",
    "support_arm_tip_lift_mm",
    "support_arm_x_mm",
    "write_calibration",
]
