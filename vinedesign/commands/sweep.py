"""The ``sweep`` subcommand.

``vinedesign sweep [DESIGN] [--set ...] --vary KEY=START:STOP:STEP --vary KEY=V1,V2,...
[--geometry] [--workers N] [--scheduler tcp://HOST:PORT] [--calibration FILE] --out DIR``
evaluates every combination of the varied values and writes ``DIR/results.csv``,
``DIR/sweep.json`` and ``DIR/plots/*.png`` (docs/sweeps.md).
"""

from __future__ import annotations

from pathlib import Path

from vinedesign.commands.common import add_design_arguments, add_json_argument, load_design_of, print_json, turn_calibration
from vinedesign.errors import InputError
from vinedesign.limits import MAX_GEOMETRY_DESIGNS, MAX_SWEEP_WORKERS
from vinedesign.output import transaction
from vinedesign.sweep.grid import make_grid
from vinedesign.sweep.run import run_sweep


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        description="Evaluate every combination of the --vary values around a design: predictions and checks "
        "vectorised over the whole grid, and with --geometry the parts and the assembly check of every valid design "
        "in worker processes. Writes OUT/results.csv (one row per design, invalid ones with their reason), "
        "OUT/sweep.json and plots (lines for one varied key, heat maps for two). See docs/sweeps.md.")
    add_design_arguments(p)
    p.add_argument("--vary", action="append", default=[], metavar="KEY=START:STOP:STEP|KEY=V1,V2,...",
                   help="a design key and its values: an inclusive range or a list (repeatable; one axis each)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for results.csv, sweep.json and plots/")
    p.add_argument("--geometry", action="store_true",
                   help="also build the parts and check the assembly of every valid design")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes for --geometry (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the --geometry builds on this Dask scheduler (needs the 'sweep' extra)")
    p.add_argument("--reasons", choices=("full", "rules"), default="full",
                   help="invalid rows get the broken rules' messages (full, default) or only their names (rules, "
                   "faster for grids that are mostly invalid)")
    p.add_argument("--no-plots", action="store_true", help="write no plots")
    p.add_argument("--no-progress", action="store_true", help="show no progress bar")
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.workers is not None and not 1 <= args.workers <= MAX_SWEEP_WORKERS:
        raise InputError(f"--workers {args.workers}: must be 1..{MAX_SWEEP_WORKERS}; valid: a whole number in "
                         f"1..{MAX_SWEEP_WORKERS} (vinedesign.limits.MAX_SWEEP_WORKERS)")
    if args.scheduler and not args.geometry:
        raise InputError(f"--scheduler {args.scheduler}: only the --geometry builds run on a cluster (the analytic "
                         "sweep is vectorised and runs here); valid: add --geometry, or drop --scheduler")
    grid = make_grid(args.vary, args.overrides)
    if args.geometry and grid.size > MAX_GEOMETRY_DESIGNS:
        raise InputError(f"--vary: the grid has {grid.size:,} designs and --geometry builds each as meshes (about "
                         f"1.6 designs/s a worker); valid: at most {MAX_GEOMETRY_DESIGNS:,} designs with --geometry "
                         "(a coarser STEP, fewer keys), or the analytic sweep without it")
    design = load_design_of(args)
    calibration = turn_calibration(args)
    # the old results stay whole until the new ones are complete (vinedesign.output)
    with transaction(args.out, "--out", old_owned=lambda _: ("results.csv", "sweep.json", "plots")) as stage:
        result = run_sweep(design, grid, stage, geometry=args.geometry, workers=args.workers,
                           scheduler=args.scheduler, calibration=calibration, progress=not args.no_progress,
                           plots=not args.no_plots, reasons=args.reasons)
    result.out_dir, result.csv_path = Path(args.out), Path(args.out) / result.csv_path.name
    if args.json:
        print_json(result.record)
        return 0
    s = result.seconds
    shape = " x ".join(str(len(a)) for a in grid.axes)
    lines = [f"{result.n_designs:,} designs ({shape}): {result.n_valid:,} valid, {result.n_feasible:,} feasible"
             + (f", {result.n_built:,} built" if args.geometry else ""),
             f"evaluated in {s['evaluate']:.2f} s ({result.record['designs_per_s']['evaluate']:,.0f} designs/s)"
             + (f", geometry {s['geometry']:.2f} s" if args.geometry else "")
             + f", csv {s['write_csv']:.2f} s, plots {s['plots']:.2f} s",
             f"wrote {result.csv_path}" + (f" and {len(result.plots)} plots in {result.out_dir / 'plots'}"
                                            if result.plots else "")]
    if len(grid.axes) > 2 and not args.no_plots:
        lines.append("no plots: they are drawn for one or two varied keys")
    print("\n".join(lines))
    return 0
