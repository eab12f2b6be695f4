"""Poses, the turn model, fixed-heading closure and body clearance for fixed-angle growth paths.

Conventions used across :mod:`vinedesign.plan`:

* positions in millimetres, headings in degrees counter-clockwise from +x;
* a *left* wrinkle turns the tip counter-clockwise (heading increases), a *right* wrinkle
  clockwise (heading decreases);
* a path with ``n`` wrinkles has ``n + 1`` straight segments; segment ``i`` has heading
  ``h_i`` and length ``l_i``; wrinkle ``k`` sits between segments ``k - 1`` and ``k``.

The closure linear program (docs/planning.md, section "Closure LP"): for fixed headings the tip
is ``start + sum_i l_i (cos h_i, sin h_i)``, linear in the lengths. Minimising ``sum_i l_i``
subject to reaching the goal and ``l_i >= b_i`` is an LP with two equality rows; writing
``l_i = b_i + t_i`` it becomes ``min sum t_i`` s.t. ``sum t_i u_i = r`` with
``r = goal - start - sum b_i u_i``, whose optimum is the gauge of the unit vectors' hull at
``r``: the two headings that bracket the direction of ``r`` carry all the extra length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np

from vinedesign.errors import VineDesignError
from vinedesign.model.turns import LEFT, RIGHT, SIDE_SIGN, TurnModel, same_side_streaks  # noqa: F401 (the one turn model)

#: Paper's planar turn angle (section MATHEMATICAL MODELING): theta' = theta * cos(45 deg) with the
#: quoted theta = 30.3 deg. (Its own formula theta = D * pi / L with D = 19 mm, L = 105 mm gives
#: 32.6 deg; the paper's figures are used as printed.)
PAPER_PLANAR_ANGLE_DEG = 21.44
#: The planner's stand-alone defaults, used only when a query is built without a design (the
#: commands take them from the design's device: its wrinkle cycle's advance and its inflated
#: diameter). An assumed minimum straight growth between wrinkles (the paper gives no figure):
DEFAULT_SPACING_MM = 150.0
#: and the inflated diameter of the paper's 105 mm lay-flat tube (half the circumference is the flat width).
DEFAULT_BODY_WIDTH_MM = 2.0 * 105.0 / math.pi
#: Number of wrinkles the free-space planner considers when no limit is given.
DEFAULT_MAX_TURNS = 24

#: Geometric tolerance in millimetres for "touching".
EPS_MM = 1e-6


class PlanInfeasible(VineDesignError):
    """The goal cannot be reached; ``reason`` is one of ``heading_unreachable``, ``blocked``,
    ``turn_limit``, ``no_path``, ``time_budget`` (the search's time budget ran out first)."""

    exit_code = 1

    def __init__(self, reason: str, message: str, tried: dict | None = None):
        self.reason = reason
        self.detail = message
        #: what the planner tried before giving up (search counters, limits), for the JSON error
        self.tried = dict(tried or {})
        super().__init__(f"goal infeasible ({reason}): {message}")


def wrap_deg(angle_deg):
    """Wrap an angle (scalar or array) in degrees to [-180, 180)."""
    return (np.asarray(angle_deg, dtype=float) + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class Pose:
    """Planar pose of the tip: position in mm, heading in degrees CCW from +x."""

    x_mm: float
    y_mm: float
    heading_deg: float

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x_mm, self.y_mm], dtype=float)


def streak_counts(sides: Sequence[str], initial_streak: tuple[str | None, int] = (None, 0)) -> list[int]:
    """Number of immediately preceding same-side wrinkles for each wrinkle of ``sides``
    (:func:`vinedesign.model.turns.same_side_streaks`, as ints)."""
    return [int(k) for k in same_side_streaks(sides, initial_streak)]


def final_streak(sides: Sequence[str], initial_streak: tuple[str | None, int] = (None, 0)) -> tuple[str | None, int]:
    """``initial_streak`` to use after executing ``sides`` (same convention as :func:`streak_counts`)."""
    prev, run = initial_streak
    for side in sides:
        if side == prev:
            run += 1
        else:
            prev, run = side, 1
    return prev, run


def headings_from_turns(start_heading_deg: float, sides: Sequence[str], angles_deg: Sequence[float]) -> np.ndarray:
    """Heading in degrees of each of the ``len(sides) + 1`` segments."""
    signed = np.array([SIDE_SIGN[s] for s in sides], dtype=float) * np.asarray(angles_deg, dtype=float)
    return start_heading_deg + np.concatenate([[0.0], np.cumsum(signed)])


def polyline(start_xy: Sequence[float], headings_deg: Sequence[float], lengths_mm: Sequence[float]) -> np.ndarray:
    """Centreline vertices (start, each wrinkle point, tip) as an ``(n + 2, 2)`` array in mm."""
    h = np.radians(np.asarray(headings_deg, dtype=float))
    steps = np.asarray(lengths_mm, dtype=float)[:, None] * np.column_stack([np.cos(h), np.sin(h)])
    return np.vstack([np.asarray(start_xy, dtype=float), np.asarray(start_xy, dtype=float) + np.cumsum(steps, axis=0)])


@dataclass(frozen=True)
class GrowthPath:
    """A planned body: straight segments joined by wrinkles.

    ``turn_angles_deg`` are the (unsigned, planning) angles of the wrinkles, so the headings are
    exactly those the planner assumed; ``lengths_mm`` has one more entry than ``sides``.
    """

    start: Pose
    sides: tuple[str, ...]
    turn_angles_deg: tuple[float, ...]
    lengths_mm: tuple[float, ...]
    planner: str = "optimal"
    stats: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if len(self.lengths_mm) != len(self.sides) + 1 or len(self.turn_angles_deg) != len(self.sides):
            raise ValueError("a path with n wrinkles needs n turn angles and n + 1 lengths")

    @property
    def turns(self) -> int:
        return len(self.sides)

    @property
    def length_mm(self) -> float:
        return float(sum(self.lengths_mm))

    def headings_deg(self) -> np.ndarray:
        return headings_from_turns(self.start.heading_deg, self.sides, self.turn_angles_deg)

    def points(self) -> np.ndarray:
        """Centreline vertices in mm: start, wrinkle points, tip."""
        return polyline(self.start.xy, self.headings_deg(), self.lengths_mm)

    def tip(self) -> Pose:
        p = self.points()[-1]
        return Pose(float(p[0]), float(p[1]), float(self.headings_deg()[-1]))

    def steps(self, decimals: int = 3) -> list[dict]:
        """The command program: ``grow`` (mm) and ``wrinkle`` (side) steps in order.

        Zero-length growth (a wrinkle right at the start, or ending on a wrinkle) is omitted.
        """
        out: list[dict] = []
        for i, length in enumerate(self.lengths_mm):
            if length > EPS_MM:
                out.append({"op": "grow", "length_mm": round(float(length), decimals)})
            if i < len(self.sides):
                out.append({"op": "wrinkle", "side": self.sides[i]})
        return out

    def with_lengths(self, lengths_mm: Iterable[float], planner: str | None = None) -> "GrowthPath":
        return GrowthPath(self.start, self.sides, self.turn_angles_deg, tuple(float(v) for v in lengths_mm),
                          planner or self.planner, dict(self.stats))


def segment_lower_bounds(n_turns: int, spacing_mm: float, first_mm: float = 0.0, last_mm: float = 0.0,
                         single_mm: float = 0.0) -> np.ndarray:
    """Lower bound of each of the ``n_turns + 1`` segment lengths.

    Between two wrinkles the body must grow at least ``spacing_mm``; before the first wrinkle at
    least ``first_mm`` and after the last at least ``last_mm``. A body without wrinkles has no
    wrinkle cycle: its single segment is bounded by ``single_mm`` only (0 from a fresh start,
    so a straight grow of any length is a body; it was ``max(first_mm, last_mm)``, which refused
    straight goals closer than 62.7 mm).
    """
    if n_turns == 0:
        return np.array([float(single_mm)])
    b = np.full(n_turns + 1, float(spacing_mm))
    b[0] = first_mm
    b[-1] = last_mm
    return b


def solve_closure(displacement_mm: Sequence[float], headings_deg: Sequence[float],
                  lower_mm: Sequence[float]) -> np.ndarray | None:
    """Shortest segment lengths with the given headings that move the tip by ``displacement_mm``.

    Exact closed form of the closure LP (module docstring): all segments at their lower bound
    except the first segment of each of the two headings that bracket the residual ``r``; those
    take ``t_lo = |r| sin(up) / sin(up - lo)`` and ``t_up = |r| sin(-lo) / sin(up - lo)``, where
    ``lo <= 0 <= up`` are the bracketing headings' angles relative to ``r``. Returns ``None`` when
    ``r`` is outside the cone of the headings (no bracket within 180 deg).
    """
    h = np.asarray(headings_deg, dtype=float)
    b = np.asarray(lower_mm, dtype=float)
    hr = np.radians(h)
    u = np.column_stack([np.cos(hr), np.sin(hr)])
    r = np.asarray(displacement_mm, dtype=float) - b @ u
    rn = float(math.hypot(r[0], r[1]))
    lengths = b.copy()
    if rn < 1e-9:
        return lengths
    delta = wrap_deg(h - math.degrees(math.atan2(r[1], r[0])))
    tol = 1e-9
    lo_mask = delta <= tol
    up_mask = delta >= -tol
    if not lo_mask.any() or not up_mask.any():
        return None
    i_lo = int(np.flatnonzero(lo_mask)[np.argmax(delta[lo_mask])])
    i_up = int(np.flatnonzero(up_mask)[np.argmin(delta[up_mask])])
    lo, up = min(delta[i_lo], 0.0), max(delta[i_up], 0.0)
    gap = up - lo
    if gap >= 180.0 - 1e-9:
        return None
    if gap < 1e-9:
        lengths[i_lo] += rn
        return lengths
    s = math.sin(math.radians(gap))
    lengths[i_lo] += rn * math.sin(math.radians(up)) / s
    lengths[i_up] += rn * math.sin(math.radians(-lo)) / s
    return lengths


def region_closure_batch(r0: np.ndarray, headings_deg: np.ndarray, valid: np.ndarray, radius_mm: float):
    """Closure LP to a goal *disc*, vectorised over rows: ``min sum t`` s.t. ``|sum t_i u_i - r0| <=
    radius``, ``t >= 0`` (docs/planning.md, "Goal region"), exact.

    ``r0`` (complex, one per row) is the residual with every segment at its lower bound,
    ``headings_deg`` the segments' headings (``valid`` marks the used columns). The optimum of a
    linear objective over the disc lies either inside the cone of two headings ``u_j, u_k``, where
    ``sum t = c.r`` with ``c.u_j = c.u_k = 1`` and the cheapest target is ``r0 - radius c/|c|`` (``c``
    along their bisector, ``|c| = 1 / cos(gap/2)``), or on one heading's ray, where the length is
    ``projection - sqrt(radius^2 - d^2)`` (``d`` the ray's distance from ``r0``). Every pair and
    every ray is a candidate and the cheapest wins, so the result is the LP's optimum. Returns
    ``(cost, i_a, t_a, i_b, t_b)``: the extra length ``t_a`` goes on column ``i_a`` and ``t_b`` on
    ``i_b`` (the first column among equal headings); ``cost`` is ``inf`` where the disc is out of
    reach.
    """
    r0 = np.asarray(r0, dtype=complex)
    h = np.asarray(headings_deg, dtype=float)
    nb, m = h.shape
    rows = np.arange(nb)
    th = np.radians(np.where(valid, h, 0.0))
    ux, uy = np.cos(th), np.sin(th)
    rx, ry = r0.real[:, None], r0.imag[:, None]
    rho = float(radius_mm)
    # rays: all the extra length on one heading
    proj = rx * ux + ry * uy
    dist = np.abs(ux * ry - uy * rx)
    half = np.sqrt(np.maximum(rho * rho - dist * dist, 0.0))
    ray_ok = valid & (dist <= rho + EPS_MM) & (proj + half >= -EPS_MM)
    ray_t = np.where(ray_ok, np.maximum(proj - half, 0.0), np.inf)
    # pairs: the cheapest target of the disc inside the cone of u_j, u_k. The gauge is the minimum
    # of the pieces of angularly adjacent headings (the hull's facets), so only those pairs are
    # needed: sort the headings by angle and pair each with the next (the last with the first)
    ang = np.where(valid, np.mod(h, 360.0), np.inf)
    order = np.argsort(ang, axis=1, kind="stable")
    count = valid.sum(axis=1)
    pos = np.arange(m)[None, :]
    nxt = np.where(pos + 1 < count[:, None], pos + 1, 0)
    jj = order
    kk = np.take_along_axis(order, nxt, axis=1)
    take = lambda a, idx: np.take_along_axis(a, idx, axis=1)   # noqa: E731
    uxj, uyj, uxk, uyk = take(ux, jj), take(uy, jj), take(ux, kk), take(uy, kk)
    sin_g = uxj * uyk - uyj * uxk
    cos_g = uxj * uxk + uyj * uyk
    pair_ok = (pos < count[:, None]) & (count[:, None] >= 2) & (sin_g > 1e-12)   # counter-clockwise, < 180 deg
    bx, by = uxj + uxk, uyj + uyk
    bn = np.maximum(np.hypot(bx, by), 1e-300)
    tx, ty = rx - rho * bx / bn, ry - rho * by / bn
    safe = np.where(pair_ok, sin_g, 1.0)
    tj = (tx * uyk - ty * uxk) / safe
    tk = (uxj * ty - uyj * tx) / safe
    pair_ok &= (tj >= -1e-9) & (tk >= -1e-9) & (cos_g > -1.0 + 1e-12)
    tj, tk = np.maximum(tj, 0.0), np.maximum(tk, 0.0)
    pair_t = np.where(pair_ok, tj + tk, np.inf)
    allc = np.concatenate([ray_t, pair_t], axis=1)
    best = np.argmin(allc, axis=1)
    cost = allc[rows, best]
    is_ray = best < m
    pi = np.where(is_ray, 0, best - m)
    i_a = np.where(is_ray, best, jj[rows, pi])
    t_a = np.where(is_ray, ray_t[rows, np.minimum(best, m - 1)], tj[rows, pi])
    i_b = np.where(is_ray, best, kk[rows, pi])
    t_b = np.where(is_ray, 0.0, tk[rows, pi])
    inside = np.abs(r0) <= rho
    cost = np.where(inside, 0.0, cost)
    t_a = np.where(inside | ~np.isfinite(cost), 0.0, t_a)
    t_b = np.where(inside | ~np.isfinite(cost), 0.0, t_b)
    # the first column among equal headings carries the length (the tip does not depend on which)
    i_a = np.argmax(valid & (np.abs(wrap_deg(h - h[rows, i_a][:, None])) < 1e-9), axis=1)
    i_b = np.argmax(valid & (np.abs(wrap_deg(h - h[rows, i_b][:, None])) < 1e-9), axis=1)
    return cost, i_a, t_a, i_b, t_b


def planning_radius_mm(goal_tolerance_mm: float) -> float:
    """Radius of the goal disc the planners aim at: the tolerance less 1e-7 mm, so that rounding
    keeps the tip inside it; 0 (the exact closure) for tolerances of 1 um or less."""
    tol = float(goal_tolerance_mm)
    return tol - 1e-7 if tol > 1e-6 else 0.0


def solve_closure_region(displacement_mm: Sequence[float], headings_deg: Sequence[float],
                         lower_mm: Sequence[float], radius_mm: float) -> np.ndarray | None:
    """Shortest segment lengths with the given headings whose tip ends within ``radius_mm`` of
    ``displacement_mm`` (:func:`region_closure_batch` for one body; :func:`solve_closure` when the
    radius is 0). ``None`` when the disc is out of the headings' reach."""
    if radius_mm <= 0.0:
        return solve_closure(displacement_mm, headings_deg, lower_mm)
    h = np.asarray(headings_deg, dtype=float)
    b = np.asarray(lower_mm, dtype=float)
    hr = np.radians(h)
    r = np.asarray(displacement_mm, dtype=float) - b @ np.column_stack([np.cos(hr), np.sin(hr)])
    cost, i_a, t_a, i_b, t_b = region_closure_batch(np.array([complex(r[0], r[1])]), h[None, :],
                                                    np.ones((1, h.size), dtype=bool), radius_mm)
    if not np.isfinite(cost[0]):
        return None
    lengths = b.copy()
    lengths[int(i_a[0])] += float(t_a[0])
    lengths[int(i_b[0])] += float(t_b[0])
    return lengths


# ---------------------------------------------------------------------------------------------
# Distances between segments (vectorised), used for the body's self-clearance.

def _segment_distance_xy(ax0, ay0, ax1, ay1, bx0, by0, bx1, by1) -> np.ndarray:
    """Distances between segments ``a`` and ``b`` given as 1-D coordinate arrays (same length):
    the smaller of the four endpoint-to-segment distances, or 0 where they cross properly."""
    m = ax0.shape[0]
    px = np.concatenate([ax0, ax1, bx0, bx1])
    py = np.concatenate([ay0, ay1, by0, by1])
    sx = np.concatenate([bx0, bx0, ax0, ax0])
    sy = np.concatenate([by0, by0, ay0, ay0])
    ex = np.concatenate([bx1, bx1, ax1, ax1]) - sx
    ey = np.concatenate([by1, by1, ay1, ay1]) - sy
    px -= sx
    py -= sy
    den = ex * ex + ey * ey
    t = np.minimum(np.maximum((px * ex + py * ey) / np.maximum(den, 1e-300), 0.0), 1.0)
    dx = px - t * ex
    dy = py - t * ey
    d = np.sqrt((dx * dx + dy * dy).reshape(4, m).min(axis=0))
    # proper crossing: each segment's endpoints strictly on both sides of the other's line
    c = (ex * py - ey * px).reshape(4, m)   # b-line vs a0, a1; a-line vs b0, b1
    return np.where((c[0] * c[1] < 0.0) & (c[2] * c[3] < 0.0), 0.0, d)


def segment_segment_distance(a0, a1, b0, b1) -> np.ndarray:
    """Minimum distance between segments ``a0-a1`` and ``b0-b1`` (broadcast over leading axes).

    The smaller of the four endpoint-to-segment distances, or 0 where the segments cross. The
    four point-segment distances are computed in one stacked pass (this is the inner loop of the
    self-clearance checks, where numpy's per-call overhead dominates).
    """
    a0, a1, b0, b1 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a0, a1, b0, b1)))
    shape = a0.shape[:-1]
    a0, a1, b0, b1 = (v.reshape(-1, 2) for v in (a0, a1, b0, b1))
    d = _segment_distance_xy(a0[:, 0], a0[:, 1], a1[:, 0], a1[:, 1], b0[:, 0], b0[:, 1], b1[:, 0], b1[:, 1])
    return d.reshape(shape)


@lru_cache(maxsize=128)
def _pair_indices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Segment pairs ``(i, j)`` with ``j >= i + 2`` of a polyline with ``n`` segments, with
    ``i + 1`` and ``j + 1`` (the segments' end vertices)."""
    ii, jj = np.triu_indices(n, k=2)
    return ii, jj, ii + 1, jj + 1


def _without_repeats(pts: np.ndarray) -> np.ndarray:
    """The polyline without zero-length segments (consecutive vertices within ``EPS_MM``)."""
    if pts.shape[0] < 2:
        return pts
    step = np.hypot(pts[1:, 0] - pts[:-1, 0], pts[1:, 1] - pts[:-1, 1])
    return pts if (step > EPS_MM).all() else pts[np.concatenate([[True], step > EPS_MM])]


def self_clearance_mm(points: np.ndarray, body_width_mm: float) -> float:
    """Smallest surface gap between non-neighbouring parts of the body, in mm (inf if none).

    Rule (docs/planning.md, "Self-collision"): segments ``i`` and ``j >= i + 2`` are compared
    when the centreline between them (segments ``i+1 .. j-1``) is at least one body width long;
    closer pairs are the same bend of the tube. The gap is centreline distance minus the width;
    a negative value means the body crosses or touches itself. Zero-length segments (a wrinkle at
    the start or at the tip repeats a vertex) are dropped first: counted as segments they made a
    point of the neighbouring segment look like a separate part of the body.
    """
    pts = _without_repeats(np.asarray(points, dtype=float))
    n = pts.shape[0] - 1
    if n < 3:
        return math.inf
    x = pts[:, 0]
    y = pts[:, 1]
    dx = x[1:] - x[:-1]
    dy = y[1:] - y[:-1]
    cum = np.concatenate([[0.0], np.cumsum(np.sqrt(dx * dx + dy * dy))])
    ii, jj, i1, j1 = _pair_indices(n)
    keep = cum[jj] - cum[i1] >= body_width_mm - EPS_MM
    if not keep.any():
        return math.inf
    ii, jj, i1, j1 = ii[keep], jj[keep], i1[keep], j1[keep]
    d = _segment_distance_xy(x[ii], y[ii], x[i1], y[i1], x[jj], y[jj], x[j1], y[j1])
    return float(d.min() - body_width_mm)


def body_clear_of_itself(points: np.ndarray, body_width_mm: float, spacing_mm: float) -> bool:
    """Whether the body keeps a positive gap to itself (rule of :func:`self_clearance_mm`).

    Fast path: if every heading lies within ``+/- phi`` of one direction, two centreline points
    an arc length ``D`` apart are at least ``D cos(phi)`` apart, and compared pairs are at least
    one interior segment (``spacing_mm``) apart along the arc; so ``spacing_mm * cos(phi) >
    width`` proves clearance without pairwise distances.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < 4:
        return True
    dx = pts[1:, 0] - pts[:-1, 0]
    dy = pts[1:, 1] - pts[:-1, 1]
    use = dx * dx + dy * dy > EPS_MM * EPS_MM
    if np.count_nonzero(use) <= 2:
        return True
    h = np.arctan2(dy[use], dx[use])
    turn = np.concatenate([[0.0], np.cumsum((np.diff(h) + math.pi) % (2.0 * math.pi) - math.pi)])
    half_span = 0.5 * float(turn.max() - turn.min())
    if half_span < 0.5 * math.pi and max(spacing_mm, body_width_mm) * math.cos(half_span) > body_width_mm + EPS_MM:
        return True
    return self_clearance_mm(pts, body_width_mm) > EPS_MM


def new_runs_self_clearance_mm(points: np.ndarray, seg_start: np.ndarray, seg_ends: np.ndarray,
                               body_width_mm: float) -> np.ndarray:
    """Self-clearance gap (mm) of candidate segments from one start point appended after the
    polyline ``points`` (the runs of one search expansion), in one vectorised pass: the rule of
    :func:`self_clearance_mm`, only the pairs involving a new segment; one gap per row of ``seg_ends``."""
    pts = _without_repeats(np.asarray(points, dtype=float))
    ends = np.atleast_2d(np.asarray(seg_ends, dtype=float))
    k = ends.shape[0]
    if len(pts) < 3 or k == 0:
        return np.full(k, math.inf)
    x = pts[:, 0]
    y = pts[:, 1]
    dx = x[1:] - x[:-1]
    dy = y[1:] - y[:-1]
    seg_len = np.sqrt(dx * dx + dy * dy)
    tail = np.concatenate([np.cumsum(seg_len[::-1])[::-1][1:], [0.0]])
    idx = np.flatnonzero(tail >= body_width_mm - EPS_MM)
    if idx.size == 0:
        return np.full(k, math.inf)
    m = idx.size
    ii = np.tile(idx, k)
    d = _segment_distance_xy(x[ii], y[ii], x[ii + 1], y[ii + 1], np.full(m * k, float(seg_start[0])),
                             np.full(m * k, float(seg_start[1])), np.repeat(ends[:, 0], m), np.repeat(ends[:, 1], m))
    return d.reshape(k, m).min(axis=1) - body_width_mm
