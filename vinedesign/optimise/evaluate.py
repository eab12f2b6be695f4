"""One candidate of the mass optimisation, judged by everything a design must pass (issue 23).

A candidate is a set of design values (``"section.key"``) and, as material choices, the printed
parts' perimeters and infill (the pseudo-keys :data:`PRINT_KEYS`). :func:`evaluate` judges it in
the order of cost, stopping at the first verdict:

1. the design rules (the loader: :meth:`Design.with_values`); a population is screened first on
   arrays by :func:`rule_mask` (every rule of :mod:`vinedesign.device.rules` at once, as the sweep
   does), so broken designs cost no build;
2. the turn: with a target, the support arms' rotation is solved for it
   (:func:`vinedesign.model.inverse.inverse_design`) unless the rotation is itself varied, and the
   predicted planar turn must lie within the tolerance of the target;
3. the builder's checks (seal, torque, spacing, roller clearance) must all *pass* (a warning is
   a margin given up, so it binds too);
4. every part is built (the mesh kernel) and must fit the printer in its print pose;
5. the mass on the robot (:func:`vinedesign.kit.mass.device_mass_with_bom`);
6. optionally the assembly check in every state of the wrinkle cycle (no collision); the search
   runs it on its optimum (:mod:`vinedesign.optimise.search`), and ``check_every`` runs it on
   every candidate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from vinedesign.assembly.check import check_assembly
from vinedesign.assembly.mass import PrintSettings
from vinedesign.build import build_parts
from vinedesign.device import derive, derive_arrays, predict_design
from vinedesign.device.rules import rule_failures
from vinedesign.errors import DesignError, GeometryError, InputError
from vinedesign.kit.mass import device_mass_with_bom
from vinedesign.exchange.printer import Printer, fit_problems
from vinedesign.model.inverse import inverse_design

#: Material choices that are not design keys: every printed part's perimeters and infill (percent).
PRINT_KEYS = {"print.perimeters": (1, 10), "print.infill_pct": (0.0, 100.0)}
ROTATION = "wrinkle_inducer.rotation_deg"


@dataclass
class Verdict:
    values: dict
    feasible: bool
    stage: str  # where it stopped: "rules", "turn", "checks", "geometry", "printer", "collision", "ok"
    reason: str = ""
    mass_g: float = math.nan
    planar_turn_deg: float = math.nan
    torque_margin: float = math.nan
    design: object = None
    seconds: float = 0.0
    checks: dict = field(default_factory=dict)
    mass_summary: dict | None = None

    def row(self) -> dict:
        return {**self.values, "feasible": self.feasible, "stage": self.stage, "reason": self.reason,
                "on_robot_mass_g": self.mass_g, "planar_turn_angle_deg": self.planar_turn_deg,
                "torque_margin": self.torque_margin, "seconds": self.seconds}


def split(values: Mapping[str, float]) -> tuple[dict, PrintSettings]:
    """(the design values, the print settings) of a candidate."""
    design_values = {k: v for k, v in values.items() if k not in PRINT_KEYS}
    perimeters = int(round(values.get("print.perimeters", PrintSettings().perimeters)))
    infill = float(values.get("print.infill_pct", 100.0 * PrintSettings().infill)) / 100.0
    return design_values, PrintSettings(perimeters=perimeters, infill=infill)


def rule_mask(base, columns: Mapping[str, np.ndarray]) -> tuple[np.ndarray, list[list[str]]]:
    """(valid, broken rule names per row) of a population of design values, every rule on arrays at once."""
    cols = {k: np.asarray(v, dtype=float) for k, v in columns.items() if k not in PRINT_KEYS}
    n = len(next(iter(columns.values())))
    ok = np.ones(n, dtype=bool)
    names: list[list[str]] = [[] for _ in range(n)]
    if not cols:
        return ok, names
    dev = derive_arrays(cols, base)
    with np.errstate(all="ignore"):
        for name, f in rule_failures(dev):
            bad = np.broadcast_to(np.asarray(f.bad, dtype=bool), (n,))
            ok &= ~bad
            for i in np.flatnonzero(bad):
                if name not in names[i]:
                    names[i].append(name)
    return ok, names


def evaluate(base, values: Mapping[str, float], target_turn_deg: float | None = None, tolerance_deg: float = 0.5,
             check_every: bool = False, accept_warn: bool = False) -> Verdict:
    """Judge one candidate (module docstring); ``accept_warn`` lets a check's warning pass (study 8 relaxes it)."""
    t0 = time.perf_counter()
    values = dict(values)
    design_values, settings = split(values)

    def done(v: Verdict) -> Verdict:
        v.seconds = time.perf_counter() - t0
        return v

    try:
        candidate = base.with_values(design_values) if design_values else base
        if target_turn_deg is not None and ROTATION not in design_values:
            sol = inverse_design(candidate, target_turn_deg, "rotation_deg")
            candidate = candidate.with_values({ROTATION: round(sol["value"], 4)})
    except DesignError as exc:
        return done(Verdict(values, False, "rules", "; ".join(f"{p.key}: {p.rule}" for p in exc.problems)))
    except InputError as exc:
        return done(Verdict(values, False, "turn", str(exc)))
    pred = predict_design(candidate)
    turn = float(pred["planar_turn_angle_deg"])
    margin = float(pred["checks"]["torque"]["margin"]) if "margin" in pred["checks"]["torque"] else math.nan
    base_v = dict(values=values, planar_turn_deg=turn, torque_margin=margin, design=candidate,
                  checks={k: c["status"] for k, c in pred["checks"].items()})
    if target_turn_deg is not None and abs(turn - target_turn_deg) > tolerance_deg:
        return done(Verdict(feasible=False, stage="turn", reason=f"planar turn {turn:.2f} deg, wanted "
                            f"{target_turn_deg:g} +/- {tolerance_deg:g}", **base_v))
    accepted = ("pass", "warn") if accept_warn else ("pass",)
    bad = [k for k, c in pred["checks"].items() if c["status"] not in accepted]
    if bad:
        return done(Verdict(feasible=False, stage="checks", reason="; ".join(
            f"{k} check {pred['checks'][k]['status']}: {pred['checks'][k]['summary']}" for k in bad), **base_v))
    try:
        built = build_parts(derive(candidate))
    except GeometryError as exc:
        return done(Verdict(feasible=False, stage="geometry", reason=str(exc), **base_v))
    sizes = {b.name: tuple(float(v) for v in b.mesh.extents) for b in built}
    problems = fit_problems(Printer.of(candidate), sizes)
    if problems:
        return done(Verdict(feasible=False, stage="printer", reason="; ".join(str(p) for p in problems), **base_v))
    report = device_mass_with_bom(candidate, {b.name: b.solid for b in built}, settings)
    mass = float(report.totals()["mass_g"])
    summary = report.summary(candidate)
    if check_every:
        verdict = collision_verdict(candidate)
        if verdict:
            return done(Verdict(feasible=False, stage="collision", reason=verdict, mass_g=mass,
                                mass_summary=summary, **base_v))
    return done(Verdict(feasible=True, stage="ok", mass_g=mass, mass_summary=summary, **base_v))


def collision_verdict(design) -> str:
    """'' if the assembly check finds no collision in any state, else the first collision in words."""
    report = check_assembly(design)
    if report.ok:
        return ""
    c = report.collisions[0]
    return f"collision of {c.a} x {c.b} in state '{c.state}' ({c.volume_mm3:.1f} mm^3; {len(report.collisions)} in all)"
