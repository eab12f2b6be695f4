"""The derived device: everything that follows from a design, derived once.

:func:`derive` turns a validated :class:`~vinedesign.design.Design` into a :class:`Device`, a
frozen tree of every part's derived sizes, the layout and its named frames, the servo angles, the
fold and turn prediction, the turn model and the wrinkle cycle. Every other part of the tool
reads the device instead of recomputing a quantity from the design values: the parts build
from it, the assembly places parts from its layout, the prediction, the planner, ``config`` and
the sweep read its numbers. Devices are cached by design hash, so a command derives once.

The layers of the package, lowest first (docs/architecture.md; tests/test_architecture.py checks
them): design -> model -> sizes -> device -> parts -> assembly / build -> sweep / plan / track ->
controller -> loop -> web / kit -> commands. The device reads the model's math and the parts'
sizes (:mod:`vinedesign.sizes`, pure numpy) and never the mesh kernel; the parts build meshes
from the device.
"""

from vinedesign.device.derive import (
    DERIVATIONS,
    Device,
    RollerDrive,
    ServoAngles,
    clear_cache,
    derive,
    derive_arrays,
    forget,
)
from vinedesign.device.layout import STATES, Layout, State, state
from vinedesign.device.predict import PREDICTION_KEYS, predict_arrays
from vinedesign.device.report import predict_design
from vinedesign.device.validate import check_design, design_from_dict, load_design

__all__ = [
    "DERIVATIONS",
    "PREDICTION_KEYS",
    "STATES",
    "Device",
    "Layout",
    "RollerDrive",
    "ServoAngles",
    "State",
    "check_design",
    "clear_cache",
    "derive",
    "derive_arrays",
    "design_from_dict",
    "forget",
    "load_design",
    "predict_arrays",
    "predict_design",
    "state",
]
