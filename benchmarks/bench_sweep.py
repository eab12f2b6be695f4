"""Benchmark: sweep throughput in designs per second, analytic and with --geometry.

Not a test (timings flake on shared machines): it prints figures. Run:

    python benchmarks/bench_sweep.py [--analytic-designs N] [--geometry-designs N] [--workers 1,2]

Analytic: a rotation x arm-length x tube-width grid around the reference design (mostly valid),
and the same grid widened so that most of it is invalid (each invalid row gets its reason).
It reports the evaluation alone (predictions, checks, validity masks, reasons: the part the
issue's aim of 1,000,000 designs/s is about: each chunk is derived on arrays and every rule
evaluates on it once), and the whole sweep with
results.csv written (the CSV's text formatting dominates). Geometry: designs/s of --geometry with 1, 2, ... local worker
processes (coarse facets, print_fit.chord_error_mm = 0.35) and the ratio to one worker.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import load_design  # noqa: E402
from vinedesign.sweep import make_grid, run_sweep  # noqa: E402
from vinedesign.sweep.evaluate import evaluate_chunk  # noqa: E402
from vinedesign.sweep.run import DEFAULT_CHUNK_ROWS  # noqa: E402
from vinedesign.sweep.validity import RuleMasks  # noqa: E402


def analytic_grid(n: int, widen: bool):
    """About ``n`` designs: rotation x arm length x three tube widths."""
    side = max(2, int(math.sqrt(n / 3)))
    rot_hi, arm_hi = (85.0, 250.0) if widen else (30.0, 75.0)
    rot_step = (rot_hi - 5.0) / (side - 1)
    arm_step = (arm_hi - 40.0) / (side - 1)
    return make_grid([f"wrinkle_inducer.rotation_deg=5:{rot_hi}:{rot_step:.9g}",
                      f"wrinkle_inducer.support_arm_length_mm=40:{arm_hi}:{arm_step:.9g}",
                      "tube.flat_width_mm=100,105,110"])


def evaluate_only(design, grid, reasons: str) -> tuple[float, float, float]:
    """(set-up s, chunk evaluation s, valid fraction), writing nothing.

    Set-up is the once-per-sweep part (the rule masks' object); every rule evaluates on each
    chunk's array-derived device (vinedesign.device.derive_arrays), so there are no scalar rule calls.
    """
    t0 = time.perf_counter()
    masks = RuleMasks(grid, design, reasons=reasons)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    valid = 0
    for start in range(0, grid.size, DEFAULT_CHUNK_ROWS):
        out = evaluate_chunk(grid, design, masks, start, min(grid.size, start + DEFAULT_CHUNK_ROWS))
        valid += int(out["valid"].sum())
    return setup, time.perf_counter() - t0, valid / grid.size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--analytic-designs", type=int, default=3_000_000)
    ap.add_argument("--csv-designs", type=int, default=300_000, help="designs of the end-to-end run with results.csv")
    ap.add_argument("--geometry-designs", type=int, default=8)
    ap.add_argument("--workers", default=",".join(str(w) for w in sorted({1, os.cpu_count() or 1})))
    args = ap.parse_args()
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    print(f"cores: {os.cpu_count()}")
    for widen, label in ((False, "mostly valid"), (True, "mostly invalid")):
        grid = analytic_grid(args.analytic_designs, widen)
        for reasons in (("full", "rules") if widen else ("full",)):
            setup, seconds, frac = evaluate_only(design, grid, reasons)
            print(f"analytic, evaluate only, {label} ({frac:.0%} valid), reasons={reasons}: {grid.size:,} designs "
                  f"({' x '.join(map(str, grid.shape))}); chunks {seconds:.2f} s = {grid.size / seconds:,.0f} designs/s; "
                  f"with the once-per-sweep set-up ({setup:.2f} s) "
                  f"{grid.size / (setup + seconds):,.0f} designs/s")
    grid = analytic_grid(args.csv_designs, False)
    with tempfile.TemporaryDirectory() as tmp:
        r = run_sweep(design, grid, tmp, progress=False, plots=False)
    s = r.seconds
    print(f"analytic, whole sweep with results.csv: {grid.size:,} designs in {s['total']:.2f} s = "
          f"{grid.size / s['total']:,.0f} designs/s (evaluate {s['evaluate']:.2f} s, csv {s['write_csv']:.2f} s)")

    coarse = design.with_values({"print_fit.chord_error_mm": 0.35})
    n = args.geometry_designs
    grid = make_grid([f"wrinkle_inducer.rotation_deg=12:16:{4.0 / max(1, n - 1):.9g}"])
    base_rate = None
    for w in (int(x) for x in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            r = run_sweep(coarse, grid, tmp, geometry=True, workers=w, progress=False, plots=False)
        rate = r.n_built / r.seconds["geometry"]
        base_rate = base_rate or rate
        print(f"--geometry, {w} worker(s): {r.n_built} designs built and checked in {r.seconds['geometry']:.2f} s = "
              f"{rate:.2f} designs/s, {rate / base_rate:.2f}x one worker")


if __name__ == "__main__":
    main()
