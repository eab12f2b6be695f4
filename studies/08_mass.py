"""Study 8: a lighter end-device (issue 23) - what each constraint costs, and what lighter buys on the tube.

The paper's future work: "reducing the end-device mass through materials optimization and
component redesign". From the reference at its 22 deg planar turn, ``vinedesign optimise``'s
search (vinedesign/optimise/search.py) finds the lightest design over KEYS; then each constraint
that stops it is relaxed alone and the compass search (:func:`vinedesign.optimise.search.refine`)
continues from the optimum, so the mass the constraint costs is ``m(strict) - m(relaxed)``, both
searched on from the optimum with the same budget of designs:

* a material bound vinedesign holds as "what the loads allow" (two perimeters, 10 % infill),
  relaxed to one perimeter and no infill;
* a key's range (the marker down to the schema's 20 mm, the rollers' length down to the tube);
* a design rule (removed from the loader's rule list for that run only);
* a check's pass (a warning accepted).

What lighter means on the tube (:mod:`vinedesign.model.mass`): the roller motor's hold torque
``F R`` is set by the pressure on the nip, not by the device's mass, so a lighter device frees no
torque (the motor is 10.5 g of it); in 3D it is the weight's moment about the tip against the
tube's collapse moment ``p pi r^3`` (Comer and Levy 1963) that limits a horizontal reach, and
the sag below it.

Outputs (under ``--out``): ``constraint_cost.csv``, ``load.csv`` (reference and optimum at
pressures 1-10 kPa: tip moment, collapse moment, reach, sag at 500 mm), ``reach.csv`` (for each
horizontal reach the least pressure that carries the device there and the hold torque that
pressure asks of the roller motor), ``mass.png``.

Run: ``python studies/08_mass.py --out out/08 [--small]`` (``--small``: three keys, a tiny
search; the full run takes about half an hour on a shared 2-core machine).
"""

from __future__ import annotations

import argparse
import csv
import sys
from contextlib import contextmanager
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import load_design  # noqa: E402
from vinedesign.device import rules as design_rules  # noqa: E402
from vinedesign.model import checks  # noqa: E402
from vinedesign.model import mass as mm  # noqa: E402
from vinedesign.optimise import evaluate as ev  # noqa: E402
from vinedesign.optimise.search import Bound, optimise, parse_bound, refine  # noqa: E402

DESIGN = ROOT / "parts" / "two-tape-prototype.toml"
TARGET, TOL = 22.0, 0.5
KEYS = ("print.perimeters=2:3", "print.infill_pct=10:20", "frame.wall_mm=1.5:3", "rollers.length_mm=106:115",
        "rollers.rubber_thickness_mm=2.5:4", "rollers.core_diameter_mm=29:33", "tracking.marker_size_mm=40:100")
SMALL_KEYS = ("print.perimeters=2:3", "print.infill_pct=10:20", "frame.wall_mm=2:3")
#: Each relaxation: (name, what it relaxes, the new lower bound of a key or None, a rule to drop or None, accept warn)
RELAX = [
    ("one perimeter", "print.perimeters", 1, None, False),
    ("no infill", "print.infill_pct", 0.0, None, False),
    ("thinner frame walls (to print_fit.min_wall_mm)", "frame.wall_mm", 1.2, None, False),
    ("marker down to 20 mm", "tracking.marker_size_mm", 20.0, None, False),
    ("rollers to the tube's width", "rollers.length_mm", 105.0, None, False),
    ("rule rollers_span_tube", "rollers.length_mm", 100.0, "rollers_span_tube", False),
    ("rule nip_seals_flat_tube", "rollers.rubber_thickness_mm", 1.5, "nip_seals_flat_tube", False),
    ("checks may warn", None, None, None, True),
]


@contextmanager
def relaxed(rule: str | None):
    """The loader without ``rule``, for one run (the rule list is restored after)."""
    saved = list(design_rules.RULES)
    if rule:
        design_rules.RULES[:] = [r for r in design_rules.RULES if r.__name__ != rule]
    try:
        yield
    finally:
        design_rules.RULES[:] = saved


def constraint_costs(design, res, small: bool, budget: int) -> list[dict]:
    out = []
    best = res.best
    # the baseline: the strict constraints, searched on with the same budget, so a cost is the relaxation's alone
    base = refine(design, best, res.bounds, TARGET, TOL, budget, {}, [])
    relax = list(RELAX)
    for b in res.binding:  # the rules that stopped a key at the optimum, by name, each relaxed alone
        if "step_to" in b and b["binds"].startswith("rules"):
            _, names = ev.rule_mask(design, {k: np.array([float(v)]) for k, v in
                                             {**best.values, b["key"]: b["step_to"]}.items()})
            for rule_name in names[0]:
                item = (f"rule {rule_name}", b["key"], None, rule_name, False)
                if all(x[3] != rule_name for x in relax):
                    relax.append(item)
    for name, key, new_lo, rule, warn_ok in relax:
        if key is not None and key not in best.values:
            continue
        if small and rule is not None:
            continue
        bounds = [Bound(b.key, new_lo if (b.key == key and new_lo is not None) else b.lo, b.hi, b.integer)
                  for b in res.bounds]
        judge = partial(ev.evaluate, accept_warn=warn_ok)
        with relaxed(rule):
            cache, verdicts = {}, []
            v = refine(design, best, bounds, TARGET, TOL, budget, cache, verdicts, judge)
        out.append({"relaxed": name, "key": key or "", "rule": rule or "", "strict_mass_g": round(base.mass_g, 2),
                    "relaxed_mass_g": round(v.mass_g, 2), "cost_g": round(base.mass_g - v.mass_g, 2),
                    "relaxed_value": v.values.get(key, "") if key else "", "designs_judged": len(verdicts)})
    return out


def load_rows(res) -> list[dict]:
    rows = []
    r = res.reference.design.tube.flat_width_mm / np.pi
    t = res.reference.design.tube.wall_thickness_mm
    E = mm.catalogue()["film"]["youngs_modulus_mpa"]
    w = float(mm.tube_weight_n_per_mm(r, t, mm.density_g_cm3("pvc_film")))
    for label, v in (("reference", res.reference), ("optimum", res.best)):
        m, yc = v.mass_g, v.mass_summary["com_mm"][1]
        d = v.design
        for p in (1.0, 2.0, 3.0, 5.0, 7.5, 10.0):
            torque = checks.torque_check(p, d.tube.flat_width_mm, t, d.rollers.centre_distance_mm,
                                         d.roller_motor.stall_torque_n_mm, d.roller_motor.no_load_speed_rpm,
                                         d.operation.growth_speed_mm_per_s)
            reach = mm.max_reach_mm(m, yc, p, r, w)
            rows.append({"device": label, "mass_g": round(m, 2), "com_behind_tip_mm": round(-yc, 2),
                         "pressure_kpa": p, "tip_moment_n_mm": round(float(mm.tip_moment_n_mm(m, yc)), 2),
                         "collapse_moment_n_mm": round(float(mm.collapse_moment_n_mm(p, r)), 2),
                         "max_horizontal_reach_mm": round(float(reach), 1),
                         # below the reach the tube has kinked: no sag to speak of
                         "sag_at_500_mm": round(float(mm.tip_sag_mm(m, yc, 500.0, r, t, E, w)), 1)
                         if reach >= 500.0 else "",
                         "hold_torque_n_mm": round(float(torque["hold_torque_n_mm"]), 2),
                         "torque_margin": round(float(torque["margin"]), 3)})
    return rows


REACHES_MM = (0.0, 100.0, 200.0, 300.0, 500.0)


def reach_rows(res) -> list[dict]:
    """For each horizontal reach: the least pressure that carries each device there, and the hold torque that
    pressure asks of the roller motor (the torque check at that pressure)."""
    rows = []
    d0 = res.reference.design
    r = d0.tube.flat_width_mm / np.pi
    t = d0.tube.wall_thickness_mm
    w = float(mm.tube_weight_n_per_mm(r, t, mm.density_g_cm3("pvc_film")))
    for label, v in (("reference", res.reference), ("optimum", res.best)):
        m, yc, d = v.mass_g, v.mass_summary["com_mm"][1], v.design
        for L in REACHES_MM:
            p = float(mm.pressure_for_reach_kpa(m, yc, L, r, w))
            tq = checks.torque_check(p, d.tube.flat_width_mm, t, d.rollers.centre_distance_mm,
                                     d.roller_motor.stall_torque_n_mm, d.roller_motor.no_load_speed_rpm,
                                     d.operation.growth_speed_mm_per_s)
            rows.append({"device": label, "mass_g": round(m, 2), "reach_mm": L, "pressure_needed_kpa": round(p, 3),
                         "hold_torque_n_mm": round(float(tq["hold_torque_n_mm"]), 2),
                         "torque_margin": round(float(tq["margin"]), 3),
                         "torque_check": checks.status_name(tq["status"])})
    return rows


def write_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def plot(out: Path, costs: list[dict], loads: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.barh([c["relaxed"] for c in costs], [c["cost_g"] for c in costs], color="C0")
    a.set_xlabel("mass the constraint costs (g)")
    a.set_title("relax one constraint at a time")
    for label, c in (("reference", "C3"), ("optimum", "C2")):
        rows = [r for r in loads if r["device"] == label]
        b.plot([r["pressure_kpa"] for r in rows], [r["max_horizontal_reach_mm"] for r in rows], "o-", c=c,
               label=f"{label} ({rows[0]['mass_g']:.0f} g)")
    b.set_xlabel("tube pressure (kPa)")
    b.set_ylabel("horizontal reach before the tube kinks (mm)")
    b.set_title("Comer & Levy collapse moment p pi r^3")
    b.legend()
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "mass.png", dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/08")
    ap.add_argument("--small", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    design = load_design(DESIGN)
    keys = SMALL_KEYS if args.small else KEYS
    bounds = [parse_bound(k, design) for k in keys]
    res = optimise(design, bounds, TARGET, TOL, popsize=2 if args.small else 3, maxiter=1 if args.small else 4,
                   refine_budget=4 if args.small else 60)
    costs = constraint_costs(design, res, args.small, 3 if args.small else 16)
    loads = load_rows(res)
    reach = reach_rows(res)
    write_csv(out / "constraint_cost.csv", costs)
    write_csv(out / "load.csv", loads)
    write_csv(out / "reach.csv", reach)
    plot(out, costs, loads)
    print(f"reference {res.reference.mass_g:.1f} g, optimum {res.best.mass_g:.1f} g ({res.saving_pct:.1f} % lighter)")
    for c in costs:
        print(f"  {c['relaxed']:<48} costs {c['cost_g']:7.1f} g")
    for row in reach:
        print(f"  {row['device']:<9} reach {row['reach_mm']:5.0f} mm needs {row['pressure_needed_kpa']:6.2f} kPa, "
              f"hold torque {row['hold_torque_n_mm']:7.1f} N mm (margin {row['torque_margin']:.2f}, "
              f"{row['torque_check']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
