"""Study 4: the paper's planner against the optimal planner on the shipped maps; open loop against replanning.

What it shows (all under ``--out``):

* ``planners.csv``: for each shipped map (``vinedesign/plan/maps/``) and each query (start
  (200, 1000) mm heading +x; goals across the 4 m x 2 m table), each planner's body: whether it
  found one (and why not), its length (mm), its number of wrinkles, the time the robot needs to
  grow it (s: length / growth speed + wrinkles x the wrinkle cycle of the design's
  ``[operation]`` times) and the planning time (ms);
* ``paths_<map>.png``: the bodies of both planners over the map and its inflated obstacles;
* ``replanning.csv`` / ``replanning.png``: tip errors (mm) of open-loop execution (the program run
  blind under the calibrated turn model with its spread) against closed-loop execution
  (the tip measured after every wrinkle and the rest replanned), same seeds; in free space
  (``--small``: only there) and on the empty and clutter5 maps.

The turn model is the reference design's, calibrated on the SYNTHETIC turns of
``studies/data/synthetic-turns.csv``; the wrinkle spacing and the growth before the first and
after the last wrinkle are the design's wrinkle cycle's, and the body width the inflated tube's
diameter 2 L / pi. Run:
``python studies/04_planning.py --out out/04 [--small]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import derive, load_design  # noqa: E402
from vinedesign.errors import VineDesignError  # noqa: E402
from vinedesign.model.calibration import calibrate, read_measurements  # noqa: E402
from vinedesign.plan import PlanProblem, Pose, load_map, plan  # noqa: E402
from vinedesign.plan.maps import shipped_maps  # noqa: E402
from vinedesign.plan.simulate import closed_loop, monte_carlo  # noqa: E402

SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"
START = Pose(200.0, 1000.0, 0.0)
GOALS = [(3800.0, 1000.0), (3000.0, 1600.0), (2500.0, 400.0), (3600.0, 300.0)]
PLANNERS = ("paper", "optimal")


def design_models(design, calibration):
    """(deterministic turn model for planning, the same with its spread for execution, the query's
    wrinkle-cycle and body values: spacing, first and last growth, body width, as PlanProblem keywords).

    Everything comes from the design's device, as ``vinedesign plan`` takes it: the calibrated turn
    model, the wrinkle cycle's advance as the spacing (:mod:`vinedesign.model.cycle`) and the
    inflated diameter ``2 L / pi`` as the body width."""
    dev = derive(design)
    robot = dev.turn_model(calibration)
    planning = robot.with_spread(0.0)
    query = {"spacing_mm": dev.cycle.min_spacing_mm, "first_mm": dev.cycle.first_mm, "last_mm": dev.cycle.last_mm,
             "body_width_mm": dev.body_width_mm}
    return planning, robot, query


def growth_time_s(design, length_mm: float, wrinkles: int) -> float:
    """Time to grow a body (s): length / growth speed + wrinkles x (compensate + induce + bond + retract)."""
    op = design.section("operation")
    cycle_s = (op["compensate_ms"] + op["induce_ms"] + op["bond_ms"] + op["retract_ms"]) / 1000.0
    return length_mm / op["growth_speed_mm_per_s"] + wrinkles * cycle_s


def plot_paths(wmap_name, results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vinedesign.plan.plot import draw_map, draw_plan

    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    drawn_map = False
    colours = {"paper": "tab:orange", "optimal": "tab:blue"}
    for (goal, planner), res in results.items():
        if res is None:
            ax.plot(*goal, "rx", ms=9)
            continue
        if res.inflated is not None and not drawn_map:
            draw_map(ax, res.inflated)
            drawn_map = True
        draw_plan(ax, res.path, body_width_mm=res.problem.body_width_mm, goal_xy=goal, color=colours[planner],
                  label=f"{planner} to {goal[0]:g},{goal[1]:g}: {res.path.length_mm:.0f} mm, {res.path.turns} wrinkles")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"map {wmap_name}: paper's planner (orange) and optimal planner (blue); x: no body found",
                 fontsize="small")
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/04_planning"), help="output folder")
    ap.add_argument("--small", action="store_true", help="two maps, two goals, few runs (for tests)")
    ap.add_argument("--runs", type=int, default=None, help="executions per mode (default 200, --small 4)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    runs = args.runs or (4 if args.small else 200)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    calibration = calibrate(read_measurements(SYNTHETIC), design, derive(design).nominal_planar_turn_deg)
    planning, robot, query = design_models(design, calibration)
    maps = shipped_maps()
    names = ["empty", "clutter5"] if args.small else list(maps)
    goals = GOALS[1:3] if args.small else GOALS

    rows = []
    for name in names:
        wmap = load_map(maps[name])
        results = {}
        for goal in goals:
            problem = PlanProblem(start=START, goal_xy=goal, turn_model=planning, **query, max_ms=None)
            for planner in PLANNERS:
                row = {"map": name, "goal_x_mm": goal[0], "goal_y_mm": goal[1], "planner": planner}
                try:
                    res = plan(problem, wmap, planner)
                except VineDesignError as exc:
                    results[(goal, planner)] = None
                    row.update(found=False, length_mm="", wrinkles="", growth_time_s="", planning_ms="",
                               min_clearance_mm="", reason=str(exc).replace("\n", " "))
                else:
                    results[(goal, planner)] = res
                    row.update(found=True, length_mm=res.path.length_mm, wrinkles=res.path.turns,
                               growth_time_s=growth_time_s(design, res.path.length_mm, res.path.turns),
                               planning_ms=res.planning_time_ms, min_clearance_mm=res.min_clearance_mm, reason="")
                rows.append(row)
        plot_paths(name, results, args.out / f"paths_{name}.png")
    with open(args.out / "planners.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    rep_rows = []
    errors = {}
    # free space replans in milliseconds; on a map every replan is a search (seconds)
    for name in (["free space"] if args.small else ["free space", "empty", "clutter5"]):
        wmap = None if name == "free space" else load_map(maps[name])
        goal = GOALS[2]
        problem = PlanProblem(start=START, goal_xy=goal, turn_model=planning, **query, max_ms=None)
        path = plan(problem, wmap).path
        open_loop = monte_carlo(path, robot, goal, runs=runs, seed=1).errors_mm
        closed = np.array([closed_loop(problem, robot, seed=1 + k, wmap=wmap)[1] for k in range(runs)])
        errors[name] = (open_loop, closed)
        for mode, e in (("open_loop", open_loop), ("replanned", closed)):
            rep_rows.append({"map": name, "goal_x_mm": goal[0], "goal_y_mm": goal[1], "mode": mode, "runs": runs,
                             "wrinkles_planned": path.turns, "mean_error_mm": float(e.mean()),
                             "median_error_mm": float(np.median(e)), "p95_error_mm": float(np.percentile(e, 95)),
                             "max_error_mm": float(e.max())})
    with open(args.out / "replanning.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rep_rows[0]))
        w.writeheader()
        w.writerows(rep_rows)
    plot_errors(errors, args.out / "replanning.png")
    found = sum(1 for r in rows if r["found"])
    print(f"wrote {args.out}: {found} of {len(rows)} plans found; replanning.csv over {runs} runs")
    return 0


def plot_errors(errors, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    data, labels = [], []
    for name, (o, c) in errors.items():
        data += [o, c]
        labels += [f"{name}\nopen loop", f"{name}\nreplanned"]
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize="small")
    ax.set_ylabel("tip error at the goal [mm]")
    ax.set_title("open loop vs replanning after every wrinkle (calibrated spread)", fontsize="small")
    ax.grid(True, axis="y", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
