"""The ``vinedesign plan`` subcommand: a goal on a map -> the wrinkle/grow program for the board.

The design is given like every command's (``DESIGN``, ``--set``, ``--calibration``); the query's
defaults come from its derived device: the turn model (calibrated when a calibration is given),
the wrinkle cycle's spacing and its first/last growth (:mod:`vinedesign.model.cycle`), and the
inflated body's width. The paper's constants stay as explicit options: ``--alpha 21.44`` (its
planar turn angle), ``--spacing``, ``--body-width``. The JSON plan carries the design hash, the
turn model (with its id) and the wrinkle cycle it was made for, and its ``steps`` are the board
program: grow lengths net of each wrinkle's advance, so the board feeds exactly ``length_mm``.
"""

from __future__ import annotations

import argparse
import json
import sys

from vinedesign.commands.common import number as _number
from vinedesign.commands.common import add_design_arguments, comma_numbers, load_device, turn_calibration
from vinedesign.device import Device
from vinedesign.errors import InputError, VineDesignError
from vinedesign.plan.geometry import PAPER_PLANAR_ANGLE_DEG, PlanInfeasible, Pose, TurnModel
from vinedesign.plan.maps import load_map
from vinedesign.plan.document import plan_document
from vinedesign.plan.planner import plan
from vinedesign.plan.plot import check_plot_path, plot_result
from vinedesign.plan.problem import (
    DEFAULT_CLEAR_PROBABILITY,
    DEFAULT_CLEARANCE_WEIGHT_MM,
    DEFAULT_MAX_MS,
    DEFAULT_MEASUREMENT_STD_DEG,
    DEFAULT_MEASUREMENT_STD_MM,
    DEFAULT_TURN_WEIGHT_MM,
    PlanProblem,
)


_NAMES_START = ("x_mm", "y_mm", "heading_deg")
_UNITS = " (mm, and degrees CCW from +x)"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``plan`` on an argparse subparsers object and set ``func=run``."""
    p = subparsers.add_parser(
        "plan",
        description="Plan the wrinkle/grow program that takes the tip from START to GOAL around the map's "
                    "obstacles. Headings in degrees counter-clockwise from +x; lengths in mm.")
    add_design_arguments(p)
    p.add_argument("--start", required=True, metavar="X,Y,H", help="start pose: x mm, y mm, heading deg")
    p.add_argument("--goal", required=True, metavar="X,Y[,H]", help="goal position (mm) and optional heading (deg)")
    p.add_argument("--map", metavar="MAP.geojson", help="GeoJSON FeatureCollection of obstacles (and bounds), in mm")
    p.add_argument("--planner", default="optimal", help="optimal (default) or paper (the paper's baseline)")
    p.add_argument("--alpha", type=str, default=None, metavar="DEG",
                   help=f"planar turn angle per wrinkle, instead of the design's (the paper's is {PAPER_PLANAR_ANGLE_DEG})")
    p.add_argument("--angles", type=str, default=None, metavar="DEG[,DEG...]",
                   help="extra available turn angles, for designs that vary their fold")
    p.add_argument("--streak-decrement", type=str, default=None, metavar="DEG",
                   help="with --alpha: decrease of the angle per preceding same-side wrinkle")
    p.add_argument("--spacing", type=str, default=None, metavar="MM",
                   help="minimum growth between wrinkles (default: the design's wrinkle-cycle advance)")
    p.add_argument("--body-width", type=str, default=None, metavar="MM",
                   help="inflated tube diameter (default: the design's, 2 x flat width / pi)")
    p.add_argument("--max-turns", type=str, default=None, metavar="N", help="limit on the number of wrinkles")
    p.add_argument("--goal-tolerance", type=str, default="1.0", metavar="MM",
                   help="radius of the goal region: the plan is the cheapest body whose tip ends within it (default 1 mm)")
    p.add_argument("--heading-tolerance", type=str, default=None, metavar="DEG",
                   help="goal heading tolerance (default: half the turn angle)")
    p.add_argument("--margin", type=str, default="0", metavar="MM", help="extra clearance beyond the body radius")
    p.add_argument("--turn-weight", type=str, default=None, metavar="MM",
                   help=f"cost per wrinkle, in mm of growth (default {DEFAULT_TURN_WEIGHT_MM:g}; docs/planning.md, Cost)")
    p.add_argument("--clearance-weight", type=str, default=None, metavar="MM",
                   help=f"cost of a collision in mm of growth, charged on the collision probability bound "
                        f"(default {DEFAULT_CLEARANCE_WEIGHT_MM:g})")
    p.add_argument("--clear-probability", type=str, default=None, metavar="P",
                   help=f"probability with which the body must miss every obstacle under the turn spread "
                        f"(default {DEFAULT_CLEAR_PROBABILITY:g}; 0 turns the chance constraint off)")
    p.add_argument("--spread", type=str, default=None, metavar="DEG",
                   help="turn-to-turn spread of the wrinkle angle (default: the design's turn model: 1.5 deg, the "
                        "paper's, uncalibrated, or the calibration's)")
    p.add_argument("--open-loop", action="store_true",
                   help="bound the risk of the whole body executed blind (no replanning); default: closed loop, the "
                        "tip measured and the rest replanned after every wrinkle")
    p.add_argument("--measurement-std", type=str, default=None, metavar="MM,DEG",
                   help=f"closed loop: std of the measured tip position (mm) and heading (deg) "
                        f"(default {DEFAULT_MEASUREMENT_STD_MM:g},{DEFAULT_MEASUREMENT_STD_DEG:g})")
    p.add_argument("--max-ms", type=str, default=None, metavar="MS",
                   help=f"search time budget: the best plan so far is returned with its optimality gap "
                        f"(default {DEFAULT_MAX_MS:g}; 'none' for no budget)")
    p.add_argument("--streak-weight", type=str, default="0", metavar="MM",
                   help="cost per preceding same-side wrinkle, in mm of growth")
    p.add_argument("--json", action="store_true", help="print the program as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, inflated obstacles, body and wrinkle points")
    p.set_defaults(func=run)
    return p




def turn_model_of(args, device: Device) -> TurnModel:
    """The design's turn model (calibrated with ``--calibration``), or the explicit ``--alpha`` one."""
    calibration = turn_calibration(args)
    if args.alpha is None:
        if args.streak_decrement is not None:
            raise InputError(f"--streak-decrement = {args.streak_decrement!r}: only with --alpha (the design's turn "
                             "model takes it from --calibration); valid: add --alpha DEG, or drop it")
        return device.turn_model(calibration)
    if calibration is not None:
        raise InputError(f"--alpha = {args.alpha!r}: conflicts with --calibration, which sets the turn model; "
                         "valid: one of them")
    alpha = _number("--alpha", args.alpha, positive=True, valid=f"0 < alpha < 90 deg (paper: {PAPER_PLANAR_ANGLE_DEG})")
    decrement = _number("--streak-decrement", args.streak_decrement or "0", minimum=0.0, valid=">= 0 deg")
    return TurnModel(alpha, streak_decrement_deg=decrement, design_hash=None)


def build_problem(args, device: Device | None = None) -> PlanProblem:
    """Turn parsed arguments into a validated :class:`PlanProblem` (InputError on bad input)."""
    sx, sy, sh = comma_numbers("--start", args.start, _NAMES_START, (3,), "0,0,90", hint=_UNITS)
    goal = comma_numbers("--goal", args.goal, _NAMES_START, (2, 3), "1500,800 or 1500,800,45", hint=_UNITS)
    device = device or load_device(args)
    model = turn_model_of(args, device)
    cycle = device.cycle
    spacing_default, width_default = cycle.min_spacing_mm, device.body_width_mm
    options: tuple[float, ...] = ()
    if args.angles:
        options = tuple(_number("--angles", a.strip(), positive=True, valid="comma-separated angles in (0, 90) deg")
                        for a in args.angles.split(","))
    max_turns = None
    if args.max_turns is not None:
        try:
            max_turns = int(args.max_turns)
        except ValueError:
            raise InputError(f"--max-turns = {args.max_turns!r}: is not a whole number; valid: an integer 0..60") from None
    problem = PlanProblem(
        start=Pose(sx, sy, sh),
        goal_xy=(goal[0], goal[1]),
        goal_heading_deg=goal[2] if len(goal) == 3 else None,
        goal_tolerance_mm=_number("--goal-tolerance", args.goal_tolerance, positive=True, valid="> 0 mm"),
        goal_heading_tolerance_deg=(None if args.heading_tolerance is None else
                                    _number("--heading-tolerance", args.heading_tolerance, minimum=0.0, valid="0..180 deg")),
        turn_model=_with_spread(model, args),
        angle_options_deg=options,
        spacing_mm=_number("--spacing", spacing_default if args.spacing is None else args.spacing, positive=True,
                           valid="> 0 mm"),
        body_width_mm=_number("--body-width", width_default if args.body_width is None else args.body_width,
                              positive=True, valid="> 0 mm"),
        max_turns=max_turns,
        first_mm=cycle.first_mm,
        last_mm=cycle.last_mm,
        margin_mm=_number("--margin", args.margin, minimum=0.0, valid=">= 0 mm"),
        turn_weight_mm=_number("--turn-weight", DEFAULT_TURN_WEIGHT_MM if args.turn_weight is None else args.turn_weight,
                               minimum=0.0, valid=">= 0 mm"),
        streak_weight_mm=_number("--streak-weight", args.streak_weight, minimum=0.0, valid=">= 0 mm"),
        **_robust_options(args),
    )
    return problem.validate()


def _robust_options(args) -> dict:
    """The cost, chance-constraint and budget options (only the ones given; PlanProblem has the defaults)."""
    out = {}
    if getattr(args, "clearance_weight", None) is not None:
        out["clearance_weight_mm"] = _number("--clearance-weight", args.clearance_weight, minimum=0.0, valid=">= 0 mm")
    if getattr(args, "clear_probability", None) is not None:
        p = _number("--clear-probability", args.clear_probability, minimum=0.0, valid="0 <= P < 1 (default 0.95)")
        if p >= 1.0:
            raise InputError(f"--clear-probability = {args.clear_probability!r}: must be below 1 (no body is certain "
                             f"to miss an obstacle under a spread); valid: 0 <= P < 1 (default 0.95)")
        out["clear_probability"] = p
    if getattr(args, "open_loop", False):
        out["risk_model"] = "open_loop"
    if getattr(args, "measurement_std", None) is not None:
        std_mm, std_deg = comma_numbers("--measurement-std", args.measurement_std, ("mm", "deg"), (2,), "2,0.5")
        for name, v in (("mm", std_mm), ("deg", std_deg)):
            if v < 0:
                raise InputError(f"--measurement-std = {args.measurement_std!r}: the {name} std {v:g} is negative; "
                                 f"valid: two numbers >= 0, e.g. 2,0.5")
        out["measurement_std_mm"], out["measurement_std_deg"] = std_mm, std_deg
    if getattr(args, "max_ms", None) is not None:
        if str(args.max_ms).strip().lower() == "none":
            out["max_ms"] = None
        else:
            out["max_ms"] = _number("--max-ms", args.max_ms, positive=True, valid="> 0 ms, or none")
    return out


def _with_spread(model: TurnModel, args) -> TurnModel:
    """The turn model with the spread of ``--spread`` (default: the model's own, the design's or its calibration's)."""
    if getattr(args, "spread", None) is None:
        return model
    return model.with_spread(_number("--spread", args.spread, minimum=0.0, valid=">= 0 deg (paper: 1.5)"))


_RISK_TEXT = {"closed_loop": "closed loop: tip measured and the rest replanned after every wrinkle",
              "open_loop": "open loop: the whole body grown without replanning"}


def format_text(doc: dict) -> str:
    """Human-readable program and figures."""
    lines = [f"planner: {doc['planner']}; design {doc['design_hash']}, turn model {doc['turn_model']['id']} "
             f"({doc['turn_model']['nominal_deg'] * doc['turn_model']['factor']:.2f} deg per wrinkle)"]
    for k, step in enumerate(doc["steps"], 1):
        if step["op"] == "grow":
            lines.append(f"{k:3d}. grow {step['length_mm']:.1f} mm")
        else:
            lines.append(f"{k:3d}. wrinkle {step['side']} (then the cycle advances "
                         f"{doc['wrinkle_cycle']['advance_mm']:.1f} mm)")
    tip = doc["tip"]
    clear = "inf (no map)" if doc["min_clearance_mm"] is None else f"{doc['min_clearance_mm']:.1f} mm"
    lines += [f"length: {doc['length_mm']:.1f} mm (the tube the board feeds)", f"turns: {doc['turns']}",
              f"tip: ({tip['x_mm']:.1f}, {tip['y_mm']:.1f}) heading {tip['heading_deg']:.2f} deg",
              f"min clearance: {clear}",
              f"clear probability: {doc['clear_probability']:.4f} (target {doc['clear_probability_target']:g}, "
              f"spread {doc['spread_deg']:g} deg; {_RISK_TEXT[doc['risk_model']]})",
              f"open-loop clear probability: {doc['open_loop_clear_probability']:.4f} (the whole body grown blind)"]
    cost, gap = doc["cost"], doc["optimality_gap"]
    lines += [f"cost: {cost['total_mm']:.1f} mm = length {cost['length_mm']:.1f} + wrinkles {cost['wrinkles_mm']:.1f} "
              f"+ streaks {cost['streak_mm']:.1f} + clearance {cost['clearance_mm']:.1f}",
              "optimality gap: " + ("n/a (paper's planner)" if gap is None else f"{100 * gap:.2f} %"),
              "centreline: " + " ".join(f"({x:.1f},{y:.1f})" for x, y in doc["centreline"])]
    return "\n".join(lines)


def run(args) -> int:
    """Execute ``vinedesign plan``; returns the exit code (0 ok, 1 infeasible goal, 2 bad input)."""
    try:
        device = load_device(args)
        problem = build_problem(args, device)
        if args.plot:
            check_plot_path(args.plot)
        wmap = load_map(args.map) if args.map else None
        # the bar is for a person watching: on a pipe or a log, tqdm would write a line per refresh
        result = plan(problem, wmap, planner=args.planner, search_options={"progress": sys.stderr.isatty()})
        doc = plan_document(result, device)
    except VineDesignError as exc:
        if args.json:
            error = {"reason": getattr(exc, "reason", "bad_input"), "message": str(exc), "exit_code": exc.exit_code}
            if isinstance(exc, PlanInfeasible):
                error["tried"] = exc.tried
            print(json.dumps({"error": error}))
        raise
    if args.json:
        print(json.dumps(doc))
    else:
        print(format_text(doc))
    if args.plot:
        plot_result(result, args.plot)
    return 0
