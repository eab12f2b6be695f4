"""The simulated table: the world a closed loop is tested against. It alone owns the truth.

It listens to the board's own log (the events the firmware sends: each job's steps and the tube
it fed, :mod:`vinedesign.controller`), grows the body the way the wrinkle cycle does
(:mod:`vinedesign.model.cycle`: a wrinkle made at fed length ``F`` bends the body at
``F + fold_offset``) and turns each wrinkle by an angle drawn from the *true* turn model (mean
``max(0, base - decrement x streak)`` plus ``N(0, spread^2)``, seeded), which the loop does not
know. It renders camera frames of the table (:mod:`vinedesign.track.render`) for the tracker,
and it judges the run: contact of the body (centreline distance below the body radius) with any
obstacle or the table's bounds, measured with shapely on the map's own polygons.

The loop never reads this object's state; the tests and the run log compare with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.geometry as sg

from vinedesign.model.cycle import WrinkleCycle
from vinedesign.model.turns import SIDE_SIGN, TurnModel
from vinedesign.plan.geometry import Pose
from vinedesign.plan.maps import WorkspaceMap
from vinedesign.track.render import render_frame, scene_from_map


@dataclass
class TrueWrinkle:
    """One wrinkle as it happened: fed length when it was made, its tape, its true angle (deg)."""

    fed_mm: float
    tape: str
    angle_deg: float
    streak: int


@dataclass
class SimTable:
    """The truth of one simulated run (mm, deg CCW from +x).

    ``truth`` is the turn model the world draws angles from (with its spread); ``seed`` makes a
    run repeatable.
    """

    start: Pose
    truth: TurnModel
    cycle: WrinkleCycle
    wmap: WorkspaceMap | None = None
    body_width_mm: float = 66.8
    seed: int = 0
    fed_mm: float = 0.0
    wrinkles: list[TrueWrinkle] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        self._job_start: float | None = None
        self._geoms = None
        if self.wmap is not None:
            parts = [sg.Polygon(p) if not hasattr(p, "geom_type") else p for p in self._obstacles()]
            self._geoms = shapely.union_all(parts) if parts else None

    def _obstacles(self):
        return list(self.wmap.obstacles) if self.wmap is not None else []

    # -- the board's log ------------------------------------------------------------------
    def on_event(self, ev: dict) -> None:
        """Take one event of the board's log. A ``step`` event carries the feed since its job
        began (``grown_mm``, from the roller's encoder): a wrinkle step is made right then, at
        that feed; ``done`` or ``fault`` gives the job's whole feed. Live jobs (one step each)
        and programs read the same way."""
        self.events.append(dict(ev))
        kind = ev.get("ev")
        if kind == "step":
            if self._job_start is None:
                self._job_start = self.fed_mm
            if ev.get("op") == "wrinkle":
                self._wrinkle(str(ev.get("arg")), self._job_start + float(ev.get("grown_mm", 0.0) or 0.0))
        elif kind in ("done", "fault"):
            start = self.fed_mm if self._job_start is None else self._job_start
            self.fed_mm = start + float(ev.get("grown_mm", 0.0) or 0.0)
            self._job_start = None

    def _wrinkle(self, tape: str, fed_mm: float) -> None:
        streak = 0
        for w in reversed(self.wrinkles):
            if w.tape != tape:
                break
            streak += 1
        mean = self.truth.angle_deg(streak)
        angle = mean + (self.rng.normal(0.0, self.truth.spread_deg) if self.truth.spread_deg > 0 else 0.0)
        self.wrinkles.append(TrueWrinkle(fed_mm, tape, float(angle), streak))

    # -- the truth --------------------------------------------------------------------------
    def bends(self) -> list[tuple[float, TrueWrinkle]]:
        """Arc length of each bend already carried past the nip, with its wrinkle."""
        out = []
        for w in self.wrinkles:
            s = w.fed_mm + self.cycle.fold_offset_of(w.tape)
            if s <= self.fed_mm + 1e-9:
                out.append((s, w))
        return out

    def centreline(self) -> np.ndarray:
        """The grown body's centreline: start, each bend, tip (mm)."""
        pts = [self.start.xy.astype(float)]
        heading = self.start.heading_deg
        last = 0.0
        for s, w in self.bends() + [(self.fed_mm, None)]:
            h = math.radians(heading)
            pts.append(pts[-1] + (s - last) * np.array([math.cos(h), math.sin(h)]))
            last = s
            if w is not None:
                heading += SIDE_SIGN[w.tape] * w.angle_deg
        return np.vstack(pts)

    def tip(self) -> Pose:
        """The true tip pose."""
        pts = self.centreline()
        heading = self.start.heading_deg + sum(SIDE_SIGN[w.tape] * w.angle_deg for _, w in self.bends())
        return Pose(float(pts[-1, 0]), float(pts[-1, 1]), float(heading))

    def clearance_mm(self) -> float:
        """Body surface to the nearest obstacle or the bounds' edge (mm; negative = contact)."""
        if self.wmap is None:
            return math.inf
        line = sg.LineString(self.centreline()) if self.fed_mm > 0 else sg.Point(*self.start.xy)
        d = math.inf
        if self._geoms is not None:
            d = min(d, float(line.distance(self._geoms)))
        if self.wmap.bounds is not None:
            b = self.wmap.bounds if hasattr(self.wmap.bounds, "exterior") else sg.Polygon(self.wmap.bounds)
            inside = b.contains(line)
            edge = float(line.distance(b.exterior))
            d = min(d, edge if inside else -edge)
        return d - 0.5 * self.body_width_mm

    def in_contact(self) -> bool:
        return self.clearance_mm() < 0.0

    def scene(self, layout=None):
        """What a camera above the table sees now (:class:`vinedesign.track.render.TableScene`)."""
        tip = self.tip()
        empty = WorkspaceMap(())
        return scene_from_map(self.wmap or empty, (tip.x_mm, tip.y_mm, tip.heading_deg), self.centreline(),
                              layout=layout, body_width_mm=self.body_width_mm)

    def summary(self) -> dict:
        tip = self.tip()
        return {"fed_mm": round(self.fed_mm, 3), "wrinkles": len(self.wrinkles),
                "true_angles_deg": [round(w.angle_deg, 4) for w in self.wrinkles],
                "tip": {"x_mm": round(tip.x_mm, 3), "y_mm": round(tip.y_mm, 3), "heading_deg": round(tip.heading_deg, 4)},
                "clearance_mm": None if not math.isfinite(self.clearance_mm()) else round(self.clearance_mm(), 3),
                "truth": {"base_deg": self.truth.base_deg, "streak_decrement_deg": self.truth.streak_decrement_deg,
                          "spread_deg": self.truth.spread_deg, "seed": self.seed}}


class SimFrames:
    """A camera above the simulated table: each call renders a SYNTHETIC frame of the truth now
    (:func:`vinedesign.track.render.render_frame`: perspective, lens distortion, noise, blur,
    lighting drawn per frame from its own seeded generator)."""

    def __init__(self, world: SimTable, camera, layout, seed: int = 0, **effects):
        self.world, self.camera, self.layout, self.effects = world, camera, layout, effects
        self.rng = np.random.default_rng(seed + 7919)

    def __call__(self) -> np.ndarray:
        return render_frame(self.world.scene(self.layout), self.camera, self.rng, **self.effects)
