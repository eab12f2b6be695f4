"""Benchmark: ``vinedesign optimise`` against an exhaustive sweep over the same keys on a coarse grid (issue 23).

Not a test (timings flake on shared machines): it prints figures. Run:

    python benchmarks/bench_optimise.py [--levels N] [--popsize P] [--maxiter G] [--refine R]

Both judge each design the same way (:func:`vinedesign.optimise.evaluate.evaluate`: the rules on
arrays first, then the turn at 22 deg, the checks, the build, the printer and the mass). The
grid takes ``--levels`` values per key (integers: every whole value). It prints, for each, the
designs judged, the designs built, the seconds and the lightest feasible mass; the optimiser
should find a design at least as light with far fewer designs judged. The keys: the print
settings, the frame's walls, the rollers' length and the marker's size (KEYS).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import load_design  # noqa: E402
from vinedesign.optimise.evaluate import evaluate, rule_mask  # noqa: E402
from vinedesign.optimise.search import optimise, parse_bound  # noqa: E402

KEYS = ("print.perimeters=2:3", "print.infill_pct=10:20", "frame.wall_mm=1.5:3", "rollers.length_mm=106:115",
        "tracking.marker_size_mm=40:100")
TARGET, TOL = 22.0, 0.5


def exhaustive(design, bounds, levels: int):
    axes = [np.arange(b.lo, b.hi + 0.5) if b.integer else np.linspace(b.lo, b.hi, levels) for b in bounds]
    rows = [dict(zip([b.key for b in bounds], (float(v) for v in combo))) for combo in itertools.product(*axes)]
    for r in rows:
        if "print.perimeters" in r:
            r["print.perimeters"] = int(r["print.perimeters"])
    t0 = time.perf_counter()
    ok, _ = rule_mask(design, {k: np.array([r[k] for r in rows]) for k in rows[0]})
    best, built = None, 0
    for r, good in zip(rows, ok):
        if not good:
            continue
        v = evaluate(design, r, TARGET, TOL)
        built += v.stage in ("ok", "printer", "geometry")
        if v.feasible and (best is None or v.mass_g < best.mass_g):
            best = v
    return len(rows), built, time.perf_counter() - t0, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--popsize", type=int, default=3)
    ap.add_argument("--maxiter", type=int, default=4)
    ap.add_argument("--refine", type=int, default=24)
    args = ap.parse_args()
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    bounds = [parse_bound(k, design) for k in KEYS]
    res = optimise(design, bounds, TARGET, TOL, popsize=args.popsize, maxiter=args.maxiter, refine_budget=args.refine)
    built = sum(v.stage in ("ok", "printer", "geometry") for v in res.verdicts)
    print(f"optimise:   {res.evaluations:5d} designs judged, {built:4d} built, {res.seconds:7.1f} s, lightest "
          f"{res.best.mass_g:.1f} g ({res.saving_pct:.1f} % under the reference's {res.reference.mass_g:.1f} g)")
    n, built, secs, best = exhaustive(design, bounds, args.levels)
    print(f"exhaustive: {n:5d} designs judged, {built:4d} built, {secs:7.1f} s, lightest {best.mass_g:.1f} g "
          f"({args.levels} levels per key; integers every whole value)")
    print(f"optimiser/exhaustive: designs judged {res.evaluations / n:.2f}, time {res.seconds / secs:.2f}, "
          f"mass {res.best.mass_g - best.mass_g:+.1f} g")


if __name__ == "__main__":
    main()
