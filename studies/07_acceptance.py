"""Study 7: does "the loader accepts it" mean "it builds and clears"?

Samples designs two ways and puts each through the whole tool: the loader (every rule), the build
(every part one valid body) and the assembly check (no collision in any state of the cycle).

* ``single``: one numeric key at a time resampled uniformly over its whole schema range (keys with
  an open-ended range up to 4 x the reference value);
* ``near``: four numeric keys of the geometry sections at once, each within +/- 30 % of the
  reference (integers rounded; gear teeth re-matched to the centre distance so the gears can mesh).

For every design it records the verdict: refused (and the first key named), accepted and
buildable and clear, accepted but the build fails (the part and the step), accepted but
colliding (the first pair). Writes ``studies/out/07_acceptance.json`` and prints the shares.

    python studies/07_acceptance.py [--n 150] [--seed 0] [--workers 2] [--small]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vinedesign.assembly import check_assembly  # noqa: E402
from vinedesign.build import build_parts  # noqa: E402
from vinedesign.design import SECTIONS  # noqa: E402
from vinedesign.device import load_design  # noqa: E402
from vinedesign.errors import DesignError, VineDesignError  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
GEOMETRY_SECTIONS = ("tube", "tape", "rollers", "wrinkle_inducer", "bonding_arm", "compensation_arm", "frame",
                     "print_fit")


def numeric_fields():
    return [(s, f) for s, fields in SECTIONS.items() for f in fields if f.kind in ("float", "int")]


def sample_single(rng, base, fields):
    s, f = fields[rng.integers(len(fields))]
    ref = base.value(f"{s}.{f.key}")
    lo = f.lo if f.lo is not None else -4 * abs(ref)
    hi = f.hi if f.hi is not None else 4 * abs(ref) + 1
    hi = min(hi, 4 * abs(ref) + 1) if f.hi is None or f.hi > 1e4 else hi
    v = rng.uniform(lo, hi)
    if f.kind == "int":
        v = int(round(v))
    return {f"{s}.{f.key}": v}


NEAR_KEYS = 4


def sample_near(rng, base, fields):
    out = {}
    geometry = [(s, f) for s, f in fields if s in GEOMETRY_SECTIONS and f.key != "count"]
    for j in rng.choice(len(geometry), size=NEAR_KEYS, replace=False):
        s, f = geometry[j]
        ref = base.value(f"{s}.{f.key}")
        v = ref * rng.uniform(0.7, 1.3)
        out[f"{s}.{f.key}"] = int(round(v)) if f.kind == "int" else float(v)
    if "rollers.gear_teeth" in out:
        C, m = out.get("rollers.centre_distance_mm", base.value("rollers.centre_distance_mm")), \
            out.get("rollers.gear_module_mm", base.value("rollers.gear_module_mm"))
        out["rollers.gear_teeth"] = max(1, int(round(C / m)))
        out["rollers.gear_module_mm"] = C / out["rollers.gear_teeth"]
    return out


def verdict(overrides: dict) -> dict:
    try:
        design = load_design(None, overrides)
    except DesignError as exc:
        return {"verdict": "refused", "key": exc.problems[0].key}
    try:
        build_parts(design)
    except VineDesignError as exc:
        return {"verdict": "build fails", "why": str(exc)[:200]}
    report = check_assembly(design)
    if not report.ok:
        c = report.collisions[0]
        return {"verdict": "collides", "why": f"{c.a} x {c.b}"}
    return {"verdict": "works"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150, help="designs per sampling mode (default 150)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--small", action="store_true", help="12 designs per mode (the test's size)")
    args = ap.parse_args(argv)
    n = 12 if args.small else args.n
    base = load_design()
    fields = numeric_fields()
    rng = np.random.default_rng(args.seed)
    cases = [("single", sample_single(rng, base, fields)) for _ in range(n)] + \
        [("near", sample_near(rng, base, fields)) for _ in range(n)]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(verdict, [c for _, c in cases]))
    summary = {}
    for mode in ("single", "near"):
        rows = [r for (m, _), r in zip(cases, results) if m == mode]
        counts = Counter(r["verdict"] for r in rows)
        accepted = len(rows) - counts["refused"]
        summary[mode] = {"designs": len(rows), "accepted": accepted, **counts,
                         "works_share_of_accepted": (counts["works"] / accepted) if accepted else math.nan,
                         "failures": Counter(r.get("why", "") for r in rows if r["verdict"] in ("build fails", "collides"))
                         .most_common(8)}
        print(f"{mode}: {len(rows)} designs, {accepted} accepted, of which {counts['works']} build and clear, "
              f"{counts['build fails']} fail to build, {counts['collides']} collide")
        for why, k in summary[mode]["failures"]:
            print(f"    {k} x {why}")
    OUT.mkdir(exist_ok=True)
    (OUT / "07_acceptance.json").write_text(json.dumps({"summary": summary, "cases": [
        {"mode": m, "overrides": c, **r} for (m, c), r in zip(cases, results)]}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
