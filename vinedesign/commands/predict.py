"""The ``predict`` and ``calibrate`` subcommands.

``vinedesign predict [DESIGN] [--set ...] [--calibration FILE] [--json] [--target-planar-turn-deg DEG]``
prints the fold length, bend angle, planar turn angle with its spread, the minimum wrinkle
spacing and the builder's checks (or one JSON object); with a target turn it also solves for
the rotation (or arm length) that gives it.

``vinedesign calibrate [DESIGN] [--set ...] --measurements TURNS.csv [--out FILE]`` fits the
turn model to measured turns and writes the calibration file ``predict``, ``plan`` and ``config``
accept.
"""

from __future__ import annotations

from pathlib import Path

from vinedesign.commands.common import (
    add_design_arguments,
    add_json_argument,
    load_design_of,
    print_json,
    turn_calibration,
)
from vinedesign.device import derive, predict_design
from vinedesign.errors import InputError
from vinedesign.model.calibration import calibrate, read_measurements, write_calibration


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("predict",
                              description="Predict a design's fold length, bend angle, planar turn angle (with its "
                              "spread) and minimum wrinkle spacing, and run the seal, torque, spacing and roller "
                              "clearance checks. Equations and sources: docs/model.md.")
    add_design_arguments(p)
    add_json_argument(p)
    p.add_argument("--target-planar-turn-deg", type=float, default=None, metavar="DEG",
                   help="also solve for the value that gives this planar turn angle (the proposed design is "
                        "checked by the loader and by the assembly check in every state)")
    p.add_argument("--solve-for", choices=("rotation_deg", "support_arm_length_mm"), default="rotation_deg",
                   help="which wrinkle_inducer key --target-planar-turn-deg solves for (default: rotation_deg)")
    p.set_defaults(func=run_predict)

    c = subparsers.add_parser("calibrate",
                              description="Fit the turn model (factor, same-side streak decrement, spread) to "
                              "measured turns by least squares and write a calibration file. Columns: "
                              "sequence_id, turn_index, side, planar_angle_deg and optionally fold_length_mm.")
    add_design_arguments(c, calibration=False)
    c.add_argument("--measurements", required=True, metavar="TURNS.csv",
                   help="CSV file of turns measured on DESIGN")
    c.add_argument("--out", default=None, metavar="FILE",
                   help="calibration file to write (default: MEASUREMENTS.calibration.json beside the CSV)")
    add_json_argument(c)
    c.set_defaults(func=run_calibrate)


def run_predict(args) -> int:
    design = load_design_of(args)
    calibration = turn_calibration(args)
    result = predict_design(design, calibration)
    if args.target_planar_turn_deg is not None:
        # deferred: the inverse is refereed by the mesh check, the one part of predict that loads the kernel
        from vinedesign.assembly.inverse import checked_inverse_design

        result["inverse"] = checked_inverse_design(design, args.target_planar_turn_deg, args.solve_for, calibration)
    if args.json:
        print_json(result)
        return 0
    print(format_prediction(result, design))
    return 0


def format_prediction(r: dict, design) -> str:
    """The ``predict`` command's text output."""
    tm = r["turn_model"]
    cal = r["calibration"]
    lines = [
        f"design {design.source or '(in memory)'} (hash {r['design_hash']}), planar projection "
        f"'{r['planar_projection']}', " + (f"calibration {cal['source']}" + ("" if cal["same_design"] else
                                           " (fitted on another design)") if cal else "uncalibrated"),
        f"fold length D          {r['fold_length_mm']:8.2f} mm   support-arm tip lift "
        f"{r['support_arm_tip_lift_mm']:.2f} mm + one wall",
        f"bend angle theta       {r['bend_angle_deg']:8.2f} deg  D pi / L",
        f"planar turn angle      {r['planar_turn_angle_deg']:8.2f} deg  +/- {r['planar_turn_spread_deg']:.2f} deg "
        "(1 sd per turn)",
        f"  turn model: nominal {tm['nominal_deg']:.2f} deg x factor {tm['factor']:.3f}, "
        f"minus {tm['streak_decrement_deg']:.2f} deg per previous same-side turn; "
        f"at most {tm['max_same_side_turns']} same-side turns in a row (paper)",
        f"min wrinkle spacing    {r['min_wrinkle_spacing_mm']:8.1f} mm   = the cycle's advance after each "
        f"wrinkle; a wrinkle lands {r['wrinkle_cycle']['fold_offset_mm']:.1f} mm ahead of the fed length",
        f"tracking marker        {r['marker_mount']['marker_height_mm']:8.2f} mm   above the table "
        f"(marker_height_mm), {r['marker_mount']['marker_offset_mm']:.2f} mm from the nip line along the growth "
        f"direction (marker_offset_mm; negative: behind); ArUco {r['marker_mount']['marker_id']}, "
        f"{r['marker_mount']['marker_size_mm']:g} mm",
        "checks:",
    ]
    for name, c in r["checks"].items():
        lines.append(f"  {name:<17} {c['status'].upper():<5} {c['summary']}")
    if "inverse" in r:
        inv = r["inverse"]
        lines.append(f"for a {inv['planar_turn_angle_deg']:g} deg turn: {inv['key']} = {inv['value']:.3f} "
                     f"(fold {inv['fold_length_mm']:.2f} mm; reach {inv['reach']['planar_turn_deg'][0]:.2f} to "
                     f"{inv['reach']['planar_turn_deg'][1]:.2f} deg, limited by {inv['reach']['limit']}; "
                     f"checked: {inv['checked']})")
    return "\n".join(lines)


def run_calibrate(args) -> int:
    measurements = read_measurements(args.measurements)
    design = load_design_of(args)
    calibration = calibrate(measurements, design, derive(design).nominal_planar_turn_deg)
    out = Path(args.out) if args.out else Path(args.measurements).with_suffix(".calibration.json")
    if out.resolve() == Path(args.measurements).resolve():
        raise InputError(f"--out {out} would overwrite the measurement file; valid: another path")
    write_calibration(calibration, out)
    if args.json:
        print_json(calibration.as_dict())
        return 0
    c = calibration
    dec = (f"{c.streak_decrement_deg:.3f} +/- {c.streak_decrement_std_deg:.3f} deg per previous same-side turn"
           if c.decrement_identified else "0 (not identified: no turn follows a same-side turn)")
    print(f"calibrated on {c.n_turns} turns in {c.n_sequences} sequences of {measurements.source} "
          f"(design hash {c.design_hash}, nominal {c.nominal_deg:.2f} deg)\n"
          f"  factor            {c.factor:.4f} +/- {c.factor_std:.4f}\n"
          f"  streak decrement  {dec}\n"
          f"  spread            {c.spread_deg:.3f} +/- {c.spread_std_deg:.3f} deg (1 sd per turn)\n"
          f"  residual rms      {c.residual_rms_deg:.3f} deg\n"
          f"wrote {out}")
    return 0
