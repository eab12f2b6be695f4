"""Clearance that survives the turn spread: a lower bound on the probability that the body misses
every obstacle, from the heading errors of the wrinkles propagated along the body.

Model (docs/planning.md, "Robust clearance"). Wrinkle ``k`` turns by its planned angle plus an
independent error ``e_k ~ N(0, sigma^2)`` (the turn model's ``spread_deg``). Growth is exact, so
to first order the error of wrinkle ``k`` rotates everything grown after it about the wrinkle
point ``w_k``: a body point ``x`` moves by

    delta(x) = sum_{k before x} e_k J (x - w_k),      J = rotation by +90 deg,

a zero-mean Gaussian with covariance ``sigma^2 sum_k J v_k v_k^T J^T`` (``v_k = x - w_k``): the
linearised covariance propagation of LQG-MP (van den Berg, Abbeel, Goldberg, IJRR 2011) for a
motion whose only noise is the turn at each wrinkle. Its standard deviation in the worst
direction is ``s(x) = sigma sqrt(lambda_max(sum_k v_k v_k^T))``.

Chance constraint per segment and obstacle piece (Blackmore, Ono, Williams, "Chance-constrained
optimal path planning with obstacles", IEEE T-RO 27(6), 2011: risk bounded per constraint and
summed with Boole's inequality). A segment ``a-b`` at distance ``D`` from a convex piece ``P``
has a separating direction ``n`` with ``n.x + D <= n.y`` for every ``x`` on the segment and ``y``
in ``P``. The displaced segment (delta is affine along a segment) keeps ``r`` (the body radius,
plus any margin) from ``P`` unless ``n.delta(a) >= d`` or ``n.delta(b) >= d`` with
``d = D - r``, so

    P(segment hits P) <= Q(d / s(a)) + Q(d / s(b)),     Q the normal upper tail,

and the body hits some obstacle with probability at most the sum over all pairs. The reported
``clear_probability`` is one minus that sum: a lower bound, checked by Monte Carlo in the tests.
Pieces are the convex obstacles themselves, the edges of non-convex ones and the edges of the
workspace bounds (a body point that comes within ``r`` of an obstacle or of the wall comes within
``r`` of one of its boundary edges). Pairs further than ``Z_CUT`` standard deviations are left out
(their terms are below 1e-9 each).

Closed loop (``closed_loop=True``, docs/planning.md, "Closed-loop chance constraint"). When the
tip pose is measured after every wrinkle and the rest is replanned from it, segment ``i`` is
grown on the heading its wrinkle gave it, which no replan can change before the next wrinkle,
from a pose known up to the measurement error. Assuming each replan keeps the rest's nominal
path (the receding-horizon reading of a chance constraint: each replan bounds the risk of what
is grown before the next measurement; Ono, "Closed-loop chance-constrained MPC with
probabilistic resolvability", IEEE CDC 2012), a point ``x`` of segment ``i >= 1`` moves by

    delta(x) = (e_i + m_h) J (x - w_i) + m_p,

``e_i ~ N(0, sigma^2)`` the error of the wrinkle at its start, ``m_h ~ N(0, sigma_m^2)`` the
heading and ``m_p ~ N(0, sigma_p^2 I)`` the position error of the measurement the replan
started from; segment 0 carries the measurement error only (lever arm from the start). The
moment matrix is ``(sigma^2 + sigma_m^2) v v^T + sigma_p^2 I`` with ``v = x - w_i``, and the
same per-segment bound and Boole sum follow.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from vinedesign.plan.geometry import SIDE_SIGN
from shapely.geometry import LineString
from shapely.strtree import STRtree

def _upper_tail(z: np.ndarray) -> np.ndarray:
    """Standard normal upper tail ``Q(z) = erfc(z / sqrt 2) / 2`` (math.erfc; importing
    scipy.special costs more than a whole query)."""
    return np.fromiter((0.5 * math.erfc(v * _SQRT_HALF) for v in np.ravel(z)), dtype=float, count=np.size(z))


_SQRT_HALF = math.sqrt(0.5)
#: Pairs whose clearance is more than this many standard deviations contribute Q(8) = 6e-16.
Z_CUT = 8.0


class ObstaclePieces:
    """The convex pieces a body must keep ``radius_mm`` from, with an R-tree (built once per map)."""

    def __init__(self, wmap, radius_mm: float):
        pieces = []
        for poly in wmap.obstacles:
            hull = poly.convex_hull
            if poly.interiors or hull.area - poly.area > 1e-9 * max(hull.area, 1.0):
                c = np.asarray(poly.exterior.coords)[:, :2]
                pieces += [LineString(c[i:i + 2]) for i in range(len(c) - 1)]
                for ring in poly.interiors:
                    c = np.asarray(ring.coords)[:, :2]
                    pieces += [LineString(c[i:i + 2]) for i in range(len(c) - 1)]
            else:
                pieces.append(poly)
        if wmap.bounds is not None:
            for ring in [wmap.bounds.exterior, *wmap.bounds.interiors]:
                c = np.asarray(ring.coords)[:, :2]
                pieces += [LineString(c[i:i + 2]) for i in range(len(c) - 1)]
        self.geoms = np.array(pieces, dtype=object)
        self.tree = STRtree(self.geoms) if pieces else None
        self.radius_mm = float(radius_mm)


def _moments(points: np.ndarray, wrinkles: np.ndarray) -> np.ndarray:
    """``sum_k v_k v_k^T`` as ``(xx, yy, xy)`` per row of ``points``, ``v_k = x - w_k``."""
    pts = np.atleast_2d(points)
    if wrinkles.shape[0] == 0:
        return np.zeros((pts.shape[0], 3))
    v = pts[:, None, :] - wrinkles[None, :, :]
    return np.stack([(v[..., 0] ** 2).sum(axis=1), (v[..., 1] ** 2).sum(axis=1),
                     (v[..., 0] * v[..., 1]).sum(axis=1)], axis=1)


def _worst(m: np.ndarray) -> np.ndarray:
    """``sqrt(lambda_max)`` of the 2 x 2 moment matrices ``(xx, yy, xy)``."""
    xx, yy, xy = m[:, 0], m[:, 1], m[:, 2]
    return np.sqrt(np.maximum(0.5 * (xx + yy + np.sqrt((xx - yy) ** 2 + 4.0 * xy * xy)), 0.0))


def _along(m: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Standard deviation (per unit sigma) of ``n . delta``: ``delta`` is ``sum_k e_k J v_k``, so
    ``n . J v = v x n`` and the variance is ``t^T M t`` with ``t = (n_y, -n_x)``."""
    tx, ty = n[:, 1], -n[:, 0]
    return np.sqrt(np.maximum(tx * tx * m[:, 0] + ty * ty * m[:, 1] + 2.0 * tx * ty * m[:, 2], 0.0))


def worst_std(points: np.ndarray, wrinkles: np.ndarray, sigma_rad: float) -> np.ndarray:
    """``s(x)`` (mm): standard deviation of each row of ``points``'s displacement in its worst
    direction, given the wrinkle points before all of them."""
    return sigma_rad * _worst(_moments(points, wrinkles))


def _pair_risk(pieces: ObstaclePieces, a: np.ndarray, b: np.ndarray, ma: np.ndarray, mb: np.ndarray,
               sigma_rad: float) -> np.ndarray:
    """Risk bound of each segment ``a[i]-b[i]`` summed over the pieces near it; ``ma``, ``mb`` are
    the moment matrices at its ends. Each pair uses the standard deviation along its separating
    direction (closest points of the segment and the piece, from shapely)."""
    m = a.shape[0]
    out = np.zeros(m)
    if pieces.tree is None or m == 0 or sigma_rad <= 0.0:
        return out
    # sqrt(trace) >= sqrt(lambda_max): a cheap, safe reach for the R-tree query
    smax = sigma_rad * np.sqrt(np.maximum(ma[:, 0] + ma[:, 1], mb[:, 0] + mb[:, 1]))
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    rows, piece = pieces.tree.query(lines, predicate="dwithin", distance=pieces.radius_mm + Z_CUT * smax)
    if rows.size == 0:
        return out
    link = shapely.get_coordinates(shapely.shortest_line(lines[rows], pieces.geoms[piece])).reshape(-1, 2, 2)
    p0 = link[:, 0]
    gap = link[:, 1] - p0
    dist = np.sqrt(np.einsum("ij,ij->i", gap, gap))
    n = gap / np.maximum(dist, 1e-12)[:, None]
    # distance of each end to the separating line (offset by the radius): d at the closest point,
    # more at an end that lies back from it (the gap is affine along the segment, like delta)
    d = dist - pieces.radius_mm
    ends = np.concatenate([a[rows], b[rows]])
    nn = np.concatenate([n, n])
    d_end = np.concatenate([d, d]) + np.einsum("ij,ij->i", nn, np.concatenate([p0, p0]) - ends)
    s_end = sigma_rad * _along(np.concatenate([ma[rows], mb[rows]]), nn)
    z = np.where(s_end > 0, d_end / np.maximum(s_end, 1e-300), np.where(d_end > 0, np.inf, -np.inf))
    live = np.flatnonzero(z < Z_CUT)
    if live.size:
        np.add.at(out, np.concatenate([rows, rows])[live], _upper_tail(z[live]))
    return out


def _closed_moments(points: np.ndarray, pivot: np.ndarray, turn_var: float, meas_std_mm: float) -> np.ndarray:
    """Moments (per unit variance, ``(xx, yy, xy)``) of the closed-loop displacement of ``points``
    about the one ``pivot``: ``turn_var v v^T + sigma_p^2 I`` with ``v = x - pivot`` (variances in
    rad^2 and mm^2; the caller passes sigma = 1)."""
    v = np.atleast_2d(points) - np.asarray(pivot, dtype=float)[None, :]
    p2 = float(meas_std_mm) ** 2
    return np.stack([turn_var * v[:, 0] ** 2 + p2, turn_var * v[:, 1] ** 2 + p2, turn_var * v[:, 0] * v[:, 1]], axis=1)


def runs_risk(pieces: ObstaclePieces | None, wrinkles: np.ndarray, start: np.ndarray, ends: np.ndarray,
              sigma_rad: float, *, closed_loop: bool = False, measurement_std_mm: float = 0.0,
              measurement_std_rad: float = 0.0) -> np.ndarray:
    """Risk bound of each straight run ``start -> ends[i]`` grown after the wrinkle points
    ``wrinkles`` (the runs of one search expansion). Open loop: every wrinkle so far moves the
    run; closed loop: only the last one (at ``start``, or none at the start of the body) plus
    the measurement error (module docstring)."""
    ends = np.atleast_2d(ends)
    if pieces is None or sigma_rad <= 0.0:
        return np.zeros(ends.shape[0])
    if closed_loop:
        turn_var = (sigma_rad ** 2 if wrinkles.shape[0] else 0.0) + measurement_std_rad ** 2
        if turn_var <= 0.0 and measurement_std_mm <= 0.0:
            return np.zeros(ends.shape[0])
        pivot = wrinkles[-1] if wrinkles.shape[0] else start
        mom = _closed_moments(np.vstack([start[None, :], ends]), pivot, turn_var, measurement_std_mm)
        sigma = 1.0
    else:
        if wrinkles.shape[0] == 0:
            return np.zeros(ends.shape[0])
        mom = _moments(np.vstack([start[None, :], ends]), wrinkles)
        sigma = sigma_rad
    a = np.ascontiguousarray(np.broadcast_to(start, ends.shape))
    return _pair_risk(pieces, a, ends, np.broadcast_to(mom[0], (ends.shape[0], 3)), mom[1:], sigma)


def path_segment_risks(pieces: ObstaclePieces | None, points: np.ndarray, sigma_rad: float,
                       first_segment: int = 0, *, closed_loop: bool = False, measurement_std_mm: float = 0.0,
                       measurement_std_rad: float = 0.0) -> np.ndarray:
    """Risk bound of every segment of a centreline ``points`` (start, wrinkle points, tip; a
    wrinkle at the start or at the tip repeats a vertex), from ``first_segment`` on.

    Open loop: segment ``i`` (from ``points[i]`` to ``points[i + 1]``) is moved by the wrinkles
    at ``points[1..i]``; the first segment is exact (no wrinkle before it). Closed loop: segment
    ``i >= 1`` by the wrinkle at ``points[i]`` and the measurement, segment 0 by the measurement
    only (module docstring).
    """
    pts = np.asarray(points, dtype=float)
    n = pts.shape[0] - 1
    if closed_loop:
        count = max(n - int(first_segment), 0)
        if pieces is None or sigma_rad <= 0.0 or count == 0:
            return np.zeros(count)
        seg = np.arange(int(first_segment), n)
        var = np.where(seg >= 1, sigma_rad ** 2, 0.0) + measurement_std_rad ** 2
        p2 = float(measurement_std_mm) ** 2
        piv = pts[seg]
        va, vb = pts[seg] - piv, pts[seg + 1] - piv
        ma = np.stack([var * va[:, 0] ** 2 + p2, var * va[:, 1] ** 2 + p2, var * va[:, 0] * va[:, 1]], axis=1)
        mb = np.stack([var * vb[:, 0] ** 2 + p2, var * vb[:, 1] ** 2 + p2, var * vb[:, 0] * vb[:, 1]], axis=1)
        live = (var > 0) | (p2 > 0)
        out = np.zeros(count)
        if live.any():
            out[live] = _pair_risk(pieces, pts[seg][live], pts[seg + 1][live], ma[live], mb[live], 1.0)
        return out
    first = max(int(first_segment), 1)
    if pieces is None or sigma_rad <= 0.0 or n <= first:
        return np.zeros(max(n - first_segment, 0))
    seg = np.arange(first, n)
    v = pts[first:, None, :] - pts[None, 1:n, :]               # (vertex first.., wrinkle point 1..n-1, 2)
    prods = np.stack([v[..., 0] ** 2, v[..., 1] ** 2, v[..., 0] * v[..., 1]], axis=-1)
    k = np.arange(1, n)
    mask = (k[None, :] <= seg[:, None]).astype(float)          # wrinkles 1..i move segment i
    ma = np.einsum("sk,skc->sc", mask, prods[:-1])
    mb = np.einsum("sk,skc->sc", mask, prods[1:])
    risk = _pair_risk(pieces, pts[first:-1], pts[first + 1:], ma, mb, sigma_rad)
    return np.concatenate([np.zeros(first - int(first_segment)), risk]) if first > first_segment else risk


def clear_probability(pieces: ObstaclePieces | None, points: np.ndarray, sigma_rad: float) -> float:
    """Lower bound of the probability that the body keeps its radius from every obstacle and wall."""
    return max(0.0, 1.0 - float(path_segment_risks(pieces, points, sigma_rad).sum()))


def monte_carlo_clear_rate(path, turn_model, wmap, radius_mm: float, runs: int = 10_000, seed: int = 0,
                           initial_streak=(None, 0), chunk: int = 2_000) -> float:
    """Share of ``runs`` executions of ``path`` (turn angles with the model's spread, exact
    rotations, no linearisation) whose centreline keeps ``radius_mm`` from every obstacle and the
    bounds wall, measured with shapely distances to the original polygons (vectorised)."""
    rng = np.random.default_rng(seed)
    sides = path.sides
    base = turn_model.angles_deg(sides, initial_streak)
    sign = np.array([SIDE_SIGN[s] for s in sides], dtype=float)
    L = np.asarray(path.lengths_mm, dtype=float)
    keep = L > 1e-9
    # everything the centreline must keep radius_mm from: the obstacles and the bounds' wall
    parts = list(wmap.obstacles) + ([wmap.bounds.boundary] if wmap.bounds is not None else [])
    barrier = shapely.union_all(parts) if parts else None
    if barrier is not None:
        shapely.prepare(barrier)
    clear = 0
    done = 0
    while done < runs:
        m = min(chunk, runs - done)
        noise = rng.normal(0.0, turn_model.spread_deg, size=(m, len(sides))) if turn_model.spread_deg > 0 else 0.0
        signed = (base + noise) * sign
        heads = path.start.heading_deg + np.concatenate(
            [np.zeros((m, 1)), np.cumsum(np.broadcast_to(signed, (m, len(sides))), axis=1)], axis=1)
        hr = np.radians(heads[:, keep])
        steps = L[keep][None, :, None] * np.stack([np.cos(hr), np.sin(hr)], axis=-1)
        pts = path.start.xy[None, None, :] + np.concatenate([np.zeros((m, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
        lines = shapely.linestrings(pts) if pts.shape[1] > 1 else shapely.points(pts[:, 0])
        ok = np.ones(m, dtype=bool)
        if barrier is not None:
            ok &= shapely.distance(lines, barrier) >= radius_mm
        if wmap.bounds is not None:
            ok &= shapely.within(lines, wmap.bounds)
        clear += int(ok.sum())
        done += m
    return clear / runs
