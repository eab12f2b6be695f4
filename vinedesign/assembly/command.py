"""``vinedesign check``: the assembly in every state of the wrinkle cycle."""

from __future__ import annotations

import argparse
import json

from vinedesign.design import load_design


def run(args: argparse.Namespace) -> int:
    from vinedesign.assembly import check_assembly, format_report
    from vinedesign.model.fold import support_arm_tip_lift_mm

    design = load_design(args.design, args.overrides)
    report = check_assembly(design)
    wi = design.wrinkle_inducer
    predicted = float(support_arm_tip_lift_mm(wi.support_arm_length_mm, wi.pivot_z_mm, wi.rest_angle_deg,
                                              wi.rotation_deg))
    if args.json:
        out = report.as_dict()
        out["predicted_support_arm_tip_lift_mm"] = predicted
        print(json.dumps(out, indent=2))
    else:
        print(f"checking {design.source} (design {design.hash}) in {len(report.states)} states")
        print(format_report(report, predicted))
    return 0 if report.ok else 1


def add_parser(sub) -> None:
    from vinedesign.cli import add_design_arguments

    p = sub.add_parser("check", help="collisions and gaps of the assembly in every state of the wrinkle cycle",
                       description="Place every part of DESIGN in each state of the wrinkle cycle; report every "
                                   "pair of parts that collide (overlap volume), the smallest gaps between parts that "
                                   "move relative to each other, and the support arms' fold lift. Exit 1 on any "
                                   "collision.")
    add_design_arguments(p)
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=run)
