"""``check --range N``: the assembly over a variable-angle design's rotation range, mesh as referee (issue 22).

Each checked rotation ``r`` (``N`` evenly from ``wrinkle_inducer.rotation_min_deg`` to
``rotation_deg``, both ends included) is the design with ``rotation_deg = r``: its induced states
pose the support arms at ``r`` and the bonding arm at the linkage's stroke for ``r``
(:mod:`vinedesign.device.layout`), and :func:`vinedesign.assembly.check.check_assembly` measures
collisions, gaps and the support arms' tip lift on the posed meshes. The measured lift is
compared with :func:`vinedesign.model.angle.tip_lift_at_rotation_mm` at ``r``.
"""

from __future__ import annotations

import numpy as np

from vinedesign.assembly.check import check_assembly
from vinedesign.errors import InputError
from vinedesign.model.angle import rotation_range_deg, tip_lift_at_rotation_mm

#: Most rotations one ``check --range`` poses (each is a whole assembly check).
MAX_RANGE_CHECKS = 25


def range_rotations_deg(design, count: int) -> list[float]:
    """``count`` rotations evenly over the design's range, both ends (one for a fixed angle)."""
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_RANGE_CHECKS:
        raise InputError(f"--range = {count!r}: the number of rotations to check; valid: an integer "
                         f"1..{MAX_RANGE_CHECKS}")
    lo, hi = rotation_range_deg(design)
    if hi <= lo or count == 1:
        return [hi]
    return [float(x) for x in np.linspace(lo, hi, count)]


def check_range(design, count: int = 3, keep_gaps: int = 3) -> dict:
    """Check the assembly at ``count`` rotations of the range: ``{"ok", "rotations": [{"rotation_deg",
    "ok", "collisions", "min_gap_mm", "support_arm_tip_lift_mm", "model_tip_lift_mm"}, ...]}``."""
    rows = []
    for r in range_rotations_deg(design, count):
        posed = design.with_values({"wrinkle_inducer.rotation_deg": r})
        rep = check_assembly(posed, keep_gaps=keep_gaps)
        rows.append({"rotation_deg": r, "ok": rep.ok, "collisions": len(rep.collisions),
                     "min_gap_mm": rep.min_gap_mm, "support_arm_tip_lift_mm": rep.tip_lift_mm,
                     "model_tip_lift_mm": float(tip_lift_at_rotation_mm(design, r))})
    return {"ok": all(row["ok"] for row in rows), "rotations": rows}


def format_range(result: dict) -> str:
    lines = ["rotation   status      min gap    tip lift (mesh)   tip lift (model)"]
    for row in result["rotations"]:
        status = "ok" if row["ok"] else f"{row['collisions']} COLLISION(S)"
        lines.append(f"{row['rotation_deg']:7.3f}    {status:<10} {row['min_gap_mm']:7.3f} mm   "
                     f"{row['support_arm_tip_lift_mm']:9.3f} mm      {row['model_tip_lift_mm']:9.3f} mm")
    lines.append("no collisions at any checked rotation" if result["ok"] else "COLLISIONS at some rotation")
    return "\n".join(lines)
