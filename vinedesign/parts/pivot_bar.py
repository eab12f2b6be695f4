"""The shared shape of every pivoted arm: a bar with a hub on its pivot axis.

Local frame (the arm's ``pivot`` frame): the pivot axis is the local x axis; the bar runs along
+y from the pivot to its tip; its *face line* (the top face of a support arm, the pad face of a
bonding or compensation arm) is the plane z = 0 and contains the pivot axis; the bar's body lies
on one side of it (``body_side`` -1: below, +1: above). The hub, a cylinder about the pivot axis,
carries the pin bore (pin plus the fit clearance, circumscribed). Frames: ``pivot`` (identity)
and ``tip`` (the face-line tip corner, at y = length).
"""

from __future__ import annotations

import math

import numpy as np

from vinedesign.kernel import Kernel, Solid, arc_points
from vinedesign.sizes.pivot_bar import PivotBarDims

#: maps a (u, v) outline extruded along w onto (x = w, y = u, z = v)
YZ_PLANE = np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


def build_pivot_bar(k: Kernel, d: PivotBarDims) -> Solid:
    z0 = -d.thickness_mm if d.body_side < 0 else 0.0
    bar = k.box((d.width_mm, d.length_mm, d.thickness_mm), step="bar").translate((-d.width_mm / 2, 0.0, z0))
    hub = k.cylinder(d.hub_radius_mm, d.width_mm, step="hub", center=True).rotate((0, 90, 0))
    hub = _flush_with_back_face(k, hub, d)
    bore = k.hole(d.pin_bore_diameter_mm / 2, d.width_mm + 2.0, step="pin bore", center=True).rotate((0, 90, 0))
    return bar.union(hub, step="join hub").difference(bore, step="cut pin bore")


def _flush_with_back_face(k: Kernel, hub: Solid, d: PivotBarDims) -> Solid:
    """Cut the hub flush with the bar's back face where it stands proud of it by less than a wall.

    (issue 11) A hub slightly larger than the bar is thick stood 0.2 mm beyond the support arm's
    flat underside, so that face never lay on a bed or a mating face; the cut leaves the bore's
    wall at least ``hub_radius - thickness`` thick (the loader's rules keep it printable)."""
    back = -d.thickness_mm if d.body_side < 0 else d.thickness_mm
    proud = d.hub_radius_mm - d.thickness_mm
    if not 0.0 < proud < d.hub_radius_mm - d.pin_bore_diameter_mm / 2.0:
        return hub
    r, w = d.hub_radius_mm, d.width_mm
    keep = k.box((w + 2.0, 2 * r + 2.0, 2 * r + 2.0), step="hub flush with the back face").translate(
        (-w / 2 - 1.0, -r - 1.0, back - (2 * r + 2.0) if back > 0 else back))
    return hub.intersection(keep, step="hub flush with the back face")


def stadium(length: float, radius: float, chord_error: float) -> np.ndarray:
    """Outline (u, v) of a slot shape from (0, 0) to (length, 0) with round ends of ``radius``."""
    right = arc_points(radius, -math.pi / 2, math.pi / 2, chord_error) + np.array([length, 0.0])
    left = arc_points(radius, math.pi / 2, 3 * math.pi / 2, chord_error)
    return np.vstack([right, left])


def build_link_plate(k: Kernel, length: float, radius: float, thickness: float, hole_radii: tuple[float, float],
                     step: str) -> Solid:
    """A flat link in the local (y, z) plane, x in [0, thickness], holes at y = 0 and y = length."""
    plate = k.extrude([stadium(length, radius, k.chord_error_mm)], thickness, step=step).transform(YZ_PLANE)
    holes = []
    for r, y in zip(hole_radii, (0.0, length)):
        if r > 0:
            holes.append(k.hole(r, thickness + 2.0, step=f"{step} hole", center=True).rotate((0, 90, 0)).translate(
                (thickness / 2, y, 0.0)))
    return plate.difference(*holes, step=f"{step} holes") if holes else plate
