"""Benchmark and property check: accepted designs build (issue 20).

Samples designs across the schema's ranges (vinedesign/design/schema.py), seeded: each design is
the reference design with one to three numeric keys redrawn, half of them uniformly over the
key's whole valid range and half within a factor of two of the reference value (clipped to the
range), so that both the far corners of the ranges and the neighbourhood of working designs are
tried. Every design the loader and the rules accept is then built the way ``build`` and ``check``
do: every part through the kernel, each printed part in its print pose laid out on the printer's
plates (vinedesign.kit.plates, which refuses a part that does not fit), the bed-fit check on the
meshes, the frame's cut computed by the kernel's layer compared with the rules' vectorised one,
and the assembly check of every state. It prints the share accepted and the share of those that
build, and every failure. Not a test (it takes minutes); tests/test_buildable.py runs a small
sample fast and the full 500 under ``-m slow``. Run:

    python benchmarks/bench_buildable.py [--designs 500] [--seed 20] [--no-check]
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.design.load import PACKAGED_REFERENCE_DESIGN  # noqa: E402
from vinedesign.design.schema import SECTIONS  # noqa: E402
from vinedesign.errors import DesignError, VineDesignError  # noqa: E402

BASE = tomllib.loads(PACKAGED_REFERENCE_DESIGN.read_text())
#: Numeric keys the sampler redraws (every float and int key of the schema).
NUMERIC = [(s, f) for s, fields in SECTIONS.items() for f in fields if f.kind in ("float", "int")]


def _draw(rng, f, ref):
    lo = f.lo if f.lo is not None else -1000.0
    hi = f.hi if f.hi is not None else 1000.0
    if rng.random() < 0.5 or not isinstance(ref, (int, float)) or ref == 0:
        v = rng.uniform(lo, hi)
    else:
        v = ref * math.exp(rng.uniform(-math.log(2), math.log(2)))
        v = min(max(v, lo), hi)
    if f.kind == "int":
        v = int(round(v))
        v = min(max(v, int(math.ceil(lo))), int(math.floor(hi)))
    return round(float(v), 4) if f.kind == "float" else v


def sample_designs(n: int, seed: int = 20) -> list[tuple[dict, dict]]:
    """``n`` raw designs (TOML-shaped dicts) and, for each, the keys redrawn ``{"section.key": value}``."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        raw = copy.deepcopy(BASE)
        changed = {}
        for i in rng.choice(len(NUMERIC), size=int(rng.integers(1, 4)), replace=False):
            sec, f = NUMERIC[int(i)]
            v = _draw(rng, f, raw[sec].get(f.key))
            raw[sec][f.key] = v
            changed[f"{sec}.{f.key}"] = v
        out.append((raw, changed))
    return out


def verdict(raw: dict, run_check: bool = True) -> tuple[str, str]:
    """("refused", message) for a design the loader or the rules refuse, ("builds", "") for one whose parts
    build, lay out on the printer's plates and (with ``run_check``) pass the assembly check, else
    ("fails", what failed)."""
    from vinedesign.assembly import check_assembly
    from vinedesign.build import build_parts
    from vinedesign.device import derive, design_from_dict
    from vinedesign.device.rules import frame_split_y_mm
    from vinedesign.kit import device as kit_device
    from vinedesign.kit import plates
    from vinedesign.kit.files import posed_solids
    from vinedesign.exchange.printer import Printer, check_fits_printer
    from vinedesign.sizes.frame_split import frame_joint

    try:
        design = design_from_dict(raw, "sampled")
    except DesignError as exc:
        return "refused", str(exc).splitlines()[1] if "\n" in str(exc) else str(exc)
    try:
        dev = derive(design)
        split = frame_joint(dev).split_y_mm
        mine = float(frame_split_y_mm(dev))
        if abs(split - mine) > 1e-6:
            return "fails", f"the rules' frame cut y = {mine} differs from the kernel layer's {split}"
        built = build_parts(design)
        posed = posed_solids(design, {b.name: b.solid for b in built})
        sizes = {n: tuple(v.max(0) - v.min(0)) for n, (v, f) in posed.items() if n not in kit_device.CAST_PARTS}
        check_fits_printer(design, sizes)
        specs = kit_device.part_specs()
        printer = Printer.of(design)
        printed = [(n, specs[n].count(dev), posed[n][0]) for n in specs if n not in kit_device.CAST_PARTS]
        plates.arrange((printer.bed_x_mm, printer.bed_y_mm), printed)
        if run_check:
            report = check_assembly(design)
            if not report.ok:
                return "fails", "check: " + "; ".join(str(c) for c in report.collisions)[:300]
    except (VineDesignError, ValueError, RuntimeError, ArithmeticError) as exc:
        return "fails", f"{type(exc).__name__}: {exc}"[:400]
    return "builds", ""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=500)
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--no-check", action="store_true", help="skip the assembly check (faster)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    counts = {"refused": 0, "builds": 0, "fails": 0}
    for i, (raw, changed) in enumerate(sample_designs(a.designs, a.seed)):
        v, why = verdict(raw, not a.no_check)
        counts[v] += 1
        if v == "fails":
            print(f"FAILS #{i} {changed}: {why}", flush=True)
        if (i + 1) % 50 == 0:
            print(f"  {i + 1} designs: {counts}", flush=True)
    acc = counts["builds"] + counts["fails"]
    print(f"{a.designs} designs sampled (seed {a.seed}): {acc} accepted ({100 * acc / a.designs:.1f} %), "
          f"{counts['builds']} of them build{'' if a.no_check else ' and pass check'} "
          f"({100 * counts['builds'] / max(acc, 1):.1f} %), "
          f"{counts['fails']} fail; {time.perf_counter() - t0:.0f} s")
    return 0 if counts["fails"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
