"""The constrained search for the lightest end-device (issue 23, ``vinedesign optimise``).

Method: :func:`scipy.optimize.differential_evolution` (Storn and Price 1997) over the varied keys,
integers kept whole (``integrality``), the reference design in the first population, a fixed
seed. The space is not smooth (a rule or a check switches a design off; the printed parts' mass
jumps with a perimeter), so an evolutionary method rather than a gradient one. Each generation is
handed over whole (``vectorized=True``, ``updating="deferred"``): every design rule is evaluated
on the whole population's arrays first (:func:`vinedesign.optimise.evaluate.rule_mask`), and only
the designs that pass are judged further (:func:`~vinedesign.optimise.evaluate.evaluate`: the
turn, the checks, the build, the printer, the mass). Constraints are handled by the
feasibility-first penalty (Deb 2000): an infeasible design scores ``2 M_ref + stage``, worse than
any feasible one, and worse the earlier it stopped.

The optimum is then put through the assembly check in every state of the wrinkle cycle (the
referee); if it collides, the next lightest feasible design is tried.

Outputs (:func:`write_outputs`): ``optimised.toml`` (the design, with a comment on every changed
key), ``evaluations.csv`` (every design judged), ``pareto.csv`` and ``pareto.png`` (mass against
planar turn and against torque margin, over the feasible designs, and the optimum's keys judged
again at turns 4 deg either side of the target, :func:`turn_front`), ``optimise.json`` (the
optimum, its binding constraints, the counts and times).

The evolution's best is then refined by a compass search (:func:`refine`, a small budget of
designs): the mass falls steadily along most keys up to the constraint that stops it, which a
pattern search follows more cheaply than more generations do.

Binding constraints (:func:`binding`): for each varied key at the optimum, a step of 2 % of its
range towards lighter is judged; what stops it (a rule, the turn, a check, the printer, or the
key's own bound) is what keeps the design from going lighter along that key.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import differential_evolution

from vinedesign.design.schema import field as schema_field
from vinedesign.errors import InputError
from vinedesign.optimise.evaluate import PRINT_KEYS, Verdict, collision_verdict, evaluate, rule_mask
from vinedesign.output import transaction

STAGE_RANK = {"rules": 6, "turn": 5, "checks": 4, "geometry": 3, "printer": 2, "collision": 1, "ok": 0}


@dataclass(frozen=True)
class Bound:
    key: str
    lo: float
    hi: float
    integer: bool


@dataclass
class Result:
    reference: Verdict
    best: Verdict | None
    verdicts: list[Verdict]
    bounds: list[Bound]
    target_turn_deg: float
    tolerance_deg: float
    seconds: float
    screened: int = 0
    binding: list[dict] = field(default_factory=list)
    refereed: str = ""
    turn_front: list[Verdict] = field(default_factory=list)

    @property
    def evaluations(self) -> int:
        return len(self.verdicts)

    @property
    def saving_pct(self) -> float:
        if self.best is None:
            return 0.0
        return 100.0 * (1.0 - self.best.mass_g / self.reference.mass_g)


def parse_bound(text: str, base) -> Bound:
    """``KEY=LO:HI`` -> a bound, refused with the rule when the key, the numbers or their order are wrong."""
    key, sep, rng = text.partition("=")
    key = key.strip()
    lo_s, colon, hi_s = rng.partition(":")
    if not sep or not colon:
        raise InputError(f"--vary {text!r}: the form is KEY=LO:HI (e.g. frame.wall_mm=1.5:3); valid: a design "
                         f"key or one of {', '.join(PRINT_KEYS)}, and two numbers")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise InputError(f"--vary {text!r}: LO and HI must be numbers; valid: e.g. {key}=1.5:3") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"--vary {text!r}: needs finite LO < HI; valid: e.g. {key}={lo_s}:<a larger number>")
    if key in PRINT_KEYS:
        plo, phi = PRINT_KEYS[key]
        integer = key == "print.perimeters"
    else:
        try:
            f = schema_field(key)
        except (KeyError, ValueError):
            raise InputError(f"--vary {text!r}: {key!r} is not a design key; valid: section.key of the design "
                             f"file (docs/design-file.md) or one of {', '.join(PRINT_KEYS)}") from None
        if f.kind == "str":
            raise InputError(f"--vary {text!r}: {key} is a text key; valid: a numeric key")
        plo, phi = f.lo, f.hi
        integer = f.kind == "int"
        base.value(key)
    if (plo is not None and lo < plo) or (phi is not None and hi > phi):
        raise InputError(f"--vary {text!r}: {key} must stay within [{plo}, {phi}]; valid: LO:HI inside that")
    return Bound(key, lo, hi, integer)


def _reference_values(base, bounds: Sequence[Bound]) -> dict:
    out = {}
    for b in bounds:
        if b.key == "print.perimeters":
            out[b.key] = 3
        elif b.key == "print.infill_pct":
            out[b.key] = 20.0
        else:
            out[b.key] = base.value(b.key)
    return out


def _as_values(x: np.ndarray, bounds: Sequence[Bound]) -> dict:
    out = {}
    for b, v in zip(bounds, x):
        out[b.key] = int(round(float(v))) if b.integer else round(float(v), 3)
    return out


def _score(v: Verdict, ref_mass: float) -> float:
    return v.mass_g if v.feasible else 2.0 * ref_mass + STAGE_RANK[v.stage]


def optimise(base, bounds: Sequence[Bound], target_turn_deg: float, tolerance_deg: float = 0.5, *,
             popsize: int = 5, maxiter: int = 6, seed: int = 1, refine_budget: int = 24,
             progress: Callable[[str], None] | None = None) -> Result:
    """Minimise the mass on the robot over ``bounds`` at the target turn (module docstring)."""
    if not bounds:
        raise InputError("--vary: nothing to vary; valid: one or more KEY=LO:HI")
    t0 = time.perf_counter()
    ref_values = _reference_values(base, bounds)
    reference = evaluate(base, ref_values, target_turn_deg, tolerance_deg)
    if not reference.feasible:
        raise InputError(f"the reference design at the target turn {target_turn_deg:g} deg is not feasible "
                         f"({reference.stage}: {reference.reason}); valid: a target the reference reaches with "
                         "every check passing")
    cache: dict[tuple, Verdict] = {tuple(ref_values.values()): reference}
    verdicts = [reference]
    screened = 0

    def population(X: np.ndarray) -> np.ndarray:
        nonlocal screened
        X = np.atleast_2d(X.T)  # scipy hands (S, N)
        rows = [_as_values(x, bounds) for x in X]
        cols = {b.key: np.array([r[b.key] for r in rows], dtype=float) for b in bounds}
        ok, names = rule_mask(base, cols)
        out = np.empty(len(rows))
        for i, r in enumerate(rows):
            key = tuple(r.values())
            if key not in cache:
                if not ok[i]:
                    screened += 1
                    v = Verdict(r, False, "rules", "breaks " + ", ".join(names[i]))
                else:
                    v = evaluate(base, r, target_turn_deg, tolerance_deg)
                cache[key] = v
                verdicts.append(v)
            out[i] = _score(cache[key], reference.mass_g)
        if progress:
            feas = [v for v in verdicts if v.feasible]
            progress(f"  {len(verdicts)} designs judged ({screened} by the rules alone), lightest feasible "
                     f"{min(v.mass_g for v in feas):.1f} g")
        return out

    lo = np.array([b.lo for b in bounds])
    hi = np.array([b.hi for b in bounds])
    x0 = np.clip(np.array([float(ref_values[b.key]) for b in bounds]), lo, hi)
    differential_evolution(population, list(zip(lo, hi)), integrality=[b.integer for b in bounds],
                           popsize=popsize, maxiter=maxiter, seed=seed, polish=False, tol=0.0,
                           vectorized=True, updating="deferred", x0=x0, init="sobol")
    feasible = sorted((v for v in verdicts if v.feasible), key=lambda v: v.mass_g)
    if feasible and refine_budget:
        refined = refine(base, feasible[0], bounds, target_turn_deg, tolerance_deg, refine_budget, cache, verdicts)
        feasible = sorted((v for v in verdicts if v.feasible), key=lambda v: v.mass_g)
        if progress:
            progress(f"  refined by pattern search: {refined.mass_g:.1f} g ({len(verdicts)} designs judged)")
    best, refereed = None, ""
    for v in feasible[:3]:  # the referee: the assembly check in every state
        why = collision_verdict(v.design)
        if not why:
            best = v
            refereed = "assembly check in every state of the wrinkle cycle: no collision"
            break
        v.feasible, v.stage, v.reason = False, "collision", why
    res = Result(reference, best, verdicts, list(bounds), target_turn_deg, tolerance_deg,
                 time.perf_counter() - t0, screened, refereed=refereed)
    if best is not None:
        res.binding = binding(base, best, bounds, target_turn_deg, tolerance_deg)
        res.turn_front = turn_front(base, best, target_turn_deg, tolerance_deg)
    return res


#: Turns (deg from the target) at which the optimum's keys are judged again for the mass-against-turn front.
TURN_OFFSETS_DEG = (-4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0)


def turn_front(base, best: Verdict, target_turn_deg: float, tolerance_deg: float) -> list[Verdict]:
    """The optimum's keys at other turns (the rotation solved for each): the mass a turn costs, and where it
    stops being feasible. Within the rotation's reach no part changes size, so the mass is flat there."""
    return [evaluate(base, best.values, target_turn_deg + d, tolerance_deg) for d in TURN_OFFSETS_DEG]


def refine(base, start: Verdict, bounds: Sequence[Bound], target_turn_deg: float, tolerance_deg: float,
           budget: int, cache: dict, verdicts: list, judge: Callable = evaluate) -> Verdict:
    """A compass (pattern) search from the evolution's best (Torczon 1997): along each key, a step
    each way; a feasible lighter design is taken and that key's step doubles; when no key gains, the
    steps halve. At most
    ``budget`` new designs; integer keys step by 1 and stop there. ``judge``: :func:`evaluate` or a
    relaxed copy of it (study 8)."""
    steps = {b.key: (1.0 if b.integer else 0.1 * (b.hi - b.lo)) for b in bounds}
    best, spent = start, 0
    while spent < budget:
        gained = False
        for b in bounds:
            for sign in (-1, 1):
                x = best.values[b.key] + sign * steps[b.key]
                x = int(round(x)) if b.integer else round(float(min(max(x, b.lo), b.hi)), 3)
                if x == best.values[b.key] or x < b.lo or x > b.hi:
                    continue
                values = {**best.values, b.key: x}
                key = tuple(values.values())
                if key not in cache:
                    if spent >= budget:
                        return best
                    cache[key] = judge(base, values, target_turn_deg, tolerance_deg)
                    verdicts.append(cache[key])
                    spent += 1
                v = cache[key]
                if v.feasible and v.mass_g < best.mass_g - 1e-9:
                    best, gained = v, True
                    if not b.integer:  # a step that gains is doubled next time along this key (Hooke-Jeeves)
                        steps[b.key] = min(2.0 * steps[b.key], b.hi - b.lo)
                    break
        if not gained:
            for b in bounds:
                if not b.integer:
                    steps[b.key] /= 2.0
            if all(b.integer or steps[b.key] < 1e-3 * (b.hi - b.lo) for b in bounds):
                return best
    return best


def binding(base, best: Verdict, bounds: Sequence[Bound], target_turn_deg: float, tolerance_deg: float) -> list[dict]:
    """What stops the optimum going lighter along each varied key (module docstring)."""
    out = []
    for b in bounds:
        v0 = best.values[b.key]
        step = 1 if b.integer else 0.02 * (b.hi - b.lo)
        found, edges = None, []
        for sign in (-1, 1):
            x = v0 + sign * step
            x = int(x) if b.integer else round(float(x), 3)
            if x < b.lo - 1e-12 or x > b.hi + 1e-12:
                edges.append(f"its --vary {'lower' if sign < 0 else 'upper'} bound ({b.lo if sign < 0 else b.hi:g})")
                continue
            v = evaluate(base, {**best.values, b.key: x}, target_turn_deg, tolerance_deg)
            if v.feasible and v.mass_g < best.mass_g - 1e-6:
                found = {"key": b.key, "value": v0, "binds": "nothing found: a step to "
                         f"{x} is lighter ({v.mass_g:.1f} g); the search stopped before it (a larger budget helps)"}
                break
            if not v.feasible:
                found = found or {"key": b.key, "value": v0, "step_to": x, "binds": f"{v.stage}: {v.reason}"}
        if found is None:
            found = {"key": b.key, "value": v0, "binds": " and ".join(edges) if edges else
                     "nothing: a step either way is feasible and not lighter (a local optimum along this key)"}
        out.append(found)
    return out


def pareto(points: Sequence[tuple[float, float]], maximise_second: bool) -> list[int]:
    """Indices of the non-dominated points: least mass (first) and least/most second."""
    idx = []
    for i, (m, s) in enumerate(points):
        dominated = False
        for j, (m2, s2) in enumerate(points):
            better2 = s2 >= s if maximise_second else s2 <= s
            strictly = m2 < m or (s2 > s if maximise_second else s2 < s)
            if j != i and m2 <= m and better2 and strictly:
                dominated = True
                break
        if not dominated:
            idx.append(i)
    return sorted(idx, key=lambda i: points[i][0])


# -- outputs -----------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def optimised_toml(res: Result) -> str:
    """The optimum as a design file, a comment on every key that changed from the reference and why."""
    best, ref = res.best, res.reference
    changed = {k: (ref.values[k], best.values[k]) for k in best.values if best.values[k] != ref.values[k]}
    rot = "wrinkle_inducer.rotation_deg"
    lines = [f"# vinedesign optimise: the lightest end-device found at a {res.target_turn_deg:g} deg planar turn "
             f"(+/- {res.tolerance_deg:g} deg)",
             f"# on the robot {best.mass_g:.1f} g against the reference's {ref.mass_g:.1f} g "
             f"({res.saving_pct:.1f} % lighter), predicted turn {best.planar_turn_deg:.2f} deg, torque margin "
             f"{best.torque_margin:.2f}; every check passes; {res.refereed}",
             f"# {res.evaluations} designs judged in {res.seconds:.0f} s (differential evolution and a compass "
             "search, vinedesign/optimise/search.py)"]
    prints = {k: v for k, v in best.values.items() if k in PRINT_KEYS}
    if prints:
        lines.append("# print the parts with " + ", ".join(f"{k.split('.')[1]} = {v}" for k, v in prints.items())
                     + " (not design keys: set them in your slicer; the mass above assumes them, as "
                     f"`vinedesign build --perimeters {prints.get('print.perimeters', 3)} --infill-pct "
                     f"{prints.get('print.infill_pct', 20.0):g}` reports it in mass.json)")
    lines.append("")
    bind = {b["key"]: b["binds"] for b in res.binding}
    for section, fields in best.design.as_dict().items():
        lines.append(f"[{section}]")
        for key, value in fields.items():
            dotted = f"{section}.{key}"
            note = ""
            if dotted in changed:
                was = changed[dotted][0]
                note = f"  # optimised: was {was}; lighter, and held by {bind.get(dotted, 'the search budget')}"
            elif dotted == rot and value != ref.design.value(rot):
                note = f"  # solved for the {res.target_turn_deg:g} deg turn (was {ref.design.value(rot)})"
            lines.append(f"{key} = {_toml_value(value)}{note}")
        lines.append("")
    return "\n".join(lines)


def evaluations_csv(res: Result) -> str:
    buf = io.StringIO()
    keys = [b.key for b in res.bounds]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys + ["feasible", "stage", "on_robot_mass_g", "planar_turn_angle_deg", "torque_margin", "seconds",
                       "reason"])
    for v in res.verdicts:
        w.writerow([v.values[k] for k in keys] + [v.feasible, v.stage, f"{v.mass_g:.3f}",
                                                  f"{v.planar_turn_deg:.4f}", f"{v.torque_margin:.4f}",
                                                  f"{v.seconds:.3f}", v.reason])
    return buf.getvalue()


def pareto_rows(res: Result) -> list[dict]:
    feas = [v for v in res.verdicts if v.feasible]
    rows = [{"front": "optimum's keys at other turns", "on_robot_mass_g": round(v.mass_g, 3) if v.feasible else "",
             "planar_turn_angle_deg": round(v.planar_turn_deg, 4), "torque_margin": round(v.torque_margin, 4),
             "feasible": v.feasible, "stage": v.stage, **v.values} for v in res.turn_front]
    for name, second, maxi in (("turn", "planar_turn_angle_deg", False), ("torque", "torque_margin", True)):
        pts = [(v.mass_g, v.planar_turn_deg if name == "turn" else v.torque_margin) for v in feas]
        for i in pareto(pts, maxi):
            rows.append({"front": f"mass vs {second}", "on_robot_mass_g": round(pts[i][0], 3),
                         second: round(pts[i][1], 4), **feas[i].values})
    return rows


def pareto_csv(rows: list[dict], keys: list[str]) -> str:
    buf = io.StringIO()
    cols = ["front", "on_robot_mass_g", "planar_turn_angle_deg", "torque_margin", "feasible", "stage"] + keys
    w = csv.DictWriter(buf, cols, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def pareto_png(res: Result) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    feas = [v for v in res.verdicts if v.feasible]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (label, get, maxi) in zip(axes, (("planar turn angle (deg)", lambda v: v.planar_turn_deg, False),
                                             ("torque margin (motor / need)", lambda v: v.torque_margin, True))):
        xs, ys = [get(v) for v in feas], [v.mass_g for v in feas]
        ax.scatter(xs, ys, s=10, c="0.6", label="feasible designs judged")
        front = pareto(list(zip(ys, xs)), maxi)
        ax.plot([xs[i] for i in front], [ys[i] for i in front], "o-", c="C0", label="Pareto front")
        ax.scatter([get(res.reference)], [res.reference.mass_g], marker="s", c="C3", label="reference")
        if res.best is not None:
            ax.scatter([get(res.best)], [res.best.mass_g], marker="*", s=120, c="C2", label="optimum")
        if label.startswith("planar") and res.turn_front:
            ok = [v for v in res.turn_front if v.feasible]
            ax.plot([v.planar_turn_deg for v in ok], [v.mass_g for v in ok], "^--", c="C1",
                    label="optimum's keys at other turns")
        ax.set_xlabel(label)
        ax.set_ylabel("mass on the robot (g)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"vinedesign optimise: {res.evaluations} designs at {res.target_turn_deg:g} +/- "
                 f"{res.tolerance_deg:g} deg (the turn is solved for, so the searched designs share it)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def summary(res: Result) -> dict:
    best = res.best
    return {
        "target_planar_turn_deg": res.target_turn_deg,
        "tolerance_deg": res.tolerance_deg,
        "reference_mass_g": round(res.reference.mass_g, 3),
        "optimum_mass_g": None if best is None else round(best.mass_g, 3),
        "saving_pct": round(res.saving_pct, 2),
        "optimum": None if best is None else {**best.values, "planar_turn_angle_deg": round(best.planar_turn_deg, 4),
                                              "torque_margin": round(best.torque_margin, 4),
                                              "design_hash": best.design.hash, "checks": best.checks,
                                              "load": best.mass_summary["load"],
                                              "on_robot_by_kind_g": best.mass_summary["on_robot_by_kind_g"]},
        "reference_load": res.reference.mass_summary["load"],
        "binding": res.binding,
        "refereed": res.refereed,
        "evaluations": res.evaluations,
        "screened_by_rules": res.screened,
        "feasible": sum(v.feasible for v in res.verdicts),
        "seconds": round(res.seconds, 2),
        "vary": [{"key": b.key, "lo": b.lo, "hi": b.hi, "integer": b.integer} for b in res.bounds],
    }


def write_outputs(res: Result, out_dir: str | Path) -> dict:
    """Write the outputs (module docstring) as one transaction; returns the summary."""
    record = summary(res)
    rows = pareto_rows(res)
    files = {"evaluations.csv": evaluations_csv(res).encode(),
             "pareto.csv": pareto_csv(rows, [b.key for b in res.bounds]).encode(),
             "pareto.png": pareto_png(res), "optimise.json": json.dumps(record, indent=2).encode()}
    if res.best is not None:
        files["optimised.toml"] = optimised_toml(res).encode()
    with transaction(Path(out_dir), "--out") as stage:
        for name, data in files.items():
            (stage / name).write_bytes(data)
    record["files"] = sorted(files)
    return record
