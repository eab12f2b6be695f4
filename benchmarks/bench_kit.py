"""Benchmark: the kit files of ``vinedesign build`` (plates, fit test, BOM, instructions with their
pictures, print report) for the reference design, after the parts are built.

Not a test: it prints figures. Run ``python benchmarks/bench_kit.py [--repeat N]``. It reports the
median over N runs (after a warm-up) of the parts' build, the assembly files and the kit files,
and their sum: the whole of what ``vinedesign build`` writes without ``--slice``. Aim (issue 11):
the sum well under 2 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.build import assembly_files, build_parts  # noqa: E402
from vinedesign.design import load_design  # noqa: E402
from vinedesign.kit.files import kit_files  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--printer", default=None)
    args = ap.parse_args()
    overrides = []
    if args.printer:
        from vinedesign.exchange.printer import profile_overrides

        overrides = profile_overrides(args.printer)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml", overrides)
    built = build_parts(design)
    assembly_files(design, built)
    kit_files(design, built)  # warm-up
    rows = {"parts": [], "assembly files": [], "kit files": []}
    for _ in range(args.repeat):
        for name, fn in (("parts", lambda: build_parts(design)), ("assembly files", lambda: assembly_files(design, built)),
                         ("kit files", lambda: kit_files(design, built))):
            w, c = time.perf_counter(), time.process_time()
            fn()
            rows[name].append((time.perf_counter() - w, time.process_time() - c))
    m = statistics.median
    # CPU time beside wall time: on a shared machine the wall time also counts the waits for a core
    print(f"printer {design.printer.name}, median of {args.repeat} (wall ms / CPU ms):")
    for name, vals in rows.items():
        print(f"  {name:<15} {m(v[0] for v in vals) * 1000:7.0f} {m(v[1] for v in vals) * 1000:7.0f}")
    print(f"  {'total':<15} {sum(m(v[0] for v in vals) for vals in rows.values()) * 1000:7.0f} "
          f"{sum(m(v[1] for v in vals) for vals in rows.values()) * 1000:7.0f}")


if __name__ == "__main__":
    main()
