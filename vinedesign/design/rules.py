"""Cross-field rules of a design: constraints between keys that no single range can express.

Each rule is a small function of the (already type- and range-checked) values that returns the
problems it finds. Every rule that a docstring or the docs promise is here, and is tested with a
design that breaks it (tests/test_design_errors.py).
"""

from __future__ import annotations

import math
from typing import Callable

from vinedesign.errors import Problem
from vinedesign.model import nip

Values = dict[str, dict]
Rule = Callable[[Values], list[Problem]]

RULES: list[Rule] = []


def rule(fn: Rule) -> Rule:
    RULES.append(fn)
    return fn


def check_rules(values: Values) -> list[Problem]:
    """Run every rule; return all problems found (empty when the design is consistent)."""
    problems: list[Problem] = []
    for r in RULES:
        problems.extend(r(values))
    return problems


def _f(x: float) -> str:
    return f"{x:.6g}"


def shaft_bore_diameter_mm(v: Values) -> float:
    """Roller and gear shaft bore: shaft plus the fit clearance on each side."""
    return v["rollers"]["shaft_diameter_mm"] + 2.0 * v["print_fit"]["clearance_mm"]


def undercut_min_teeth(pressure_angle_deg: float) -> int:
    """Fewest teeth of a standard (unshifted) involute gear without undercut: floor(2 / sin^2 a)."""
    return math.floor(2.0 / math.sin(math.radians(pressure_angle_deg)) ** 2)


@rule
def rollers_span_tube(v: Values) -> list[Problem]:
    L, length = v["tube"]["flat_width_mm"], v["rollers"]["length_mm"]
    if length <= L:
        return [Problem("rollers.length_mm", length,
                        f"the rollers must be longer than the flat tube is wide (tube.flat_width_mm = {_f(L)})",
                        f"rollers.length_mm > {_f(L)}")]
    return []


@rule
def side_gears_mesh(v: Values) -> list[Problem]:
    r = v["rollers"]
    m, z, C = r["gear_module_mm"], r["gear_teeth"], r["centre_distance_mm"]
    pitch = m * z
    if abs(pitch - C) > 1e-6 * max(1.0, C):
        near = max(1, round(C / m))
        return [Problem("rollers.gear_teeth", z,
                        f"the side gears mesh only if their pitch diameter gear_module_mm x gear_teeth "
                        f"({_f(m)} x {z} = {_f(pitch)} mm) equals rollers.centre_distance_mm ({_f(C)} mm)",
                        f"gear_teeth = {_f(C / m)} (= centre distance / module) if that is whole, "
                        f"or gear_module_mm = {_f(C / z)} for {z} teeth, "
                        f"or centre_distance_mm = {_f(pitch)} (nearest whole tooth count: {near})")]
    return []


@rule
def side_gears_not_undercut(v: Values) -> list[Problem]:
    r = v["rollers"]
    zmin = undercut_min_teeth(r["gear_pressure_angle_deg"])
    if r["gear_teeth"] < zmin:
        return [Problem("rollers.gear_teeth", r["gear_teeth"],
                        f"an unshifted involute gear with a {_f(r['gear_pressure_angle_deg'])} deg pressure angle "
                        f"needs at least {zmin} teeth to avoid undercut",
                        f"gear_teeth >= {zmin} (with a matching module and centre distance)")]
    return []


@rule
def gear_ring_around_hub(v: Values) -> list[Problem]:
    r, fit = v["rollers"], v["print_fit"]
    root_r = r["gear_module_mm"] * (r["gear_teeth"] / 2.0 - 1.25)
    hex_circ_r = r["hub_hex_across_flats_mm"] / math.sqrt(3.0) + fit["clearance_mm"]
    need = hex_circ_r + fit["min_wall_mm"]
    if root_r < need:
        return [Problem("rollers.hub_hex_across_flats_mm", r["hub_hex_across_flats_mm"],
                        f"the gear's root circle (radius {_f(root_r)} mm) must leave print_fit.min_wall_mm "
                        f"around the hexagon hub (corner radius {_f(hex_circ_r)} mm with clearance)",
                        f"hub_hex_across_flats_mm <= {_f((root_r - fit['min_wall_mm'] - fit['clearance_mm']) * math.sqrt(3))}")]
    return []


@rule
def hub_wall_around_shaft(v: Values) -> list[Problem]:
    r, fit = v["rollers"], v["print_fit"]
    bore = shaft_bore_diameter_mm(v)
    need = bore + 2.0 * fit["min_wall_mm"]
    if r["hub_hex_across_flats_mm"] < need:
        return [Problem("rollers.hub_hex_across_flats_mm", r["hub_hex_across_flats_mm"],
                        f"the hexagon hub must leave print_fit.min_wall_mm around the shaft bore "
                        f"({_f(bore)} mm with clearance)",
                        f"hub_hex_across_flats_mm >= {_f(need)}")]
    return []


@rule
def core_holds_its_bores(v: Values) -> list[Problem]:
    r, fit, motor = v["rollers"], v["print_fit"], v["roller_motor"]
    out = []
    hub_circ = r["hub_hex_across_flats_mm"] / math.sqrt(3.0) * 2.0
    need = hub_circ + 2.0 * fit["min_wall_mm"]
    if r["core_diameter_mm"] < need:
        out.append(Problem("rollers.core_diameter_mm", r["core_diameter_mm"],
                           f"the core must be at least the hexagon hub's corner diameter ({_f(hub_circ)} mm) "
                           f"plus print_fit.min_wall_mm on each side",
                           f"core_diameter_mm >= {_f(need)}"))
    d_bore = motor["shaft_diameter_mm"] + 2.0 * fit["clearance_mm"]
    if r["core_diameter_mm"] < d_bore + 2.0 * fit["min_wall_mm"]:
        out.append(Problem("rollers.core_diameter_mm", r["core_diameter_mm"],
                           "the core must hold the motor D-bore with print_fit.min_wall_mm around it",
                           f"core_diameter_mm >= {_f(d_bore + 2 * fit['min_wall_mm'])}"))
    total = r["length_mm"] + 2.0 * r["shoulder_width_mm"]
    if r["motor_coupling_depth_mm"] > total / 2.0 - fit["min_wall_mm"]:
        out.append(Problem("rollers.motor_coupling_depth_mm", r["motor_coupling_depth_mm"],
                           "the motor D-bore and the shaft bore are blind bores from opposite ends of the "
                           "driven roller and must stay print_fit.min_wall_mm apart",
                           f"motor_coupling_depth_mm <= {_f(total / 2 - fit['min_wall_mm'])}"))
    if r["motor_coupling_depth_mm"] > motor["shaft_length_mm"]:
        out.append(Problem("rollers.motor_coupling_depth_mm", r["motor_coupling_depth_mm"],
                           f"the D-bore must not be deeper than the motor shaft is long "
                           f"(roller_motor.shaft_length_mm = {_f(motor['shaft_length_mm'])})",
                           f"motor_coupling_depth_mm <= {_f(motor['shaft_length_mm'])}"))
    return out


@rule
def shoulders_clear_each_other(v: Values) -> list[Problem]:
    r = v["rollers"]
    shoulder_d = r["core_diameter_mm"] + r["rubber_thickness_mm"]
    if shoulder_d >= r["centre_distance_mm"]:
        return [Problem("rollers.rubber_thickness_mm", r["rubber_thickness_mm"],
                        f"the shoulders that hold the sleeves (diameter core + rubber thickness = {_f(shoulder_d)} mm) "
                        f"face each other across the nip and must be smaller than rollers.centre_distance_mm "
                        f"({_f(r['centre_distance_mm'])} mm)",
                        f"core_diameter_mm + rubber_thickness_mm < {_f(r['centre_distance_mm'])}")]
    return []


@rule
def nip_seals_flat_tube(v: Values) -> list[Problem]:
    r, tube = v["rollers"], v["tube"]
    s = nip.flat_stack_mm(tube["wall_thickness_mm"])
    c = float(nip.rubber_compression_mm(s, r["core_diameter_mm"], r["rubber_thickness_mm"], r["centre_distance_mm"]))
    if c <= 0.0:
        need = r["core_diameter_mm"] + 2 * r["rubber_thickness_mm"] + float(s)
        return [Problem("rollers.centre_distance_mm", r["centre_distance_mm"],
                        f"the rubber must be compressed on flat tube or air leaks through the nip: "
                        f"core + 2 x rubber + 2 walls = {_f(need)} mm, so the compression is {_f(c)} mm",
                        f"centre_distance_mm < {_f(need)}")]
    return []


@rule
def rubber_absorbs_taped_wrinkle(v: Values) -> list[Problem]:
    r, tube, tape = v["rollers"], v["tube"], v["tape"]
    s = nip.wrinkle_stack_mm(tube["wall_thickness_mm"], tape["thickness_mm"])
    pct = float(nip.rubber_compression_pct(s, r["core_diameter_mm"], r["rubber_thickness_mm"], r["centre_distance_mm"]))
    allowed = r["rubber_allowed_compression_pct"]
    if pct > allowed:
        return [Problem("rollers.rubber_thickness_mm", r["rubber_thickness_mm"],
                        f"a taped wrinkle ({_f(float(s))} mm thick: 6 walls + 3 tapes) compresses each sleeve "
                        f"by {_f(pct)} %, more than rollers.rubber_allowed_compression_pct ({_f(allowed)} %)",
                        "a thicker rubber layer, a larger centre distance (with matching gears) "
                        "or a larger allowed compression")]
    return []


@rule
def tapes_fit_on_their_half(v: Values) -> list[Problem]:
    L, w = v["tube"]["flat_width_mm"], v["tape"]["width_mm"]
    if w >= L / 2.0:
        return [Problem("tape.width_mm", w,
                        f"each tape sits centred on its quarter point of the flat tube, so it must be narrower "
                        f"than half the flat width ({_f(L / 2)} mm)",
                        f"tape.width_mm < {_f(L / 2)}")]
    return []


@rule
def servo_is_consistent(v: Values) -> list[Problem]:
    s = v["servo"]
    out = []
    if s["pulse_min_us"] >= s["pulse_max_us"]:
        out.append(Problem("servo.pulse_max_us", s["pulse_max_us"], "must be greater than servo.pulse_min_us "
                           f"({_f(s['pulse_min_us'])} us)", f"pulse_max_us > {_f(s['pulse_min_us'])}"))
    if s["tab_span_mm"] <= s["body_length_mm"]:
        out.append(Problem("servo.tab_span_mm", s["tab_span_mm"], "the tabs must stick out past the body",
                           f"tab_span_mm > body_length_mm ({_f(s['body_length_mm'])})"))
    if not (s["body_length_mm"] < s["mount_hole_spacing_mm"] < s["tab_span_mm"]):
        out.append(Problem("servo.mount_hole_spacing_mm", s["mount_hole_spacing_mm"],
                           "the mounting holes must lie on the tabs, between the body and the tab ends",
                           f"{_f(s['body_length_mm'])} < mount_hole_spacing_mm < {_f(s['tab_span_mm'])}"))
    if s["tab_height_mm"] + s["tab_thickness_mm"] > s["body_height_mm"]:
        out.append(Problem("servo.tab_height_mm", s["tab_height_mm"], "the tabs must lie within the body's height",
                           f"tab_height_mm <= {_f(s['body_height_mm'] - s['tab_thickness_mm'])}"))
    if s["shaft_offset_mm"] > s["body_length_mm"] / 2.0:
        out.append(Problem("servo.shaft_offset_mm", s["shaft_offset_mm"],
                           "is measured from the nearer body end, so it is at most half the body length",
                           f"shaft_offset_mm <= {_f(s['body_length_mm'] / 2)}"))
    return out


@rule
def arms_within_servo_travel(v: Values) -> list[Problem]:
    """Each servo's middle of travel is its arm's standby (controller/config.py), so an arm can turn
    half the travel from there: the inducer from the support arms' rest angle, each compensation arm
    from level. The bonding arm has no servo of its own (the linkage turns it)."""
    half = v["servo"]["travel_deg"] / 2.0
    wi = v["wrinkle_inducer"]
    out = []
    if abs(wi["rest_angle_deg"] + wi["rotation_deg"]) > half:
        out.append(Problem("wrinkle_inducer.rotation_deg", wi["rotation_deg"],
                           f"the inducer servo turns {_f(half)} deg each way from its middle (half of "
                           f"servo.travel_deg = {_f(2 * half)} deg), which is the support arms' rest angle "
                           f"({_f(wi['rest_angle_deg'])} deg)",
                           f"rest_angle_deg + rotation_deg <= {_f(half)}"))
    rot = v["compensation_arm"]["rotation_deg"]
    if rot > half:
        out.append(Problem("compensation_arm.rotation_deg", rot,
                           f"each compensation servo turns {_f(half)} deg each way from its middle (half of "
                           f"servo.travel_deg = {_f(2 * half)} deg)",
                           f"rotation_deg <= {_f(half)}"))
    return out


@rule
def motor_shaft_is_a_d_shaft(v: Values) -> list[Problem]:
    m = v["roller_motor"]
    if not (m["shaft_diameter_mm"] / 2.0 < m["shaft_flat_mm"] < m["shaft_diameter_mm"]):
        return [Problem("roller_motor.shaft_flat_mm", m["shaft_flat_mm"],
                        "a D-shaft's flat leaves more than half and less than the whole diameter",
                        f"{_f(m['shaft_diameter_mm'] / 2)} < shaft_flat_mm < {_f(m['shaft_diameter_mm'])}")]
    return []


@rule
def frame_parts_are_consistent(v: Values) -> list[Problem]:
    f, r, fit = v["frame"], v["rollers"], v["print_fit"]
    out = []
    if f["bearing_outer_diameter_mm"] < r["shaft_diameter_mm"] + 2.0 * fit["min_wall_mm"]:
        out.append(Problem("frame.bearing_outer_diameter_mm", f["bearing_outer_diameter_mm"],
                           "the bearing's ring around the roller shaft must be at least print_fit.min_wall_mm thick",
                           f"bearing_outer_diameter_mm >= {_f(r['shaft_diameter_mm'] + 2 * fit['min_wall_mm'])}"))
    if f["fastener_head_diameter_mm"] <= f["fastener_diameter_mm"]:
        out.append(Problem("frame.fastener_head_diameter_mm", f["fastener_head_diameter_mm"],
                           "a fastener head is wider than its shank",
                           f"fastener_head_diameter_mm > {_f(f['fastener_diameter_mm'])}"))
    return out


@rule
def fit_is_printable(v: Values) -> list[Problem]:
    fit, motor = v["print_fit"], v["roller_motor"]
    out = []
    if fit["clearance_mm"] >= fit["min_wall_mm"]:
        out.append(Problem("print_fit.clearance_mm", fit["clearance_mm"],
                           "a fit clearance as large as the thinnest wall leaves nothing to fit",
                           f"clearance_mm < min_wall_mm ({_f(fit['min_wall_mm'])})"))
    smallest_r = motor["shaft_diameter_mm"] / 2.0
    if fit["chord_error_mm"] > smallest_r / 4.0:
        out.append(Problem("print_fit.chord_error_mm", fit["chord_error_mm"],
                           f"the smallest circle (the motor shaft, radius {_f(smallest_r)} mm) needs facets finer "
                           "than a quarter of its radius",
                           f"chord_error_mm <= {_f(smallest_r / 4)}"))
    return out


# Rules of the fold model (vinedesign.model.fold, docs/model.md): the support arms must lift a
# fold the kinematic model describes and the tube can take.


@rule
def support_arms_tip_up_below_vertical(v: Values) -> list[Problem]:
    wi = v["wrinkle_inducer"]
    rest, rot = wi["rest_angle_deg"], wi["rotation_deg"]
    total = rest + rot
    if total <= 0.0 or total > 90.0:
        return [Problem("wrinkle_inducer.rotation_deg", rot,
                        f"induced, the support arms stand at rest_angle_deg + rotation_deg = {_f(total)} deg; they lift "
                        "a fold only tipped up, and past 90 deg they tip back over the pivot and lift less",
                        f"{_f(max(-rest, 0.0))} < rotation_deg <= {_f(90.0 - rest)} (with rest_angle_deg = {_f(rest)})")]
    return []


@rule
def fold_fits_the_tube(v: Values) -> list[Problem]:
    from vinedesign.model import fold

    wi, tube = v["wrinkle_inducer"], v["tube"]
    total = wi["rest_angle_deg"] + wi["rotation_deg"]
    if total <= 0.0 or total > 90.0:
        return []  # reported by support_arms_tip_up_below_vertical
    D = float(fold.fold_length_mm(wi["support_arm_length_mm"], wi["pivot_z_mm"], wi["rest_angle_deg"],
                                  wi["rotation_deg"], tube["wall_thickness_mm"]))
    D_max = float(fold.max_fold_length_mm(tube["flat_width_mm"]))
    s = math.sin(math.radians(total))
    rise_max = D_max - tube["wall_thickness_mm"] - wi["pivot_z_mm"]
    if D <= 0.0:
        return [Problem("wrinkle_inducer.pivot_z_mm", wi["pivot_z_mm"],
                        f"the support-arm tip ends {_f(-D)} mm below the tape (fold length D = pivot_z + "
                        "support_arm_length x sin(rest + rotation) + wall thickness), so it lifts no fold",
                        f"pivot_z_mm > {_f(-tube['wall_thickness_mm'] - wi['support_arm_length_mm'] * s)}")]
    if D >= D_max:
        return [Problem("wrinkle_inducer.support_arm_length_mm", wi["support_arm_length_mm"],
                        f"a fold the tube cannot take: D = {_f(D)} mm, but a fold of half the flat width "
                        f"(tube.flat_width_mm / 2 = {_f(D_max)} mm) already bends the tube by 90 deg",
                        f"support_arm_length_mm < {_f(rise_max / s)} at this rotation, or a smaller rotation_deg")]
    return []


@rule
def support_arm_tip_stays_upstream(v: Values) -> list[Problem]:
    from vinedesign.model import fold

    wi = v["wrinkle_inducer"]
    tip_y = float(fold.support_arm_max_tip_y_mm(wi["support_arm_length_mm"], wi["pivot_y_mm"],
                                                wi["rest_angle_deg"], wi["rotation_deg"]))
    if tip_y >= 0.0:
        reach = wi["support_arm_length_mm"] * math.cos(math.radians(min(max(0.0, wi["rest_angle_deg"]),
                                                                       wi["rest_angle_deg"] + wi["rotation_deg"])))
        return [Problem("wrinkle_inducer.pivot_y_mm", wi["pivot_y_mm"],
                        f"the support-arm tip reaches y = {_f(tip_y)} mm during its stroke, at or past the nip "
                        "line; it must stay on the uninflated side (y < 0)",
                        f"pivot_y_mm < {_f(-reach)}")]
    return []


# Rules of the wrinkle-inducer linkage (vinedesign.model.linkage): one servo turns the support
# arms and, through a coupler, the bonding arm the other way.


@rule
def bonding_arm_reaches_the_nip_plane(v: Values) -> list[Problem]:
    b = v["bonding_arm"]
    if abs(b["pivot_z_mm"]) >= b["length_mm"]:
        return [Problem("bonding_arm.pivot_z_mm", b["pivot_z_mm"],
                        "the bonding arm presses its pad up to the nip plane, so its pivot must lie closer "
                        "to that plane than the arm is long",
                        f"|pivot_z_mm| < bonding_arm.length_mm ({_f(b['length_mm'])})")]
    return []


@rule
def linkage_turns_the_bonding_arm(v: Values) -> list[Problem]:
    """The coupler must reach over the whole stroke, and each crank must be long enough for the
    coupler's eye (pin + clearance + wall) to pass beside the other pin."""
    from vinedesign.model import linkage

    wi, b = v["wrinkle_inducer"], v["bonding_arm"]
    support, bonding = (wi["pivot_y_mm"], wi["pivot_z_mm"]), (b["pivot_y_mm"], b["pivot_z_mm"])
    c_s, c_b = b["support_crank_mm"], b["bonding_crank_mm"]
    apart = math.dist(support, bonding)
    if apart <= c_s + c_b:
        return [Problem("bonding_arm.bonding_crank_mm", c_b,
                        f"the cranks on the support-arm and bonding-arm pins ({_f(apart)} mm apart) would reach "
                        "each other",
                        f"support_crank_mm + bonding_crank_mm < {_f(apart)}")]
    fit, pin_r = v["print_fit"], v["frame"]["fastener_diameter_mm"] / 2.0
    eye = pin_r + fit["clearance_mm"] + max(fit["min_wall_mm"], 1.5)
    shortest = eye + pin_r + fit["clearance_mm"]
    out = [Problem(f"bonding_arm.{key}", c, f"the coupler's eye ({_f(eye)} mm radius) would rub the pin of this crank",
                   f"{key} >= {_f(shortest)}")
           for key, c in (("support_crank_mm", c_s), ("bonding_crank_mm", c_b)) if c < shortest]
    if out:
        return out
    try:
        for k in range(1, 9):
            linkage.bonding_rotation_deg(wi["rotation_deg"] * k / 8, support, bonding, c_s, c_b)
    except ValueError:
        return [Problem("bonding_arm.bonding_crank_mm", c_b,
                        f"the coupler link locks before the support arms have turned {_f(wi['rotation_deg'])} deg",
                        "cranks closer in length, or a smaller wrinkle_inducer.rotation_deg")]
    return []


# -- issue 11 (kit): the printer ------------------------------------------------------------------

@rule
def layer_fits_the_nozzle(v: Values) -> list[Problem]:
    """FDM layers thicker than about 80 % of the nozzle do not bond (slicers' usual upper limit)."""
    layer, nozzle = v["printer"]["layer_height_mm"], v["printer"]["nozzle_diameter_mm"]
    if layer > 0.8 * nozzle:
        return [Problem("printer.layer_height_mm", layer,
                        f"a layer must be at most 80 % of the nozzle (printer.nozzle_diameter_mm = {_f(nozzle)})",
                        f"printer.layer_height_mm <= {_f(0.8 * nozzle)}")]
    return []
