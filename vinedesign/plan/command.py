"""The ``vinedesign plan`` subcommand: a goal on a map -> the wrinkle/grow program.

Defaults: ``--alpha 21.44`` is the paper's planar turn angle, ``--spacing 150`` an assumed
minimum growth between wrinkles, ``--body-width 66.8`` the inflated diameter of the paper's
105 mm lay-flat tube (105 * 2 / pi).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from vinedesign.errors import InputError, VineDesignError
from vinedesign.plan.geometry import (
    DEFAULT_BODY_WIDTH_MM,
    DEFAULT_SPACING_MM,
    PAPER_PLANAR_ANGLE_DEG,
    Pose,
    TurnModel,
)
from vinedesign.plan.problem import (
    DEFAULT_CLEAR_PROBABILITY,
    DEFAULT_CLEARANCE_WEIGHT_MM,
    DEFAULT_MAX_MS,
    DEFAULT_TURN_WEIGHT_MM,
    PlanProblem,
)

#: Turn-to-turn spread without --design: the paper's single-turn 21.5 +/- 1.5 deg.
PAPER_SPREAD_DEG = 1.5

_NAMES_START = ("x_mm", "y_mm", "heading_deg")


def _numbers(option: str, text: str, names: tuple[str, ...], lengths: tuple[int, ...], example: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in lengths:
        want = " or ".join(str(n) for n in lengths)
        raise InputError(f"{option} = {text!r}: needs {want} comma-separated numbers ({', '.join(names[:max(lengths)])}); "
                         f"valid: e.g. {option} {example}")
    out = []
    for name, part in zip(names, parts):
        try:
            v = float(part)
        except ValueError:
            raise InputError(f"{option} {name} = {part!r}: is not a number; valid: e.g. {option} {example} "
                             f"(mm, and degrees CCW from +x)") from None
        if not math.isfinite(v):
            raise InputError(f"{option} {name} = {part!r}: must be finite; valid: e.g. {option} {example}")
        out.append(v)
    return out


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``plan`` on an argparse subparsers object and set ``func=run``."""
    p = subparsers.add_parser(
        "plan", help="plan a fixed-angle growth path to a goal",
        description="Plan the wrinkle/grow program that takes the tip from START to GOAL around the map's "
                    "obstacles. Headings in degrees counter-clockwise from +x; lengths in mm.")
    p.add_argument("--start", required=True, metavar="X,Y,H", help="start pose: x mm, y mm, heading deg")
    p.add_argument("--goal", required=True, metavar="X,Y[,H]", help="goal position (mm) and optional heading (deg)")
    p.add_argument("--map", metavar="MAP.geojson", help="GeoJSON FeatureCollection of obstacles (and bounds), in mm")
    p.add_argument("--design", metavar="D", help="design file: take the turn angle from the prediction module")
    p.add_argument("--calibration", metavar="F", help="calibration file for --design")
    p.add_argument("--planner", default="optimal", help="optimal (default) or paper (the paper's baseline)")
    p.add_argument("--alpha", type=str, default=None, metavar="DEG",
                   help=f"planar turn angle per wrinkle (default {PAPER_PLANAR_ANGLE_DEG}, the paper's)")
    p.add_argument("--angles", type=str, default=None, metavar="DEG[,DEG...]",
                   help="extra available turn angles, for designs that vary their fold")
    p.add_argument("--streak-decrement", type=str, default="0", metavar="DEG",
                   help="decrease of the angle per preceding same-side wrinkle (calibrated bias)")
    p.add_argument("--spacing", type=str, default=None, metavar="MM",
                   help=f"minimum growth between wrinkles (default {DEFAULT_SPACING_MM:g}, assumed; "
                        f"with --design the predicted minimum spacing)")
    p.add_argument("--body-width", type=str, default=None, metavar="MM",
                   help="inflated tube diameter (default 66.8 = 105 * 2 / pi; with --design from the tube width)")
    p.add_argument("--max-turns", type=str, default=None, metavar="N", help="limit on the number of wrinkles")
    p.add_argument("--goal-tolerance", type=str, default="1.0", metavar="MM", help="position tolerance (default 1 mm)")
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
                   help=f"turn-to-turn spread of the wrinkle angle (default: the design's, calibrated with "
                        f"--calibration; without --design the paper's {PAPER_SPREAD_DEG:g})")
    p.add_argument("--max-ms", type=str, default=None, metavar="MS",
                   help=f"search time budget: the best plan so far is returned with its optimality gap "
                        f"(default {DEFAULT_MAX_MS:g}; 'none' for no budget)")
    p.add_argument("--streak-weight", type=str, default="0", metavar="MM",
                   help="cost per preceding same-side wrinkle, in mm of growth")
    p.add_argument("--json", action="store_true", help="print the program as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, inflated obstacles, body and wrinkle points")
    p.set_defaults(func=run)
    return p


def _number(option: str, text, *, positive: bool = False, minimum: float | None = None, valid: str = "") -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{option} = {text!r}: is not a number; valid: {valid or 'a number'}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (minimum is not None and v < minimum):
        rule = "must be positive" if positive else f"must be at least {minimum:g}" if minimum is not None else "must be finite"
        raise InputError(f"{option} = {text!r}: {rule}; valid: {valid or 'a finite number'}")
    return v


def _design_prediction(args) -> dict:
    """Prediction of the design (and calibration) from the prediction module, as a dict with
    ``turn_model`` (``nominal_deg``, ``factor``, ``streak_decrement_deg``, ``spread_deg``) and
    ``min_wrinkle_spacing_mm``."""
    try:
        from vinedesign.model import load_calibration, predict_design  # noqa: PLC0415 - optional module
        from vinedesign.design.load import load_design  # noqa: PLC0415
    except ImportError:
        raise InputError(f"--design = {args.design!r}: design-based planning needs the prediction module "
                         f"(vinedesign.model.predict_design), which is not available; valid: give --alpha DEG "
                         f"(and --streak-decrement DEG) directly") from None
    design = load_design(args.design)
    calibration = load_calibration(args.calibration) if args.calibration else None
    pred = predict_design(design, calibration=calibration)
    tm = pred.get("turn_model") if isinstance(pred, dict) else None
    if not isinstance(tm, dict) or "nominal_deg" not in tm:
        raise InputError(f"--design = {args.design!r}: the prediction module returned no turn model; "
                         f"valid: give --alpha DEG directly")
    return {"turn_model": TurnModel(abs(float(tm["nominal_deg"])), float(tm.get("factor", 1.0)),
                                    float(tm.get("streak_decrement_deg", 0.0)), float(tm.get("spread_deg", 0.0))),
            "min_wrinkle_spacing_mm": pred.get("min_wrinkle_spacing_mm"),
            "flat_width_mm": design.value("tube.flat_width_mm") if hasattr(design, "value") else None}


def build_problem(args) -> PlanProblem:
    """Turn parsed arguments into a validated :class:`PlanProblem` (InputError on bad input)."""
    sx, sy, sh = _numbers("--start", args.start, _NAMES_START, (3,), "0,0,90")
    goal = _numbers("--goal", args.goal, _NAMES_START, (2, 3), "1500,800 or 1500,800,45")
    if args.calibration and not args.design:
        raise InputError(f"--calibration = {args.calibration!r}: needs --design; valid: --design D --calibration F")
    decrement = _number("--streak-decrement", args.streak_decrement, minimum=0.0, valid=">= 0 deg")
    spacing_default, width_default = DEFAULT_SPACING_MM, DEFAULT_BODY_WIDTH_MM
    if args.design:
        if args.alpha is not None:
            raise InputError(f"--alpha = {args.alpha!r}: conflicts with --design, which sets the angle; valid: one of them")
        pred = _design_prediction(args)
        model = pred["turn_model"]
        if pred["min_wrinkle_spacing_mm"]:
            spacing_default = float(pred["min_wrinkle_spacing_mm"])
        if pred["flat_width_mm"]:
            width_default = 2.0 * float(pred["flat_width_mm"]) / math.pi
    else:
        alpha = _number("--alpha", args.alpha if args.alpha is not None else PAPER_PLANAR_ANGLE_DEG, positive=True,
                        valid="0 < alpha < 90 deg (paper: 21.44)")
        model = TurnModel(alpha, streak_decrement_deg=decrement)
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
        turn_model=_with_spread(model, args, bool(args.design)),
        angle_options_deg=options,
        spacing_mm=_number("--spacing", spacing_default if args.spacing is None else args.spacing, positive=True,
                           valid="> 0 mm"),
        body_width_mm=_number("--body-width", width_default if args.body_width is None else args.body_width,
                              positive=True, valid="> 0 mm"),
        max_turns=max_turns,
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
    if getattr(args, "max_ms", None) is not None:
        if str(args.max_ms).strip().lower() == "none":
            out["max_ms"] = None
        else:
            out["max_ms"] = _number("--max-ms", args.max_ms, positive=True, valid="> 0 ms, or none")
    return out


def _with_spread(model: TurnModel, args, from_design: bool) -> TurnModel:
    """The turn model with the spread of ``--spread``, or the paper's without a design."""
    if getattr(args, "spread", None) is not None:
        spread = _number("--spread", args.spread, minimum=0.0, valid=">= 0 deg (paper: 1.5)")
    elif from_design:
        return model
    else:
        spread = PAPER_SPREAD_DEG
    return TurnModel(model.nominal_deg, model.factor, model.streak_decrement_deg, spread)


def format_text(result) -> str:
    """Human-readable program and figures."""
    lines = [f"planner: {result.path.planner}"]
    for k, step in enumerate(result.path.steps(), 1):
        if step["op"] == "grow":
            lines.append(f"{k:3d}. grow {step['length_mm']:.1f} mm")
        else:
            lines.append(f"{k:3d}. wrinkle {step['side']}")
    tip = result.path.tip()
    clear = "inf (no map)" if not math.isfinite(result.min_clearance_mm) else f"{result.min_clearance_mm:.1f} mm"
    cost = result.cost
    gap = result.optimality_gap
    lines += [f"length: {result.path.length_mm:.1f} mm", f"turns: {result.path.turns}",
              f"tip: ({tip.x_mm:.1f}, {tip.y_mm:.1f}) heading {tip.heading_deg:.2f} deg",
              f"min clearance: {clear}",
              f"clear probability: {result.clear_probability:.4f} (target {result.problem.clear_probability:g}, "
              f"spread {result.problem.turn_model.spread_deg:g} deg)",
              f"cost: {cost['total_mm']:.1f} mm = length {cost['length_mm']:.1f} + wrinkles {cost['wrinkles_mm']:.1f} "
              f"+ streaks {cost['streak_mm']:.1f} + clearance {cost['clearance_mm']:.1f}",
              "optimality gap: " + ("n/a (paper's planner)" if gap is None else f"{100 * gap:.2f} %"),
              "centreline: " + " ".join(f"({x:.1f},{y:.1f})" for x, y in result.path.points())]
    return "\n".join(lines)


def run(args) -> int:
    """Execute ``vinedesign plan``; returns the exit code (0 ok, 1 infeasible goal, 2 bad input)."""
    from vinedesign.plan.geometry import PlanInfeasible  # noqa: PLC0415 - keep CLI start-up light
    from vinedesign.plan.maps import load_map  # noqa: PLC0415
    from vinedesign.plan.planner import plan  # noqa: PLC0415
    from vinedesign.plan.plot import check_plot_path  # noqa: PLC0415

    try:
        problem = build_problem(args)
        if args.plot:
            check_plot_path(args.plot)
        wmap = load_map(args.map) if args.map else None
        result = plan(problem, wmap, planner=args.planner, search_options={"progress": True})
        if args.json:
            print(json.dumps(result.to_json()))
        else:
            print(format_text(result))
        if args.plot:
            from vinedesign.plan.plot import plot_result  # noqa: PLC0415
            plot_result(result, args.plot)
    except VineDesignError as exc:
        print(f"vinedesign plan: {exc}", file=sys.stderr)
        if args.json:
            error = {"reason": getattr(exc, "reason", "bad_input"), "message": str(exc), "exit_code": exc.exit_code}
            if isinstance(exc, PlanInfeasible):
                error["tried"] = exc.tried
            print(json.dumps({"error": error}))
        return exc.exit_code
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m vinedesign.plan.command``) with the same arguments."""
    parser = argparse.ArgumentParser(prog="vinedesign")
    sub = parser.add_subparsers(dest="command")
    add_parser(sub)
    args = parser.parse_args(["plan", *(sys.argv[1:] if argv is None else argv)])
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
