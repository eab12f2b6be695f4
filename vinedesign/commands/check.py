"""``vinedesign check``: the assembly in every state of the wrinkle cycle."""

from __future__ import annotations

import argparse
import json

from vinedesign.assembly import check_assembly, format_report
from vinedesign.commands.common import add_design_arguments, add_json_argument, load_design_of
from vinedesign.device import derive


def run(args: argparse.Namespace) -> int:
    design = load_design_of(args)
    report = check_assembly(design)
    predicted = report_prediction(report, design)
    if args.json:
        out = report.as_dict()
        out["predicted_support_arm_tip_lift_mm"] = predicted
        print(json.dumps(out, indent=2))
    else:
        print(f"checking {design.source} (design {design.hash}) in {len(report.states)} states")
        print(format_report(report, predicted))
    return 0 if report.ok else 1


def report_prediction(report, design) -> float:
    """The model's support-arm tip lift of the design (the device's), to print beside the measured one."""
    return derive(design).prediction["support_arm_tip_lift_mm"]


def add_parser(sub) -> None:
    p = sub.add_parser("check",
                       description="Place every part of DESIGN in each state of the wrinkle cycle; report every "
                                   "pair of parts that collide (overlap volume), the smallest gaps between parts that "
                                   "move relative to each other, and the support arms' fold lift. Exit 1 on any "
                                   "collision.")
    add_design_arguments(p, calibration=False)
    add_json_argument(p)
    p.set_defaults(func=run)
