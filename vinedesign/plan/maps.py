"""Workspace maps: GeoJSON loading and validation, obstacle inflation, fast body collision checks.

A map is a GeoJSON ``FeatureCollection`` (so it can be drawn in QGIS, geojson.io, ...) whose
coordinates are planar millimetres (not longitude/latitude; any ``crs`` member is ignored).
Each feature is a ``Polygon`` or ``MultiPolygon`` with ``properties.role`` either ``"obstacle"``
(the default) or ``"bounds"`` (at most one: the workspace the whole body must stay inside).

The body clears the map when its centreline stays outside every obstacle inflated by the body
radius (plus any margin) and inside the bounds eroded by the same amount. Inflation uses
shapely's ``buffer`` with the distance scaled by ``1 / cos(pi / (4 q))`` so that the polygon
*circumscribes* the exact rounded offset (shapely's own buffer is inscribed, which would let the
body clip obstacle corners by up to ``r (1 - cos(pi / 4q))``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity
import shapely.prepared
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.ops import unary_union
from shapely.validation import explain_validity

from vinedesign.errors import InputError
from vinedesign.plan.geometry import EPS_MM
from vinedesign.plan.visibility import VisibilityGraph
from vinedesign.plan.visibility import GeodesicBound
from vinedesign.plan.robust import ObstaclePieces
from vinedesign.inputs import read_json
from vinedesign.limits import MAX_MAP_OBSTACLES, MAX_MAP_VERTICES

#: Segments per quarter circle of the inflated obstacles.
QUAD_SEGS = 4
#: Extra inflation, as a fraction of the distance: GEOS simplifies the buffer's input with a
#: tolerance of 1 % of the distance, which can pull the offset up to that much inside the exact
#: one (a planned body came 6 um too close to an obstacle before this).
BUFFER_SLACK = 0.01
#: Folder of the shipped example maps (GeoJSON in ``*.json`` files).
MAPS_DIR = Path(__file__).with_name("maps")


@dataclass(frozen=True)
class WorkspaceMap:
    """Obstacles and optional workspace bounds, as shapely polygons in mm."""

    obstacles: tuple[Polygon, ...]
    bounds: Polygon | None = None
    name: str = ""
    _inflated: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    def inflate(self, body_radius_mm: float, margin_mm: float = 0.0) -> "InflatedMap":
        """The map prepared for one body radius and margin; kept on the map, so that repeated
        queries (replanning, a benchmark, a service) pay for inflation and the visibility graph
        once. The map is immutable, so the cached preparation cannot go stale."""
        key = (float(body_radius_mm), float(margin_mm))
        if key not in self._inflated:
            if len(self._inflated) >= 8:
                self._inflated.pop(next(iter(self._inflated)))
            self._inflated[key] = InflatedMap.build(self, body_radius_mm, margin_mm)
        return self._inflated[key]


def _err(where: str, value, rule: str, valid: str) -> InputError:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return InputError(f"map {where} = {text}: {rule}; valid: {valid}")


def _check_ring(ring, where: str) -> None:
    if not isinstance(ring, list):
        raise _err(where, ring, "a linear ring must be a list of [x, y] positions", "[[x0, y0], [x1, y1], ..., [x0, y0]]")
    if len(ring) < 4:
        raise _err(where, ring, f"a ring needs at least 4 positions (a closed triangle), it has {len(ring)}",
                   "at least 4 positions, first equal to last")
    for k, pos in enumerate(ring):
        if (not isinstance(pos, (list, tuple)) or len(pos) < 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pos[:2])):
            raise _err(f"{where}[{k}]", pos, "a position must be two finite numbers", "[x_mm, y_mm]")
    if list(ring[0][:2]) != list(ring[-1][:2]):
        raise _err(where, [ring[0], ring[-1]], "a ring must be closed (first position equal to last)",
                   "repeat the first position at the end")


def _polygons_of(geom: dict, where: str) -> list[Polygon]:
    if not isinstance(geom, dict) or "type" not in geom:
        raise _err(where, geom, "a feature needs a geometry object with a type", "Polygon or MultiPolygon")
    gtype = geom["type"]
    coords = geom.get("coordinates")
    if gtype == "Polygon":
        polys = [coords]
    elif gtype == "MultiPolygon":
        if not isinstance(coords, list):
            raise _err(f"{where}.coordinates", coords, "MultiPolygon coordinates must be a list of polygons", "[[[...]]]")
        polys = coords
    else:
        raise _err(f"{where}.type", gtype, "only areas can be obstacles or bounds", "Polygon or MultiPolygon")
    out = []
    for pi, rings in enumerate(polys):
        pw = f"{where}.coordinates" + (f"[{pi}]" if gtype == "MultiPolygon" else "")
        if not isinstance(rings, list) or not rings:
            raise _err(pw, rings, "a polygon needs at least its exterior ring", "[[[x, y], ...]]")
        for ri, ring in enumerate(rings):
            _check_ring(ring, f"{pw}[{ri}]")
        poly = Polygon([p[:2] for p in rings[0]], [[p[:2] for p in r] for r in rings[1:]])
        if not poly.is_valid:
            raise _err(pw, rings[0][:3], f"polygon is invalid ({explain_validity(poly)})",
                       "a simple ring that does not cross itself, holes inside the exterior")
        if poly.area <= 0:
            raise _err(pw, rings[0][:3], "polygon has zero area", "a ring enclosing an area")
        out.append(poly)
    return out


def parse_map(data, source: str = "map") -> WorkspaceMap:
    """Validate a GeoJSON object (already parsed) into a :class:`WorkspaceMap`."""
    if isinstance(data, dict) and data.get("type") == "Feature":
        data = {"type": "FeatureCollection", "features": [data]}
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        got = data.get("type") if isinstance(data, dict) else type(data).__name__
        raise _err("type", got, "a map must be a GeoJSON FeatureCollection", '{"type": "FeatureCollection", "features": [...]}')
    feats = data.get("features")
    if not isinstance(feats, list):
        raise _err("features", feats, "must be a list of features", "[{...}, ...]")
    if len(feats) > MAX_MAP_OBSTACLES + 1:  # the obstacles and one bounds polygon
        raise _err("features", f"{len(feats):,} features", f"more than {MAX_MAP_OBSTACLES:,} obstacles (every plan "
                   "checks the body against each)",
                   f"at most {MAX_MAP_OBSTACLES:,} obstacle polygons (vinedesign.limits.MAX_MAP_OBSTACLES)")
    obstacles: list[Polygon] = []
    bounds: Polygon | None = None
    vertices = 0
    for i, feat in enumerate(feats):
        where = f"features[{i}]"
        if not isinstance(feat, dict) or feat.get("type") != "Feature":
            raise _err(f"{where}.type", feat.get("type") if isinstance(feat, dict) else feat,
                       "each entry must be a GeoJSON Feature", '"Feature"')
        props = feat.get("properties") or {}
        if not isinstance(props, dict):
            raise _err(f"{where}.properties", props, "must be an object", '{"role": "obstacle"}')
        role = props.get("role", "obstacle")
        if role not in ("obstacle", "bounds"):
            raise _err(f"{where}.properties.role", role, "unknown role", '"obstacle" or "bounds"')
        polys = _polygons_of(feat.get("geometry"), f"{where}.geometry")
        vertices += sum(len(p.exterior.coords) + sum(len(r.coords) for r in p.interiors) for p in polys)
        if vertices > MAX_MAP_VERTICES or len(obstacles) + (0 if role == "bounds" else len(polys)) > MAX_MAP_OBSTACLES:
            raise _err(f"{where}.geometry", f"{len(obstacles) + len(polys):,} polygons, {vertices:,} positions so far",
                       f"the map has more than {MAX_MAP_OBSTACLES:,} obstacle polygons or {MAX_MAP_VERTICES:,} "
                       "positions", f"at most {MAX_MAP_OBSTACLES:,} obstacle polygons with {MAX_MAP_VERTICES:,} "
                       "positions in all (vinedesign.limits.MAX_MAP_OBSTACLES, MAX_MAP_VERTICES)")
        if role == "bounds":
            if bounds is not None or len(polys) != 1:
                raise _err(f"{where}.properties.role", role, "a map has at most one bounds polygon",
                           "one Polygon feature with role bounds")
            bounds = polys[0]
        else:
            obstacles.extend(polys)
    return WorkspaceMap(tuple(obstacles), bounds, name=source)


def load_map(path: str | Path) -> WorkspaceMap:
    """Read and validate a GeoJSON map file (coordinates in mm)."""
    p = Path(path)
    # bounded, regular, UTF-8, finite numbers, shallow nesting: vinedesign.inputs
    data = read_json(p, "--map", "map", "a readable GeoJSON FeatureCollection (UTF-8 JSON, coordinates in mm)")
    return parse_map(data, source=p.name)


def shipped_maps() -> dict[str, Path]:
    """The example maps shipped with the package, by stem."""
    return {p.stem: p for p in sorted(MAPS_DIR.glob("*.json"))}


def map_to_geojson(wmap: WorkspaceMap) -> dict:
    """GeoJSON FeatureCollection of a map (inverse of :func:`parse_map`)."""
    feats = []
    if wmap.bounds is not None:
        feats.append({"type": "Feature", "properties": {"role": "bounds"}, "geometry": shapely.geometry.mapping(wmap.bounds)})
    for k, poly in enumerate(wmap.obstacles):
        feats.append({"type": "Feature", "properties": {"role": "obstacle", "name": f"obstacle-{k}"},
                      "geometry": shapely.geometry.mapping(poly)})
    return {"type": "FeatureCollection", "features": json.loads(json.dumps(feats))}


def _ring_edges(geom) -> list[np.ndarray]:
    out = []
    polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
    for poly in polys:
        if poly.is_empty:
            continue
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)[:, :2]
            out.append(np.stack([c[:-1], c[1:]], axis=1))
    return out


@dataclass
class InflatedMap:
    """A map prepared for one body radius: inflated obstacles, eroded bounds and their edges."""

    source: WorkspaceMap
    radius_mm: float  # body radius plus margin: the inflation distance before circumscribing
    body_radius_mm: float
    blocked: object  # shapely geometry: union of inflated obstacles and the outside of the bounds
    inflated: tuple[Polygon, ...]
    free_bounds: Polygon | None
    edges: np.ndarray  # (E, 2, 2) every boundary edge of the blocked region
    _prepared: object = field(default=None, repr=False)
    _blocked_all: object = field(default=None, repr=False)
    _visibility: object = field(default=None, repr=False)
    _pieces: object = field(default=None, repr=False)
    _goal_bounds: dict = field(default_factory=dict, repr=False)

    def visibility_graph(self):
        """The reduced visibility graph of this map's inscribed inflated obstacles (built once)."""
        if self._visibility is None:
            self._visibility = VisibilityGraph(self.source.obstacles, self.radius_mm)
        return self._visibility

    def obstacle_pieces(self):
        """Convex obstacle pieces and wall edges for the collision-probability bound (built once)."""
        if self._pieces is None:
            self._pieces = ObstaclePieces(self.source, self.radius_mm)
        return self._pieces

    def goal_bound(self, goal_xy, use_geodesic: bool = True):
        """The geodesic lower bound to one goal (its Dijkstra run once per goal and kept, so
        replanning towards the same goal after each wrinkle reuses it)."""
        key = (round(float(goal_xy[0]), 9), round(float(goal_xy[1]), 9), bool(use_geodesic))
        if key not in self._goal_bounds:
            if len(self._goal_bounds) >= 16:
                self._goal_bounds.pop(next(iter(self._goal_bounds)))
            graph = self.visibility_graph() if use_geodesic and self.source.obstacles else None
            self._goal_bounds[key] = GeodesicBound(graph, np.asarray(goal_xy, dtype=float))
        return self._goal_bounds[key]

    @classmethod
    def build(cls, wmap: WorkspaceMap, body_radius_mm: float, margin_mm: float = 0.0) -> "InflatedMap":
        radius_mm = body_radius_mm + margin_mm
        dist = radius_mm / math.cos(math.pi / (4 * QUAD_SEGS)) * (1.0 + BUFFER_SLACK)
        inflated = tuple(o.buffer(dist, quad_segs=QUAD_SEGS) for o in wmap.obstacles)
        union = unary_union(inflated) if inflated else Polygon()
        free_bounds = None
        edge_sets = _ring_edges(union) if not union.is_empty else []
        if wmap.bounds is not None:
            free_bounds = wmap.bounds.buffer(-dist, quad_segs=QUAD_SEGS)
            if free_bounds.is_empty:
                raise InputError(f"map bounds: the workspace is narrower than the body ({2 * radius_mm:.1f} mm); "
                                 f"valid: bounds wider than the body width")
            edge_sets += _ring_edges(free_bounds)
        edges = np.concatenate(edge_sets, axis=0) if edge_sets else np.zeros((0, 2, 2))
        blocked = union
        m = cls(wmap, radius_mm, body_radius_mm, blocked, inflated, free_bounds, edges)
        m._prepared = shapely.prepared.prep(union) if not union.is_empty else None
        # everything the centreline must not touch, obstacles and the outside of the bounds, as
        # one prepared geometry: GEOS's indexed segment tests beat numpy's per-call overhead
        parts = [union] if not union.is_empty else []
        if free_bounds is not None:
            x0, y0, x1, y1 = free_bounds.bounds
            big = shapely.geometry.box(x0 - 1e3, y0 - 1e3, x1 + 1e3, y1 + 1e3)
            parts.append(big.difference(free_bounds))
        if parts:
            m._blocked_all = unary_union(parts)
            shapely.prepare(m._blocked_all)
        return m

    def point_free(self, xy) -> bool:
        """Whether a centreline point keeps the body clear of obstacles and inside the bounds."""
        p = Point(float(xy[0]), float(xy[1]))
        if self._prepared is not None and self._prepared.intersects(p):
            return False
        if self.free_bounds is not None and not self.free_bounds.contains(p):
            return False
        return True

    def blocking_obstacle(self, xy) -> int | None:
        """Index of the (inflated) obstacle containing a point, or None."""
        p = Point(float(xy[0]), float(xy[1]))
        for k, poly in enumerate(self.inflated):
            if poly.intersects(p):
                return k
        return None

    @property
    def blocked_region(self):
        """Prepared shapely geometry the centreline must not touch (inflated obstacles and the
        outside of the eroded bounds), or ``None`` for an empty map."""
        return self._blocked_all

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """For segments ``a[k] -> b[k]``: whether each keeps the body clear of the map (the
        centreline does not touch the inflated obstacles or the outside of the eroded bounds).

        One vectorised GEOS ``intersects`` against the prepared blocked region (touching counts
        as blocked).
        """
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        if self._blocked_all is None:
            return np.ones(a.shape[0], dtype=bool)
        return ~shapely.intersects(self._blocked_all, shapely.linestrings(np.stack([a, b], axis=1)))

    def path_free(self, points: np.ndarray) -> bool:
        """Whether a whole centreline polyline keeps the body clear of the map."""
        pts = np.asarray(points, dtype=float)
        if self._blocked_all is None:
            return True
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > EPS_MM])
        pts = pts[keep]
        geom = LineString(pts) if len(pts) > 1 else Point(pts[0])
        return not self._blocked_all.intersects(geom)

    def clearance_mm(self, points: np.ndarray) -> float:
        """Smallest gap (mm) between the body surface and any obstacle or the bounds wall.

        Measured with shapely against the *original* polygons: centreline distance minus the body
        radius given at build time (so a margin shows up as positive clearance). ``inf`` if the
        map is empty.
        """
        pts = np.asarray(points, dtype=float)
        line = LineString(pts) if len(pts) > 1 and np.ptp(pts, axis=0).max() > 0 else Point(pts[0])
        gaps = [line.distance(o) for o in self.source.obstacles]
        if self.source.bounds is not None:
            gaps.append(line.distance(self.source.bounds.boundary))
        if not gaps:
            return math.inf
        return float(min(gaps) - self.body_radius_mm)


def random_map(rng: np.random.Generator, n_obstacles: int, *, bounds=(0.0, 0.0, 4000.0, 2000.0),
               keep_clear=((200.0, 1000.0), (3800.0, 1000.0)), clear_radius_mm: float = 250.0,
               size_mm=(120.0, 320.0), min_gap_mm: float = 90.0, max_tries: int = 20000) -> WorkspaceMap:
    """Random convex obstacles (rotated rectangles and hulls of random points) inside ``bounds``.

    Obstacles keep ``min_gap_mm`` from each other and ``clear_radius_mm`` from the ``keep_clear``
    points (start and goal), so that a query between those points is well posed. Used for the
    shipped example maps and the property tests.
    """
    x0, y0, x1, y1 = bounds
    clear = [Point(*p).buffer(clear_radius_mm) for p in keep_clear]
    placed: list[Polygon] = []
    tries = 0
    while len(placed) < n_obstacles and tries < max_tries:
        tries += 1
        cx, cy = rng.uniform(x0 + 100, x1 - 100), rng.uniform(y0 + 100, y1 - 100)
        w, h = rng.uniform(*size_mm, size=2)
        if rng.random() < 0.6:
            poly = shapely.affinity.rotate(shapely.geometry.box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2),
                                           float(rng.uniform(0, 180)), origin=(cx, cy))
        else:
            pts = np.column_stack([cx + rng.uniform(-w / 2, w / 2, 7), cy + rng.uniform(-h / 2, h / 2, 7)])
            poly = shapely.geometry.MultiPoint([tuple(p) for p in pts]).convex_hull
            if poly.geom_type != "Polygon" or poly.area < 0.2 * w * h:
                continue
        poly = shapely.geometry.polygon.orient(Polygon(np.round(np.asarray(poly.exterior.coords), 1)), 1.0)
        if any(poly.intersects(c) for c in clear):
            continue
        if any(poly.distance(o) < min_gap_mm for o in placed):
            continue
        placed.append(poly)
    return WorkspaceMap(tuple(placed), shapely.geometry.box(x0, y0, x1, y1), name=f"random{n_obstacles}")
