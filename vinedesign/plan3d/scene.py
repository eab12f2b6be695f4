"""3D obstacles (boxes and closed meshes) and the body's clearance, computed with python-fcl.

The body is a chain of capsules: each straight segment of the centreline swept by the tube's
radius. A segment is clear of an obstacle when the capsule does not touch it, measured by the
Flexible Collision Library (``fcl.distance``: exact capsule-box and capsule-triangle distances
over a bounding-volume tree), and (for meshes, which fcl sees as triangle surfaces) when the
segment is not inside the closed mesh (trimesh's ``contains``). Self-clearance uses the same
capsules and the planar planner's rule (docs/planning.md, "Self-collision"): segments ``i`` and
``j >= i + 2`` are compared when the centreline between them is at least one body width long.

Scene file (JSON, millimetres)::

    {"boxes": [{"name": "wall", "min_mm": [x, y, z], "max_mm": [x, y, z]}, ...],
     "meshes": [{"name": "rock", "path": "rock.stl"}, ...]}       # paths relative to the file

Mesh files are read with trimesh (STL, OBJ, PLY, ...) and must be closed (watertight).

Limits (:mod:`vinedesign.limits`, docs/limits.md): at most ``MAX_SCENE_OBSTACLES`` obstacles,
``MAX_MESH_TRIANGLES`` triangles in all meshes together, mesh files of at most
``MAX_MESH_FILE_BYTES``; the scene file is read as every JSON input is (:mod:`vinedesign.inputs`:
size, nesting depth, numbers).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import fcl
import numpy as np
import trimesh

from vinedesign.errors import InputError
from vinedesign.inputs import read_json
from vinedesign.limits import MAX_MESH_FILE_BYTES, MAX_MESH_TRIANGLES, MAX_SCENE_OBSTACLES, over_limit, quoted

_REQUEST = fcl.DistanceRequest()


@dataclass
class Obstacle:
    """One obstacle: a name, its closed trimesh (for pictures and independent checks) and its fcl object."""

    name: str
    mesh: trimesh.Trimesh
    body: fcl.CollisionObject
    solid: bool            # fcl sees a solid (box): no inside test needed

    def contains(self, point) -> bool:
        """Whether ``point`` is inside the closed mesh (trimesh's ray test; a box is a solid to fcl)."""
        if self.solid:
            return False
        p = np.asarray(point, float)
        lo, hi = self.mesh.bounds
        if np.any(p < lo) or np.any(p > hi):
            return False
        return bool(self.mesh.contains(p[None])[0])


@dataclass
class Scene:
    """Obstacles in 3D (mm)."""

    obstacles: list[Obstacle] = field(default_factory=list)
    source: str | None = None

    def _room(self, label: str) -> None:
        if len(self.obstacles) >= MAX_SCENE_OBSTACLES:
            raise over_limit("scene", label, f"more than {MAX_SCENE_OBSTACLES:,} obstacles (boxes and meshes, from "
                             "--scene, --box and --mesh together)",
                             f"at most {MAX_SCENE_OBSTACLES:,} obstacles (vinedesign.limits.MAX_SCENE_OBSTACLES)")

    def _triangles(self) -> int:
        return sum(len(o.mesh.faces) for o in self.obstacles if not o.solid)

    def add_box(self, lo, hi, name: str | None = None) -> "Scene":
        self._room(name or f"box {len(self.obstacles)}")
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        label = name or f"box {len(self.obstacles)}"
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(np.r_[lo, hi])) or np.any(hi <= lo):
            raise InputError(f"{label} = {lo.tolist()}..{hi.tolist()}: a box needs finite min_mm < max_mm on every "
                             f"axis; valid: e.g. min_mm [0, 0, 0], max_mm [100, 200, 50]")
        size, centre = hi - lo, 0.5 * (hi + lo)
        mesh = trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix(centre))
        body = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(np.eye(3), centre))
        self.obstacles.append(Obstacle(label, mesh, body, True))
        return self

    def add_mesh(self, mesh: trimesh.Trimesh, name: str | None = None) -> "Scene":
        label = name or f"mesh {len(self.obstacles)}"
        self._room(label)
        if self._triangles() + len(mesh.faces) > MAX_MESH_TRIANGLES:
            raise over_limit(f"{label} triangles", len(mesh.faces),
                             f"with the scene's other meshes ({self._triangles():,} triangles) more than "
                             f"{MAX_MESH_TRIANGLES:,} triangles",
                             f"at most {MAX_MESH_TRIANGLES:,} triangles in all meshes together (simplify the mesh, "
                             "e.g. trimesh's simplify_quadric_decimation; vinedesign.limits.MAX_MESH_TRIANGLES)")
        if len(mesh.faces) == 0 or not mesh.is_watertight:
            raise InputError(f"{label}: the mesh is not closed (watertight), so its inside is undefined; "
                             f"valid: a closed triangle mesh (repair it, e.g. trimesh.repair.fill_holes)")
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
        bvh.endModel()
        self.obstacles.append(Obstacle(label, mesh, fcl.CollisionObject(bvh, fcl.Transform()), False))
        return self

    def add_mesh_file(self, path, name: str | None = None) -> "Scene":
        p = Path(path)
        try:
            size = os.stat(p).st_size if os.path.isfile(p) else None
        except OSError as exc:
            raise InputError(f"mesh = {quoted(str(p))}: cannot be read ({exc.strerror}); valid: an STL, OBJ or PLY "
                             "file of a closed mesh in mm") from None
        if size is None:
            raise InputError(f"mesh = {quoted(str(p))}: is not a regular file (missing, a folder or a device); "
                             "valid: an STL, OBJ or PLY file of a closed mesh in mm")
        if size > MAX_MESH_FILE_BYTES:
            raise over_limit("mesh", str(p), f"the file is {size / (1 << 20):,.0f} MB, more than the "
                             f"{MAX_MESH_FILE_BYTES >> 20} MB a mesh obstacle may be",
                             f"a mesh file of at most {MAX_MESH_FILE_BYTES >> 20} MB and {MAX_MESH_TRIANGLES:,} "
                             "triangles (vinedesign.limits)")
        try:
            mesh = trimesh.load(p, force="mesh")
        except Exception as exc:  # trimesh raises many kinds for unreadable files
            raise InputError(f"mesh = {str(p)!r}: cannot be read as a mesh ({exc}); valid: an STL, OBJ or PLY "
                             f"file of a closed mesh in mm") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError(f"mesh = {str(p)!r}: holds no triangles; valid: an STL, OBJ or PLY file of a closed mesh")
        return self.add_mesh(mesh, name or p.name)

    # ------------------------------------------------------------------ clearance
    def segment_clearance_mm(self, a, b, radius_mm: float) -> float:
        """Smallest gap (mm) between the capsule of radius ``radius_mm`` about segment a-b and any
        obstacle; negative (-1 or the penetration) when it touches one or lies inside; inf without obstacles."""
        if not self.obstacles:
            return math.inf
        cap = capsule(a, b, radius_mm)
        best = math.inf
        for ob in self.obstacles:
            d = fcl.distance(cap, ob.body, _REQUEST, fcl.DistanceResult())
            if d > 0 and ob.contains(a):
                d = -1.0
            best = min(best, d)
        return best

    def segment_clear(self, a, b, radius_mm: float, margin_mm: float = 0.0) -> bool:
        """Whether the capsule about a-b keeps more than ``margin_mm`` from every obstacle. Obstacles
        whose bounding box is farther than ``radius + margin`` from the segment's are skipped
        (a box-to-box gap is a lower bound of the true gap); the rest go to fcl."""
        if not self.obstacles:
            return True
        a, b = np.asarray(a, float), np.asarray(b, float)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        boxes = self._boxes()
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(boxes[:, 0] - hi, lo - boxes[:, 1])), axis=1)
        near = np.flatnonzero(gap <= radius_mm + margin_mm)
        if near.size == 0:
            return True
        cap = capsule(a, b, radius_mm)
        for k in near:
            ob = self.obstacles[k]
            d = fcl.distance(cap, ob.body, _REQUEST, fcl.DistanceResult())
            if d <= margin_mm or ob.contains(a):
                return False
        return True

    def _boxes(self) -> np.ndarray:
        if getattr(self, "_box_cache", None) is None or len(self._box_cache) != len(self.obstacles):
            self._box_cache = np.array([ob.mesh.bounds for ob in self.obstacles])
        return self._box_cache

    def body_clearance_mm(self, points: np.ndarray, radius_mm: float) -> float:
        """Smallest gap (mm) between the body (capsules along ``points``) and any obstacle."""
        pts = np.asarray(points, float)
        return min((self.segment_clearance_mm(pts[i], pts[i + 1], radius_mm) for i in range(len(pts) - 1)),
                   default=math.inf)

    def point_inside(self, point, radius_mm: float) -> str | None:
        """Name of the obstacle a sphere of ``radius_mm`` at ``point`` touches, or None."""
        p = np.asarray(point, float)
        sphere = fcl.CollisionObject(fcl.Sphere(radius_mm), fcl.Transform(np.eye(3), p))
        for ob in self.obstacles:
            d = fcl.distance(sphere, ob.body, _REQUEST, fcl.DistanceResult())
            if d <= 0 or ob.contains(p):
                return ob.name
        return None

    def bounds_mm(self) -> np.ndarray | None:
        if not self.obstacles:
            return None
        b = np.array([ob.mesh.bounds for ob in self.obstacles])
        return np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])


def capsule(a, b, radius_mm: float) -> fcl.CollisionObject:
    """fcl capsule of ``radius_mm`` about segment a-b (a sphere when the segment has no length).

    fcl's capsule lies along its local z; the quaternion (w, x, y, z) = (1 + d_z, -d_y, d_x, 0),
    normalised, turns z onto the unit direction d by the smallest rotation.
    """
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    vx, vy, vz = float(b[0]) - ax, float(b[1]) - ay, float(b[2]) - az
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    centre = np.array([ax + 0.5 * vx, ay + 0.5 * vy, az + 0.5 * vz])
    if n < 1e-9:
        return fcl.CollisionObject(fcl.Sphere(radius_mm), fcl.Transform(centre))
    dx, dy, dz = vx / n, vy / n, vz / n
    if dz < -1.0 + 1e-12:
        q = np.array([0.0, 1.0, 0.0, 0.0])           # half turn about x
    else:
        q = np.array([1.0 + dz, -dy, dx, 0.0])
        q /= math.sqrt(float(q @ q))
    return fcl.CollisionObject(fcl.Capsule(radius_mm, n), fcl.Transform(q, centre))


def self_clearance_mm(points: np.ndarray, body_width_mm: float, new_from: int = 0, caps: dict | None = None) -> float:
    """Smallest gap (mm) between non-neighbouring parts of the body (planar rule, module docstring);
    inf if no pair is compared. ``new_from``: only pairs whose later segment index is at least this;
    ``caps``: a cache ``{(a, b): capsule}`` shared between calls (the search's)."""
    pts = np.asarray(points, float)
    n = len(pts) - 1
    if n < 3:
        return math.inf
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    r = 0.5 * body_width_mm
    cache = {} if caps is None else caps
    keys = [(pts[i].tobytes(), pts[i + 1].tobytes(), r) for i in range(n)]

    def cap(i):
        c = cache.get(keys[i])
        if c is None:
            c = cache[keys[i]] = capsule(pts[i], pts[i + 1], r)
        return c

    best = math.inf
    for j in range(max(2, new_from), n):
        for i in range(j - 1):
            if cum[j] - cum[i + 1] < body_width_mm - 1e-6:
                continue
            best = min(best, fcl.distance(cap(i), cap(j), _REQUEST, fcl.DistanceResult()))
    return best


def load_scene(path) -> Scene:
    """Read a scene file (module docstring), or a single mesh file (STL/OBJ/...) as a one-obstacle scene."""
    p = Path(path)
    if not os.path.exists(p):
        raise InputError(f"--scene = {quoted(str(p))}: the file does not exist; valid: a scene JSON or a mesh file")
    if p.suffix.lower() != ".json":
        return Scene(source=str(p)).add_mesh_file(p)
    # bounded size, nesting depth (50,000 levels overflowed json's recursion) and numbers: vinedesign.inputs
    doc = read_json(p, "--scene", "scene",
                    '{"boxes": [{"min_mm": [...], "max_mm": [...]}], "meshes": [{"path": "x.stl"}]}')
    if not isinstance(doc, dict) or set(doc) - {"boxes", "meshes", "name", "comment"}:
        raise InputError(f"--scene = {str(p)!r}: a scene is an object with 'boxes' and/or 'meshes'; "
                         f"valid keys: boxes, meshes, name, comment")
    for key in ("boxes", "meshes"):
        items = doc.get(key, [])
        if not isinstance(items, list):
            raise InputError(f"--scene {key} = {quoted(items)}: must be a list; valid: "
                             '{"boxes": [{"min_mm": [0, 0, 0], "max_mm": [100, 100, 100]}], "meshes": [{"path": "x.stl"}]}')
    count = len(doc.get("boxes", [])) + len(doc.get("meshes", []))
    if count > MAX_SCENE_OBSTACLES:
        raise over_limit("--scene", str(p), f"holds {count:,} obstacles, more than {MAX_SCENE_OBSTACLES:,}",
                         f"at most {MAX_SCENE_OBSTACLES:,} boxes and meshes (vinedesign.limits.MAX_SCENE_OBSTACLES)")
    scene = Scene(source=str(p))
    for k, box in enumerate(doc.get("boxes", [])):
        try:
            lo, hi = [float(v) for v in box["min_mm"]], [float(v) for v in box["max_mm"]]
        except (KeyError, TypeError, ValueError):
            raise InputError(f"boxes[{k}] = {quoted(box)}: needs min_mm and max_mm, three numbers each; valid: "
                             '{"min_mm": [0, 0, 0], "max_mm": [100, 100, 100]}') from None
        scene.add_box(lo, hi, str(box.get("name", f"boxes[{k}]"))[:80])
    for k, m in enumerate(doc.get("meshes", [])):
        if not isinstance(m, dict) or not isinstance(m.get("path"), str) or not m["path"] or "\x00" in m["path"]:
            raise InputError(f"meshes[{k}] = {quoted(m)}: needs a path (text); valid: " '{"path": "rock.stl"}')
        scene.add_mesh_file(p.parent / m["path"], str(m.get("name", f"meshes[{k}] ({m['path']})"))[:80])
    return scene
