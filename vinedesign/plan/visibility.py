"""Geodesic lower bound for the obstacle search: a reduced visibility graph, built once per map.

The centreline must stay outside every obstacle inflated by the body radius. A shortest path of a
point among polygons bends only at convex vertices, and only where it is *tangent* to the
polygon, so distances on the graph of mutually visible, bitangent convex vertices are exact
shortest-path lengths for those polygons (the "reduced visibility graph"). To stay admissible the
polygons are the obstacles inflated with an *inscribed* buffer (inside the region the body must
avoid), so the bound never exceeds the true centreline length around the real inflated obstacles.

Per map (cached on the :class:`~vinedesign.plan.maps.InflatedMap`): vertices, the polygons as one
prepared shapely geometry for sight-line tests, and the vertex-vertex graph. Per goal: the goal's tangent edges and
one Dijkstra (scipy). Per point: the tangent vertices seen from the point, tried in order of
``|p - v| + D(v)`` until the first visible one (which is then the exact minimum).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from shapely.geometry import Polygon
from shapely.ops import unary_union
from scipy.sparse.csgraph import dijkstra

#: Vertices are pushed out of their own polygon by this much (mm) so that a sight line to a
#: vertex does not count as crossing the polygon it belongs to.
PUSH_MM = 1e-3
#: The polygons' interiors are shrunk by this much (mm) for the sight-line test, so that touching
#: a polygon (a tangent line through a vertex) is not entering it. Far below the gap between the
#: inscribed and the true inflated obstacles, so the bound stays admissible.
SOLID_SHRINK_MM = 1e-4
#: A neighbour vertex this close (mm) to a sight line counts as on either side of it.
TANGENT_TOL_MM = 1e-2
#: Candidate vertices tested for visibility per vectorised pass.
CHUNK = 8


def _orient(px, py, qx, qy, rx, ry):
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


class VisibilityGraph:
    """Reduced visibility graph of the inscribed inflated obstacles of one map (mm)."""

    def __init__(self, obstacles, radius_mm: float):
        polys = [o.buffer(radius_mm * 0.999, quad_segs=2) for o in obstacles]
        verts, prev, nxt, owner, edge_sets = [], [], [], [], []
        for k, poly in enumerate(polys):
            if poly.is_empty:
                continue
            geoms = getattr(poly, "geoms", [poly])
            for g in geoms:
                ring = np.asarray(g.exterior.coords)[:-1, :2]
                if ring.shape[0] < 3:
                    continue
                area2 = np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1) * ring[:, 1])
                if area2 < 0:
                    ring = ring[::-1]   # counter-clockwise
                edge_sets.append(np.stack([ring, np.roll(ring, -1, axis=0)], axis=1))
                a, c = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
                turn = _orient(a[:, 0], a[:, 1], ring[:, 0], ring[:, 1], c[:, 0], c[:, 1])
                convex = turn > 1e-9
                din = (ring - a) / (np.linalg.norm(ring - a, axis=1, keepdims=True) + 1e-12)
                dout = (c - ring) / (np.linalg.norm(c - ring, axis=1, keepdims=True) + 1e-12)
                bis = din - dout   # points out of the polygon at a convex vertex
                bis /= np.linalg.norm(bis, axis=1, keepdims=True) + 1e-12
                verts.append((ring + PUSH_MM * bis)[convex])
                prev.append(a[convex])
                nxt.append(c[convex])
                owner.append(np.full(int(convex.sum()), len(edge_sets) - 1))
        self.n_polys = len(edge_sets)
        # the polygons' interiors (shrunk by SOLID_SHRINK_MM so that a sight line touching a
        # polygon does not count as entering it), prepared for GEOS's indexed segment tests
        solids = [Polygon(e[:, 0]).buffer(-SOLID_SHRINK_MM, join_style="mitre") for e in edge_sets]
        solids = [g for g in solids if not g.is_empty]
        self._solid = unary_union(solids) if solids else None
        if self._solid is not None:
            shapely.prepare(self._solid)
        if not edge_sets:
            self.V = np.zeros((0, 2))
            return
        self.V = np.concatenate(verts)
        self.prev = np.concatenate(prev)
        self.next = np.concatenate(nxt)
        self.owner = np.concatenate(owner)
        self._build_graph()

    # -- visibility ---------------------------------------------------------------------------
    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``vis[k]``: segment ``a[k] -> b[k]`` does not enter any polygon's interior (touching is
        allowed). One vectorised GEOS ``intersects`` against the prepared, slightly shrunk polygons."""
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        if a.shape[0] == 0 or self._solid is None:
            return np.ones(a.shape[0], dtype=bool)
        return ~shapely.intersects(self._solid, shapely.linestrings(np.stack([a, b], axis=1)))

    def tangent(self, p: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """``tan[k]``: the sight line from ``p[k]`` (or one point) to vertex ``idx[k]`` touches the
        vertex's polygon only there (both neighbours on one side), so a shortest path may bend there."""
        idx = np.arange(self.V.shape[0]) if idx is None else idx
        p = np.broadcast_to(np.asarray(p, dtype=float), (idx.size, 2))
        v, a, c = self.V[idx], self.prev[idx], self.next[idx]
        scale = np.hypot(v[:, 0] - p[:, 0], v[:, 1] - p[:, 1]) * TANGENT_TOL_MM
        s1 = _orient(p[:, 0], p[:, 1], v[:, 0], v[:, 1], a[:, 0], a[:, 1])
        s2 = _orient(p[:, 0], p[:, 1], v[:, 0], v[:, 1], c[:, 0], c[:, 1])
        # inclusive: an extra (visible) edge is still a real path, so distances stay exact
        return ~(((s1 < -scale) & (s2 > scale)) | ((s1 > scale) & (s2 < -scale)))

    def _build_graph(self) -> None:
        n = self.V.shape[0]
        i, j = np.triu_indices(n, k=1)
        ok = self.tangent(self.V[i], j) & self.tangent(self.V[j], i)
        i, j = i[ok], j[ok]
        vis = np.zeros(i.size, dtype=bool)
        for k in range(0, i.size, 4096):
            vis[k:k + 4096] = self.visible(self.V[i[k:k + 4096]], self.V[j[k:k + 4096]])
        i, j = i[vis], j[vis]
        self.graph_i, self.graph_j = i, j
        self.graph_w = np.linalg.norm(self.V[i] - self.V[j], axis=1)

    def distances_to(self, goal: np.ndarray) -> np.ndarray:
        """Shortest distance (mm) from every vertex to ``goal`` around the polygons (inf if none)."""
        n = self.V.shape[0]
        gi = np.flatnonzero(self.tangent(goal))
        gi = gi[self.visible(np.broadcast_to(goal, (gi.size, 2)), self.V[gi])]
        gw = np.linalg.norm(self.V[gi] - goal, axis=1)
        rows = np.concatenate([self.graph_i, self.graph_j, gi, np.full(gi.size, n)])
        cols = np.concatenate([self.graph_j, self.graph_i, np.full(gi.size, n), gi])
        w = np.concatenate([self.graph_w, self.graph_w, gw, gw])
        g = coo_matrix((w, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
        return dijkstra(g, directed=True, indices=n)[:n]


class GeodesicBound:
    """Lower bound (mm) of the centreline length from a point to one goal around the obstacles."""

    def __init__(self, graph: VisibilityGraph | None, goal_xy):
        self.goal = np.asarray(goal_xy, dtype=float)
        self.graph = graph
        self.enabled = graph is not None and graph.V.shape[0] > 0
        if self.enabled:
            dist = graph.distances_to(self.goal)
            reach = np.flatnonzero(np.isfinite(dist))
            # the vertices that lead to the goal, with their polygon neighbours, as flat arrays
            self.vx, self.vy = graph.V[reach, 0].copy(), graph.V[reach, 1].copy()
            self.ax, self.ay = graph.prev[reach, 0].copy(), graph.prev[reach, 1].copy()
            self.cx, self.cy = graph.next[reach, 0].copy(), graph.next[reach, 1].copy()
            self.dist = dist[reach]

    def goal_visible(self, p) -> bool:
        """Whether the straight line from ``p`` to the goal clears the (inscribed) polygons."""
        if not self.enabled:
            return True
        return bool(self.graph.visible(np.asarray(p, dtype=float)[None, :], self.goal[None, :])[0])

    def look_ahead(self, node_xy, end_xy, run_blocker=None) -> tuple[bool, float, bool]:
        """``(run free, D(end), goal visible from node)`` in one GEOS call for the common case.

        Same values as ``(not run_blocker.intersects(node -> end), self(end_xy),
        self.goal_visible(node_xy))``: the run against ``run_blocker`` (a prepared shapely
        geometry, e.g. the map's blocked region; ``None``: not tested) and the sight lines node ->
        goal, end -> goal and end -> its first ``CHUNK`` candidate vertices are tested together
        (numpy's and shapely's per-call overhead, not the arithmetic, is the cost of a bound).
        ``D(end)`` is ``nan`` when the run is blocked.
        """
        x, y = float(end_xy[0]), float(end_xy[1])
        straight = math.hypot(x - self.goal[0], y - self.goal[1])
        if self.enabled:
            near, order = self._candidates(x, y)
            sel = order[:CHUNK]
        else:
            sel = np.zeros(0, dtype=int)
        k0 = 0 if run_blocker is None else 1
        a = np.empty((k0 + 2 + sel.size, 2))
        b = np.empty_like(a)
        a[:k0] = node_xy
        b[:k0] = (x, y)
        a[k0] = node_xy
        a[k0 + 1:] = (x, y)
        b[k0:k0 + 2] = self.goal
        b[k0 + 2:, 0] = self.vx[sel] if self.enabled else 0.0
        b[k0 + 2:, 1] = self.vy[sel] if self.enabled else 0.0
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        solid = self.graph._solid if self.enabled else None
        if solid is None:
            hit = np.zeros(lines.size, dtype=bool)
            if k0:
                hit[0] = shapely.intersects(run_blocker, lines[0])
        else:
            geoms = np.full(lines.size, solid, dtype=object)
            if k0:
                geoms[0] = run_blocker
            hit = shapely.intersects(geoms, lines)
        run_free = not (k0 and hit[0])
        vis = ~hit[k0:]
        node_sees_goal = bool(vis[0])
        if not run_free:
            return False, math.nan, node_sees_goal
        if not self.enabled or vis[1] or order.size == 0:
            return True, straight, node_sees_goal
        if vis[2:].any():
            w = sel[np.argmax(vis[2:])]
            return True, float(near[w] + self.dist[w]), node_sees_goal
        return True, self._first_visible(np.array([x, y]), near, order, CHUNK, straight), node_sees_goal

    def _candidates(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """Distances from ``(x, y)`` to the vertices, and the tangent vertices in order of
        ``|p - v| + D(v)``."""
        dx, dy = self.vx - x, self.vy - y
        near = np.sqrt(dx * dx + dy * dy)
        scale = near * TANGENT_TOL_MM
        s1 = dx * (self.ay - y) - dy * (self.ax - x)
        s2 = dx * (self.cy - y) - dy * (self.cx - x)
        tangent = ~(((s1 < -scale) & (s2 > scale)) | ((s1 > scale) & (s2 < -scale)))
        idx = np.flatnonzero(tangent)
        return near, idx[np.argsort(near[idx] + self.dist[idx])]

    def _first_visible(self, p: np.ndarray, near: np.ndarray, order: np.ndarray, first: int,
                       straight: float) -> float:
        for k in range(first, order.size, CHUNK):
            sel = order[k:k + CHUNK]
            vis = self.graph.visible(np.broadcast_to(p, (sel.size, 2)), np.column_stack([self.vx[sel], self.vy[sel]]))
            if vis.any():
                w = sel[np.argmax(vis)]
                return float(near[w] + self.dist[w])
        return straight

    def __call__(self, p) -> float:
        """``min(|p - v| + D(v))`` over vertices ``v`` visible from ``p``, or ``|p - goal|`` when the
        goal is visible (exact shortest-path length among the inscribed polygons)."""
        p = np.asarray(p, dtype=float)
        straight = math.hypot(p[0] - self.goal[0], p[1] - self.goal[1])
        if not self.enabled or self.goal_visible(p):
            return straight
        near, order = self._candidates(float(p[0]), float(p[1]))
        return self._first_visible(p, near, order, 0, straight)
