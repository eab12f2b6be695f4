"""Closed-loop Monte Carlo on the simulated table: success, tracker error and replanning time.

For each query (the shipped maps' own query across the table, random queries on the shipped maps
and on random maps drawn here, each kept only if it is *nominally feasible*: the planner finds a
body with the chance constraint off), ``--runs`` closed-loop runs (``vinedesign.loop.montecarlo``)
on a fresh simulated table each: the true turns are the paper's 21.5 +/- 1.5 deg with an assumed
0.3 deg loss per preceding same-side wrinkle (seeded), the board is the in-process model of the
firmware's feed arithmetic (SIMULATED: the real-time board would take a minute per run; the test
suite runs the loop on the real firmware too), and the tip is measured from rendered 1280 x 720
frames by the marker tracker (``--no-camera``: the truth plus 2 mm / 0.5 deg noise). A run
succeeds when the true tip ends inside the 30 mm goal region and the true body never touched an
obstacle or the bounds (body radius included). Beside it, the open-loop success of the same queries
and truths: the plan made under the open-loop chance constraint (95 %), run blind (0 % where no
such plan exists).

Not a test: ``python benchmarks/bench_grow.py [--quick] [--runs N] [--no-camera]``. A load gauge
is printed first: the machine is shared and every time scales with it.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vinedesign.cli import make_parser  # noqa: E402
from vinedesign.commands.plan import build_problem  # noqa: E402
from vinedesign.controller.config import build_config, validate  # noqa: E402
from vinedesign.device import derive, load_design  # noqa: E402
from vinedesign.errors import InputError  # noqa: E402
from vinedesign.loop.montecarlo import closed_loop_trial, open_loop_plan, open_loop_trial, rate, sim_truth  # noqa: E402
from vinedesign.plan.geometry import PlanInfeasible  # noqa: E402
from vinedesign.plan.maps import load_map, random_map  # noqa: E402
from vinedesign.plan.planner import plan  # noqa: E402

EXTRA: list[str] = []
MAPS = Path(__file__).resolve().parents[1] / "vinedesign" / "plan" / "maps"


def load_gauge_us() -> float:
    a = np.arange(64.0)
    t0 = time.perf_counter()
    for _ in range(2000):
        a.sum()
    return (time.perf_counter() - t0) / 2000 * 1e6


def problem_of(device, start: str, goal: str, tol: float = 30.0):
    args = make_parser().parse_args(["grow", f"--start={start}", f"--goal={goal}", "--port", "model", "--camera", "sim", *EXTRA,
                                     "--goal-tolerance", str(tol)])
    return build_problem(args, device)


def nominally_feasible(problem, wmap) -> bool:
    try:
        plan(replace(problem, clear_probability=0.0, clearance_weight_mm=0.0, max_ms=3000.0), wmap)
        return True
    except (PlanInfeasible, InputError):
        return False


def random_queries(device, wmap, rng, n: int) -> list:
    """Start on the left third heading right, goal on the right third: long crossings of the map."""
    out, tries = [], 0
    imap = wmap.inflate(0.5 * device.body_width_mm)
    while len(out) < n and tries < 200:
        tries += 1
        sx, sy = rng.uniform(150, 900), rng.uniform(300, 1700)
        gx, gy = rng.uniform(2800, 3850), rng.uniform(300, 1700)
        h = rng.uniform(-30, 30)
        if imap.blocking_obstacle(np.array([sx, sy])) is not None or imap.blocking_obstacle(np.array([gx, gy])) is not None:
            continue
        try:
            p = problem_of(device, f"{sx:.0f},{sy:.0f},{h:.0f}", f"{gx:.0f},{gy:.0f}")
        except Exception:
            continue
        if nominally_feasible(p, wmap):
            out.append(p)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer queries and runs (about 5 minutes)")
    ap.add_argument("--runs", type=int, default=None, help="runs per query")
    ap.add_argument("--no-camera", action="store_true", help="measure from the truth with noise (no frames)")
    ap.add_argument("--replan-ms", type=float, default=150.0)
    ap.add_argument("--maps", default="empty,clutter5,clutter15,clutter50,random",
                    help="comma-separated sets: shipped map names and 'random' (default: all)")
    ap.add_argument("--queries", type=int, default=None, help="random queries per map")
    ap.add_argument("--margin", type=float, default=0.0, help="the loop's extra clearance (mm)")
    a = ap.parse_args()
    EXTRA.extend(["--margin", str(a.margin)])
    runs = a.runs or (3 if a.quick else 10)
    n_random = a.queries if a.queries is not None else (1 if a.quick else 3)
    chosen = a.maps.split(",")
    device = derive(load_design(None, []))
    applied = validate(build_config(device.design))
    print(f"load gauge: {load_gauge_us():.2f} us per small numpy call (about 0.5 on an idle core)")
    print(f"truth: first turn 21.5 deg, spread 1.5 deg, loss 0.3 deg per same-side turn; board: in-process model "
          f"(SIMULATED feed arithmetic); measurement: {'truth + noise' if a.no_camera else 'rendered frames + tracker'}; "
          f"{runs} runs per query; replan budget {a.replan_ms:g} ms")
    rng = np.random.default_rng(2026)
    sets = []
    for name in [m for m in ("empty", "clutter5", "clutter15", "clutter50") if m in chosen]:
        wmap = load_map(MAPS / f"{name}.json")
        qs = [problem_of(device, "200,1000,0", "3800,1000")]
        qs = [q for q in qs if nominally_feasible(q, wmap)] + random_queries(device, wmap, rng, n_random)
        sets.append((name, wmap, qs))
    for k in range(0 if "random" not in chosen else 1 if a.quick else 2):
        wmap = random_map(np.random.default_rng(900 + k), 25)
        sets.append((f"random map {900 + k} (25 obstacles)", wmap, random_queries(device, wmap, rng, n_random + 1)))
    all_replan, all_pos, all_head = [], [], []
    print(f"\n{'set':34s} {'queries':>7s} {'runs':>5s} {'closed loop':>12s} {'open loop':>10s} {'open plans':>10s} "
          f"{'wrinkles':>8s} {'replan med/p95 ms':>18s} {'s/run':>6s}")
    for name, wmap, qs in sets:
        closed, opened, wr, rp, n_open, holds = [], [], [], [], 0, 0
        t0 = time.perf_counter()
        for qi, q in enumerate(qs):
            op = open_loop_plan(q, wmap)
            n_open += op is not None
            truth = sim_truth(q.turn_model)
            for r in range(runs):
                seed = 1000 * qi + r
                t = closed_loop_trial(q, wmap, device, truth, seed, camera=not a.no_camera, replan_ms=a.replan_ms,
                                      applied=applied)
                closed.append(t)
                wr.append(t.wrinkles)
                rp += t.replan_ms
                holds += t.holds
                all_pos += t.pose_errors_mm
                all_head += t.heading_errors_deg
                opened.append(open_loop_trial(op, q, wmap, device, truth, seed, applied=applied))
        per = (time.perf_counter() - t0) / max(1, len(closed))
        all_replan += rp
        rp_txt = f"{np.median(rp):7.1f} / {np.percentile(rp, 95):7.1f}" if rp else "-"
        print(f"{name:34s} {len(qs):7d} {len(closed):5d} {100 * rate(closed):11.1f}% {100 * rate(opened):9.1f}% "
              f"{n_open:5d}/{len(qs):<4d} {np.median(wr) if wr else 0:8.1f} {rp_txt:>18s} {per:6.1f}  holds {holds}")
        fails = [t.reason + (f" (true tip {t.tip_error_mm:.0f} mm off)" if not t.contact else "")
                 for t in closed if not t.success]
        for f in sorted(set(fails))[:4]:
            print(f"    failed: {f[:150]}")
    if all_replan:
        print(f"\nreplanning per wrinkle: {len(all_replan)} replans, median {np.median(all_replan):.1f} ms, "
              f"p95 {np.percentile(all_replan, 95):.1f} ms, max {max(all_replan):.1f} ms")
    if all_pos:
        print(f"tip measurement error against the truth ({len(all_pos)} measurements): position median "
              f"{np.median(all_pos):.2f} mm, p95 {np.percentile(all_pos, 95):.2f} mm; heading median "
              f"{np.median(all_head):.3f} deg, p95 {np.percentile(all_head, 95):.3f} deg")


if __name__ == "__main__":
    main()
