"""The geometry kernel adapter: the only module that imports manifold3d.

Parts are written against :class:`Kernel` and :class:`Solid`. Every construction and every
boolean is checked (manifold status *and* emptiness, since an empty result can report
``NoError``) and a failure raises :class:`~vinedesign.errors.GeometryError` naming the part and
the step. Circle resolution is never left to manifold's global defaults (coarse at millimetre
scale, and global state that leaks between callers): it comes from the design's chord error.

Facts this module relies on (manifold3d 3.5):

* polygons are inscribed in their circle, so a hole that must not print undersized uses the
  circumscribed radius ``r / cos(pi / n)`` (:meth:`Kernel.hole`);
* a clockwise outline has zero area under the default fill rule, so outlines are re-oriented
  counter-clockwise before use;
* ``genus()`` is meaningful only for one body.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import manifold3d
import numpy as np

from vinedesign.errors import GeometryError

_MIN_SEGMENTS = 8


def segments_for(radius: float, chord_error: float) -> int:
    """Number of facets for a circle of ``radius`` (mm) whose sagitta stays within ``chord_error``.

    A chord spanning angle ``2 pi / n`` on radius ``r`` deviates from the arc by
    ``r (1 - cos(pi / n))``; solving for ``n`` gives ``n = ceil(pi / acos(1 - e / r))``. Rounded up
    to a multiple of 4 so that circles are symmetric about both axes; at least 8.
    """
    if radius <= 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if chord_error >= radius:
        n = _MIN_SEGMENTS
    else:
        n = math.ceil(math.pi / math.acos(1.0 - chord_error / radius))
    n = max(_MIN_SEGMENTS, n)
    return int(4 * math.ceil(n / 4))


def circumscribed_radius(radius: float, segments: int) -> float:
    """Radius of an ``segments``-gon whose inscribed circle has ``radius``: ``r / cos(pi / n)``."""
    return radius / math.cos(math.pi / segments)


def arc_points(radius: float, start: float, stop: float, chord_error: float, endpoint: bool = True) -> np.ndarray:
    """Points on an arc (angles in radians) with facets within ``chord_error``; shape (k, 2)."""
    full = segments_for(radius, chord_error)
    k = max(1, math.ceil(abs(stop - start) / (2 * math.pi) * full))
    t = np.linspace(start, stop, k + 1, endpoint=True)
    if not endpoint:
        t = t[:-1]
    return np.column_stack([radius * np.cos(t), radius * np.sin(t)])


def signed_area(points: np.ndarray) -> float:
    """Shoelace signed area of a closed outline (positive when counter-clockwise)."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


class Solid:
    """A checked solid of one part. Every operation returns a new, checked :class:`Solid`."""

    __slots__ = ("_m", "part")

    def __init__(self, manifold: manifold3d.Manifold, part: str):
        self._m = manifold
        self.part = part

    # -- placement -------------------------------------------------------------------
    def translate(self, offset: Sequence[float]) -> "Solid":
        return Solid(self._m.translate(tuple(float(v) for v in offset)), self.part)

    def rotate(self, degrees_xyz: Sequence[float]) -> "Solid":
        """Rotate about x, then y, then z (degrees), about the origin."""
        return Solid(self._m.rotate(tuple(float(v) for v in degrees_xyz)), self.part)

    def transform(self, matrix: np.ndarray) -> "Solid":
        """Apply a 4x4 (or 3x4) affine matrix."""
        m = np.asarray(matrix, dtype=float)
        return Solid(self._m.transform(np.ascontiguousarray(m[:3, :4])), self.part)

    def mirror(self, normal: Sequence[float]) -> "Solid":
        return Solid(self._m.mirror(tuple(float(v) for v in normal)), self.part)

    # -- booleans --------------------------------------------------------------------
    def union(self, *others: "Solid", step: str) -> "Solid":
        return _checked(manifold3d.Manifold.batch_boolean([self._m] + [o._m for o in others], manifold3d.OpType.Add),
                        self.part, step)

    def difference(self, *cutters: "Solid", step: str) -> "Solid":
        if not cutters:
            return self
        cut = cutters[0]._m if len(cutters) == 1 else manifold3d.Manifold.batch_boolean(
            [c._m for c in cutters], manifold3d.OpType.Add)
        return _checked(self._m - cut, self.part, step)

    def intersection(self, other: "Solid", step: str) -> "Solid":
        return _checked(self._m ^ other._m, self.part, step)

    # -- measures --------------------------------------------------------------------
    @property
    def volume(self) -> float:
        """Enclosed volume (mm^3)."""
        return float(self._m.volume())

    @property
    def bodies(self) -> int:
        """Number of disconnected bodies."""
        return len(self._m.decompose())

    @property
    def genus(self) -> int:
        """Genus (number of through-holes) of a single-body solid."""
        if self.bodies != 1:
            raise ValueError(f"genus of part '{self.part}' is undefined: it has {self.bodies} bodies")
        return int(self._m.genus())

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box as (min xyz, max xyz) in mm."""
        b = self._m.bounding_box()
        return np.array(b[:3], dtype=float), np.array(b[3:], dtype=float)

    def min_gap(self, other: "Solid", search_length: float) -> float:
        """Smallest distance to ``other`` up to ``search_length`` (mm); ``search_length`` if farther."""
        return float(self._m.min_gap(other._m, float(search_length)))

    def slice_z(self, z: float) -> list[np.ndarray]:
        """Outlines of the cross-section at height ``z``: a list of (k, 2) arrays.

        Outer boundaries are counter-clockwise, holes clockwise (positive/negative signed area).
        """
        return [np.asarray(p, dtype=float) for p in self._m.slice(float(z)).to_polygons()]

    @property
    def triangles(self) -> int:
        return int(self._m.num_tri())

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (n, 3) float64 and triangle indices (m, 3) int64."""
        mesh = self._m.to_mesh64()  # double precision: float32 would blur closed-form checks
        verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
        faces = np.asarray(mesh.tri_verts, dtype=np.int64)
        return verts, faces


def _checked(m: manifold3d.Manifold, part: str, step: str) -> Solid:
    status = m.status()
    if status != manifold3d.Error.NoError:
        raise GeometryError(part, step, f"the mesh kernel reported {status.name}")
    if m.is_empty():
        raise GeometryError(part, step, "the result is empty",
                            "an outline may be clockwise or degenerate, or a cutter removed everything")
    return Solid(m, part)


class Kernel:
    """Builds checked primitives for one named part at the design's chord error."""

    def __init__(self, part: str, chord_error_mm: float):
        self.part = part
        self.chord_error_mm = float(chord_error_mm)

    def segments(self, radius: float) -> int:
        return segments_for(radius, self.chord_error_mm)

    # -- 2D ----------------------------------------------------------------------------
    def _section(self, outlines: Iterable[np.ndarray], step: str) -> manifold3d.CrossSection:
        """Outlines (each (k, 2)) as a cross-section: outer outlines counter-clockwise.

        The first outline is the outer boundary; later ones that lie inside it are holes
        (given either way round: they are oriented clockwise here).
        """
        contours = []
        for i, pts in enumerate(outlines):
            pts = np.ascontiguousarray(np.asarray(pts, dtype=np.float64)[:, :2])
            if len(pts) < 3 or abs(signed_area(pts)) < 1e-12:
                raise GeometryError(self.part, step, f"outline {i} is degenerate ({len(pts)} points)")
            want_ccw = i == 0
            if (signed_area(pts) > 0) != want_ccw:
                pts = pts[::-1].copy()
            contours.append(pts)
        cs = manifold3d.CrossSection(contours, manifold3d.FillRule.Positive)
        if cs.is_empty() or cs.area() <= 0:
            raise GeometryError(self.part, step, "the outline encloses no area")
        return cs

    # -- 3D primitives -------------------------------------------------------------------
    def cylinder(self, radius: float, height: float, step: str, center: bool = False,
                 segments: int | None = None) -> Solid:
        """A cylinder along +z (inscribed polygon), base at z = 0 unless ``center``."""
        if radius <= 0 or height <= 0:
            raise GeometryError(self.part, step, f"cylinder radius {radius} and height {height} must be positive")
        n = segments or self.segments(radius)
        return _checked(manifold3d.Manifold.cylinder(float(height), float(radius), float(radius), int(n), center),
                        self.part, step)

    def hole(self, radius: float, height: float, step: str, center: bool = False) -> Solid:
        """A cutter for a hole of at least ``radius``: the polygon circumscribes the circle."""
        n = self.segments(radius)
        return self.cylinder(circumscribed_radius(radius, n), height, step, center=center, segments=n)

    def box(self, size: Sequence[float], step: str, center: bool = False) -> Solid:
        if min(size) <= 0:
            raise GeometryError(self.part, step, f"box size {tuple(size)} must be positive")
        return _checked(manifold3d.Manifold.cube(tuple(float(s) for s in size), center), self.part, step)

    def extrude(self, outlines: Sequence[np.ndarray], height: float, step: str) -> Solid:
        """Extrude outlines (first = outer boundary, rest = holes) along +z from z = 0."""
        if height <= 0:
            raise GeometryError(self.part, step, f"extrusion height {height} must be positive")
        return _checked(manifold3d.Manifold.extrude(self._section(outlines, step), float(height)), self.part, step)

    def revolve(self, outline: np.ndarray, step: str, radius_for_segments: float) -> Solid:
        """Revolve an outline in the (r, z) half-plane (r >= 0) about the z axis, full turn."""
        n = self.segments(radius_for_segments)
        return _checked(manifold3d.Manifold.revolve(self._section([outline], step), n, 360.0), self.part, step)

    def union_all(self, solids: Sequence[Solid], step: str) -> Solid:
        """One boolean union of many solids (much faster than fusing in a loop)."""
        if not solids:
            raise GeometryError(self.part, step, "nothing to unite")
        return _checked(manifold3d.Manifold.batch_boolean([s._m for s in solids], manifold3d.OpType.Add),
                        self.part, step)


def to_trimesh(solid: Solid):
    """The solid as a ``trimesh.Trimesh`` (``process=False``: manifold's indexed mesh is kept as is)."""
    import trimesh

    verts, faces = solid.arrays()
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)


def check_printable(name: str, mesh) -> None:
    """Refuse a mesh that is not a closed, consistently oriented, single-body, positive volume."""
    if len(mesh.faces) == 0:
        raise GeometryError(name, "export check", "the mesh has no triangles")
    if not mesh.is_watertight:
        raise GeometryError(name, "export check", "the mesh is not closed (some edges have no partner face)")
    if not mesh.is_winding_consistent:
        raise GeometryError(name, "export check", "the triangles are not consistently oriented")
    bodies = int(mesh.body_count)
    if bodies != 1:
        raise GeometryError(name, "export check", f"the mesh has {bodies} separate bodies, a part must be one")
    if not mesh.volume > 0:
        raise GeometryError(name, "export check", f"the mesh encloses volume {mesh.volume:.3g} mm^3 "
                            "(inside out or flat)")
