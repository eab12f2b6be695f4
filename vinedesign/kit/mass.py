"""The end-device's mass with every bought part of the BOM (issue 23).

:func:`vinedesign.assembly.mass.device_mass` weighs every placed solid of the assembly; the BOM
(:func:`vinedesign.kit.bom.bought_parts`) also has fasteners that the assembly does not model as
solids: the motor clamp's, tape guides', marker mount's and servo tabs' screws and nuts. Each is
added here as a steel point mass at the hole it fills (:func:`vinedesign.model.mass.screw_mass_g`,
:func:`~vinedesign.model.mass.nut_mass_g`: closed forms of ISO 4762 / ISO 4032 shapes). The frame
joint's hardware is already a solid of the assembly; the mounting-hole screws fix the device to
your mount and are not counted on the robot.
"""

from __future__ import annotations

import json

from vinedesign.assembly.mass import MassReport, PrintSettings, device_mass
from vinedesign.kit import bom, device
from vinedesign.model import mass as mm

#: BOM joints whose fasteners have no solid in the assembly but ride on the robot.
MASS_JSON = "mass.json"
POINT_JOINTS = ("motor clamp", "tape guide", "lower tape guide", "marker mount", "servo tabs")


def bom_fastener_bodies(design, asm) -> list[mm.Body]:
    """One steel point body per screw or nut of :data:`POINT_JOINTS`, at the hole it fills."""
    fr = design.frame
    j = device.frame_joint(design)
    out = []
    for line in bom.fasteners(design, asm):
        joint = line.key.get("joint")
        if joint not in POINT_JOINTS:
            continue
        d = float(line.key["diameter_mm"])
        if line.key.get("nut"):
            each = float(mm.nut_mass_g(d, j.nut_across_flats_mm, j.nut_thickness_mm))
            what = f"M{d:g} hex nut"
        else:
            head = fr.fastener_head_diameter_mm if abs(d - fr.fastener_diameter_mm) < 1e-9 else 2.0 * d
            each = float(mm.screw_mass_g(d, float(line.key["length_mm"]), head))
            what = f"M{d:g} x {line.key['length_mm']:g} screw"
        # a line's holes list one hole per copy first (the marker mount's pilots follow its plate holes)
        for k, h in enumerate(line.holes[: line.quantity], 1):
            out.append(mm.point_body(f"{joint.replace(' ', '_')}_{'nut' if line.key.get('nut') else 'screw'}_{k}",
                                     "bought", each, h.point, f"steel {what}, closed form (ISO shape)"))
    return out


def device_mass_with_bom(design, built: dict | None = None, settings: PrintSettings | None = None) -> MassReport:
    """Every body on the robot and the tooling, with the BOM's fasteners (module docstring)."""
    asm = device.assemble(device.derive(design), built)
    report = device_mass(design, built, settings, asm=asm)
    report.bodies += bom_fastener_bodies(design, asm)
    return report


def mass_files(design, built: dict | None = None, settings: PrintSettings | None = None) -> tuple[dict, bytes]:
    """(the manifest's ``mass`` summary without the bodies, ``mass.json`` with every body) of a build."""
    summary = device_mass_with_bom(design, built, settings).summary(design)
    summary["print_settings"] = (settings or PrintSettings()).as_dict()
    blob = json.dumps(summary, indent=2).encode("utf-8")
    short = {k: v for k, v in summary.items() if k != "bodies"}
    return short, blob
