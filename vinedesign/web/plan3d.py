"""The 3D plan on the design page: ``vinedesign plan3d`` over boxes (or one uploaded mesh).

:func:`plan3d_query` builds the problem the command builds with its defaults (the design's
bends from its turn model, wrinkle spacing, body width, first/last growth; goal tolerance 1 mm,
at most 6 wrinkles), plans it with the same planner and returns the same document (``plan3d
--json``) plus the obstacles as the page draws them: boxes by their corners, a mesh by its
vertices and triangles.
"""

from __future__ import annotations

import base64
import binascii
import io
import math
from typing import Any

import trimesh

from vinedesign.device import derive
from vinedesign.errors import InputError
from vinedesign.plan3d.device import device_from_design
from vinedesign.document_hash import seal
from vinedesign.plan3d.document import plan3d_document
from vinedesign.plan3d.path import DEFAULT_MAX_TURNS_3D, Pose3D, Problem3D
from vinedesign.plan3d.planner import plan3d
from vinedesign.plan3d.scene import Scene
from vinedesign.plan3d.search import DEFAULT_MAX_EXPANSIONS
from vinedesign.web.engine import Design

#: Most boxes one query may carry, and the largest uploaded mesh (triangles).
MAX_BOXES = 64
MAX_MESH_TRIANGLES = 200_000
#: The example the page starts from (the reference's body turning up and left beside one box).
DEFAULTS = {"start": [0, 0, 0, 0, 0], "goal": [1500, 300, 300], "boxes": [[600, 100, -50, 800, 500, 250]]}


def _numbers(name: str, v: Any, lengths: tuple[int, ...], example: str) -> list[float]:
    ok = isinstance(v, list) and len(v) in lengths and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    if not ok:
        raise InputError(f"{name} = {str(v)[:80]}: must be a list of {' or '.join(map(str, lengths))} finite numbers "
                         f"(mm, deg); valid: e.g. {example}")
    return [float(x) for x in v]


def uploaded_mesh(data: Any) -> trimesh.Trimesh:
    """An uploaded mesh file, ``{"type": "stl" | "obj" | "ply", "base64": the file's bytes}``, read by
    trimesh (InputError if it cannot be read; the scene refuses one that is not closed)."""
    if not isinstance(data, dict) or data.get("type") not in ("stl", "obj", "ply") or not isinstance(data.get("base64"), str):
        raise InputError("mesh: valid: {\"type\": \"stl\" | \"obj\" | \"ply\", \"base64\": the file's bytes}")
    try:
        raw = base64.b64decode(data["base64"], validate=True)
    except (binascii.Error, ValueError):
        raise InputError("mesh: base64 is not valid base64; valid: the file's bytes, base64-encoded") from None
    try:
        mesh = trimesh.load(io.BytesIO(raw), file_type=data["type"], force="mesh")
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds for a bad file
        raise InputError(f"mesh: the file could not be read as {data['type']} ({type(exc).__name__}); "
                         "valid: a closed triangle mesh") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) > MAX_MESH_TRIANGLES:
        raise InputError(f"mesh: valid: one triangle mesh of at most {MAX_MESH_TRIANGLES} triangles")
    return mesh


def plan3d_query(design: Design, data: dict) -> dict:
    """The ``plan3d --json`` document for ``data``'s start, goal, boxes and mesh, with ``obstacles``."""
    start = _numbers("start", data.get("start", DEFAULTS["start"]), (4, 5, 6), "[0, 0, 0, 0, 0]")
    goal = _numbers("goal", data.get("goal", DEFAULTS["goal"]), (3,), "[1500, -300, -400]")
    boxes = data.get("boxes", DEFAULTS["boxes"])
    if not isinstance(boxes, list) or len(boxes) > MAX_BOXES:
        raise InputError(f"boxes: valid: a list of at most {MAX_BOXES} [x0, y0, z0, x1, y1, z1] corners (mm)")
    dev = derive(design)
    scene = Scene()
    drawn = []
    for k, b in enumerate(boxes):
        c = _numbers(f"boxes[{k}]", b, (6,), "[600, -500, -150, 800, 100, 50]")
        lo = [min(a, b) for a, b in zip(c[:3], c[3:])]
        hi = [max(a, b) for a, b in zip(c[:3], c[3:])]
        scene.add_box(lo, hi, f"box {k + 1}")
        drawn.append({"kind": "box", "lo": lo, "hi": hi})
    if data.get("mesh") is not None:
        mesh = uploaded_mesh(data["mesh"])
        scene.add_mesh(mesh, "uploaded mesh")
        drawn.append({"kind": "mesh", "vertices": mesh.vertices.round(3).tolist(), "faces": mesh.faces.tolist()})
    problem = Problem3D(start=Pose3D(*start), goal_xyz=tuple(goal), device=device_from_design(dev),
                        max_turns=DEFAULT_MAX_TURNS_3D, first_mm=dev.cycle.first_mm, last_mm=dev.cycle.last_mm,
                        ).validate()
    result = plan3d(problem, scene if scene.obstacles else None, max_expansions=DEFAULT_MAX_EXPANSIONS)
    doc = plan3d_document(result, dev, dev.turn_model())
    doc["obstacles"] = drawn
    doc["body_radius_mm"] = problem.device.body_radius_mm
    return seal(doc)  # the content hash covers the two fields added here (vinedesign.document_hash)
