"""The end-device's measured mass properties: every placed part of the assembly, from its mesh (issue 23).

Each instance of :func:`vinedesign.assembly.assemble` in the standby state is a body
(:class:`vinedesign.model.mass.Body`):

* printed parts: the plastic of :func:`vinedesign.model.mass.plastic_volume_mm3` (the part's
  volume and surface area on its mesh, the printer's nozzle, the perimeters and infill of
  :class:`PrintSettings`) at the filament's density; centre of mass and inertia of the placed
  mesh scaled to that mass;
* the rubber sleeves: their solid volume at the casting silicone's density (catalogue.toml);
* bought parts modelled in the assembly: servos and the roller motor at their catalogue mass
  (placed at their body's centroid, inertia of the body scaled to it; a model not in the
  catalogue is estimated from the SG90's or the N20's density and labelled so), pins, shafts,
  screws and nuts as steel solids;
* the roller bearings, not modelled as solids, as point masses in their seats.

What rides on the robot and what is tooling is explicit: the sleeve mould's cup and lid
(and the kit's fit coupon, which is not a part of the assembly) are listed as tooling, off the
robot; electronics (board, driver, supply) are off the robot, on the tether. Fasteners that the
BOM adds without a solid (tape guides, motor clamp, marker mount, servo tabs) are added by the
kit layer (:func:`vinedesign.kit.mass.device_mass_with_bom`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vinedesign.assembly.assemble import Assembly, assemble
from vinedesign.device import Device, derive
from vinedesign.device.layout import state
from vinedesign.kernel import Solid, to_trimesh
from vinedesign.exchange.printer import Printer
from vinedesign.model import mass as mm
from vinedesign.parts import PARTS

#: Parts that are tooling, not on the robot.
TOOLING = ("sleeve_mould_cup", "sleeve_mould_lid")
CAST = ("rubber_sleeve",)
#: Density (g/cm^3) used for a servo or motor not in the catalogue: the SG90's 9 g over its body's volume
#: (22.8 x 12.2 x 22.7 mm plus tabs, about 6.66 cm^3) and the N20's 10.5 g over its 3.96 cm^3 modelled body.
FALLBACK_DENSITY = {"servo": 9.0 / 6.657, "motor": 10.5 / 3.962}


@dataclass(frozen=True)
class PrintSettings:
    """Perimeters and infill of the printed parts: one default, and per part overrides."""

    perimeters: int = mm.PERIMETERS
    infill: float = mm.INFILL
    per_part: dict = field(default_factory=dict)  # part -> (perimeters, infill)

    def of(self, part: str) -> tuple[int, float]:
        return self.per_part.get(part, (self.perimeters, self.infill))

    def as_dict(self) -> dict:
        return {"perimeters": self.perimeters, "infill": self.infill,
                "per_part": {k: {"perimeters": p, "infill": f} for k, (p, f) in sorted(self.per_part.items())}}


@dataclass
class MassReport:
    bodies: list[mm.Body]

    def on_robot(self) -> list[mm.Body]:
        return [b for b in self.bodies if b.on_robot]

    def totals(self, on_robot: bool = True) -> dict:
        bodies = self.on_robot() if on_robot else self.bodies
        M, com, inertia = mm.combine(bodies)
        return {"mass_g": M, "com_mm": com, "inertia_g_mm2": inertia}

    def by_kind(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for b in self.on_robot():
            out[b.kind] = out.get(b.kind, 0.0) + b.mass_g
        return out

    def summary(self, design) -> dict:
        t = self.totals()
        tube = design.tube
        r = tube.flat_width_mm / np.pi
        load = mm.load_on_tube(t["mass_g"], float(t["com_mm"][1]), tube.pressure_kpa, r, tube.wall_thickness_mm)
        tooling = [b for b in self.bodies if not b.on_robot]
        return {
            "on_robot_mass_g": round(t["mass_g"], 2),
            "on_robot_by_kind_g": {k: round(v, 2) for k, v in sorted(self.by_kind().items())},
            "com_mm": [round(float(v), 3) for v in t["com_mm"]],
            "inertia_about_com_g_mm2": [[round(float(v), 0) for v in row] for row in t["inertia_g_mm2"]],
            "tooling_mass_g": round(sum(b.mass_g for b in tooling), 2),
            "tooling": [b.name for b in tooling],
            "off_robot": "controller board, motor driver and power supply (on the tether); the tube and tape",
            "load": load,
            "frame": "device frame: x along the roller axes, y along the tube's growth (nip line at y = 0), z up",
            "bodies": [b.as_dict() for b in self.bodies],
        }


def _mesh_body(name, kind, solid: Solid, mass_g: float, on_robot: bool, source: str, detail: dict) -> mm.Body:
    mesh = to_trimesh(solid)
    V = float(mesh.volume)
    scale = mass_g / V if V > 0 else 0.0
    # trimesh's moment_inertia is about the centre of mass at unit density (mm^5): scale to g mm^2
    return mm.Body(name, kind, mass_g, np.asarray(mesh.center_mass, dtype=float),
                   np.asarray(mesh.moment_inertia, dtype=float) * scale, on_robot, source,
                   {"volume_mm3": round(V, 2), **detail})


def _catalogued(family: str, model: str, solid: Solid) -> tuple[float, str]:
    mass, source = mm.catalogue_mass_g(family, model)
    if mass is None:
        V = float(to_trimesh(solid).volume)
        mass = V * FALLBACK_DENSITY[family] / 1000.0
        source = f"estimate: {model!r} {source}: its modelled body at {FALLBACK_DENSITY[family]:.2f} g/cm^3"
    return mass, source


def device_mass(design, built: dict[str, Solid] | None = None, settings: PrintSettings | None = None,
                asm: Assembly | None = None) -> MassReport:
    """Every body of the end-device (module docstring). ``built``: part name -> solid (else built)."""
    dev: Device = derive(design)
    design = dev.design
    settings = settings or PrintSettings()
    asm = asm or assemble(dev, built)
    solids = built or {i.part: i.solid for i in asm.instances if i.part}
    printer = Printer.of(design)
    rho_p = printer.density_g_cm3
    rho_steel = mm.density_g_cm3("steel")
    st = state("standby")
    bodies: list[mm.Body] = []
    for inst in asm.instances:
        posed = inst.posed(st)
        if inst.part in CAST:
            V = float(to_trimesh(inst.solid).volume)
            bodies.append(_mesh_body(inst.name, "cast", posed, V * mm.density_g_cm3("silicone") / 1000.0, True,
                                     mm.catalogue()["density"]["silicone"]["source"], {}))
        elif inst.part is not None:
            mesh = to_trimesh(inst.solid)
            n, f = settings.of(inst.part)
            plastic = mm.plastic_volume_mm3(float(mesh.volume), float(mesh.area), printer.nozzle_diameter_mm, n, f)
            bodies.append(_mesh_body(inst.name, "printed", posed, plastic * rho_p / 1000.0, True,
                                     f"{printer.filament} at {rho_p:g} g/cm^3, {n} perimeters, {f:.0%} infill",
                                     {"part": inst.part, "plastic_mm3": round(plastic, 2), "area_mm2":
                                      round(float(mesh.area), 2), "perimeters": n, "infill": f}))
        elif inst.name.startswith("servo_"):
            mass, source = _catalogued("servo", design.servo.model, inst.solid)
            bodies.append(_mesh_body(inst.name, "bought", posed, mass, True, source, {}))
        elif inst.name == "roller_motor":
            mass, source = _catalogued("motor", design.roller_motor.model, inst.solid)
            bodies.append(_mesh_body(inst.name, "bought", posed, mass, True, source, {}))
        else:  # pins, shafts, the frame joint's screws and nuts: steel solids
            V = float(to_trimesh(inst.solid).volume)
            bodies.append(_mesh_body(inst.name, "bought", posed, V * rho_steel / 1000.0, True,
                                     "steel solid as modelled", {}))
    # the bearings in the frame's seats (bom.py's positions)
    lay, r, fr = dev.layout, design.rollers, design.frame
    dims = (r.shaft_diameter_mm, fr.bearing_outer_diameter_mm, fr.bearing_width_mm)
    designation = "685ZZ" if dims == (5.0, 11.0, 5.0) else None
    bm, bsrc = mm.bearing_mass_g(*dims, designation)
    sx_r = lay.right_cheek_inner_x_mm + fr.bearing_width_mm / 2
    sx_l = lay.left_cheek_inner_x_mm - fr.bearing_width_mm / 2
    for i, p in enumerate([(sx_r, 0.0, lay.idler_axis_z_mm), (sx_r, 0.0, lay.driven_axis_z_mm),
                           (sx_l, 0.0, lay.idler_axis_z_mm)], 1):
        bodies.append(mm.point_body(f"bearing_{i}", "bought", bm, p, bsrc))
    # tooling: printed, not on the robot
    for spec in PARTS:
        if spec.name in TOOLING:
            solid = solids.get(spec.name) if solids else None
            if solid is None:
                solid = spec.build(dev)
            mesh = to_trimesh(solid)
            n, f = settings.of(spec.name)
            plastic = mm.plastic_volume_mm3(float(mesh.volume), float(mesh.area), printer.nozzle_diameter_mm, n, f)
            bodies.append(_mesh_body(spec.name, "printed", solid, spec.count(dev) * plastic * rho_p / 1000.0, False,
                                     "tooling: casts the sleeves, not on the robot", {"part": spec.name}))
    return MassReport(bodies)
