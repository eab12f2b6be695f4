"""Vectorised evaluation of a chunk of sweep rows: predictions, checks, validity and reasons.

One call of :func:`vinedesign.model.predict_arrays` on the chunk's arrays gives every
prediction and check; :class:`~vinedesign.sweep.validity.RuleMasks` gives the validity and the
reasons. The columns (:func:`columns`) are what ``results.csv`` holds, in order.
"""

from __future__ import annotations


import numpy as np

from vinedesign.model.checks import FAIL, STATUS_NAMES
from vinedesign.device.predict import CHECK_NAMES, PREDICTION_KEYS, predict_arrays
from vinedesign.sweep.grid import Grid
from vinedesign.sweep.validity import REASON_SEPARATOR, RuleMasks

#: Prediction columns, as :func:`predict_arrays` names them (mm and deg).
PREDICTION_COLUMNS = (
    "fold_length_mm",
    "support_arm_tip_lift_mm",
    "support_arm_x_mm",
    "bend_angle_deg",
    "nominal_planar_turn_angle_deg",
    "planar_turn_angle_deg",
    "planar_turn_spread_deg",
    "min_wrinkle_spacing_mm",
)

#: Geometry columns (``--geometry``): build and assembly results per design.
GEOMETRY_COLUMNS = (
    "geometry.ok",
    "geometry.parts",
    "geometry.build_s",
    "assembly.ok",
    "assembly.collisions",
    "assembly.min_gap_mm",
    "assembly.tip_lift_mm",
    "assembly.tip_lift_error_mm",
    "geometry.reason",
)

_STATUS_WORDS = np.asarray(STATUS_NAMES, dtype=object)


def check_columns(base) -> list[str]:
    """``<check>.status`` and ``<check>.<number>`` for every check, in the model's order."""
    out = predict_arrays({}, base=base)["checks"]
    cols = []
    for name in CHECK_NAMES:
        cols.append(f"{name}.status")
        cols += [f"{name}.{k}" for k in out[name] if k != "status"]
    return cols


def columns(grid: Grid, base, geometry: bool) -> list[str]:
    """Every column of ``results.csv``: index, varied keys, validity, predictions, checks, geometry."""
    cols = ["index", *grid.keys, "valid", "feasible", "reason", *PREDICTION_COLUMNS, *check_columns(base)]
    if geometry:
        cols += list(GEOMETRY_COLUMNS)
    return cols


def evaluate_chunk(grid: Grid, base, masks: RuleMasks, start: int, stop: int, calibration=None) -> dict[str, np.ndarray]:
    """Evaluate rows ``[start, stop)`` of the grid; returns ``{column: array}`` (no geometry columns).

    Statuses are words (``pass``/``warn``/``fail``); ``reason`` is empty for feasible rows, the
    broken rules (or ranges) for invalid ones, and ``checks failed: ...`` for valid rows whose
    seal, torque, spacing or roller clearance check fails.
    """
    n = stop - start
    idx = grid.indices(start, stop)
    arrays = {a.key: a.values[i] for a, i in zip(grid.axes, idx)}
    with np.errstate(all="ignore"):
        pred = predict_arrays({k: v for k, v in arrays.items() if k in PREDICTION_KEYS}, base=base,
                              calibration=calibration)
    validity = masks.evaluate(idx, n)
    valid = validity.valid

    out: dict[str, np.ndarray] = {"index": np.arange(start, stop, dtype=np.int64)}
    out.update(arrays)
    failed_checks = np.zeros(n, dtype=np.int64)  # bit per check
    check_out: dict[str, np.ndarray] = {}
    for bit, name in enumerate(CHECK_NAMES):
        c = pred["checks"][name]
        status = np.broadcast_to(np.asarray(c["status"]), (n,))
        failed_checks |= (status == FAIL).astype(np.int64) << bit
        check_out[f"{name}.status"] = _STATUS_WORDS[status]
        for k, x in c.items():
            if k != "status":
                check_out[f"{name}.{k}"] = np.broadcast_to(np.asarray(x, dtype=float), (n,))
    feasible = valid & (failed_checks == 0)

    reason = np.empty(n, dtype=object)
    reason[:] = ""
    invalid_rows = np.flatnonzero(~valid)
    reason[invalid_rows] = masks.reasons(idx, validity, invalid_rows)
    check_failed = valid & (failed_checks != 0)
    if check_failed.any():
        codes = failed_checks[check_failed]
        uniq, inverse = np.unique(codes, return_inverse=True)
        words = np.array(["checks failed: " + ", ".join(nm for b, nm in enumerate(CHECK_NAMES) if u >> b & 1)
                          for u in uniq], dtype=object)
        reason[check_failed] = words[inverse]

    out["valid"] = valid
    out["feasible"] = feasible
    out["reason"] = reason
    for k in PREDICTION_COLUMNS:
        out[k] = np.broadcast_to(np.asarray(pred[k], dtype=float), (n,))
    out.update(check_out)
    return out


__all__ = ["GEOMETRY_COLUMNS", "PREDICTION_COLUMNS", "REASON_SEPARATOR", "check_columns", "columns", "evaluate_chunk"]
