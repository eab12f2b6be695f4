"""``vinedesign check``: collisions and gaps in every state of the wrinkle cycle, and the fold lift.

For each state every pair of instances whose bounding boxes come within ``GAP_SEARCH_MM`` is
examined with the mesh kernel:

* a **collision** is an intersection of more than ``COLLISION_MM3`` (pairs in
  :data:`~vinedesign.assembly.assemble.CONTACTS` touch or overlap by design and are reported
  apart, as contacts);
* for pairs that **move relative to each other** (different motion groups, at least one not
  static) the smallest gap up to ``GAP_SEARCH_MM`` is measured.

Static pairs are the same in every state, so they are measured once. The support arms' tip lift
above the nip plane in each state is measured on the posed mesh: the highest vertex of the arm's
bar beyond its hub, which is the top-face tip corner -- the fold the mechanism lifts, to compare
with :func:`vinedesign.model.fold.support_arm_tip_lift_mm`.

With ``tape.layers = "both"`` the states are the top station's cycle (the bottom one standing by)
and then the bottom station's (the top one standing by; never both at once), and in a bottom
state the lift is the bottom support arms' reflected: the depth of their lowest vertex beyond the
hub below the nip plane.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from vinedesign.assembly.assemble import CONTACTS, STATIC, Assembly, assemble, instance_keys
from vinedesign.device.layout import MX, MZ, State
from vinedesign.design import Design
from vinedesign.device import Device, derive
from vinedesign.errors import GeometryError
from vinedesign.kernel import Solid
from vinedesign.errors import DesignError, Problem

COLLISION_MM3 = 1e-3
GAP_SEARCH_MM = 10.0


@dataclass
class Collision:
    state: str
    a: str
    b: str
    volume_mm3: float


@dataclass
class Gap:
    state: str
    a: str
    b: str
    gap_mm: float


@dataclass
class StateReport:
    state: State
    collisions: list[Collision] = field(default_factory=list)
    contacts: list[Collision] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    tip_lift_mm: float = float("nan")


@dataclass
class AssemblyReport:
    design_hash: str
    states: list[StateReport]
    four_tapes: bool = False

    @property
    def collisions(self) -> list[Collision]:
        return [c for s in self.states for c in s.collisions]

    @property
    def ok(self) -> bool:
        return not self.collisions

    @property
    def min_gap_mm(self) -> float:
        gaps = [g.gap_mm for s in self.states for g in s.gaps]
        return min(gaps) if gaps else float("inf")

    @property
    def tip_lift_mm(self) -> float:
        """Support-arm tip lift in the fully induced state."""
        return max(s.tip_lift_mm for s in self.states)

    def as_dict(self) -> dict:
        return {
            "design_hash": self.design_hash,
            "ok": self.ok,
            "min_gap_mm": self.min_gap_mm,
            "support_arm_tip_lift_mm": self.tip_lift_mm,
            "states": [{
                "state": s.state.name,
                **({"station": s.state.station} if self.four_tapes else {}),
                "description": s.state.description,
                "support_arm_tip_lift_mm": s.tip_lift_mm,
                "collisions": [{"a": c.a, "b": c.b, "volume_mm3": c.volume_mm3,
                                "keys": sorted(set(instance_keys(c.a)) | set(instance_keys(c.b)))}
                               for c in s.collisions],
                "contacts": [{"a": c.a, "b": c.b, "volume_mm3": c.volume_mm3,
                              "reason": CONTACTS[frozenset({c.a, c.b})]} for c in s.contacts],
                "smallest_gaps": [{"a": g.a, "b": g.b, "gap_mm": g.gap_mm} for g in s.gaps],
            } for s in self.states],
        }


def _boxes_near(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], margin: float) -> bool:
    return bool(np.all(a[0] - margin <= b[1]) and np.all(b[0] - margin <= a[1]))


def measure_tip_lift_mm(arm: Solid, pivot_yz: tuple[float, float], hub_radius: float) -> float:
    """Highest z of the posed support arm's vertices farther from the pivot axis than its hub."""
    verts, _ = arm.arrays()
    r = np.hypot(verts[:, 1] - pivot_yz[0], verts[:, 2] - pivot_yz[1])
    beyond = verts[r > hub_radius + 1e-6, 2]
    if beyond.size == 0:
        raise DesignError([Problem("wrinkle_inducer.support_arm_length_mm", round(float(r.max()), 3),
                                   f"the support arm ends inside its own pivot hub (radius {hub_radius:g} mm), "
                                   "so it has no tip to lift the fold",
                                   f"an arm longer than the hub radius {hub_radius:g} mm")])
    return float(beyond.max())


def station_tip_lift_mm(arm: Solid, station, hub_radius: float) -> float:
    """The fold lift of a posed support arm of ``station``: :func:`measure_tip_lift_mm`, for the bottom
    station on the arm reflected back through the nip plane (its fold is lifted downwards)."""
    if station.mirrored:
        arm = arm.transform(MZ @ MX)  # a proper half turn about y: z -> -z (x -> -x does not change the heights)
    return measure_tip_lift_mm(arm, station.support_pivot if not station.mirrored else
                               (station.support_pivot[0], -station.support_pivot[1]), hub_radius)


def check_assembly(design: Design | Device, assembly: Assembly | None = None, keep_gaps: int = 5) -> AssemblyReport:
    """Check every state; ``keep_gaps`` smallest relative-motion gaps are kept per state."""
    dev = derive(design)
    asm = assembly or assemble(dev)
    groups = {i.name: i.group for i in asm.instances}
    static_cache: dict[frozenset, tuple[float, float | None]] = {}
    hub_r = dev.support_arm.hub_radius_mm
    reports = []
    lay = asm.layout
    for st in lay.states:
        posed = asm.posed(st)
        boxes = {n: s.bounds for n, s in posed.items()}
        rep = StateReport(st)
        gaps: list[Gap] = []
        for a, b in itertools.combinations(posed, 2):
            if not _boxes_near(boxes[a], boxes[b], GAP_SEARCH_MM):
                continue
            key = frozenset({a, b})
            moving = groups[a] != groups[b] and (groups[a] != STATIC or groups[b] != STATIC)
            both_static = groups[a] == STATIC and groups[b] == STATIC
            if both_static and key in static_cache:
                vol, gap = static_cache[key]
            else:
                vol = 0.0
                if _boxes_near(boxes[a], boxes[b], 0.0):
                    try:
                        vol = posed[a].intersection(posed[b], step="collision").volume
                    except GeometryError:  # the kernel refuses an empty result: no overlap
                        vol = 0.0
                gap = posed[a].min_gap(posed[b], GAP_SEARCH_MM) if moving and vol <= COLLISION_MM3 else None
                if both_static:
                    static_cache[key] = (vol, gap)
            if vol > COLLISION_MM3:
                (rep.contacts if key in CONTACTS else rep.collisions).append(Collision(st.name, a, b, vol))
            elif gap is not None and gap < GAP_SEARCH_MM and key not in CONTACTS:
                gaps.append(Gap(st.name, a, b, gap))
        rep.gaps = sorted(gaps, key=lambda g: g.gap_mm)[:keep_gaps]
        station = next(t for t in lay.stations if t.name == st.station)
        rep.tip_lift_mm = max(station_tip_lift_mm(posed[f"support_arm_{side}"], station, hub_r)
                              for side, _ in station.sides)
        reports.append(rep)
    return AssemblyReport(dev.hash, reports, lay.four_tapes)


def format_report(report: AssemblyReport, predicted_lift_mm: float | None = None) -> str:
    lines = []
    status_of = {id(s): "ok" if not s.collisions else f"{len(s.collisions)} COLLISION(S)" for s in report.states}
    # columns as wide as their longest entry (the bottom states' names are longer than the top ones')
    name_w = max([20] + [len(s.state.name) + 1 for s in report.states])
    status_w = max([16] + [len(v) + 1 for v in status_of.values()])
    for s in report.states:
        lines.append(f"{s.state.name:<{name_w}} {status_of[id(s)]:<{status_w}} tip lift {s.tip_lift_mm:7.3f} mm"
                     f"   ({s.state.description})")
        for c in s.collisions:
            keys = sorted(set(instance_keys(c.a)) | set(instance_keys(c.b)))
            lines.append(f"    collision  {c.a} x {c.b}: overlap {c.volume_mm3:.3f} mm^3 (keys that size or move them: "
                         f"{', '.join(keys)})")
        for c in s.contacts:
            lines.append(f"    contact    {c.a} x {c.b}: {c.volume_mm3:.3f} mm^3 ({CONTACTS[frozenset({c.a, c.b})]})")
        for g in s.gaps:
            lines.append(f"    gap        {g.a} - {g.b}: {g.gap_mm:.3f} mm")
    lines.append(f"fold lift of the support-arm tips (induced, measured on the mesh): {report.tip_lift_mm:.3f} mm"
                 + (f"; kinematic model: {predicted_lift_mm:.3f} mm" if predicted_lift_mm is not None else ""))
    lines.append("no collisions in any state" if report.ok else
                 f"{len(report.collisions)} collision(s): the design does not work as drawn")
    if math.isfinite(report.min_gap_mm):
        lines.append(f"smallest gap between parts that move relative to each other: {report.min_gap_mm:.3f} mm")
    return "\n".join(lines)
