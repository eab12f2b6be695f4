"""Benchmark (issue 22): variable-angle plans against fixed-angle plans on random free-space goals.

The reference design with ``wrinkle_inducer.rotation_min_deg`` set (default 5 deg: planar turns
7.52..22.08 deg) plans each goal twice from the origin heading +x: with the fixed angle
(:func:`vinedesign.plan.freespace.plan_free_space`) and with a choice of angle per wrinkle on a
grid of ``--step`` deg (:func:`vinedesign.plan.angles.plan_free_space_angles`). Goals are uniform
in the disc of radius ``--radius`` mm (default 2 m) outside 300 mm, seeded. Prints the median and
worst of the wrinkle counts, body lengths, their differences, the planning times and their ratio,
and how many variable plans were proven optimal over the grid.

Run: ``python benchmarks/bench_angles.py [--goals 40] [--step 1] [--seed 3] [--bearing 180]``
(``--bearing 15``: goals nearly ahead, where the fixed angle overshoots; ``--dim 3``: the 3D planners).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vinedesign.device import derive, load_design  # noqa: E402
from vinedesign.model.angle import planar_levels_deg  # noqa: E402
from vinedesign.plan.angles import plan_free_space_angles  # noqa: E402
from vinedesign.plan.document import problem_from_device  # noqa: E402
from vinedesign.plan.freespace import plan_free_space  # noqa: E402
from vinedesign.plan.geometry import PlanInfeasible, Pose  # noqa: E402
from vinedesign.plan3d.angles import plan_free_space3d_angles  # noqa: E402
from vinedesign.plan3d.device import device_from_design  # noqa: E402
from vinedesign.plan3d.freespace import plan_free_space3d  # noqa: E402
from vinedesign.plan3d.path import Pose3D, Problem3D  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=40)
    ap.add_argument("--step", type=float, default=1.0, help="angle grid step, deg of planar turn")
    ap.add_argument("--radius", type=float, default=2000.0)
    ap.add_argument("--rotation-min", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3), help="2: planar planners; 3: the 3D ones")
    ap.add_argument("--bearing", type=float, default=180.0,
                    help="largest bearing of a goal from the start heading, deg (default 180: the whole annulus)")
    args = ap.parse_args(argv)
    design = load_design(overrides=[f"wrinkle_inducer.rotation_min_deg={args.rotation_min}"])
    dev = derive(design)
    levels = planar_levels_deg(design, args.step)
    if args.dim == 3:
        return bench3d(args, design, dev, levels)
    rng = np.random.default_rng(args.seed)
    rows = []
    # warm both planners' caches once (word tables), as a session would
    warm = problem_from_device(dev, Pose(0.0, 0.0, 0.0), (800.0, 300.0))
    plan_free_space(warm), plan_free_space_angles(warm, levels)
    while len(rows) < args.goals:
        r = args.radius * np.sqrt(rng.uniform((300.0 / args.radius) ** 2, 1.0))
        a = np.radians(rng.uniform(-args.bearing, args.bearing))
        goal = (float(r * np.cos(a)), float(r * np.sin(a)))
        p = problem_from_device(dev, Pose(0.0, 0.0, 0.0), goal)
        try:
            t0 = time.perf_counter()
            f = plan_free_space(p)
            t1 = time.perf_counter()
            v = plan_free_space_angles(p, levels)
            t2 = time.perf_counter()
        except PlanInfeasible:
            continue
        rows.append((f.turns, f.length_mm, (t1 - t0) * 1e3, v.turns, v.length_mm, (t2 - t1) * 1e3,
                     bool(v.stats["proven"]), float(v.stats["optimality_gap"])))
    R = np.array(rows, dtype=float)
    def line(name, x, unit=""):
        print(f"{name:<34} median {np.median(x):9.2f}{unit}   worst {np.max(x):9.2f}{unit}   best {np.min(x):9.2f}{unit}")
    print(f"{len(rows)} goals within {args.radius:g} mm, bearing within {args.bearing:g} deg (seed {args.seed}); "
          f"{len(levels)} levels "
          f"{levels[0]:.2f}..{levels[-1]:.2f} deg (step <= {args.step:g}); rotation {args.rotation_min:g}..15 deg")
    line("fixed wrinkles", R[:, 0])
    line("variable wrinkles", R[:, 3])
    line("wrinkles saved (fixed - variable)", R[:, 0] - R[:, 3])
    line("fixed length", R[:, 1], " mm")
    line("variable length", R[:, 4], " mm")
    line("length saved (fixed - variable)", R[:, 1] - R[:, 4], " mm")
    line("fixed planning time", R[:, 2], " ms")
    line("variable planning time", R[:, 5], " ms")
    ratio = R[:, 5] / np.maximum(R[:, 2], 1e-3)
    line("time ratio variable / fixed", ratio)
    print(f"total time ratio {R[:, 5].sum() / R[:, 2].sum():.2f}; proven optimal over the grid: "
          f"{int(R[:, 6].sum())} of {len(rows)}; gap of the unproven (vs the wrinkle-count bound): median "
          f"{np.median(R[R[:, 6] == 0, 7]) if (R[:, 6] == 0).any() else 0:.3f}")
    print(f"variable never worse: {bool(np.all(R[:, 4] + 500 * R[:, 3] <= R[:, 1] + 500 * R[:, 0] + 1e-6))} (cost)")
    return 0


def bench3d(args, design, dev, levels) -> int:
    """The 3D planners on random goals in the ball of radius ``--radius`` ahead of the start (x > 300 mm),
    turn weight 500 mm, top tapes; goals neither planner reaches within its limits are skipped."""
    dev3, tm = device_from_design(dev), dev.turn_model(None)
    rng = np.random.default_rng(args.seed)
    rows, skipped = [], 0
    while len(rows) < args.goals:
        g = rng.uniform(-args.radius, args.radius, 3)
        if np.linalg.norm(g) > args.radius or g[0] < 300.0:
            continue
        p = Problem3D(Pose3D(0.0, 0.0, 0.0, 0.0), tuple(float(x) for x in g), dev3, turn_weight_mm=500.0,
                      first_mm=dev.cycle.first_mm, last_mm=dev.cycle.last_mm).validate()
        try:
            t0 = time.perf_counter()
            f = plan_free_space3d(p)
            t1 = time.perf_counter()
            v = plan_free_space3d_angles(p, levels, tm, design.tape.angle_deg, design.model.planar_projection)
            t2 = time.perf_counter()
        except PlanInfeasible:
            skipped += 1
            continue
        rows.append((f.turns, f.length_mm, (t1 - t0) * 1e3, v.turns, v.length_mm, (t2 - t1) * 1e3,
                     bool(v.stats["proven"])))
    R = np.array(rows, dtype=float)
    print(f"3D: {len(rows)} goals within {args.radius:g} mm ahead (seed {args.seed}; {skipped} unreachable by a "
          f"planner skipped); {len(levels)} levels")
    for name, x, unit in (("fixed wrinkles", R[:, 0], ""), ("variable wrinkles", R[:, 3], ""),
                          ("wrinkles saved", R[:, 0] - R[:, 3], ""), ("fixed length", R[:, 1], " mm"),
                          ("variable length", R[:, 4], " mm"), ("length saved", R[:, 1] - R[:, 4], " mm"),
                          ("fixed planning time", R[:, 2], " ms"), ("variable planning time", R[:, 5], " ms")):
        print(f"{name:<34} median {np.median(x):9.2f}{unit}   worst {np.max(x):9.2f}{unit}   best {np.min(x):9.2f}{unit}")
    print(f"total time ratio {R[:, 5].sum() / R[:, 2].sum():.2f}; proven optimal over the grid: {int(R[:, 6].sum())} "
          f"of {len(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
