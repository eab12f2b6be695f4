"""Planning in 3D for vine robots with tapes round the tube (docs/planning3d.md).

Each wrinkle rotates the heading toward its tape (:mod:`vinedesign.model.bend3d`); between
wrinkles the body grows straight. :func:`plan3d` turns a 3D goal among 3D obstacles (boxes and
closed meshes) into the grow/wrinkle program. Planar planning (:mod:`vinedesign.plan`) is
untouched.
"""

from vinedesign.plan3d.device import Device3D, device_from_design
from vinedesign.plan3d.freespace import plan_exhaustive, plan_free_space3d
from vinedesign.plan3d.path import Path3D, Pose3D, Problem3D
from vinedesign.plan3d.planner import Plan3DResult, plan3d  # noqa: E402
from vinedesign.plan3d.scene import Scene, load_scene

__all__ = ["Device3D", "Path3D", "Plan3DResult", "Pose3D", "Problem3D", "Scene", "device_from_design", "load_scene",
           "plan3d", "plan_exhaustive", "plan_free_space3d"]
