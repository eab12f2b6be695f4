"""The design file's schema: every section, every key, its type, its unit and its range.

A design file is TOML with exactly these sections and keys. Every key is required but the
optional ones (``Field.absent_means``: ``wrinkle_inducer.rotation_min_deg``, which absent reads as
``rotation_deg`` and is left out of the hash), and there are no hidden defaults: the reference
design ``parts/two-tape-prototype.toml`` is where the published and default values live, with a
comment on each saying which is which. Units are in
the key names: ``_mm`` millimetres, ``_deg`` degrees, ``_us`` microseconds, ``_ms``
milliseconds, ``_pct`` percent, ``_kpa`` kilopascals, ``_n_mm`` newton-millimetres,
``_rpm`` revolutions per minute, ``_mm_per_s`` millimetres per second.

Geometry conventions used by every part (see docs/design-file.md): the flat tube lies in the
*nip plane* z = 0 and travels along +y through the nip between the two rollers; the roller axes
run along x (across the tube); the upper roller is the driven one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vinedesign.limits import MAX_DESIGN_STRING_CHARS, MIN_CHORD_ERROR_MM


@dataclass(frozen=True)
class Field:
    """One key of the design file.

    ``kind`` is ``"float"``, ``"int"`` or ``"str"``. Numeric ranges are ``lo``/``hi`` with
    inclusivity flags; strings may list their ``choices``.
    """

    key: str
    kind: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    #: An optional key: absent, it reads as the value of this other key of its section (and is
    #: left out of the design hash, so designs without it keep their hash and outputs).
    absent_means: str | None = None

    def range_text(self) -> str:
        """The valid values in words, for error messages."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        what = "an integer" if self.kind == "int" else "a number"
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            right = ")" if self.hi_open else "]"
            return f"{what} in {left}{_fmt(self.lo)}, {_fmt(self.hi)}{right}"
        if self.lo is not None:
            return f"{what} {'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        if self.hi is not None:
            return f"{what} {'<' if self.hi_open else '<='} {_fmt(self.hi)}"
        return what if self.kind != "str" else f"a string of at most {MAX_DESIGN_STRING_CHARS} characters"

    def in_range(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            return False
        return True


def _fmt(x: float) -> str:
    return f"{x:g}"


#: Smallest length a design may give (mm): 10 um is below what a printer makes or a caliper
#: measures, and above the float32 rounding of an STL corner (about 2 um at 20 mm), so a length
#: this small cannot flatten a facet of a written part. (An open bound at 0 let 5e-324 through.)
MIN_LENGTH_MM = 0.01


def _len(key: str, doc: str, lo: float = MIN_LENGTH_MM, hi: float = 1000.0, lo_open: bool = False) -> Field:
    return Field(key, "float", doc, lo=lo, hi=hi, lo_open=lo_open)


def _ang(key: str, doc: str, lo: float, hi: float, lo_open: bool = False) -> Field:
    return Field(key, "float", doc, lo=lo, hi=hi, lo_open=lo_open)


def _num(key: str, doc: str, lo: float, hi: float, lo_open: bool = True) -> Field:
    return Field(key, "float", doc, lo=lo, hi=hi, lo_open=lo_open)


def _int(key: str, doc: str, lo: int, hi: int) -> Field:
    return Field(key, "int", doc, lo=lo, hi=hi)


def _str(key: str, doc: str, choices: tuple[str, ...] | None = None) -> Field:
    return Field(key, "str", doc, choices=choices)


SECTIONS: dict[str, tuple[Field, ...]] = {
    "tube": (
        _len("flat_width_mm", "width L of the tube laid flat (paper: 105 mm)", hi=2000.0),
        _len("wall_thickness_mm", "thickness of one wall of the tube", hi=5.0),
        _str("material", "tube material", ("PVC", "LDPE", "TPU", "nylon")),
        _num("pressure_kpa", "inflation pressure above ambient; at least 0.1 kPa (1 mbar), below which no "
             "torque or seal figure means anything (5e-324 made the torque margin infinite)", 0.1, 100.0,
             lo_open=False),
    ),
    "tape": (
        _len("width_mm", "width of each of the two tape strips", hi=200.0),
        _len("thickness_mm", "thickness of the tape (backing and adhesive)", hi=2.0),
        _ang("angle_deg", "angle phi of the tapes around the circumference from the horizontal "
             "(paper: 45 deg, the quarter points)", 0.0, 90.0, lo_open=False),
        _str("layers", "layers of the flat tube that carry tapes at the two quarter points: 'top' = two tapes "
             "(left, right; the paper's), 'both' = four, the two under them too (a second, bottom inducer "
             "station: six servos, four tape guides; docs/four-tape-end-device.md)", ("top", "both")),
    ),
    "rollers": (
        _len("core_diameter_mm", "diameter of the printed roller core under the rubber layer", hi=300.0),
        _len("length_mm", "length of the rubber seat (working length of the nip)", hi=2000.0),
        _len("shoulder_width_mm", "axial width of each shoulder that holds the rubber sleeve", hi=50.0),
        _len("rubber_thickness_mm", "radial thickness of the rubber sleeve", hi=50.0),
        _num("rubber_allowed_compression_pct", "largest radial compression the rubber takes "
             "without losing its seal or set, as a percentage of its thickness", 0.0, 80.0),
        _len("centre_distance_mm", "distance between the two roller axes", hi=400.0),
        _len("gear_module_mm", "module m of the side gears (pitch diameter = m x teeth); at least 0.2 mm, "
             "the finest module printed gears are made with", lo=0.2, hi=10.0),
        _int("gear_teeth", "number of teeth z of each side gear", 6, 400),
        _ang("gear_pressure_angle_deg", "pressure angle of the involute teeth", 14.5, 30.0),
        _len("gear_face_width_mm", "axial face width of each side gear", hi=100.0),
        _len("shaft_diameter_mm", "diameter of the steel shaft each roller turns on", hi=50.0),
        _len("hub_hex_across_flats_mm", "across-flats size of the hexagon hub that drives each gear", hi=100.0),
        _len("motor_coupling_depth_mm", "depth of the D-bore in the driven roller for the motor shaft", hi=100.0),
    ),
    "wrinkle_inducer": (
        _len("support_arm_length_mm", "length of each support arm from its pivot axis to its tip", hi=500.0),
        _len("support_arm_width_mm", "width of each support arm", hi=200.0),
        _len("support_arm_thickness_mm", "thickness of each support arm", hi=50.0),
        Field("pivot_y_mm", "float", "position of the support-arm pivot axis along the feed "
              "direction, from the nip line (negative: on the uninflated side)", lo=-500.0, hi=500.0),
        Field("pivot_z_mm", "float", "height of the support-arm pivot axis above the nip plane",
              lo=-100.0, hi=100.0),
        _ang("rest_angle_deg", "angle of the support arms to the nip plane in standby", -45.0, 45.0),
        _ang("rotation_deg", "rotation of the support arms from standby to the induced state "
             "(paper: 15 deg); with rotation_min_deg, the largest rotation of the range", 0.0, 90.0, lo_open=True),
        Field("rotation_min_deg", "float", "optional: the smallest rotation of the range the servo may "
              "command per wrinkle (variable angle, issue 22); absent means rotation_deg (one fixed angle); "
              "at most rotation_deg", lo=0.0, hi=90.0, lo_open=True, absent_means="rotation_deg"),
    ),
    "bonding_arm": (
        _len("length_mm", "length of the bonding arm from its pivot axis to its pad", hi=500.0),
        _len("width_mm", "width of the bonding arm and its pad", hi=200.0),
        _len("thickness_mm", "thickness of the bonding arm", hi=50.0),
        Field("pivot_y_mm", "float", "position of the bonding-arm pivot along the feed direction, "
              "from the nip line", lo=-500.0, hi=500.0),
        Field("pivot_z_mm", "float", "height of the bonding-arm pivot axis (negative: below the outer face)",
              lo=-100.0, hi=100.0),
        _len("support_crank_mm", "length of the crank on the support-arm pin (it points down in standby); a "
             "coupler link joins its tip to the bonding crank's, so one servo turns the bonding arm opposite "
             "to the support arms", hi=100.0),
        _len("bonding_crank_mm", "length of the crank on the bonding-arm pin (it points up in standby); the "
             "bonding arm turns about wrinkle_inducer.rotation_deg x support_crank_mm / bonding_crank_mm",
             hi=100.0),
    ),
    "compensation_arm": (
        _int("count", "number of compensation arms: one per tape, since either side can be the "
             "wrinkle side (the parts, the assembly and the controller are built for two)", 2, 2),
        _len("length_mm", "length of each compensation arm from pivot to pad", hi=500.0),
        _len("pad_width_mm", "width of the pad that presses the tape onto the tube", hi=200.0),
        _len("thickness_mm", "thickness of the compensation arm", hi=50.0),
        Field("pivot_y_mm", "float", "position of the compensation-arm pivot along the feed direction",
              lo=-500.0, hi=500.0),
        Field("pivot_z_mm", "float", "height of the compensation-arm pivot axis above the nip plane",
              lo=-100.0, hi=100.0),
        _ang("rotation_deg", "rotation of each compensation arm from standby to pressed", 0.0, 120.0,
             lo_open=True),
    ),
    "servo": (
        _str("model", "servo model (label; the dimensions below are what the parts use)"),
        _len("body_length_mm", "length of the servo body", hi=100.0),
        _len("body_width_mm", "width of the servo body", hi=100.0),
        _len("body_height_mm", "height of the servo body without the output shaft", hi=100.0),
        _len("tab_span_mm", "overall length across the two mounting tabs", hi=150.0),
        _len("tab_thickness_mm", "thickness of the mounting tabs", hi=20.0),
        _len("tab_height_mm", "height of the tabs' underside above the body's bottom", hi=100.0),
        _len("mount_hole_spacing_mm", "distance between the two tab mounting holes", hi=150.0),
        _len("mount_hole_diameter_mm", "diameter of the tab mounting holes", hi=10.0),
        _len("shaft_offset_mm", "distance of the output shaft axis from the nearer body end", hi=100.0),
        _len("spline_diameter_mm", "outer diameter of the output spline the horn adapter fits on", hi=20.0),
        _len("spline_length_mm", "length of the output spline above the body's top", hi=20.0),
        _num("pulse_min_us", "pulse width at one end of travel", 100.0, 5000.0),
        _num("pulse_max_us", "pulse width at the other end of travel", 100.0, 5000.0),
        _ang("travel_deg", "rotation between pulse_min_us and pulse_max_us", 0.0, 360.0, lo_open=True),
        _num("stall_torque_n_mm", "stall torque of the servo", 0.0, 1e5),
    ),
    "roller_motor": (
        _str("model", "roller gear motor model (label)"),
        _len("body_width_mm", "width of the gearbox/motor body", hi=100.0),
        _len("body_height_mm", "height of the gearbox/motor body", hi=100.0),
        _len("body_length_mm", "length of motor plus gearbox, without the shaft and encoder", hi=200.0),
        _len("encoder_length_mm", "length of the encoder at the back of the motor", hi=100.0, lo=0.0,
             lo_open=False),
        _len("shaft_diameter_mm", "diameter of the output shaft", hi=20.0),
        _len("shaft_flat_mm", "D-shaft: distance from the flat to the opposite side of the shaft", hi=20.0),
        _len("shaft_length_mm", "length of the output shaft", hi=100.0),
        _num("gear_ratio", "gearbox reduction (motor revolutions per output revolution)", 0.0, 1e4),
        _int("encoder_counts_per_motor_rev", "quadrature counts per motor-shaft revolution", 1, 100000),
        _num("stall_torque_n_mm", "stall torque at the gearbox output", 0.0, 1e6),
        _num("no_load_speed_rpm", "no-load speed at the gearbox output", 0.0, 1e5),
    ),
    "frame": (
        _len("wall_mm", "wall thickness of the printed frame", hi=50.0),
        _str("fastener", "fastener size (label)"),
        _len("fastener_diameter_mm", "nominal diameter of the fasteners", hi=20.0),
        _len("fastener_head_diameter_mm", "head diameter of the fasteners", hi=40.0),
        _len("bearing_outer_diameter_mm", "outer diameter of the roller shaft bearings", hi=100.0),
        _len("bearing_width_mm", "width of the roller shaft bearings", hi=50.0),
    ),
    "print_fit": (
        _num("clearance_mm", "the one fit clearance added to every mating surface (radial gap)",
             0.0, 2.0, lo_open=False),
        _len("min_wall_mm", "thinnest wall the printer makes reliably", hi=20.0),
        _num("chord_error_mm", "largest distance between a true curve and its facets; sets every "
             "circle's resolution (at least vinedesign.limits.MIN_CHORD_ERROR_MM: finer ones only cost time)",
             MIN_CHORD_ERROR_MM, 1.0, lo_open=False),
    ),
    # issue 11 (kit): the printer the parts are printed on; profiles in vinedesign/exchange/printers.toml
    "printer": (
        _str("name", "printer profile label (vinedesign/exchange/printers.toml; --printer NAME sets this whole section)"),
        _len("bed_x_mm", "usable bed width (x)", hi=2000.0),
        _len("bed_y_mm", "usable bed depth (y)", hi=2000.0),
        _len("build_height_mm", "largest printable height (z)", hi=2000.0),
        _num("nozzle_diameter_mm", "nozzle diameter", 0.1, 2.0),
        _num("layer_height_mm", "layer height the parts are sliced at", 0.02, 1.5),
        _str("filament", "filament material of the printed parts", ("PLA", "PETG", "ABS", "ASA")),
        _num("filament_diameter_mm", "filament diameter", 1.0, 3.5),
        _ang("max_overhang_deg", "steepest overhang the printer makes without supports, from the vertical",
             0.0, 89.0, lo_open=True),
    ),
    "model": (
        _str("planar_projection", "how the 3D bend projects onto the table: 'paper' uses "
             "theta*cos(phi), 'exact' uses atan(tan(theta)*cos(phi))", ("paper", "exact")),
    ),
    # issue 19 (camera tracker): the ArUco marker on the end-device and its printed mount (parts/marker_mount.py)
    "tracking": (
        _len("marker_size_mm", "printed side of the tip marker's square, white border included (the sheet "
             "`vinedesign track --sheet` prints it at this size; the mount's pocket is this plus the fit clearance "
             "on each side)", lo=20.0, hi=500.0),
        _int("marker_id", "ArUco id of the tip marker (0 .. 49: every ArUco dictionary holds at least 50 markers)",
             0, 49),
        _len("pocket_depth_mm", "depth of the mount's square pocket the printed marker is glued into (paper, or "
             "card up to this thick)", lo=0.2, hi=5.0),
    ),
    "operation": (
        _num("growth_speed_mm_per_s", "speed of straight growth", 0.0, 1000.0),
        _num("compensate_ms", "time for the compensation arm to press the tape", 0.0, 60000.0),
        _num("induce_ms", "time for the support arms to lift the fold", 0.0, 60000.0),
        _num("bond_ms", "time the bonding arm holds the tape on the fold", 0.0, 60000.0),
        _num("retract_ms", "time for every arm to return to standby", 0.0, 60000.0),
    ),
}


def field(dotted: str) -> Field:
    """The field for ``"section.key"``; raises KeyError for an unknown key."""
    section, _, key = dotted.partition(".")
    for f in SECTIONS[section]:
        if f.key == key:
            return f
    raise KeyError(dotted)


def all_keys() -> list[str]:
    """Every ``section.key`` of the schema, in schema order."""
    return [f"{s}.{f.key}" for s, fields in SECTIONS.items() for f in fields]


def keys_markdown() -> str:
    """The "Every key" tables of docs/design-file.md (regenerate: ``python -m vinedesign.design.schema``)."""
    out = []
    for section, fields in SECTIONS.items():
        out.append(f"\n### `[{section}]`\n\n| key | valid | meaning |\n| --- | --- | --- |")
        out += [f"| `{f.key}` | {f.range_text()} | {f.doc} |" for f in fields]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(keys_markdown(), end="")
