"""Print orientation: each printed part's print frame, and what it needs on the bed.

Every part is built in its *build frame* (the frame the assembly places). Its *print frame* is a
4x4 matrix from the build frame to the pose on the bed: the part turned so that its declared face
points down, then moved so that it stands on z = 0 centred on x = y = 0. It is applied only at
export (STL files, plates, slicing), so the assembly keeps placing build-frame solids.

:data:`PRINT_DOWN` declares, for each part, which build-frame direction points down on the bed.
The choice follows one rule -- no overhang steeper than the printer's limit where the geometry
allows, then the largest flat face down -- and ``tests/test_kit_orient.py`` checks that no other
axis-aligned pose of the part needs no supports where the declared one needs them, or needs them
as little and has more bed contact. Why each part stands as it does:

* rollers, gears, mould cup and lid, tape guides, frame pieces, the marker mount, the fit coupon:
  as built (on their flat end, floor, foot, base plate or underside); the rollers (the far shoulder's ledge) and the frame
  pieces (the tops of the horizontal bores) need supports in every pose, so they stand on their
  largest face;
* the pivoted arms (support, bonding, compensation) lie on their *side* (build -x down): bar and
  hub are one prism along x, so every wall is vertical, the pin bore is printed round and
  upright, and bending loads in the arm's plane of motion run along the layers;
* the cranks and the coupler lie on their plate (build -x down), the crank pin upright;
* the horn adapter stands on its pin end (build +z down): the pin bore's ceiling is the smaller
  bridge;
* the motor clamp stands on its flange (build +z down): the cap's closed end bridges the pocket.

Overhang (:func:`analyse`), on the mesh with trimesh's face normals: a face overhangs when its
normal is within ``90 - max_overhang_deg`` of straight down and it is above the first layer. A
*horizontal* overhanging region is a bridge -- printable without supports -- when it is held at
both ends: its boundary is wholly on walls that go down from it (the ceiling of a blind hole), or
the part of its boundary on such walls comes in two or more separate pieces (a slot's or pocket's
ceiling) -- and spans no more than :data:`MAX_BRIDGE_MM` (twice the farthest point from its
anchors). A horizontal ledge held on one side only (a shoulder's underside) needs support, as
does every sloped overhang steeper than the limit and a longer bridge (the four-tape frame's
beam across the cheeks, issue 24).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Build-frame direction that points down on the bed, per part (see the module docstring).
PRINT_DOWN: dict[str, tuple[float, float, float]] = {
    "roller_driven": (0, 0, -1),
    "roller_idler": (0, 0, -1),
    "side_gear": (0, 0, -1),
    "rubber_sleeve": (0, 0, -1),
    "sleeve_mould_cup": (0, 0, -1),
    "sleeve_mould_lid": (0, 0, -1),
    "support_arm": (-1, 0, 0),
    "bonding_arm": (-1, 0, 0),
    "compensation_arm": (-1, 0, 0),
    "support_crank": (-1, 0, 0),
    "bonding_crank": (-1, 0, 0),
    "coupler_link": (-1, 0, 0),
    "servo_horn_adapter": (0, 0, 1),
    "tape_guide": (0, 0, -1),
    "motor_clamp": (0, 0, 1),
    "marker_mount": (0, 0, -1),
    "frame_front": (0, 0, -1),
    "frame_rear": (0, 0, -1),
    "fit_coupon": (0, 0, -1),
}

AXES = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
_HORIZONTAL = 0.9998  # |n_z| above this: a horizontal face (within ~1.1 deg)
_BED_EPS_MM = 1e-3


def rotation_down(down) -> np.ndarray:
    """A 4x4 rotation taking the unit direction ``down`` onto -z (a proper rotation, det +1).

    For the six axis directions it is the quarter or half turn about a horizontal axis (x or y)."""
    d = np.asarray(down, dtype=float)
    d = d / np.linalg.norm(d)
    target = np.array([0.0, 0.0, -1.0])
    m = np.eye(4)
    c = float(d @ target)
    if c > 1 - 1e-12:
        return m
    if c < -1 + 1e-12:  # half turn about x
        m[:3, :3] = np.diag([1.0, -1.0, -1.0])
        return m
    axis = np.cross(d, target)
    s = np.linalg.norm(axis)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    m[:3, :3] = np.eye(3) + s * kx + (1 - c) * kx @ kx
    return m


def pose_matrix(down, verts: np.ndarray) -> np.ndarray:
    """Build frame -> print pose for ``down``: turned, then on z = 0, centred on x = y = 0."""
    r = rotation_down(down)
    v = verts @ r[:3, :3].T
    lo, hi = v.min(0), v.max(0)
    t = np.eye(4)
    t[:3, 3] = (-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2])
    return t @ r


def print_frame(part: str, verts: np.ndarray) -> np.ndarray:
    """The declared print frame of ``part`` (4x4), given its build-frame vertices."""
    return pose_matrix(PRINT_DOWN[part], verts)


@dataclass(frozen=True)
class PrintAnalysis:
    """A part in its print pose: size on the bed, contact and overhang areas (mm, mm^2)."""

    size_mm: tuple[float, float, float]
    contact_mm2: float
    overhang_mm2: float
    bridge_mm2: float

    @property
    def support_mm2(self) -> float:
        """Overhang area that needs supports (overhang minus bridges)."""
        return self.overhang_mm2 - self.bridge_mm2

    @property
    def needs_supports(self) -> bool:
        return self.support_mm2 > SUPPORT_THRESHOLD_MM2


#: Below this support area (mm^2) a part is said to need no supports (numerical slivers).
SUPPORT_THRESHOLD_MM2 = 1.0


def analyse(verts: np.ndarray, faces: np.ndarray, max_overhang_deg: float, first_layer_mm: float) -> PrintAnalysis:
    """Contact, overhang and bridge areas of a mesh already in its print pose (on z = 0)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    normals, areas = mesh.face_normals, mesh.area_faces
    tri_z = verts[faces][:, :, 2]
    zmax = tri_z.max(1)
    down = normals[:, 2]
    on_bed = (down < -_HORIZONTAL) & (zmax < _BED_EPS_MM)
    limit = np.cos(np.radians(90.0 - max_overhang_deg))  # n_z below -limit: steeper than allowed
    over = (down < -limit) & ~on_bed & (zmax > first_layer_mm)
    horizontal = over & (down < -_HORIZONTAL)
    bridge = _bridged(mesh, np.flatnonzero(horizontal), tri_z)
    lo, hi = verts.min(0), verts.max(0)
    return PrintAnalysis(tuple(float(v) for v in hi - lo), float(areas[on_bed].sum()), float(areas[over].sum()),
                         float(areas[bridge].sum()))


def _bridged(mesh, horizontal: np.ndarray, tri_z: np.ndarray) -> np.ndarray:
    """Indices of the horizontal overhang faces that lie in bridged regions (module docstring)."""
    if len(horizontal) == 0:
        return horizontal
    import trimesh

    adj = mesh.face_adjacency  # (k, 2) faces sharing an edge
    adj_edges = mesh.face_adjacency_edges  # (k, 2) that edge's vertices
    unshared = mesh.face_adjacency_unshared  # (k, 2) each face's vertex off the edge
    vz = mesh.vertices[:, 2]
    in_h = np.zeros(len(mesh.faces), dtype=bool)
    in_h[horizontal] = True
    both = in_h[adj[:, 0]] & in_h[adj[:, 1]]
    regions = trimesh.graph.connected_components(adj[both], nodes=horizontal, min_len=1)
    label = np.full(len(mesh.faces), -1)
    for i, r in enumerate(regions):
        label[np.asarray(r, dtype=int)] = i
    out = []
    for i, region in enumerate(regions):
        z = float(tri_z[int(region[0])].mean())
        a_in, b_in = label[adj[:, 0]] == i, label[adj[:, 1]] == i
        edge = a_in ^ b_in  # exactly one side in the region: a boundary edge
        other_third = np.where(a_in[edge], unshared[edge, 1], unshared[edge, 0])
        down = vz[other_third] < z - _BED_EPS_MM
        anchored = [tuple(e) for e in adj_edges[edge][down].tolist()]
        if anchored and (not np.any(~down) or _pieces(anchored) >= 2) and \
                _span_mm(mesh, np.asarray(region, dtype=int), anchored) <= MAX_BRIDGE_MM:
            out.extend(int(f) for f in region)
    return np.array(sorted(out), dtype=int)


#: The longest bridge printed without supports (mm): PLA and PETG bridge cleanly up to about 50 mm
#: on a tuned printer (the common FDM guidance); a longer one sags and is supported.
MAX_BRIDGE_MM = 50.0


def _span_mm(mesh, region: np.ndarray, anchored: list[tuple[int, int]]) -> float:
    """The bridge's span: twice the farthest any point of the region lies from its anchored edges
    (the region's triangles and the edges sampled every millimetre or so)."""
    from scipy.spatial import cKDTree

    v = mesh.vertices[:, :2]
    anchors = []
    for a, b in anchored:
        n = max(2, int(np.ceil(np.linalg.norm(v[b] - v[a]))) + 1)
        anchors.append(v[a] + (v[b] - v[a]) * np.linspace(0, 1, n)[:, None])
    tri = v[mesh.faces[region]]  # (k, 3, 2)
    g = np.linspace(0, 1, 9)
    u, w = np.meshgrid(g, g)
    keep = (u + w) <= 1
    bary = np.column_stack([1 - u[keep] - w[keep], u[keep], w[keep]])  # (m, 3)
    pts = np.einsum("mj,kjd->kmd", bary, tri).reshape(-1, 2)
    d, _ = cKDTree(np.vstack(anchors)).query(pts)
    return 2.0 * float(d.max())


def _pieces(edges: list[tuple[int, int]]) -> int:
    """Number of connected pieces of a set of edges (union-find on their vertices)."""
    parent: dict[int, int] = {}

    def find(v):
        while parent.setdefault(v, v) != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for a, b in edges:
        parent[find(a)] = find(b)
    return len({find(v) for e in edges for v in e})


def analyse_pose(verts: np.ndarray, faces: np.ndarray, down, max_overhang_deg: float,
                 first_layer_mm: float) -> PrintAnalysis:
    """:func:`analyse` of a build-frame mesh turned to the pose with ``down`` on the bed."""
    m = pose_matrix(down, verts)
    return analyse(verts @ m[:3, :3].T + m[:3, 3], faces, max_overhang_deg, first_layer_mm)


def print_pose(name: str, verts: np.ndarray) -> np.ndarray:
    """The 4x4 print frame of a part (identity for a part with no declared frame)."""
    return print_frame(name, verts) if name in PRINT_DOWN else np.eye(4)
