"""Cutters shaped for printing without supports (issue 24): teardrop bores and peaked slots.

An FDM printer lays each layer on the one below; a surface that faces down more steeply than the
printer's overhang limit (45 deg from the vertical on every shipped profile) needs supports, and a
support in a bore spoils its fit. The frame's horizontal bores and its open slots (head pockets,
nut traps) are therefore cut with tops that never face down more steeply than ``PEAK_DEG`` from
the vertical:

* a *teardrop* bore: the round (circumscribed) polygon up to the points where its facets reach
  ``PEAK_DEG`` from the vertical, then two straight flanks tangent to it that meet above the axis,
  at ``r_c / sin(PEAK_DEG)`` from it (``r_c`` the circumscribed radius). Every point of the round
  bore stays inside it, so the fit (the bottom and the sides, where a pin or a bearing bears) is
  the round bore's; only the clearance above the top grows;
* a *peaked* slot: the box with a gable roof above it, ridge along the slot's open direction,
  flanks at ``PEAK_DEG`` from the vertical, so the slot's width and height are the box's.

``PEAK_DEG`` is 42 deg, under the 45 deg limit by a margin so that faces at the limit are not
decided by rounding. Source: the usual design-for-FDM practice (teardrop holes, e.g. BOSL2's
``teardrop()``); the angle is the slicer's own threshold (PrusaSlicer: 45 deg from the horizontal).
"""

from __future__ import annotations

import math

import numpy as np

from vinedesign.kernel import Kernel, Solid, circumscribed_radius

#: Flank angle of teardrop tops and slot roofs, from the vertical (deg); below the 45 deg limit.
PEAK_DEG = 42.0


def ledge_cone(step_mm: float, room_mm: float, peak_deg: float = PEAK_DEG) -> tuple[float, float]:
    """(rise, run) in mm of the cone that replaces a downward ledge ``step_mm`` wide, its face at
    ``peak_deg`` from the vertical, rising at most ``room_mm`` (past that it ends in a smaller ledge)."""
    rise = min(step_mm / math.tan(math.radians(peak_deg)), room_mm)
    return rise, rise * math.tan(math.radians(peak_deg))


def teardrop_outline(radius: float, segments: int, peak_deg: float = PEAK_DEG) -> np.ndarray:
    """A teardrop in the (u, v) plane, tip toward +v, circumscribing the circle of ``radius``.

    The points are the regular ``segments``-gon's vertices (on the circumscribed circle) from
    ``180 - peak_deg`` round through -v to ``peak_deg``, the flanks' tangent points at those two
    angles, and the tip at ``r_c / sin(peak_deg)`` above the centre."""
    rc = circumscribed_radius(radius, segments)
    b = math.radians(peak_deg)
    step = 2 * math.pi / segments
    # the regular polygon's own vertices (so its widest and lowest points are the round bore's),
    # from the tangent point at pi - b round through the bottom to the one at b
    i = np.arange(math.floor((-math.pi - b) / step) + 1, math.ceil(b / step))
    t = np.concatenate([[-math.pi - b], i * step, [b]])
    arc = np.column_stack([rc * np.cos(t), rc * np.sin(t)])
    return np.vstack([[0.0, rc / math.sin(b)], arc])


def teardrop_hole(k: Kernel, radius: float, axis: str, start: float, stop: float, at: tuple[float, float],
                  step: str) -> Solid:
    """A bore cutter of at least ``radius`` along the horizontal ``axis`` ('x' or 'y') from ``start``
    to ``stop``, through ``at`` = the other horizontal coordinate and z, tip toward +z."""
    n = k.segments(radius)
    prism = k.extrude([teardrop_outline(radius, n)], stop - start, step=step)  # along +w, tip +v
    m = np.zeros((4, 4))
    m[3, 3] = 1.0
    if axis == "x":  # u -> y, v -> z, w -> x
        m[1, 0], m[2, 1], m[0, 2] = 1.0, 1.0, 1.0
        m[:3, 3] = (start, at[0], at[1])
    elif axis == "y":  # u -> x, v -> z, w -> -y (a proper rotation), then shifted to start
        m[0, 0], m[2, 1], m[1, 2] = 1.0, 1.0, -1.0
        m[:3, 3] = (at[0], stop, at[1])
    else:
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    return prism.transform(m)


def peaked_box(k: Kernel, lo: tuple[float, float, float], hi: tuple[float, float, float], ridge: str,
               step: str, peak_deg: float = PEAK_DEG) -> Solid:
    """The box ``lo``..``hi`` with a gable roof on its top, ridge along ``ridge`` ('x' or 'y'):
    one extrusion of the pentagon (the box's section and the roof's triangle) along the ridge."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    across, along = (1, 0) if ridge == "x" else (0, 1)
    half = (hi[across] - lo[across]) / 2
    rise = half / math.tan(math.radians(peak_deg))
    height = hi[2] - lo[2]
    pentagon = np.array([[-half, 0.0], [half, 0.0], [half, height], [0.0, height + rise], [-half, height]])
    prism = k.extrude([pentagon], hi[along] - lo[along], step=step)  # (u, v) = (across, z), w = along
    m = np.zeros((4, 4))
    m[3, 3] = 1.0
    centre = (lo[across] + hi[across]) / 2
    if ridge == "x":  # u -> y, v -> z, w -> x
        m[1, 0], m[2, 1], m[0, 2] = 1.0, 1.0, 1.0
        m[:3, 3] = (lo[0], centre, lo[2])
    else:  # u -> x, v -> z, w -> -y
        m[0, 0], m[2, 1], m[1, 2] = 1.0, 1.0, -1.0
        m[:3, 3] = (centre, hi[1], lo[2])
    return prism.transform(m)
