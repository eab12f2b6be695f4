"""``vinedesign optimise``: the lightest end-device that keeps the turn and passes every rule (issue 23).

``vinedesign optimise [DESIGN] --minimise mass --target-planar-turn-deg A [--tolerance-deg T]
[--vary KEY=LO:HI ...] [--printer P] [--out DIR] [--json]``: a differential-evolution search
(vinedesign/optimise/search.py) over the varied keys; writes ``optimised.toml``, ``pareto.csv``,
``pareto.png``, ``evaluations.csv`` and ``optimise.json`` into DIR (docs/mass.md).
"""

from __future__ import annotations

from vinedesign.commands.common import (
    add_design_arguments,
    add_json_argument,
    load_design_of,
    number,
    print_json,
    whole_number,
)
from vinedesign.errors import InputError
from vinedesign.optimise.search import optimise, parse_bound, write_outputs

#: The keys varied when no --vary is given: the material choices and the frame's walls (docs/mass.md).
DEFAULT_VARY = ("print.perimeters=2:3", "print.infill_pct=10:20", "frame.wall_mm=2:3", "rollers.length_mm=110:115")


def add_parser(sub) -> None:
    p = sub.add_parser("optimise", help="search for the lightest end-device at a planar turn, under every rule",
                       description="Minimise the end-device's mass on the robot over the --vary keys, with the "
                       "planar turn held within --tolerance-deg of the target, every design rule and check (seal, "
                       "torque, spacing, roller clearance) passing, every part fitting the printer, and the "
                       "optimum checked for collisions in every state. Method and outputs: docs/mass.md.")
    add_design_arguments(p, calibration=False)
    p.add_argument("--minimise", choices=("mass",), default="mass", help="what to minimise (mass on the robot)")
    p.add_argument("--target-planar-turn-deg", required=True, metavar="DEG",
                   help="planar turn angle to hold (the support arms' rotation is solved for it unless varied)")
    p.add_argument("--tolerance-deg", default="0.5", metavar="DEG", help="allowed distance from the target turn "
                   "(default 0.5)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=LO:HI",
                   help="a design key (or print.perimeters, print.infill_pct) and its range, repeatable (default: "
                   + ", ".join(DEFAULT_VARY) + ")")
    p.add_argument("--popsize", default="5", metavar="N", help="population per varied key (default 5)")
    p.add_argument("--maxiter", default="6", metavar="N", help="generations (default 6)")
    p.add_argument("--refine", default="24", metavar="N", help="designs the pattern search may judge after the "
                   "evolution (default 24; 0: none)")
    p.add_argument("--seed", default="1", metavar="N", help="random seed (default 1)")
    p.add_argument("--out", default="out/optimise", metavar="DIR", help="output folder (default out/optimise)")
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    design = load_design_of(args)
    target = number("--target-planar-turn-deg", args.target_planar_turn_deg, positive=True)
    tol = number("--tolerance-deg", args.tolerance_deg, positive=True)
    popsize = whole_number("--popsize", args.popsize, 2, 50)
    maxiter = whole_number("--maxiter", args.maxiter, 0, 200)
    seed = whole_number("--seed", args.seed, 0, 2 ** 31 - 1)
    refine = whole_number("--refine", args.refine, 0, 10000)
    bounds = [parse_bound(t, design) for t in (args.vary or DEFAULT_VARY)]
    keys = [b.key for b in bounds]
    if len(set(keys)) != len(keys):
        raise InputError(f"--vary: a key is given twice ({', '.join(keys)}); valid: each key once")
    say = (lambda *a, **k: None) if args.json else print
    say(f"optimising {design.source} for mass at {target:g} +/- {tol:g} deg over {', '.join(keys)}")
    res = optimise(design, bounds, target, tol, popsize=popsize, maxiter=maxiter, seed=seed, refine_budget=refine,
                   progress=lambda m: say(m, flush=True))
    record = write_outputs(res, args.out)
    record["out"] = str(args.out)
    if args.json:
        print_json(record)
        return 0 if res.best is not None else 1
    if res.best is None:
        print(f"no feasible design lighter than the reference found ({res.evaluations} judged); see {args.out}")
        return 1
    print(f"lightest: {res.best.mass_g:.1f} g on the robot, the reference {res.reference.mass_g:.1f} g "
          f"({res.saving_pct:.1f} % lighter), turn {res.best.planar_turn_deg:.2f} deg, torque margin "
          f"{res.best.torque_margin:.2f}; {res.evaluations} designs judged in {res.seconds:.0f} s")
    for k, v in res.best.values.items():
        print(f"  {k} = {v}")
    print("binding:")
    for b in res.binding:
        print(f"  {b['key']}: {b['binds']}")
    print(f"wrote {', '.join(record['files'])} in {args.out}")
    return 0
