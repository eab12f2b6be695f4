"""3D planner benchmark: free-space and cluttered-scene plan times beside the planar planner's.

Prints, per scenario set, median and p95 planning time (end to end, ``plan3d()`` / ``plan()``),
solved count, body length over the straight distance and wrinkles. The 3D sets: random goals
ahead in free space for the two-tape and four-tape devices (exact planner), and random scenes of
boxes and one closed mesh (search with fcl clearances). The planar sets run in the same process
(free space and the shipped clutter15 map) for comparison. The sequence tables are built
before the timed queries (a long-running planner keeps them). Not a test:
``python benchmarks/bench_plan3d.py [--quick]``.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import trimesh

from vinedesign.errors import InputError
from vinedesign.plan import PlanInfeasible, PlanProblem, Pose, TurnModel, load_map, plan
from vinedesign.plan.maps import shipped_maps
from vinedesign.plan3d import Pose3D, Problem3D, Scene, plan3d
from vinedesign.device import derive, load_design
from vinedesign.plan3d.device import device_from_design, make_device


def timed(fn):
    t0 = time.perf_counter()
    try:
        res = fn()
    except PlanInfeasible:
        res = None
    return res, (time.perf_counter() - t0) * 1e3


def report(name, rows):
    times = np.array([ms for _, ms, _ in rows])
    ok = [(r, d) for r, _, d in rows if r is not None]
    line = f"  {name:34s} solved {len(ok):3d}/{len(rows):3d}  median {np.median(times):9.2f} ms  p95 {np.percentile(times, 95):9.2f} ms"
    if ok:
        ratio = np.array([r.path.length_mm / d for r, d in ok])
        turns = np.array([r.path.turns for r, _ in ok])
        line += f"  length/straight median {np.median(ratio):.4f}  wrinkles median {np.median(turns):.0f} max {turns.max()}"
    print(line)


def goal_ahead(rng, reach):
    """A goal ahead of a level start heading +x: within 35 deg of the axis, some above and below."""
    d = np.array([1.0, rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.7)])
    return tuple(d / np.linalg.norm(d) * rng.uniform(0.4, 1.0) * reach)


def random_scene(rng, n_boxes):
    scene = Scene()
    for _ in range(n_boxes):
        c = np.array([rng.uniform(700, 2000), rng.uniform(-500, 500), rng.uniform(-400, 600)])
        h = rng.uniform(60, 180, 3)
        scene.add_box(c - h, c + h)
    rock = trimesh.creation.icosphere(subdivisions=2, radius=rng.uniform(100, 200))
    rock.apply_translation([rng.uniform(900, 1800), rng.uniform(-300, 300), rng.uniform(-200, 400)])
    scene.add_mesh(rock, "rock")
    return scene


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer queries")
    args = ap.parse_args(argv)
    n_free, n_scene = (30, 8) if args.quick else (200, 30)
    rng = np.random.default_rng(2026)
    print(f"python {platform.python_version()} on {platform.machine()} ({platform.processor() or 'cpu'})")
    built = device_from_design(derive(load_design(None, {"tape.layers": "both"})))
    devices = {"two-tape": make_device("top"), "four-tape": make_device("both"),
               # the built four-tape end-device: its bottom station dy upstream (per-sequence bounds)
               "four-tape, staggered stations": make_device("both", station_offsets_mm=built.station_offsets_mm)}
    start = Pose3D(0.0, 0.0, 0.0, 0.0, 0.0)
    for dev in devices.values():   # build the sequence tables once
        try:
            plan3d(Problem3D(start, (1000.0, 0.0, 100.0), dev))
        except PlanInfeasible:
            pass
    print("\n== 3D free space (exact, up to 6 wrinkles), goals ahead within 2.5 m")
    goals = [goal_ahead(rng, 2500.0) for _ in range(n_free)]
    for name, dev in devices.items():
        rows = []
        for g in goals:
            res, ms = timed(lambda: plan3d(Problem3D(start, g, dev)))
            rows.append((res, ms, float(np.linalg.norm(g))))
        report(f"{name}", rows)
    print("\n== 3D scenes: 4 random boxes and a closed mesh (search, 300 expansions at most)")
    rows_by = {name: [] for name in devices}
    for _ in range(n_scene):
        scene = random_scene(rng, 4)
        g = (2600.0, float(rng.uniform(-300, 300)), float(rng.uniform(-100, 400)))
        if scene.point_inside(g, 34.0) is not None:
            continue
        for name, dev in devices.items():
            res, ms = timed(lambda: plan3d(Problem3D(start, g, dev), scene))
            rows_by[name].append((res, ms, float(np.linalg.norm(g))))
    for name, rows in rows_by.items():
        report(f"{name}", rows)
    print("\n== planar, same process (vinedesign.plan)")
    tm = TurnModel(21.44)
    rows = []
    for _ in range(n_free):
        g = (float(rng.uniform(-2000, 2000)), float(rng.uniform(-2000, 2000)))
        res, ms = timed(lambda: plan(PlanProblem(Pose(0, 0, 90), g, turn_model=tm)))
        rows.append((res, ms, float(np.hypot(*g))))
    report("planar free space", rows)
    maps = shipped_maps()
    if "clutter15" in maps:
        wmap = load_map(maps["clutter15"])
        rows = []
        lo, hi = np.asarray(wmap.bounds.bounds[:2]) + 100, np.asarray(wmap.bounds.bounds[2:]) - 100
        while len(rows) < n_scene:
            s, g = rng.uniform(lo, hi), rng.uniform(lo, hi)
            problem = PlanProblem(Pose(float(s[0]), float(s[1]), float(rng.uniform(0, 360))), (float(g[0]), float(g[1])),
                                  turn_model=tm)
            try:
                res, ms = timed(lambda: plan(problem, wmap))
            except InputError:   # a start or goal inside an obstacle: not a planning query
                continue
            rows.append((res, ms, float(np.linalg.norm(g - s))))
        report("planar clutter15", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
