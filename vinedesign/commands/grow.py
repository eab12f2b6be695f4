"""The ``vinedesign grow`` subcommand: the closed loop from a start to a goal region, on a board.

``vinedesign grow [DESIGN] --map M --start X,Y,H --goal X,Y[,H] --port PORT --camera SOURCE``
plans, sends the next run and wrinkle to the board, measures the tip, updates the turn model
from what it saw and replans from the measured pose, until the measured tip is in the goal
region (:mod:`vinedesign.loop.grow`, docs/closed-loop.md).

* ``--port``: the board (a device path, ``socket://127.0.0.1:PORT`` of ``vinedesign
  controller-sim``), configured with this design's controller.json; or ``model``, an in-process
  stand-in with the firmware's feed arithmetic (SIMULATED: no real-time motor), for quick runs.
* ``--camera``: ``sim`` (frames rendered from the simulated table, which follows the board's log
  and owns the true turns), ``manual`` (type each measured pose), a camera index, a video file or
  stream URL, or a folder of images.
"""

from __future__ import annotations

import argparse
import json
import math

from vinedesign.commands.common import add_design_arguments, load_device, number, print_json, whole_number
from vinedesign.commands.plan import build_problem
from vinedesign.controller.config import build_config, crc32, dump, load_calibration, validate
from vinedesign.controller.link import Link
from vinedesign.errors import InputError
from vinedesign.loop.board import LinkBoard, ModelBoard, check_board_design
from vinedesign.loop.grow import RunLog, grow_loop
from vinedesign.loop.measure import CameraMeasure, ManualMeasure
from vinedesign.loop.plot import plot_run
from vinedesign.loop.world import SimFrames, SimTable
from vinedesign.model.turns import TurnModel
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.plan.maps import load_map
from vinedesign.plan.plot import check_plot_path
from vinedesign.track.camera import default_camera, load_camera
from vinedesign.track.markers import default_layout, layout_for_mount, load_layout
from vinedesign.track.sources import open_source
from vinedesign.track.tracker import Tracker

#: The streak decrement of the simulated table's true turn model (deg per preceding same-side
#: wrinkle): the paper reports "a systematic reduction in the bend angle as the number of wrinkles
#: increased" but gives no rate; 0.3 deg is the rate the shipped SYNTHETIC turn data assume.
SIM_STREAK_DECREMENT_DEG = 0.3
#: The simulated table's true mean angle of a first turn (deg): the paper's measured single turn,
#: "21.5 +/- 1.5 deg" (the reference design's geometry predicts 22.1 deg, so the loop has a bias to learn).
SIM_FIRST_TURN_DEG = 21.5
#: Frames dropped before each measurement from a live camera or stream (OpenCV's capture keeps a
#: few buffered; they were taken while the board still moved).
LIVE_FLUSH_FRAMES = 5
#: Goal region radius of a closed-loop run (mm), as the issue's success test counts it.
DEFAULT_GOAL_TOLERANCE_MM = 30.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "grow",
        description="Closed-loop growth: after every wrinkle the tip is measured (camera and marker tracker, or "
                    "typed), the turn model is updated from the observed turn and the rest is replanned from the "
                    "measured pose, until the tip is in the goal region. Lengths in mm, headings in degrees CCW "
                    "from +x.")
    add_design_arguments(p)
    p.add_argument("--start", required=True, metavar="X,Y,H", help="start pose of the tip: x mm, y mm, heading deg")
    p.add_argument("--goal", required=True, metavar="X,Y[,H]", help="goal position (mm) and optional heading (deg)")
    p.add_argument("--map", metavar="MAP.json", help="GeoJSON obstacles and bounds in mm (vinedesign/plan/maps/)")
    p.add_argument("--port", required=True, metavar="PORT",
                   help="the board: a serial device, socket://127.0.0.1:PORT (vinedesign controller-sim), or 'model' "
                        "for an in-process stand-in with the firmware's feed arithmetic (simulated, instant)")
    p.add_argument("--camera", required=True, metavar="SOURCE",
                   help="sim (rendered frames of the simulated table), manual (type each measured pose), a camera "
                        "index, a video file or URL, or a folder of images")
    p.add_argument("--layout", metavar="LAYOUT.json", help="marker layout (default: the tool's, as the sheet prints it)")
    p.add_argument("--camera-model", metavar="CAMERA.json", help="camera intrinsics and distortion (docs/tracking.md)")
    p.add_argument("--goal-tolerance", default=str(DEFAULT_GOAL_TOLERANCE_MM), metavar="MM",
                   help=f"radius of the goal region (default {DEFAULT_GOAL_TOLERANCE_MM:g} mm)")
    p.add_argument("--heading-tolerance", default=None, metavar="DEG", help="goal heading tolerance (with a goal heading)")
    p.add_argument("--clear-probability", default=None, metavar="P",
                   help="probability with which each replanned step must miss the obstacles (default 0.95)")
    p.add_argument("--margin", default="0", metavar="MM", help="extra clearance beyond the body radius (default 0)")
    p.add_argument("--spread", default=None, metavar="DEG", help="prior turn spread (default: the design's)")
    p.add_argument("--replan-ms", default="150", metavar="MS", help="budget of each replan (default 150 ms)")
    p.add_argument("--first-plan-ms", default="10000", metavar="MS",
                   help="budget of the first plan, made before the board moves (default 10000 ms)")
    p.add_argument("--max-wrinkles", default="40", metavar="N", help="stop after this many wrinkles (default 40)")
    p.add_argument("--frames", default="3", metavar="N", help="frames combined per measurement (default 3)")
    p.add_argument("--seed", default="0", metavar="N", help="seed of the simulated table's turn errors and frames")
    p.add_argument("--truth-spread", default=None, metavar="DEG",
                   help="simulated table: true turn spread (default: the design's, 1.5 deg uncalibrated)")
    p.add_argument("--truth-streak-decrement", default=str(SIM_STREAK_DECREMENT_DEG), metavar="DEG",
                   help=f"simulated table: true loss per preceding same-side wrinkle (default {SIM_STREAK_DECREMENT_DEG})")
    p.add_argument("--truth-angle", default=str(SIM_FIRST_TURN_DEG), metavar="DEG",
                   help=f"simulated table: true mean angle of a first turn (default {SIM_FIRST_TURN_DEG}, the paper's "
                        f"measured single turn)")
    p.add_argument("--log", metavar="RUN.jsonl", help="write the run log (JSON lines: frames, plans, board events)")
    p.add_argument("--plot", metavar="FILE.png", help="draw planned, tracked and (simulated) true body")
    p.add_argument("--timeout", default="2", metavar="S", help="seconds to wait for each reply of the board")
    p.add_argument("--json", action="store_true", help="print one JSON object (the run's summary)")
    p.set_defaults(func=run, alpha=None, angles=None, streak_decrement=None, spacing=None, body_width=None,
                   max_turns=None, turn_weight=None, clearance_weight=None, streak_weight="0", max_ms=None,
                   planner="optimal")
    return p


def _measure_source(args, device, world, frames_per: int, seed: int, log):
    """The measurement callable of ``--camera``."""
    if args.camera == "manual":
        return ManualMeasure()
    # the marker the design's mount holds, on the default table markers (or the user's layout)
    layout = load_layout(args.layout) if args.layout else layout_for_mount(default_layout(), device.marker_mount)
    on_frame = (lambda rec: log("frame", **rec))
    if args.camera == "sim":
        camera = load_camera(args.camera_model) if args.camera_model else default_camera()
        return CameraMeasure(SimFrames(world, camera, layout, seed), Tracker(layout, camera), per_measure=frames_per,
                             on_frame=on_frame)
    camera = load_camera(args.camera_model) if args.camera_model else None
    it = iter(open_source(args.camera))
    live = args.camera.strip().isdigit() or "://" in args.camera
    return CameraMeasure(lambda: next(it, None), Tracker(layout, camera), per_measure=frames_per, on_frame=on_frame,
                         flush=LIVE_FLUSH_FRAMES if live else 0)


def run(args) -> int:
    device = load_device(args)
    problem = build_problem(args, device)
    replan_ms = number("--replan-ms", args.replan_ms, positive=True, valid="> 0 ms (default 150)")
    first_ms = number("--first-plan-ms", args.first_plan_ms, positive=True, valid="> 0 ms (default 10000)")
    max_wrinkles = whole_number("--max-wrinkles", args.max_wrinkles, 1, 60)
    frames_per = whole_number("--frames", args.frames, 1, 30)
    seed = whole_number("--seed", args.seed, 0, 2 ** 31 - 1)
    if args.plot:
        check_plot_path(args.plot)
    if args.camera != "sim" and (args.truth_spread is not None):
        raise InputError(f"--truth-spread = {args.truth_spread!r}: sets the simulated table's turns, only with "
                         f"--camera sim; valid: drop it, or use --camera sim")
    wmap = load_map(args.map) if args.map else None
    config = build_config(device.design, load_calibration(args.calibration))
    world = None
    if args.camera == "sim":
        prior = problem.turn_model
        truth = TurnModel(prior.nominal_deg,
                          factor=number("--truth-angle", args.truth_angle, positive=True,
                                        valid="0 < angle < 90 deg (default 21.5)") / prior.nominal_deg,
                          streak_decrement_deg=number("--truth-streak-decrement", args.truth_streak_decrement,
                                                      minimum=0.0, valid=">= 0 deg"),
                          spread_deg=prior.spread_deg if args.truth_spread is None else
                          number("--truth-spread", args.truth_spread, minimum=0.0, valid=">= 0 deg"))
        world = SimTable(problem.start, truth, device.cycle, wmap, body_width_mm=problem.body_width_mm, seed=seed)
    log = RunLog(args.log)
    say = (lambda s: None) if args.json else print
    link = None
    try:
        measure = _measure_source(args, device, world, frames_per, seed, log)
        if args.port == "model":
            board = ModelBoard(validate(config))
        else:
            timeout = number("--timeout", args.timeout, positive=True, valid="> 0 s (default 2)")
            link = Link(args.port, timeout_s=timeout)
            board = LinkBoard(link)
            check_board_design(board.info, device.hash, crc32(dump(config)))
        if world is not None:
            board.listeners.append(world.on_event)
        log("start", design_hash=device.hash, start={"x_mm": problem.start.x_mm, "y_mm": problem.start.y_mm, "heading_deg": problem.start.heading_deg},
            goal={"x_mm": problem.goal_xy[0], "y_mm": problem.goal_xy[1], "heading_deg": problem.goal_heading_deg,
                  "tolerance_mm": problem.goal_tolerance_mm},
            board=args.port, camera=args.camera, prior=problem.turn_model.as_dict(),
            truth=world.summary()["truth"] if world is not None else None)
        try:
            result = grow_loop(problem, wmap, device.cycle, board, measure, log=log, replan_ms=replan_ms,
                               first_plan_ms=first_ms,
                               max_wrinkles=max_wrinkles, say=say,
                               abort=(lambda: "the body touched an obstacle (simulated truth)" if world.in_contact() else None)
                               if world is not None else None)
        except PlanInfeasible as exc:
            if args.json:
                print(json.dumps({"error": {"reason": exc.reason, "message": str(exc), "exit_code": exc.exit_code}}))
            raise
        finally:
            board.stop()
            if link is not None:
                link.release()
    finally:
        log.close()
        if link is not None:
            link.close()
    summary = result.as_dict()
    if world is not None:
        truth = world.summary()
        tip = truth["tip"]
        truth["tip_error_mm"] = round(math.dist((tip["x_mm"], tip["y_mm"]), problem.goal_xy), 3)
        truth["success"] = bool(truth["tip_error_mm"] <= problem.goal_tolerance_mm and
                                (truth["clearance_mm"] is None or truth["clearance_mm"] >= 0.0))
        summary["simulated_truth"] = truth
    if args.plot:
        plot_run(log.records, args.plot, wmap=wmap, goal_xy=problem.goal_xy, goal_tolerance_mm=problem.goal_tolerance_mm,
                 true_centreline=world.centreline() if world is not None else None, body_width_mm=problem.body_width_mm,
                 title=f"closed loop: {result.wrinkles} wrinkles, {'reached' if result.reached else 'not reached'}")
    if args.json:
        print_json(summary)
    else:
        tip = summary["tip"]
        print(f"{'reached' if result.reached else 'NOT reached'}: {result.reason}")
        print(f"tip (measured): ({tip['x_mm']:.1f}, {tip['y_mm']:.1f}) heading {tip['heading_deg']:.2f} deg; "
              f"{result.wrinkles} wrinkles, {result.fed_mm:.0f} mm fed")
        r = summary["replan_ms"]
        if r["count"]:
            holds = summary["holds"]["count"]
            print(f"replans: {r['count']}, median {r['median']:.1f} ms, p95 {r['p95']:.1f} ms"
                  + (f"; {holds} slower replans while the board held" if holds else ""))
        e = result.estimate
        print(f"turn model learned: {e['base_deg']:.2f} +/- {e['base_std_deg']:.2f} deg first turn, loss "
              f"{e['streak_decrement_deg']:.2f} +/- {e['streak_decrement_std_deg']:.2f} deg per same-side turn, "
              f"spread {e['spread_deg']:.2f} deg ({e['turns']} turns seen)")
        if world is not None:
            t = summary["simulated_truth"]
            clear = "no obstacle" if t["clearance_mm"] is None else f"clearance {t['clearance_mm']:.1f} mm"
            print(f"simulated truth: tip {t['tip_error_mm']:.1f} mm from the goal, {clear}: "
                  f"{'success' if t['success'] else 'FAILURE'}")
    if world is not None:
        return 0 if summary["simulated_truth"]["success"] and result.reached else 1
    return 0 if result.reached else 1
