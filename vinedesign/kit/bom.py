"""The bill of materials: every printed part and every bought part, from the assembly and the design.

Bought parts are read off the assembly (servos, the gear motor, pins and shafts with their cut
lengths measured on their solids, the frame joint's screws and nuts) and off the geometry's
seats and holes (bearings, the screws of each fastened joint), so a BOM line exists for every one
of them; ``tests/test_kit_bom.py`` finds every bearing seat, pin bore and fastener hole in the
meshes and matches it to a line. Each hole-filling line carries the holes it fills
(:class:`Hole`: a point on the axis, the axis, the hole's radius).

Printed parts: quantity, material, volume and -- without a slice -- an *estimate* of the plastic
and the time (:func:`estimate`); with ``vinedesign build --slice`` the plates' figures come from
PrusaSlicer and the BOM says so.

Print estimate (vinedesign's, documented in docs/kit.md): PrusaSlicer's default print settings
make walls of ``SHELL_LINES`` lines of ``1.125 x nozzle`` and fill the inside at ``INFILL``; so
the plastic is ``V_p = min(V, A t) + INFILL max(0, V - A t)`` with ``V`` the part's volume, ``A``
its surface area and ``t`` the shell thickness; mass ``= density V_p``; time ``= V_p / Q`` with
``Q`` the mean volumetric rate, fitted once to PrusaSlicer 2.5's own time estimate of the reference
design's plates (``FLOW_MM3_S``).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field

import numpy as np

from vinedesign.kit import device
from vinedesign.exchange.printer import Printer

SHELL_LINES = 3
INFILL = 0.20
#: Mean volumetric rate (mm^3/s), fitted to PrusaSlicer 2.5's time estimate of the reference plates
#: at its default speeds (docs/kit.md).
FLOW_MM3_S = 3.0

#: Common miniature ball bearings: (bore, outer, width) mm -> designation.
BEARINGS = {(5.0, 11.0, 5.0): "685ZZ", (5.0, 14.0, 5.0): "605ZZ", (5.0, 16.0, 5.0): "625ZZ",
            (3.0, 10.0, 4.0): "623ZZ", (4.0, 13.0, 5.0): "624ZZ", (6.0, 13.0, 5.0): "686ZZ",
            (8.0, 22.0, 7.0): "608ZZ"}
SCREW_LENGTHS_MM = (4, 5, 6, 8, 10, 12, 14, 16, 20, 25, 30, 35, 40)
MOTOR_DRIVER = "DRV8838 brushed DC motor driver carrier (phase/enable: DIR + PWM), or any driver with a DIR and a PWM input"
BOARD = "Raspberry Pi Pico (RP2040), MicroPython"
#: Current one micro servo draws while it starts a move (A): vinedesign's figure, the 2 A the BOM
#: has always given the two-tape device's three SG90s; not from a datasheet (the design has no
#: servo current), so check your servo's stall current.
SERVO_PEAK_A = 2.0 / 3.0


def supply_current_a(servos: int) -> float:
    """The supply's current rating (A): every servo starting at once (the firmware's ``configure``
    sets all of them to their safe pulse together; in a wrinkle it moves at most the tape's inducer
    and compensation servos, and only while the roller motor is stopped), so ``servos *
    SERVO_PEAK_A``, rounded up to 0.5 A."""
    return math.ceil(servos * SERVO_PEAK_A * 2.0 - 1e-9) / 2.0


@dataclass(frozen=True)
class Hole:
    """A hole a bought part fills: a point on its axis (world, mm), the axis, the hole's radius."""

    point: tuple[float, float, float]
    axis: str  # "x", "y" or "z"
    radius_mm: float


@dataclass
class Line:
    category: str
    item: str
    spec: str
    quantity: int
    used_in: str
    key: dict = field(default_factory=dict)  # machine-readable size: diameter_mm, length_mm, ...
    holes: list[Hole] = field(default_factory=list)


def _stock(length: float) -> int:
    return next((L for L in SCREW_LENGTHS_MM if L >= length - 1e-9), SCREW_LENGTHS_MM[-1])


def bought_parts(design, asm) -> list[Line]:
    """Every bought part of the device."""
    st = device.state("standby")
    lay = asm.layout
    fr, fit, s, m, r = design.frame, design.print_fit, design.servo, design.roller_motor, design.rollers
    c = fit.clearance_mm
    lines: list[Line] = []
    servos = [i for i in asm.instances if i.part is None and i.name.startswith("servo_")]
    lines.append(Line("actuator", f"servo {s.model}", f"{s.body_length_mm:g} x {s.body_width_mm:g} x "
                      f"{s.body_height_mm:g} mm body, {s.stall_torque_n_mm:g} N mm stall, {s.travel_deg:g} deg",
                      len(servos), ", ".join(i.name for i in servos), {"model": s.model}))
    lines.append(Line("actuator", f"gear motor {m.model}", f"{m.gear_ratio:g}:1 gearbox, {m.body_width_mm:g} x "
                      f"{m.body_height_mm:g} mm body, {m.shaft_diameter_mm:g} mm D-shaft, encoder "
                      f"{m.encoder_counts_per_motor_rev} counts/motor rev", 1, "roller_motor", {"model": m.model}))
    # pins and shafts: diameter and cut length measured on their solids (each along x)
    rods: dict[tuple[str, float, float], list[str]] = {}
    for i in asm.instances:
        if i.part is None and ("_pin" in i.name or i.name.startswith("shaft_")):
            lo, hi = i.posed(st).bounds
            kind = "shaft" if i.name.startswith("shaft_") else "pin"
            rods.setdefault((kind, round(float(hi[1] - lo[1]), 3), round(float(hi[0] - lo[0]), 2)), []).append(i.name)
    for (kind, dia, length), names in sorted(rods.items()):
        holes = []
        lines.append(Line("shaft and pin", f"steel {kind} {dia:g} mm", f"diameter {dia:g} mm (h6 ground rod), cut to "
                          f"{length:g} mm", len(names), ", ".join(names),
                          {"diameter_mm": dia, "length_mm": length}, holes))
    # pins in their frame bores
    pin_r = lay.pin_diameter_mm / 2 + c
    lx = (lay.left_cheek_outer_x_mm + lay.left_cheek_inner_x_mm) / 2
    rx = (lay.right_cheek_outer_x_mm + lay.right_cheek_inner_x_mm) / 2
    bore_at = {}
    for station in lay.stations:
        bore_at["support_pin" + station.suffix] = [(lx, *station.support_pivot)]
        bore_at["bonding_pin" + station.suffix] = [(lx, *station.bonding_pivot), (rx, *station.bonding_pivot)]
    shaft_r = r.shaft_diameter_mm / 2 + c
    seat_w = fr.bearing_width_mm
    bx_r = lay.right_cheek_inner_x_mm + seat_w + (lay.cheek_thickness_mm - seat_w) / 2
    bx_l = lay.left_cheek_inner_x_mm - seat_w - (lay.cheek_thickness_mm - seat_w) / 2
    shaft_at = {"shaft_idler": [(bx_l, 0.0, lay.idler_axis_z_mm), (bx_r, 0.0, lay.idler_axis_z_mm)],
                "shaft_driven": [(bx_r, 0.0, lay.driven_axis_z_mm)]}
    for line in lines:
        for name in line.used_in.split(", "):
            line.holes += [Hole(p, "x", pin_r) for p in bore_at.get(name, [])]
            line.holes += [Hole(p, "x", shaft_r) for p in shaft_at.get(name, [])]
    # bearings: the frame's seats
    seat_r = fr.bearing_outer_diameter_mm / 2 + c
    sx_r = lay.right_cheek_inner_x_mm + fr.bearing_width_mm / 2
    sx_l = lay.left_cheek_inner_x_mm - fr.bearing_width_mm / 2
    seats = [Hole((sx_r, 0.0, lay.idler_axis_z_mm), "x", seat_r), Hole((sx_r, 0.0, lay.driven_axis_z_mm), "x", seat_r),
             Hole((sx_l, 0.0, lay.idler_axis_z_mm), "x", seat_r)]
    dims = (r.shaft_diameter_mm, fr.bearing_outer_diameter_mm, fr.bearing_width_mm)
    name = BEARINGS.get(dims, "ball bearing")
    lines.append(Line("bearing", f"{name} ball bearing", f"{dims[0]:g} x {dims[1]:g} x {dims[2]:g} mm (bore x outer x "
                      "width)", len(seats), "roller shafts in the frame's seats", {"bore_mm": dims[0],
                                                                                   "outer_mm": dims[1],
                                                                                   "width_mm": dims[2]}, seats))
    lines += fasteners(design, asm)
    # tape, tube, rubber, electronics
    t, tube = design.tape, design.tube
    if lay.four_tapes:
        lines.append(Line("consumable", "tape", f"{t.width_mm:g} mm wide, {t.thickness_mm:g} mm thick single-sided "
                          "packing tape (four strips: two adhesive side up under the tube, two adhesive side down "
                          "over it)", 4, "tape guides, both sides, both layers", {"width_mm": t.width_mm}))
    else:
        lines.append(Line("consumable", "tape", f"{t.width_mm:g} mm wide, {t.thickness_mm:g} mm thick single-sided "
                          "packing tape (two strips, adhesive side up)", 2, "tape guides, both sides",
                          {"width_mm": t.width_mm}))
    lines.append(Line("consumable", "tube", f"{tube.material} lay-flat tube, {tube.flat_width_mm:g} mm flat width, "
                      f"{tube.wall_thickness_mm:g} mm wall", 1, "the vine body", {"flat_width_mm": tube.flat_width_mm}))
    sl = device.sleeve_dims(design)
    vol = math.pi / 4 * (sl.outer_diameter_mm ** 2 - sl.inner_diameter_mm ** 2) * sl.length_mm
    lines.append(Line("consumable", "casting rubber", f"two-part platinum silicone, Shore 20-40 A (e.g. Smooth-On "
                      "Dragon Skin 20: pot life 25 min, cure 4 h; instructions.md), "
                      f"{2 * vol / 1000:.0f} cm^3 for the two sleeves (cast in sleeve_mould_cup/lid)", 2,
                      "rubber_sleeve_upper, rubber_sleeve_lower", {"volume_cm3": round(vol / 1000, 2)}))
    # issue 24: the glue the instructions name (arms and cranks on their round pins, the marker sheet)
    lines.append(Line("consumable", "glue", "5-minute two-part epoxy (a few grams) for the arms and cranks on their "
                      "pins; a glue stick or spray adhesive for the marker sheet", 1,
                      "wrinkle inducer, tracking marker", {"kind": "epoxy"}))
    lines.append(Line("consumable", "mould release", "release agent for silicone casting (or petroleum jelly)", 1,
                      "sleeve_mould_cup, sleeve_mould_lid", {"kind": "release"}))
    mm = asm.device.marker_mount
    lines.append(Line("tracking", "printed marker sheet, `vinedesign track --sheet markers.pdf`",
                      f"ArUco marker {mm.marker_id}, {mm.marker_size_mm:g} mm square with its white border, printed at "
                      "100 % (check the sheet's scale bar), cut out and glued into the mount's pocket", 1,
                      "marker_mount", {"marker_id": int(mm.marker_id), "marker_size_mm": float(mm.marker_size_mm)}))
    lines.append(Line("electronics", "controller board", BOARD, 1, "controller (wiring table in instructions.md)",
                      {"model": "Raspberry Pi Pico"}))
    lines.append(Line("electronics", "motor driver", MOTOR_DRIVER, 1, "between the Pico and the gear motor",
                      {"model": "DRV8838"}))
    amps = supply_current_a(len(servos))
    lines.append(Line("electronics", "power supply", f"5-6 V DC, at least {amps:g} A (servos and gear motor), common "
                      f"ground with the Pico; sized for all {len(servos)} servos starting at once at "
                      f"{SERVO_PEAK_A:.2f} A each: every servo takes its safe pulse together when the board is "
                      "configured (power-up); in a wrinkle at most two move, never while the gear motor runs", 1,
                      "servos, motor driver", {"current_a": amps, "servos": len(servos)}))
    return lines


def fasteners(design, asm) -> list[Line]:
    """The screws and nuts of every fastened joint, with the holes they go through."""
    lay = asm.layout
    fr, c, s = design.frame, design.print_fit.clearance_mm, design.servo
    d = fr.fastener_diameter_mm
    hr = d / 2 + c
    size = f"M{d:g}"
    j = device.frame_joint(design)
    af, nut_t = j.nut_across_flats_mm, j.nut_thickness_mm
    out = []
    # frame joint (modelled in the assembly)
    joint = [Hole((x, j.split_y_mm, z), "y", hr) for x, z, _ in j.screws]
    hardware = [n for n, _, _ in device.joint_hardware(design)]
    out.append(Line("fastener", f"{size} x {j.screw_length_mm:g} socket head screw (ISO 4762)",
                    "joins frame_rear to frame_front across the cut, head in the pocket", len(joint),
                    ", ".join(n for n in hardware if "_screw_" in n),
                    {"diameter_mm": d, "length_mm": j.screw_length_mm, "joint": "frame"}, joint))
    out.append(Line("fastener", f"{size} hex nut (ISO 4032, {af:g} mm across flats)", "in the front piece's nut traps",
                    len(joint), ", ".join(n for n in hardware if "_nut_" in n),
                    {"diameter_mm": d, "across_flats_mm": af, "joint": "frame", "nut": True}, list(joint)))
    # motor clamp: through the flange and the left cheek into nuts trapped in the cheek
    clamp = device.motor_clamp_dims(design)
    traps = device.clamp_nut_traps(design)
    xl = (lay.left_cheek_outer_x_mm + lay.left_cheek_inner_x_mm) / 2
    ch = [Hole((xl, y, lay.driven_axis_z_mm), "x", hr) for y in traps.holes_y_mm]
    stock = traps.screw_length_mm in SCREW_LENGTHS_MM
    out.append(Line("fastener", f"{size} x {traps.screw_length_mm:g} socket head screw (ISO 4762)",
                    f"motor clamp flange ({clamp.wall_mm:g} mm) into the left cheek"
                    + ("" if stock else "; cut to length: no stock length clears the roller"), len(ch), "motor_clamp",
                    {"diameter_mm": d, "length_mm": traps.screw_length_mm, "joint": "motor clamp"}, ch))
    out.append(Line("fastener", f"{size} hex nut (ISO 4032, {af:g} mm across flats)",
                    "in the left cheek's nut traps, put in through the motor pocket before the motor", len(ch),
                    "motor_clamp", {"diameter_mm": d, "joint": "motor clamp", "nut": True}, list(ch)))
    # tape guides: foot + base plate, nut under the plate
    g = device.tape_guide_dims(design)
    zp = lay.frame_z_mm[0] + lay.plate_thickness_mm / 2
    tg = [Hole((x, lay.tape_guide_y_mm + sg * g.hole_offset_y_mm, zp), "z", g.hole_radius_mm)
          for x in (-lay.tape_x_mm, lay.tape_x_mm) for sg in (-1, 1)]
    # four tapes: the lower guides hang under the beam, screwed through it (the base plate reflected)
    lower = [Hole((x, st.tape_guide_y_mm + sg * g.hole_offset_y_mm, -zp), "z", g.hole_radius_mm)
             for st in lay.stations if st.mirrored for x in (-lay.tape_x_mm, lay.tape_x_mm) for sg in (-1, 1)]
    L = _stock(g.foot_thickness_mm + lay.plate_thickness_mm + nut_t + 1.0)
    out.append(Line("fastener", f"{size} x {L} socket head screw (ISO 4762)",
                    f"tape guide foot ({g.foot_thickness_mm:g} mm) through the base plate "
                    f"({lay.plate_thickness_mm:g} mm)", len(tg), "tape_guide_left, tape_guide_right",
                    {"diameter_mm": d, "length_mm": L, "joint": "tape guide"}, tg))
    out.append(Line("fastener", f"{size} hex nut (ISO 4032, {af:g} mm across flats)", "under the base plate",
                    len(tg), "tape guides", {"diameter_mm": d, "joint": "tape guide", "nut": True}, list(tg)))
    if lower:
        out.append(Line("fastener", f"{size} x {L} socket head screw (ISO 4762)",
                        f"lower tape guide foot ({g.foot_thickness_mm:g} mm) through the beam "
                        f"({lay.plate_thickness_mm:g} mm)", len(lower), "tape_guide_lower_left, tape_guide_lower_right",
                        {"diameter_mm": d, "length_mm": L, "joint": "lower tape guide"}, lower))
        out.append(Line("fastener", f"{size} hex nut (ISO 4032, {af:g} mm across flats)", "on top of the beam",
                        len(lower), "lower tape guides", {"diameter_mm": d, "joint": "lower tape guide", "nut": True},
                        list(lower)))
    # the tracking marker's mount (issue 19): through the plate's clearance holes into pilot holes in the cheeks' tops
    mm = device.marker_mount_dims(design)
    zh = mm.underside_z_mm + mm.plate_thickness_mm / 2
    zp_mm = mm.underside_z_mm - mm.pilot_depth_mm / 2
    pts = device.marker_mount_screws(mm)
    plate_holes = [Hole((x, y, zh), "z", mm.hole_radius_mm) for x, y in pts]
    pilots = [Hole((x, y, zp_mm), "z", mm.pilot_radius_mm) for x, y in pts]
    out.append(Line("fastener", f"{size} x {mm.screw_length_mm:g} socket head screw (ISO 4762)",
                    f"marker mount ({mm.plate_thickness_mm:g} mm plate) into the {2 * mm.pilot_radius_mm:g} mm pilot "
                    "holes in the cheeks' top edges (the screw cuts its own thread)", len(pts), "marker_mount",
                    {"diameter_mm": d, "length_mm": mm.screw_length_mm, "joint": "marker mount",
                     "pilot_diameter_mm": 2 * mm.pilot_radius_mm}, plate_holes + pilots))
    # mounting holes
    y0, y1 = lay.frame_y_mm
    mg = fr.fastener_head_diameter_mm
    mh = [Hole((x, y, zp), "z", hr) for x in (lay.left_cheek_outer_x_mm + mg, lay.right_cheek_outer_x_mm - mg)
          for y in (y0 + mg, y1 - mg)]
    L = _stock(lay.plate_thickness_mm + 7.0)
    out.append(Line("fastener", f"{size} x {L} socket head screw (ISO 4762)",
                    f"base plate ({lay.plate_thickness_mm:g} mm) to your mount; length to suit the mount", len(mh),
                    "frame mounting holes", {"diameter_mm": d, "length_mm": L, "joint": "mount"}, mh))
    # servo tabs: the servo's own self-tapping screws in the pilot holes
    tabs = []
    for mount in lay.servo_mounts.values():
        by0, by1, _, _ = device.servo_pocket_bounds(design, mount["pivot"])
        x = xl if mount["side"] == "left" else (lay.right_cheek_outer_x_mm + lay.right_cheek_inner_x_mm) / 2
        for sg in (-1, 1):
            tabs.append(Hole((x, (by0 + by1) / 2 + sg * s.mount_hole_spacing_mm / 2, mount["pivot"][1]), "x",
                             s.mount_hole_diameter_mm / 2))
    tab_screw_d = s.mount_hole_diameter_mm
    out.append(Line("fastener", f"M{tab_screw_d:g} x 8 self-tapping screw (supplied with the {s.model})",
                    f"servo tabs into the {tab_screw_d:g} mm pilot holes", len(tabs), "servos",
                    {"diameter_mm": tab_screw_d, "length_mm": 8.0, "joint": "servo tabs"}, tabs))
    return out


# -- printed parts ---------------------------------------------------------------------------------
@dataclass
class PrintedLine:
    part: str
    quantity: int
    material: str
    volume_mm3: float
    plastic_mm3: float  # per copy
    mass_g: float  # all copies
    time_s: float  # all copies
    supports: bool
    cast: bool = False


def estimate(volume_mm3: float, area_mm2: float, printer: Printer) -> tuple[float, float, float]:
    """(plastic mm^3, mass g, time s) of one copy, by the shell-and-infill estimate (module docstring)."""
    t = SHELL_LINES * 1.125 * printer.nozzle_diameter_mm
    shell = min(volume_mm3, area_mm2 * t)
    plastic = shell + INFILL * max(0.0, volume_mm3 - shell)
    return plastic, plastic * printer.density_g_cm3 / 1000.0, plastic / FLOW_MM3_S


def printed_parts(design, meshes: dict, analyses: dict) -> list[PrintedLine]:
    """``meshes``: part -> trimesh (print pose); ``analyses``: part -> PrintAnalysis."""
    p = Printer.of(design)
    specs = device.part_specs()
    dev = device.derive(design)
    out = []
    for name, mesh in meshes.items():
        q = specs[name].count(dev) if name in specs else 1
        plastic, mass, time_s = estimate(float(mesh.volume), float(mesh.area), p)
        cast = name in device.CAST_PARTS
        out.append(PrintedLine(name, q, "casting rubber" if cast else p.filament, float(mesh.volume),
                               0.0 if cast else plastic, 0.0 if cast else q * mass, 0.0 if cast else q * time_s,
                               analyses[name].needs_supports if name in analyses else False, cast))
    return out


# -- output ------------------------------------------------------------------------------------------
def _hours(s: float) -> str:
    return f"{s / 3600:.1f} h"


def bom_csv(printed: list[PrintedLine], bought: list[Line]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["category", "item", "specification", "quantity", "material", "volume_mm3_each", "mass_g_total",
                "print_time_h_total", "used_in"])
    for pl in printed:
        if pl.cast:
            w.writerow(["cast", pl.part, "cast in the sleeve mould (not printed)", pl.quantity, pl.material,
                        f"{pl.volume_mm3:.1f}", "", "", "rollers"])
        else:
            w.writerow(["printed", pl.part, "supports needed" if pl.supports else "no supports", pl.quantity,
                        pl.material, f"{pl.volume_mm3:.1f}", f"{pl.mass_g:.1f}", f"{pl.time_s / 3600:.2f}", "printed"])
    for b in bought:
        w.writerow([b.category, b.item, b.spec, b.quantity, "", "", "", "", b.used_in])
    return buf.getvalue()


def bom_md(design, printed: list[PrintedLine], bought: list[Line], plates: list[dict], source: str) -> str:
    p = Printer.of(design)
    lines = [f"# Bill of materials: {design.source} (design {design.hash})", "",
             f"Printer: `{p.name}` ({p.bed_x_mm:g} x {p.bed_y_mm:g} x {p.build_height_mm:g} mm, "
             f"{p.nozzle_diameter_mm:g} mm nozzle, {p.layer_height_mm:g} mm layers, {p.filament}).", "",
             f"**Filament and time: {source}.**", "",
             "## Printed parts", "",
             "| part | qty | material | volume each (cm^3) | mass, all (g) | print time, all | supports |",
             "| --- | ---: | --- | ---: | ---: | ---: | --- |"]
    for pl in printed:
        if pl.cast:
            lines.append(f"| {pl.part} | {pl.quantity} | cast rubber (mould below) | {pl.volume_mm3 / 1000:.1f} | "
                         "- | - | - |")
        else:
            lines.append(f"| {pl.part} | {pl.quantity} | {pl.material} | {pl.volume_mm3 / 1000:.2f} | "
                         f"{pl.mass_g:.1f} | {_hours(pl.time_s)} | {'yes' if pl.supports else 'no'} |")
    tot_m = sum(pl.mass_g for pl in printed)
    tot_t = sum(pl.time_s for pl in printed)
    lines += [f"| **total** | | | | **{tot_m:.0f}** | **{_hours(tot_t)}** | |", "", "## Plates", "",
              "| plate | parts | filament (g) | filament (m) | print time | from |", "| --- | ---: | ---: | ---: | ---: | --- |"]
    for pl in plates:
        lines.append(f"| {pl['file']} | {pl['parts']} | {pl['filament_g']:.0f} | {pl['filament_m']:.1f} | "
                     f"{_hours(pl['time_s'])} | {pl['source']} |")
    lines += ["", "## Bought parts", "", "| category | item | specification | qty | used in |",
              "| --- | --- | --- | ---: | --- |"]
    for b in bought:
        lines.append(f"| {b.category} | {b.item} | {b.spec} | {b.quantity} | {b.used_in} |")
    return "\n".join(lines) + "\n"


def hole_table(bought: list[Line]) -> list[tuple[Line, Hole]]:
    return [(b, h) for b in bought for h in b.holes]


def rod_lengths(bought: list[Line]) -> dict[str, float]:
    return {n: b.key["length_mm"] for b in bought if "length_mm" in b.key and b.category == "shaft and pin"
            for n in b.used_in.split(", ")}


def np_point(h: Hole) -> np.ndarray:
    return np.array(h.point, dtype=float)
