"""Benchmark: a whole build of the reference design at print resolution: each part, the roller
set, the whole end-device (all parts, assembly 3MF and preview picture), and the check.

Not a test (timings flake on shared machines): it prints figures. Run:

    python benchmarks/bench_build.py [--repeat N] [--chord-error MM]

It reports the median over N builds (after one warm-up build, so imports and first-call costs
are not counted) of every part and of the whole set, with the chord error used (print
resolution: 0.05 mm or finer). Aims: the roller set under 0.5 s (issue 2); the whole end-device
build (all parts, assembly, preview) under 2 s and the check of all states under 2 s (issue 3),
on a 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.assembly import assemble, check_assembly  # noqa: E402
from vinedesign.assembly.export import assembly_3mf, preview_png  # noqa: E402
from vinedesign.build import build_parts  # noqa: E402
from vinedesign.device import derive, load_design  # noqa: E402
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
        device = derive(design)  # cached: the parts build from the derived device
        for p in PARTS:
            t = time.perf_counter()
            p.build(device)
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
    rollers = [b for b in built if b.spec.family == "rollers"]
    roller_s = sum(statistics.median(per_part[b.name]) for b in rollers)
    total = statistics.median(wall)
    print(f"{'roller set':<20} {'':>9} {roller_s * 1e3:>15.2f} {sum(len(b.mesh.faces) for b in rollers):>10d}")
    print(f"{'all parts':<20} {'':>9} {total * 1e3:>15.2f} {sum(len(b.mesh.faces) for b in built):>10d}")
    print(f"STL encoding of all parts: {statistics.median(stl) * 1e3:.2f} ms")
    solids = {b.name: b.solid for b in built}
    asm_t, mf_t, png_t, check_t = [], [], [], []
    preview_png(assemble(design, solids))  # warm-up of matplotlib
    for _ in range(max(3, args.repeat // 2)):
        t = time.perf_counter()
        asm = assemble(design, solids)
        asm_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        assembly_3mf(asm)
        mf_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        preview_png(asm)
        png_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        check_assembly(design, asm)
        check_t.append(time.perf_counter() - t)
    med = statistics.median
    whole = total + med(asm_t) + med(mf_t) + med(png_t)
    print(f"assembly placement {med(asm_t) * 1e3:.1f} ms, 3MF {med(mf_t) * 1e3:.1f} ms, "
          f"preview PNG {med(png_t) * 1e3:.1f} ms")
    print(f"whole end-device build (parts + assembly + preview): {whole * 1e3:.1f} ms "
          f"-> aim 2000 ms {'met' if whole < 2 else 'NOT met'} ({whole / 2:.3f} of the budget)")
    print(f"check of all states: {med(check_t) * 1e3:.1f} ms "
          f"-> aim 2000 ms {'met' if med(check_t) < 2 else 'NOT met'} ({med(check_t) / 2:.3f} of the budget)")
    print(f"roller set: {roller_s * 1e3:.1f} ms -> aim 500 ms {'met' if roller_s < 0.5 else 'NOT met'} "
          f"({roller_s / 0.5:.3f} of the budget)")

if __name__ == "__main__":
    main()
