"""The ``vinedesign plan3d`` subcommand: a 3D goal among 3D obstacles -> the tape/grow program.

Defaults without ``--design``: the two top tapes at 45 deg (``--tapes top``), the bend
21.44 / cos 45 = 30.32 deg (the paper's planar turn carried back to 3D), spacing 150 mm and
body width 66.8 mm as ``vinedesign plan``. With ``--design`` the tapes come from
``tape.layers`` (``--tapes`` overrides it), the bends per same-tape streak from the calibrated
turn model, the spacing and width from the prediction (docs/planning3d.md).
"""

from __future__ import annotations

import argparse
import json
import math

from dataclasses import replace

from vinedesign.commands.common import number as _number
from vinedesign.commands.common import add_design_arguments, comma_numbers, load_design_of, turn_calibration
from vinedesign.device import derive
from vinedesign.errors import InputError
from vinedesign.limits import MAX_PLAN3D_EXPANSIONS, over_limit
from vinedesign.plan.plot import check_plot_path
from vinedesign.plan3d.document import plan3d_document
from vinedesign.plan3d.device import PAPER_BEND_DEG, device_from_design, make_device
from vinedesign.plan3d.path import DEFAULT_MAX_TURNS_3D, Pose3D, Problem3D
from vinedesign.plan3d.planner import plan3d
from vinedesign.plan3d.plot import plot_result3d
from vinedesign.plan3d.scene import Scene, load_scene
from vinedesign.plan3d.search import DEFAULT_MAX_EXPANSIONS

_POSE = ("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg")


def _integer(option: str, text, valid: str) -> int:
    try:
        v = int(str(text))
    except ValueError:
        raise InputError(f"{option} = {text!r}: is not a whole number; valid: {valid}") from None
    if v < 0:
        raise InputError(f"{option} = {text!r}: must not be negative; valid: {valid}")
    return v


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``plan3d`` and set ``func=run``."""
    p = subparsers.add_parser(
        "plan3d",
        description="Plan the tape/grow program that takes the tip from START to GOAL in 3D, exactly in free "
                    "space, by search among obstacles. Yaw in degrees CCW from +x, pitch up positive; mm. "
                    "Negative numbers work: --start 0,0,-50,0,0.")
    add_design_arguments(p)
    p.add_argument("--start", required=True, metavar="X,Y,Z,YAW[,PITCH[,ROLL]]", help="start pose (mm, deg)")
    p.add_argument("--goal", required=True, metavar="X,Y,Z[,YAW,PITCH]", help="goal position and optional heading")
    p.add_argument("--scene", metavar="FILE", help="obstacles: a scene JSON (boxes, meshes) or one STL/OBJ/PLY mesh")
    p.add_argument("--box", action="append", default=[], metavar="X0,Y0,Z0,X1,Y1,Z1",
                   help="a box obstacle from its two corners (repeatable)")
    p.add_argument("--mesh", action="append", default=[], metavar="FILE", help="a closed mesh obstacle (repeatable)")
    p.add_argument("--tapes", default=None, metavar="top|both", help="tape layers (default: the design's tape.layers)")
    p.add_argument("--bend", default=None, metavar="DEG",
                   help=f"bend per wrinkle instead of the design's turn model (the paper's is {PAPER_BEND_DEG:.2f})")
    p.add_argument("--spacing", default=None, metavar="MM", help="minimum growth between wrinkles")
    p.add_argument("--body-width", default=None, metavar="MM", help="inflated tube diameter")
    p.add_argument("--max-turns", default=None, metavar="N", help="wrinkle limit (default 6)")
    p.add_argument("--goal-tolerance", default="1.0", metavar="MM", help="position tolerance (default 1 mm)")
    p.add_argument("--heading-tolerance", default=None, metavar="DEG", help="goal heading tolerance (default: the bend)")
    p.add_argument("--margin", default="0", metavar="MM", help="extra clearance beyond the body radius")
    p.add_argument("--turn-weight", default="0", metavar="MM", help="cost per wrinkle, in mm of growth")
    p.add_argument("--max-expansions", default=None, metavar="N", help="search effort among obstacles (default 300)")
    p.add_argument("--json", action="store_true", help="print the program as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw the body among the obstacles in 3D")
    p.set_defaults(func=run)
    return p


def build(args):
    """Parsed arguments -> (validated Problem3D, Scene or None, the derived device, its turn model or None with --bend)."""
    start = comma_numbers("--start", args.start, _POSE, (4, 5, 6), "0,0,0,0,0")
    goal = comma_numbers("--goal", args.goal, ("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg"), (3, 5), "2000,300,400")
    if args.tapes is not None:
        args.overrides = list(args.overrides) + [f"tape.layers={args.tapes}"]  # through the loader and its rules
    dev = derive(load_design_of(args))
    calibration = turn_calibration(args)
    turn_model = None
    if args.bend is None:
        device = device_from_design(dev, calibration)
        turn_model = dev.turn_model(calibration)
    else:
        if args.calibration:
            raise InputError(f"--bend = {args.bend!r}: conflicts with --calibration, which sets the bend; valid: one of them")
        device = make_device(dev.design.tape.layers, dev.design.tape.angle_deg,
                             _number("--bend", args.bend, positive=True, valid="0 < bend < 90 deg"),
                             dev.cycle.min_spacing_mm, dev.body_width_mm, dev.cycle.station_offsets_mm)
    if args.spacing is not None or args.body_width is not None:
        device = replace(device,
                         spacing_mm=device.spacing_mm if args.spacing is None else
                         _number("--spacing", args.spacing, positive=True, valid="> 0 mm"),
                         body_width_mm=device.body_width_mm if args.body_width is None else
                         _number("--body-width", args.body_width, positive=True, valid="> 0 mm"))
    problem = Problem3D(
        start=Pose3D(*start),
        goal_xyz=tuple(goal[:3]),
        device=device,
        goal_heading=tuple(goal[3:]) if len(goal) == 5 else None,
        heading_tolerance_deg=None if args.heading_tolerance is None else
        _number("--heading-tolerance", args.heading_tolerance, minimum=0.0, valid="0..180 deg"),
        goal_tolerance_mm=_number("--goal-tolerance", args.goal_tolerance, positive=True, valid="> 0 mm"),
        max_turns=DEFAULT_MAX_TURNS_3D if args.max_turns is None else
        _integer("--max-turns", args.max_turns, "an integer >= 0 (default 6)"),
        margin_mm=_number("--margin", args.margin, minimum=0.0, valid=">= 0 mm"),
        turn_weight_mm=_number("--turn-weight", args.turn_weight, minimum=0.0, valid=">= 0 mm"),
        # the wrinkle cycle: the first fold lands fold_offset_mm ahead of the feed, and the
        # advance after the last wrinkle must not feed past the plan's end
        first_mm=dev.cycle.first_mm, last_mm=dev.cycle.last_mm,
    ).validate()
    scene = load_scene(args.scene) if args.scene else Scene()
    for k, text in enumerate(args.box):
        c = comma_numbers("--box", text, ("x0_mm", "y0_mm", "z0_mm", "x1_mm", "y1_mm", "z1_mm"), (6,),
                          "800,-200,-200,1000,200,200")
        lo = [min(a, b) for a, b in zip(c[:3], c[3:])]
        hi = [max(a, b) for a, b in zip(c[:3], c[3:])]
        scene.add_box(lo, hi, f"--box {k + 1}")
    for path in args.mesh:
        scene.add_mesh_file(path)
    return problem, (scene if scene.obstacles else None), dev, turn_model


def format_text(result, doc: dict) -> str:
    lines = [f"planner: {result.path.planner}", f"design hash: {doc['design_hash']}",
             "program (grows net of the wrinkle cycle's advance):"]
    for k, step in enumerate(doc["steps"], 1):
        lines.append(f"{k:3d}. grow {step['length_mm']:.1f} mm" if step["op"] == "grow" else
                     f"{k:3d}. wrinkle {step['tape']}")
    tip = result.path.points()[-1]
    clear = "inf (no obstacles)" if not math.isfinite(result.min_clearance_mm) else f"{result.min_clearance_mm:.1f} mm"
    lines += [f"length: {result.path.length_mm:.1f} mm", f"turns: {result.path.turns}",
              f"tip: ({tip[0]:.1f}, {tip[1]:.1f}, {tip[2]:.1f})", f"min clearance: {clear}",
              "centreline: " + " ".join(f"({x:.1f},{y:.1f},{z:.1f})" for x, y, z in result.path.points())]
    return "\n".join(lines)


def run(args) -> int:
    """Execute ``vinedesign plan3d``: 0 planned, 1 infeasible goal, 2 bad input."""
    problem, scene, dev, turn_model = build(args)
    if args.plot:
        check_plot_path(args.plot)  # before planning, as plan does
    expansions = (DEFAULT_MAX_EXPANSIONS if args.max_expansions is None else
                  _integer("--max-expansions", args.max_expansions, "an integer >= 1 (default 300)"))
    if expansions > MAX_PLAN3D_EXPANSIONS:
        raise over_limit("--max-expansions", expansions, f"more than {MAX_PLAN3D_EXPANSIONS:,} (each costs a few ms "
                         "of collision checks)", f"1..{MAX_PLAN3D_EXPANSIONS:,} (vinedesign.limits.MAX_PLAN3D_EXPANSIONS)")
    result = plan3d(problem, scene, max_expansions=max(1, expansions))
    doc = plan3d_document(result, dev, turn_model)  # refuses a body the wrinkle cycle cannot grow
    print(json.dumps(doc) if args.json else format_text(result, doc))
    if args.plot:
        plot_result3d(result, args.plot)
    return 0
