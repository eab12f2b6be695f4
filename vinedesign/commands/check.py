"""``vinedesign check``: the assembly in every state of the wrinkle cycle."""

from __future__ import annotations

import argparse
import json

from vinedesign.assembly import check_assembly, format_report
from vinedesign.assembly.check_range import check_range, format_range
from vinedesign.commands.common import add_design_arguments, add_json_argument, load_design_of
from vinedesign.device import derive


def run(args: argparse.Namespace) -> int:
    design = load_design_of(args)
    if args.range is not None:
        count = number_or_int(args.range)
        result = check_range(design, count)
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            print(f"checking {design.source} (design {design.hash}) over its rotation range")
            print(format_range(result))
        return 0 if result["ok"] else 1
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


def number_or_int(text: str):
    """``--range`` as an int, or the text itself (refused with the rule by range_rotations_deg)."""
    try:
        return int(text)
    except ValueError:
        return text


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
    p.add_argument("--range", default=None, metavar="N",
                   help="check the assembly at N rotations over the design's range (wrinkle_inducer.rotation_min_deg"
                        "..rotation_deg, both ends; issue 22), mesh tip lift beside the model's at each")
    p.set_defaults(func=run)
