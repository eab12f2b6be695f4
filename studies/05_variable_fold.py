"""Study 5: variable fold (the paper's future work) - what a set of available turn angles buys.

The paper: "this Vine robot can only turn at a fixed angle ... adding two servos to control the
folding length of each wrinkle can enable arbitrary angle control". With a servo setting the
support-arm rotation per wrinkle, each wrinkle can use any angle of a set. What it shows (under
``--out``):

* ``angle_sets.csv``: for each set of nominal planar angles, the support-arm rotation each angle
  needs on the reference design (:func:`vinedesign.model.inverse_design`) or why it is out of
  reach;
* ``variable_fold.csv``: for each angle set, map and goal, the optimal planner's body (length mm,
  wrinkles, growth time s) or why none was found, and the open-loop tip error (mm; Monte Carlo
  under the calibrated turn model, whose spread is taken to be the same for every angle - an
  assumption: the paper measured only its 21 deg fold);
* ``variable_fold.png``: length, wrinkles and tip error against the angle set, and the paths of
  the fixed and the richest set on one map.

Run: ``python studies/05_variable_fold.py --out out/05 [--small]``.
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
from vinedesign.model import OutOfReachError, inverse_design  # noqa: E402
from vinedesign.model.calibration import calibrate, read_measurements  # noqa: E402
from vinedesign.plan import PlanProblem, Pose, load_map, plan  # noqa: E402
from vinedesign.plan.maps import shipped_maps  # noqa: E402
from vinedesign.plan.geometry import SIDE_SIGN  # noqa: E402

SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"
START = Pose(200.0, 1000.0, 0.0)
GOALS = [(2500.0, 400.0), (3000.0, 1600.0), (1500.0, 1700.0)]
#: Extra nominal planar angles (deg) each set adds to the design's own; the first is the paper's fixed fold.
ANGLE_SETS = {
    "fixed": (),
    "+15": (15.0,),
    "+10,15,30": (10.0, 15.0, 30.0),
    "+5..40 by 5": (5.0, 10.0, 15.0, 25.0, 30.0, 35.0, 40.0),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/05_variable_fold"), help="output folder")
    ap.add_argument("--small", action="store_true", help="free space and one goal, few runs (for tests)")
    ap.add_argument("--runs", type=int, default=None, help="Monte Carlo runs per body (default 2000, --small 100)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    runs = args.runs or (100 if args.small else 2000)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    calibration = calibrate(read_measurements(SYNTHETIC), design, derive(design).nominal_planar_turn_deg)
    dev = derive(design)
    robot = dev.turn_model(calibration)  # with its spread, for execution
    planning = robot.with_spread(0.0)
    # the wrinkle cycle's advance is the spacing; the body is the inflated diameter 2 L / pi
    cycle, width = dev.cycle, dev.body_width_mm
    sets = dict(list(ANGLE_SETS.items())[:3]) if args.small else ANGLE_SETS
    op = design.section("operation")
    cycle_s = (op["compensate_ms"] + op["induce_ms"] + op["bond_ms"] + op["retract_ms"]) / 1000.0

    angle_rows = []
    for name, extra in sets.items():
        for nominal in (planning.nominal_deg, *extra):
            # the planner scales each nominal angle by the calibration factor, so ask the inverse for the same
            wanted = nominal * planning.factor
            row = {"set": name, "nominal_deg": nominal, "calibrated_deg": wanted}
            try:
                r = inverse_design(design, wanted, "rotation_deg", calibration)
                row.update(rotation_deg=r["value"], fold_length_mm=r["fold_length_mm"], reason="")
            except OutOfReachError as exc:
                row.update(rotation_deg="", fold_length_mm="", reason=str(exc))
            angle_rows.append(row)
    write_csv(args.out / "angle_sets.csv", angle_rows)

    maps = shipped_maps()
    places = [("free space", None)] if args.small else [("free space", None), ("clutter5", load_map(maps["clutter5"]))]
    goals = GOALS[:1] if args.small else GOALS
    rows, paths = [], {}
    for place, wmap in places:
        for goal in goals:
            for name, extra in sets.items():
                problem = PlanProblem(start=START, goal_xy=goal, turn_model=planning, angle_options_deg=extra,
                                      spacing_mm=cycle.min_spacing_mm, first_mm=cycle.first_mm,
                                      last_mm=cycle.last_mm, body_width_mm=width)
                row = {"set": name, "angles_deg": " ".join(f"{a:g}" for a in problem.nominal_angles_deg),
                       "place": place, "goal_x_mm": goal[0], "goal_y_mm": goal[1]}
                try:
                    res = plan(problem, wmap)
                except VineDesignError as exc:
                    row.update(found=False, length_mm="", wrinkles="", growth_time_s="", mean_error_mm="",
                               p95_error_mm="", reason=str(exc).replace("\n", " "))
                else:
                    e = tip_errors_mm(res.path, robot.spread_deg, goal, runs, seed=7)
                    row.update(found=True, length_mm=res.path.length_mm, wrinkles=res.path.turns,
                               growth_time_s=res.path.length_mm / op["growth_speed_mm_per_s"] + res.path.turns * cycle_s,
                               mean_error_mm=float(e.mean()), p95_error_mm=float(np.percentile(e, 95)), reason="")
                    paths[(place, goal, name)] = res
                rows.append(row)
    write_csv(args.out / "variable_fold.csv", rows)
    plot(rows, paths, sets, places[-1][0], goals[0], width, args.out / "variable_fold.png")
    print(f"wrote {args.out}: {len(sets)} angle sets, {sum(1 for r in rows if r['found'])} of {len(rows)} bodies found")
    return 0


def tip_errors_mm(path, spread_deg: float, goal, runs: int, seed: int) -> np.ndarray:
    """Open-loop tip errors (mm) of ``runs`` executions of a body with its own per-wrinkle angles.

    Each wrinkle turns by the angle the planner chose for it plus N(0, spread^2);
    ``vinedesign.plan.simulate.monte_carlo`` gives every wrinkle the turn model's one angle, so it
    does not fit a variable fold.
    """
    rng = np.random.default_rng(seed)
    n = len(path.sides)
    signs = np.array([SIDE_SIGN[s] for s in path.sides], dtype=float)
    angles = np.asarray(path.turn_angles_deg, dtype=float) + rng.normal(0.0, spread_deg, size=(runs, n))
    heads = path.start.heading_deg + np.concatenate([np.zeros((runs, 1)), np.cumsum(angles * signs, axis=1)], axis=1)
    L = np.asarray(path.lengths_mm, dtype=float)
    hr = np.radians(heads)
    tips = path.start.xy + np.column_stack([(L * np.cos(hr)).sum(axis=1), (L * np.sin(hr)).sum(axis=1)])
    return np.linalg.norm(tips - np.asarray(goal, dtype=float), axis=1)


def write_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def plot(rows, paths, sets, place, goal, width, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vinedesign.plan.plot import draw_map, draw_plan

    fig, axes = plt.subplots(1, 4, figsize=(17, 4), layout="constrained")
    names = list(sets)
    for ax, key, label in zip(axes[:3], ("length_mm", "wrinkles", "mean_error_mm"),
                              ("body length [mm]", "wrinkles", "mean open-loop tip error [mm]")):
        for (pl, g) in sorted({(r["place"], (r["goal_x_mm"], r["goal_y_mm"])) for r in rows}):
            ys = [next((r[key] for r in rows if r["set"] == n and r["place"] == pl
                        and (r["goal_x_mm"], r["goal_y_mm"]) == g and r["found"]), np.nan) for n in names]
            ax.plot(range(len(names)), [np.nan if y == "" else y for y in ys], "o-", label=f"{pl}, goal {g[0]:g},{g[1]:g}")
        ax.set_xticks(range(len(names)), names, fontsize="small", rotation=15)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="x-small")
    ax = axes[3]
    colours = ["tab:orange", "tab:green", "tab:purple", "tab:blue"]
    for c, name in zip(colours, names):
        res = paths.get((place, goal, name))
        if res is None:
            continue
        if res.inflated is not None:
            draw_map(ax, res.inflated)
        draw_plan(ax, res.path, body_width_mm=width, goal_xy=goal, color=c,
                  label=f"{name}: {res.path.length_mm:.0f} mm, {res.path.turns} wrinkles")
    ax.set_aspect("equal")
    ax.set_title(f"{place}, goal {goal[0]:g},{goal[1]:g}", fontsize="small")
    ax.legend(fontsize="x-small")
    fig.suptitle("variable fold: what a set of available planar angles buys (optimal planner)", fontsize="small")
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
