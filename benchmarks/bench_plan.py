"""Planner benchmark: time and path quality of the optimal planner and the paper's baseline.

Prints, per scenario set, median and p95 planning time, success rate, path length over the
straight-line distance, number of wrinkles, and the speed ratio baseline / optimal on the queries
both solve (same machine, same run). Then Monte Carlo tip errors under 1.5 and 2 deg spread,
open loop against closed loop. Not a test: run ``python benchmarks/bench_plan.py [--quick]``.

Times are end to end (``plan()``: validation, planner, goal checks), with the free-space word
tables and each map's preparation built before the timed queries, as a long-running planner
keeps them; the map preparation time is printed separately. Clearance figures are measured
after the timed call.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

from vinedesign.plan import PlanInfeasible, PlanProblem, Pose, TurnModel, plan
from vinedesign.plan.maps import load_map, shipped_maps
from vinedesign.plan.simulate import compare_open_closed


def timed(problem, wmap, planner, **kw):
    t0 = time.perf_counter()
    try:
        res = plan(problem, wmap, planner, **kw)
    except PlanInfeasible:
        return None, (time.perf_counter() - t0) * 1e3
    return res, (time.perf_counter() - t0) * 1e3


def report(name: str, rows: list[dict]) -> None:
    print(f"\n== {name}: {len(rows)} queries")
    for planner in ("optimal", "paper"):
        ok = [r for r in rows if r[planner] is not None]
        times = np.array([r[planner + "_ms"] for r in rows])
        if not rows:
            continue
        line = (f"  {planner:8s} solved {len(ok):4d}/{len(rows)}  time median {np.median(times):8.3f} ms  "
                f"p95 {np.percentile(times, 95):8.3f} ms")
        if ok:
            ratio = np.array([r[planner].path.length_mm / r["straight"] for r in ok])
            turns = np.array([r[planner].path.turns for r in ok])
            clear = np.array([r[planner].min_clearance_mm for r in ok])
            line += (f"  length/straight median {np.median(ratio):.4f} p95 {np.percentile(ratio, 95):.4f}"
                     f"  turns median {np.median(turns):.0f}")
            if np.isfinite(clear).any():
                line += f"  min clearance median {np.median(clear[np.isfinite(clear)]):.1f} mm"
            expansions = [r[planner].path.stats["expansions"] for r in ok if "expansions" in r[planner].path.stats]
            if expansions:
                line += f"  expansions median {np.median(expansions):.0f} max {max(expansions)}"
        print(line)
    both = [r for r in rows if r["optimal"] is not None and r["paper"] is not None]
    if both:
        speed = np.array([r["paper_ms"] / r["optimal_ms"] for r in both])
        longer = np.array([r["paper"].path.length_mm / r["optimal"].path.length_mm for r in both])
        print(f"  both solve {len(both)}: speed ratio paper/optimal median {np.median(speed):.2f}x  "
              f"(p5 {np.percentile(speed, 5):.2f}x); paper length / optimal median {np.median(longer):.4f} "
              f"max {longer.max():.4f}")


def free_space(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    # warm the word tables once, as a long-running planner would
    plan(PlanProblem(Pose(0, 0, 0), (1000.0, 0.0)))
    for k in range(n):
        dist = rng.uniform(500, 4000)
        bearing = rng.uniform(-180, 180)
        goal = (dist * math.cos(math.radians(bearing)), dist * math.sin(math.radians(bearing)))
        heading = float(rng.uniform(-180, 180)) if k % 2 else None
        p = PlanProblem(Pose(0, 0, float(rng.uniform(-180, 180))), goal, heading, goal_heading_tolerance_deg=21.44)
        row = {"straight": dist}
        for planner in ("optimal", "paper"):
            row[planner], row[planner + "_ms"] = timed(p, None, planner)
        rows.append(row)
    return rows


def cluttered(name: str, n: int, seed: int, time_limit_s: float) -> list[dict]:
    wmap = load_map(shipped_maps()[name])
    # map preparation (inflation, edge boxes, visibility graph) is kept on the map and paid once:
    # time it on a fresh copy of the map so the figures below are per query
    fresh = load_map(shipped_maps()[name])
    t0 = time.perf_counter()
    fresh.inflate(PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm).visibility_graph()
    print(f"\n  {name}: map preparation (once per map and body radius) {(time.perf_counter() - t0) * 1e3:.1f} ms")
    imap = wmap.inflate(PlanProblem(Pose(0, 0, 0), (1, 1)).body_radius_mm)
    imap.visibility_graph()
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < n:
        s = np.array([rng.uniform(150, 700), rng.uniform(150, 1850)])
        g = np.array([rng.uniform(3300, 3850), rng.uniform(150, 1850)])
        if not (imap.point_free(s) and imap.point_free(g)):
            continue
        p = PlanProblem(Pose(float(s[0]), float(s[1]), float(rng.uniform(-45, 45))), (float(g[0]), float(g[1])))
        row = {"straight": float(np.hypot(*(g - s)))}
        row["optimal"], row["optimal_ms"] = timed(p, wmap, "optimal", search_options={"time_limit_s": time_limit_s})
        row["paper"], row["paper_ms"] = timed(p, wmap, "paper")
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer queries")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=10.0, help="search time limit per cluttered query, s")
    args = ap.parse_args()
    n_free = 200 if args.quick else 1000
    n_map = 4 if args.quick else 12
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    report("free space, random start/goal/heading (500..4000 mm)", free_space(n_free, args.seed))
    for name in ("clutter5", "clutter15", "clutter50"):
        n_obs = len(load_map(shipped_maps()[name]).obstacles)
        report(f"map {name} ({n_obs} obstacles, 4 m x 2 m)", cluttered(name, n_map, args.seed, args.time_limit))
    print("\n== Monte Carlo tip error, goal (2500, 1500) from the origin, open loop vs replanning after each wrinkle")
    problem = PlanProblem(Pose(0, 0, 0), (2500.0, 1500.0))
    for spread in (1.5, 2.0):
        stats = compare_open_closed(problem, TurnModel(21.44, spread_deg=spread), runs=50 if args.quick else 200,
                                    seed=args.seed)
        o, c = stats["open_loop"], stats["closed_loop"]
        print(f"  spread {spread} deg: open median {o['median_mm']:.1f} p95 {o['p95_mm']:.1f} mm; closed median "
              f"{c['median_mm']:.1f} p95 {c['p95_mm']:.1f} mm; median reduced {100 * stats['reduction_median']:.0f} %")


if __name__ == "__main__":
    main()
