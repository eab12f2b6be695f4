"""Benchmark: time of a whole build of the reference design at print resolution, and of each part.

Not a test (timings flake on shared machines): it prints figures. Run:

    python benchmarks/bench_build.py [--repeat N] [--chord-error MM]

It reports the median over N builds (after one warm-up build, so imports and first-call costs
are not counted) of every part and of the whole set, with the chord error used (print
resolution: 0.05 mm or finer). Aim (issue 2): the whole roller set under 0.5 s on 2 cores.
Also reports the export step (trimesh conversion, checks and STL encoding) separately.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.build import build_parts  # noqa: E402
from vinedesign.design import load_design  # noqa: E402
from vinedesign.parts import PARTS  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--chord-error", type=float, default=0.05)
    args = ap.parse_args()
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml",
                         [f"print_fit.chord_error_mm={args.chord_error}"])
    build_parts(design)  # warm-up
    per_part = {p.name: [] for p in PARTS}
    solid_only = {p.name: [] for p in PARTS}
    wall = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        built = build_parts(design)
        wall.append(time.perf_counter() - t0)
        for b in built:
            per_part[b.name].append(b.seconds)
        for p in PARTS:
            t = time.perf_counter()
            p.build(design)
            solid_only[p.name].append(time.perf_counter() - t)
    stl = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        for b in built:
            b.mesh.export(file_type="stl")
        stl.append(time.perf_counter() - t)
    print(f"reference design {design.hash}, chord error {args.chord_error} mm, median of {args.repeat}")
    print(f"{'part':<20} {'solid ms':>9} {'solid+check ms':>15} {'triangles':>10}")
    for b in built:
        print(f"{b.name:<20} {statistics.median(solid_only[b.name]) * 1e3:>9.2f} "
              f"{statistics.median(per_part[b.name]) * 1e3:>15.2f} {len(b.mesh.faces):>10d}")
    total = statistics.median(wall)
    print(f"{'whole roller set':<20} {'':>9} {total * 1e3:>15.2f} {sum(len(b.mesh.faces) for b in built):>10d}")
    print(f"STL encoding of all parts: {statistics.median(stl) * 1e3:.2f} ms")
    print(f"aim: whole set under 500 ms -> {'met' if total < 0.5 else 'NOT met'} ({total / 0.5:.3f} of the budget)")


if __name__ == "__main__":
    main()
