"""Cross-field rules of a design, each written once against the derived device.

A rule is a function of a device (:func:`vinedesign.device.derive` for one design, or
:func:`vinedesign.device.derive_arrays` for a whole sweep grid) that returns its
:class:`Failure` s: which design key to change, a mask of where the rule breaks, the key's value,
and the rule and what would be valid as format strings of named numbers. The same code therefore
gives the loader its messages (:func:`check_rules`, scalars) and the sweep its masks and per-row
reasons (:func:`rule_failures`, arrays): there is no second, vectorised copy of a rule to drift.

Rules read the device's derived sizes (the gear's root radius, the bores with their clearance,
the pin eyes' wall, the fold model, the linkage) rather than recomputing them from the values.
They are grouped by what they constrain; every rule a docstring or the docs promise is here and is
tested with a design that breaks it (tests/test_design_errors.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from vinedesign.device.derive import derive_arrays
from vinedesign.errors import Problem
from vinedesign.model import linkage
from vinedesign.model.checks import roller_clearance_check
from vinedesign.model.fold import max_fold_length_mm
from vinedesign.sizes.frame_split import HEX_NUTS, SCREW_LENGTHS_MM

#: Fractions of the inducer stroke at which the linkage is solved to check it never locks.
LINKAGE_STEPS = 8


def _fmt(x) -> str:
    if isinstance(x, str):
        return x
    return f"{float(x):.6g}"


@dataclass
class Failure:
    """Where one rule breaks (``bad``: a bool or a bool array) and what to say there."""

    key: str
    bad: object
    value: object
    rule: str
    valid: str
    args: dict = field(default_factory=dict)

    def problem(self, index=None) -> Problem:
        """The :class:`~vinedesign.errors.Problem` of this failure (of row ``index`` for arrays)."""
        def pick(x):
            a = np.asarray(x)
            return a.reshape(-1)[0] if index is None or a.ndim == 0 else a.reshape(-1)[index] if a.size > 1 else a.reshape(-1)[0]
        values = {k: _fmt(pick(v)) for k, v in self.args.items()}
        value = pick(self.value)
        value = value.item() if hasattr(value, "item") else value
        return Problem(self.key, value, self.rule.format(**values), self.valid.format(**values))


Rule = Callable[[object], list[Failure]]
RULES: list[Rule] = []


def rule(fn: Rule) -> Rule:
    RULES.append(fn)
    return fn


def _a(x):
    return np.asarray(x, dtype=float)


def rule_failures(dev) -> list[tuple[str, Failure]]:
    """Every rule's failures on a device (scalar or arrays): ``[(rule name, failure), ...]``."""
    out = []
    with np.errstate(all="ignore"):
        for r in RULES:
            out.extend((r.__name__, f) for f in r(dev))
    return out


def check_rules(dev) -> list[Problem]:
    """The problems of one design's device (empty when every rule passes)."""
    return [f.problem() for _, f in rule_failures(dev) if bool(np.asarray(f.bad))]


# -- the rollers and their side gears ---------------------------------------------------------


@rule
def rollers_span_tube(dev) -> list[Failure]:
    L, length = dev.design.tube.flat_width_mm, dev.design.rollers.length_mm
    return [Failure("rollers.length_mm", _a(length) <= L, length,
                    "the rollers must be longer than the flat tube is wide (tube.flat_width_mm = {L})",
                    "rollers.length_mm > {L}", {"L": L})]


@rule
def side_gears_mesh(dev) -> list[Failure]:
    r, g = dev.design.rollers, dev.gear
    C, m, z = _a(r.centre_distance_mm), _a(g.module_mm), _a(g.teeth)
    pitch = 2.0 * g.pitch_radius_mm
    return [Failure("rollers.gear_teeth", np.abs(pitch - C) > 1e-6 * np.maximum(1.0, C), r.gear_teeth,
                    "the side gears mesh only if their pitch diameter gear_module_mm x gear_teeth "
                    "({m} x {z} = {pitch} mm) equals rollers.centre_distance_mm ({C} mm)",
                    "gear_teeth = {z_fit} (= centre distance / module) if that is whole, "
                    "or gear_module_mm = {m_fit} for {z} teeth, "
                    "or centre_distance_mm = {pitch} (nearest whole tooth count: {near})",
                    {"m": m, "z": z, "pitch": pitch, "C": C, "z_fit": C / m, "m_fit": C / z,
                     "near": np.maximum(1, np.round(C / m))})]


def undercut_min_teeth(pressure_angle_deg):
    """Fewest teeth of a standard (unshifted) involute gear without undercut: floor(2 / sin^2 a)."""
    return np.floor(2.0 / np.sin(np.radians(pressure_angle_deg)) ** 2)


@rule
def side_gears_not_undercut(dev) -> list[Failure]:
    r = dev.design.rollers
    zmin = undercut_min_teeth(r.gear_pressure_angle_deg)
    return [Failure("rollers.gear_teeth", _a(r.gear_teeth) < zmin, r.gear_teeth,
                    "an unshifted involute gear with a {a} deg pressure angle needs at least {zmin} teeth to avoid undercut",
                    "gear_teeth >= {zmin} (with a matching module and centre distance)",
                    {"a": r.gear_pressure_angle_deg, "zmin": zmin})]


@rule
def gear_ring_around_hub(dev) -> list[Failure]:
    fit = dev.design.print_fit
    root_r = dev.gear.root_radius_mm
    # the bore hexagon's corner radius: the hub's corner radius plus the clearance
    hex_circ_r = _a(dev.design.rollers.hub_hex_across_flats_mm) / math.sqrt(3.0) + fit.clearance_mm
    return [Failure("rollers.hub_hex_across_flats_mm", root_r < hex_circ_r + fit.min_wall_mm,
                    dev.design.rollers.hub_hex_across_flats_mm,
                    "the gear's root circle (radius {root} mm) must leave print_fit.min_wall_mm around the hexagon "
                    "hub (corner radius {corner} mm with clearance)",
                    "hub_hex_across_flats_mm <= {most}",
                    {"root": root_r, "corner": hex_circ_r,
                     "most": (root_r - fit.min_wall_mm - fit.clearance_mm) * math.sqrt(3)})]


@rule
def hub_wall_around_shaft(dev) -> list[Failure]:
    r, fit = dev.design.rollers, dev.design.print_fit
    bore = dev.roller.shaft_bore_diameter_mm
    need = bore + 2.0 * fit.min_wall_mm
    return [Failure("rollers.hub_hex_across_flats_mm", _a(r.hub_hex_across_flats_mm) < need, r.hub_hex_across_flats_mm,
                    "the hexagon hub must leave print_fit.min_wall_mm around the shaft bore ({bore} mm with clearance)",
                    "hub_hex_across_flats_mm >= {need}", {"bore": bore, "need": need})]


@rule
def core_holds_its_bores(dev) -> list[Failure]:
    r, fit, d = dev.design.rollers, dev.design.print_fit, dev.roller
    hub_circ = _a(r.hub_hex_across_flats_mm) / math.sqrt(3.0) * 2.0
    need = hub_circ + 2.0 * fit.min_wall_mm
    need_d = d.motor_bore_diameter_mm + 2.0 * fit.min_wall_mm
    deepest = d.body_length_mm / 2.0 - fit.min_wall_mm
    shaft = dev.design.roller_motor.shaft_length_mm
    return [
        Failure("rollers.core_diameter_mm", _a(r.core_diameter_mm) < need, r.core_diameter_mm,
                "the core must be at least the hexagon hub's corner diameter ({hub} mm) plus print_fit.min_wall_mm "
                "on each side", "core_diameter_mm >= {need}", {"hub": hub_circ, "need": need}),
        Failure("rollers.core_diameter_mm", _a(r.core_diameter_mm) < need_d, r.core_diameter_mm,
                "the core must hold the motor D-bore with print_fit.min_wall_mm around it",
                "core_diameter_mm >= {need}", {"need": need_d}),
        Failure("rollers.motor_coupling_depth_mm", _a(r.motor_coupling_depth_mm) > deepest, r.motor_coupling_depth_mm,
                "the motor D-bore and the shaft bore are blind bores from opposite ends of the driven roller and "
                "must stay print_fit.min_wall_mm apart", "motor_coupling_depth_mm <= {deepest}", {"deepest": deepest}),
        Failure("rollers.motor_coupling_depth_mm", _a(r.motor_coupling_depth_mm) > shaft, r.motor_coupling_depth_mm,
                "the D-bore must not be deeper than the motor shaft is long (roller_motor.shaft_length_mm = {shaft})",
                "motor_coupling_depth_mm <= {shaft}", {"shaft": shaft}),
    ]


@rule
def shoulders_clear_each_other(dev) -> list[Failure]:
    r = dev.design.rollers
    shoulder_d = dev.roller.shoulder_diameter_mm
    return [Failure("rollers.rubber_thickness_mm", _a(shoulder_d) >= r.centre_distance_mm, r.rubber_thickness_mm,
                    "the shoulders that hold the sleeves (diameter core + rubber thickness = {d} mm) face each other "
                    "across the nip and must be smaller than rollers.centre_distance_mm ({C} mm)",
                    "core_diameter_mm + rubber_thickness_mm < {C}", {"d": shoulder_d, "C": r.centre_distance_mm})]


@rule
def nip_seals_flat_tube(dev) -> list[Failure]:
    r, seal = dev.design.rollers, dev.prediction["checks"]["seal"]
    c = _a(seal["flat_compression_mm"])
    need = _a(r.core_diameter_mm) + 2 * _a(r.rubber_thickness_mm) + seal["flat_stack_mm"]
    return [Failure("rollers.centre_distance_mm", c <= 0.0, r.centre_distance_mm,
                    "the rubber must be compressed on flat tube or air leaks through the nip: core + 2 x rubber + "
                    "2 walls = {need} mm, so the compression is {c} mm", "centre_distance_mm < {need}",
                    {"need": need, "c": c})]


@rule
def rubber_absorbs_taped_wrinkle(dev) -> list[Failure]:
    r, seal = dev.design.rollers, dev.prediction["checks"]["seal"]
    pct = _a(seal["wrinkle_compression_pct"])
    return [Failure("rollers.rubber_thickness_mm", pct > r.rubber_allowed_compression_pct, r.rubber_thickness_mm,
                    "a taped wrinkle ({s} mm thick: 6 walls + 3 tapes) compresses each sleeve by {pct} %, more than "
                    "rollers.rubber_allowed_compression_pct ({allowed} %)",
                    "a thicker rubber layer, a larger centre distance (with matching gears) or a larger allowed compression",
                    {"s": seal["wrinkle_stack_mm"], "pct": pct, "allowed": r.rubber_allowed_compression_pct})]


# -- the tapes, the servos, the motor, the frame and the printer's fit ------------------------


@rule
def tapes_fit_on_their_half(dev) -> list[Failure]:
    L, w = dev.design.tube.flat_width_mm, dev.design.tape.width_mm
    return [Failure("tape.width_mm", _a(w) >= _a(L) / 2.0, w,
                    "each tape sits centred on its quarter point of the flat tube, so it must be narrower than half "
                    "the flat width ({half} mm)", "tape.width_mm < {half}", {"half": _a(L) / 2})]


@rule
def servo_is_consistent(dev) -> list[Failure]:
    s = dev.design.servo
    return [
        Failure("servo.pulse_max_us", _a(s.pulse_min_us) >= s.pulse_max_us, s.pulse_max_us,
                "must be greater than servo.pulse_min_us ({lo} us)", "pulse_max_us > {lo}", {"lo": s.pulse_min_us}),
        Failure("servo.tab_span_mm", _a(s.tab_span_mm) <= s.body_length_mm, s.tab_span_mm,
                "the tabs must stick out past the body", "tab_span_mm > body_length_mm ({b})", {"b": s.body_length_mm}),
        Failure("servo.mount_hole_spacing_mm",
                ~((_a(s.body_length_mm) < s.mount_hole_spacing_mm) & (_a(s.mount_hole_spacing_mm) < s.tab_span_mm)),
                s.mount_hole_spacing_mm, "the mounting holes must lie on the tabs, between the body and the tab ends",
                "{b} < mount_hole_spacing_mm < {t}", {"b": s.body_length_mm, "t": s.tab_span_mm}),
        Failure("servo.tab_height_mm", _a(s.tab_height_mm) + s.tab_thickness_mm > s.body_height_mm, s.tab_height_mm,
                "the tabs must lie within the body's height", "tab_height_mm <= {most}",
                {"most": _a(s.body_height_mm) - s.tab_thickness_mm}),
        Failure("servo.shaft_offset_mm", _a(s.shaft_offset_mm) > _a(s.body_length_mm) / 2.0, s.shaft_offset_mm,
                "is measured from the nearer body end, so it is at most half the body length",
                "shaft_offset_mm <= {half}", {"half": _a(s.body_length_mm) / 2}),
    ]


@rule
def arms_within_servo_travel(dev) -> list[Failure]:
    """Each servo's middle of travel is its arm's standby (:class:`vinedesign.device.ServoAngles`),
    so an arm can turn half the travel from there. The bonding arm has no servo of its own."""
    sv, wi = dev.servos, dev.design.wrinkle_inducer
    half = sv.half_travel_deg
    return [
        Failure("wrinkle_inducer.rotation_deg", np.abs(sv.inducer_induced_deg) > half, wi.rotation_deg,
                "the inducer servo turns {half} deg each way from its middle (half of servo.travel_deg = {travel} deg), "
                "which is the support arms' rest angle ({rest} deg)", "rest_angle_deg + rotation_deg <= {half}",
                {"half": half, "travel": 2 * _a(half), "rest": wi.rest_angle_deg}),
        Failure("compensation_arm.rotation_deg", _a(sv.compensation_pressed_deg) > half,
                dev.design.compensation_arm.rotation_deg,
                "each compensation servo turns {half} deg each way from its middle (half of servo.travel_deg = "
                "{travel} deg)", "rotation_deg <= {half}", {"half": half, "travel": 2 * _a(half)}),
    ]


@rule
def motor_shaft_is_a_d_shaft(dev) -> list[Failure]:
    m = dev.design.roller_motor
    return [Failure("roller_motor.shaft_flat_mm",
                    ~((_a(m.shaft_diameter_mm) / 2.0 < m.shaft_flat_mm) & (_a(m.shaft_flat_mm) < m.shaft_diameter_mm)),
                    m.shaft_flat_mm, "a D-shaft's flat leaves more than half and less than the whole diameter",
                    "{half} < shaft_flat_mm < {d}", {"half": _a(m.shaft_diameter_mm) / 2, "d": m.shaft_diameter_mm})]


@rule
def frame_parts_are_consistent(dev) -> list[Failure]:
    f, r, fit = dev.design.frame, dev.design.rollers, dev.design.print_fit
    need = _a(r.shaft_diameter_mm) + 2.0 * fit.min_wall_mm
    return [
        Failure("frame.bearing_outer_diameter_mm", _a(f.bearing_outer_diameter_mm) < need, f.bearing_outer_diameter_mm,
                "the bearing's ring around the roller shaft must be at least print_fit.min_wall_mm thick",
                "bearing_outer_diameter_mm >= {need}", {"need": need}),
        Failure("frame.fastener_head_diameter_mm", _a(f.fastener_head_diameter_mm) <= f.fastener_diameter_mm,
                f.fastener_head_diameter_mm, "a fastener head is wider than its shank",
                "fastener_head_diameter_mm > {d}", {"d": f.fastener_diameter_mm}),
    ]


@rule
def fit_is_printable(dev) -> list[Failure]:
    fit, motor = dev.design.print_fit, dev.design.roller_motor
    smallest_r = _a(motor.shaft_diameter_mm) / 2.0
    return [
        Failure("print_fit.clearance_mm", _a(fit.clearance_mm) >= fit.min_wall_mm, fit.clearance_mm,
                "a fit clearance as large as the thinnest wall leaves nothing to fit",
                "clearance_mm < min_wall_mm ({w})", {"w": fit.min_wall_mm}),
        Failure("print_fit.chord_error_mm", _a(fit.chord_error_mm) > smallest_r / 4.0, fit.chord_error_mm,
                "the smallest circle (the motor shaft, radius {r} mm) needs facets finer than a quarter of its radius",
                "chord_error_mm <= {most}", {"r": smallest_r, "most": smallest_r / 4}),
    ]


@rule
def four_tapes_are_distinct(dev) -> list[Failure]:
    """With tapes on both layers the four positions phi, 180 - phi, 180 + phi, 360 - phi round the
    tube must differ: at phi = 0 each lower tape lies on a top one (the flat edges), at 90 deg the
    two of each layer meet on the crest (docs/model.md, "Turns in 3D")."""
    t = dev.design.tape
    both = np.asarray(t.layers) == "both"
    phi = _a(t.angle_deg)
    return [Failure("tape.angle_deg", both & ~((phi > 0.0) & (phi < 90.0)), t.angle_deg,
                    "with tape.layers = 'both' the four tapes would coincide in pairs",
                    "0 < tape.angle_deg < 90 (the paper's 45), or tape.layers = 'top'")]


@rule
def layer_fits_the_nozzle(dev) -> list[Failure]:
    """FDM layers thicker than about 80 % of the nozzle do not bond (slicers' usual upper limit)."""
    pr = dev.design.printer
    return [Failure("printer.layer_height_mm", _a(pr.layer_height_mm) > 0.8 * _a(pr.nozzle_diameter_mm),
                    pr.layer_height_mm, "a layer must be at most 80 % of the nozzle (printer.nozzle_diameter_mm = {n})",
                    "printer.layer_height_mm <= {most}",
                    {"n": pr.nozzle_diameter_mm, "most": 0.8 * _a(pr.nozzle_diameter_mm)})]


# -- the fold model (vinedesign.model.fold, docs/model.md): a fold the model describes ------------


def _tip_up_ok(dev):
    total = dev.servos.inducer_induced_deg
    return (_a(total) > 0.0) & (_a(total) <= 90.0)


@rule
def support_arms_tip_up_below_vertical(dev) -> list[Failure]:
    wi = dev.design.wrinkle_inducer
    return [Failure("wrinkle_inducer.rotation_deg", ~_tip_up_ok(dev), wi.rotation_deg,
                    "induced, the support arms stand at rest_angle_deg + rotation_deg = {total} deg; they lift a fold "
                    "only tipped up, and past 90 deg they tip back over the pivot and lift less",
                    "{lo} < rotation_deg <= {hi} (with rest_angle_deg = {rest})",
                    {"total": dev.servos.inducer_induced_deg, "lo": np.maximum(-_a(wi.rest_angle_deg), 0.0),
                     "hi": 90.0 - _a(wi.rest_angle_deg), "rest": wi.rest_angle_deg})]


@rule
def rotation_range_is_ordered(dev) -> list[Failure]:
    """The variable-angle range (issue 22): its smallest rotation at most its largest, the arms tipped up at it.
    Every other inducer rule is checked at the largest rotation and holds over the range below it."""
    wi = dev.design.wrinkle_inducer
    lo, hi, rest = _a(wi.rotation_min_deg), _a(wi.rotation_deg), _a(wi.rest_angle_deg)
    return [Failure("wrinkle_inducer.rotation_min_deg", lo > hi, wi.rotation_min_deg,
                    "the range's smallest rotation exceeds its largest (rotation_deg = {hi})",
                    "0 < rotation_min_deg <= {hi}", {"hi": hi}),
            Failure("wrinkle_inducer.rotation_min_deg", (lo <= hi) & (rest + lo <= 0.0), wi.rotation_min_deg,
                    "at the smallest rotation the support arms stand at rest_angle_deg + rotation_min_deg = {total} "
                    "deg: not tipped up, they lift no fold", "rotation_min_deg > {least}",
                    {"total": rest + lo, "least": -rest})]


#: Rotations (evenly over the range, both ends) at which every rule is checked for a variable-angle design.
RANGE_STEPS = 13


@rule
def rules_hold_over_the_rotation_range(dev) -> list[Failure]:
    """A variable-angle design (issue 22) must pass every rule at every rotation it may command: the
    design is derived at :data:`RANGE_STEPS` rotations from rotation_min_deg to rotation_deg (one
    vectorised device, the sweep's) and each rule evaluated there. Scalar designs only."""
    wi = dev.design.wrinkle_inducer
    if getattr(dev.design, "hash", None) is None or not wi.rotation_min_deg < wi.rotation_deg:
        return []
    grid = np.linspace(wi.rotation_min_deg, wi.rotation_deg, RANGE_STEPS)
    sub = derive_arrays({"wrinkle_inducer.rotation_deg": grid}, dev.design)
    out = []
    with np.errstate(all="ignore"):
        for r in RULES:
            if r is rules_hold_over_the_rotation_range:
                continue
            for f in r(sub):
                bad = np.broadcast_to(np.asarray(f.bad, dtype=bool), grid.shape)
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    worst = float(grid[np.flatnonzero(bad)[-1]])
                    ok = grid[grid > worst]
                    msg = f.problem(k)
                    out.append(Failure(
                        "wrinkle_inducer.rotation_min_deg", True, wi.rotation_min_deg,
                        f"at rotation {{at}} deg of the range the rule on {f.key} fails ({msg.rule})",
                        "rotation_min_deg >= {least} (the smallest checked rotation above every failing one), "
                        "or a design that passes there", {"at": float(grid[k]),
                                                          "least": float(ok[0]) if ok.size else float("nan")}))
                    return out
    return out


@rule
def fold_fits_the_tube(dev) -> list[Failure]:
    wi, tube = dev.design.wrinkle_inducer, dev.design.tube
    D = _a(dev.prediction["fold_length_mm"])
    D_max = max_fold_length_mm(tube.flat_width_mm)
    s = np.sin(np.radians(dev.servos.inducer_induced_deg))
    up = _tip_up_ok(dev)
    return [
        Failure("wrinkle_inducer.pivot_z_mm", up & (D <= 0.0), wi.pivot_z_mm,
                "the support-arm tip ends {below} mm below the tape (fold length D = pivot_z + support_arm_length x "
                "sin(rest + rotation) + wall thickness), so it lifts no fold", "pivot_z_mm > {least}",
                {"below": -D, "least": -_a(tube.wall_thickness_mm) - _a(wi.support_arm_length_mm) * s}),
        Failure("wrinkle_inducer.support_arm_length_mm", up & (D >= D_max), wi.support_arm_length_mm,
                "a fold the tube cannot take: D = {D} mm, but a fold of half the flat width (tube.flat_width_mm / 2 = "
                "{Dmax} mm) already bends the tube by 90 deg",
                "support_arm_length_mm < {most} at this rotation, or a smaller rotation_deg",
                {"D": D, "Dmax": D_max, "most": (D_max - _a(tube.wall_thickness_mm) - wi.pivot_z_mm) / s}),
    ]


@rule
def support_arm_tip_stays_upstream(dev) -> list[Failure]:
    wi = dev.design.wrinkle_inducer
    tip_y = _a(dev.prediction["checks"]["spacing"]["max_tip_y_mm"])
    rest = _a(wi.rest_angle_deg)
    reach = _a(wi.support_arm_length_mm) * np.cos(np.radians(np.minimum(np.maximum(0.0, rest),
                                                                        rest + wi.rotation_deg)))
    return [Failure("wrinkle_inducer.pivot_y_mm", tip_y >= 0.0, wi.pivot_y_mm,
                    "the support-arm tip reaches y = {tip} mm during its stroke, at or past the nip line; it must stay "
                    "on the uninflated side (y < 0)", "pivot_y_mm < {most}", {"tip": tip_y, "most": -reach})]


# -- the wrinkle-inducer linkage (vinedesign.model.linkage): one servo, two arms -----------------


@rule
def bonding_arm_reaches_the_nip_plane(dev) -> list[Failure]:
    b = dev.design.bonding_arm
    return [Failure("bonding_arm.pivot_z_mm", np.abs(_a(b.pivot_z_mm)) >= b.length_mm, b.pivot_z_mm,
                    "the bonding arm presses its pad up to the nip plane, so its pivot must lie closer to that plane "
                    "than the arm is long", "|pivot_z_mm| < bonding_arm.length_mm ({L})", {"L": b.length_mm})]


@rule
def linkage_turns_the_bonding_arm(dev) -> list[Failure]:
    """The coupler must reach over the whole stroke, and each crank must be long enough for the
    coupler's eye (pin + clearance + eye wall) to pass beside the other pin."""
    lay, link, b = dev.layout, dev.link, dev.design.bonding_arm
    sp, bp = lay.support_pivot, lay.bonding_pivot
    apart = np.hypot(_a(sp[0]) - bp[0], _a(sp[1]) - bp[1])
    reach = apart <= _a(link.support_crank_mm) + link.bonding_crank_mm
    eye = link.hub_radius_mm
    shortest = _a(eye) + link.pin_bore_radius_mm
    out = [Failure("bonding_arm.bonding_crank_mm", reach, b.bonding_crank_mm,
                   "the cranks on the support-arm and bonding-arm pins ({apart} mm apart) would reach each other",
                   "support_crank_mm + bonding_crank_mm < {apart}", {"apart": apart})]
    short = np.zeros(np.shape(reach), dtype=bool)
    for key, c in (("support_crank_mm", link.support_crank_mm), ("bonding_crank_mm", link.bonding_crank_mm)):
        bad = ~reach & (_a(c) < shortest)
        short = short | bad
        out.append(Failure(f"bonding_arm.{key}", bad, c, "the coupler's eye ({eye} mm radius) would rub the pin of "
                           "this crank", f"{key} >= {{shortest}}", {"eye": eye, "shortest": shortest}))
    rotation = dev.design.wrinkle_inducer.rotation_deg
    locks = np.zeros(np.shape(reach), dtype=bool)
    for k in range(1, LINKAGE_STEPS + 1):
        eps = linkage.bonding_rotation_deg_arrays(_a(rotation) * k / LINKAGE_STEPS, sp, bp, link.support_crank_mm,
                                                  link.bonding_crank_mm)
        locks = locks | ~np.isfinite(eps)
    out.append(Failure("bonding_arm.bonding_crank_mm", ~reach & ~short & locks, b.bonding_crank_mm,
                       "the coupler link locks before the support arms have turned {rot} deg",
                       "cranks closer in length, or a smaller wrinkle_inducer.rotation_deg", {"rot": rotation}))
    return out


# -- printable and clear: what the build and the assembly check would otherwise find ------------
# Conservative analytic models of the parts that the mesh check referees (tests/test_acceptance.py).

#: Design keys that set a printed wall or bar thickness, each checked against print_fit.min_wall_mm.
PRINTED_THICKNESS_KEYS = (
    "frame.wall_mm", "wrinkle_inducer.support_arm_thickness_mm", "wrinkle_inducer.support_arm_width_mm",
    "bonding_arm.thickness_mm", "bonding_arm.width_mm", "compensation_arm.thickness_mm",
    "compensation_arm.pad_width_mm", "rollers.shoulder_width_mm", "rollers.gear_face_width_mm",
)


@rule
def printed_walls_are_thick_enough(dev) -> list[Failure]:
    w = dev.design.print_fit.min_wall_mm
    return [Failure(key, _a(dev.design.value(key)) < w, dev.design.value(key),
                    "a printed wall or bar thinner than print_fit.min_wall_mm ({w} mm) does not print",
                    f"{key} >= {{w}} (or a smaller print_fit.min_wall_mm)", {"w": w})
            for key in PRINTED_THICKNESS_KEYS]


@rule
def gear_teeth_keep_a_tip(dev) -> list[Failure]:
    g = dev.gear
    land = 2.0 * _a(g.tip_half_angle) * g.tip_radius_mm
    return [Failure("rollers.gear_pressure_angle_deg", ~(land > 0.05), dev.design.rollers.gear_pressure_angle_deg,
                    "the side gears' teeth come to a point below the tip circle (tip land {land} mm, thinned by the "
                    "backlash print_fit.clearance_mm = {c} mm)",
                    "a smaller pressure angle, more teeth with a smaller module, or a smaller clearance",
                    {"land": land, "c": dev.design.print_fit.clearance_mm})]


@rule
def support_arm_tips_clear_the_rollers(dev) -> list[Failure]:
    c = dev.prediction["checks"]["roller_clearance"]
    gap = _a(c["min_gap_mm"])
    return [Failure("wrinkle_inducer.pivot_y_mm", gap < 0.0, dev.design.wrinkle_inducer.pivot_y_mm,
                    "the support-arm tip, with the tube on it, runs {depth} mm into a roller during its stroke "
                    "(upper roller gap {up} mm, lower {lo} mm)",
                    "a pivot further upstream (more negative pivot_y_mm), shorter arms or a smaller rotation",
                    {"depth": -gap, "up": c["upper_roller_gap_mm"], "lo": c["lower_roller_gap_mm"]})]


@rule
def arm_pairs_fit_side_by_side(dev) -> list[Failure]:
    """The left and right arms of each pair sit at x = +/- tape_x: they must not reach each other, and the
    support and bonding arms (on the pins that carry the linkage) must stay inboard of the cranks,
    the compensation arms inboard of the cheeks."""
    lay, fit = dev.layout, dev.design.print_fit
    x = _a(lay.tape_x_mm)
    outer = np.minimum(_a(lay.right_cheek_inner_x_mm), -_a(lay.left_cheek_inner_x_mm))
    out = []
    for key, width, limit, what in (
            ("wrinkle_inducer.support_arm_width_mm", dev.design.wrinkle_inducer.support_arm_width_mm,
             lay.linkage_x_mm, "the cranks of the linkage"),
            ("bonding_arm.width_mm", dev.design.bonding_arm.width_mm, lay.linkage_x_mm, "the cranks of the linkage"),
            ("compensation_arm.pad_width_mm", dev.design.compensation_arm.pad_width_mm, outer, "the frame's cheeks")):
        half = _a(width) / 2.0
        most = np.minimum(2.0 * (x - fit.clearance_mm), 2.0 * (_a(limit) - x - fit.clearance_mm))
        out.append(Failure(key, (half + fit.clearance_mm > x) | (x + half + fit.clearance_mm > limit), width,
                           "the arms at the tapes' lines x = +/- {x} mm are {w} mm wide: the left and right arms "
                           f"would reach each other or {what} (at x = {{limit}} mm)",
                           f"{key} <= {{most}}, or the tapes further apart (a smaller tape.angle_deg)",
                           {"x": x, "w": width, "limit": limit, "most": most}))
    return out


def _bar_corners(pivot, length, thickness, body_side, angle_deg):
    """(y, z) of the four corners of a pivoted bar's side profile at ``angle_deg`` (face line through the pivot)."""
    a = np.radians(angle_deg)
    uy, uz = np.cos(a), np.sin(a)
    ny, nz = -uz * body_side, uy * body_side  # towards the body
    py, pz = pivot
    return [(py + s * uy + t * ny, pz + s * uz + t * nz) for s in (0.0, length) for t in (0.0, thickness)]


@rule
def arms_stay_inside_the_frame(dev) -> list[Failure]:
    """Every pivoted arm's profile, at both ends of its stroke (a bar's extreme points over a turn of
    less than 90 deg are at the ends), and its hub stay inside the frame's y range and above its base plate."""
    lay, d, fit = dev.layout, dev.design, dev.design.print_fit
    y0, y1 = lay.frame_y_mm
    floor = _a(lay.plate_top_z_mm) + fit.clearance_mm
    out = []
    arms = (
        ("wrinkle_inducer.support_arm_length_mm", d.wrinkle_inducer.support_arm_length_mm, lay.support_pivot,
         dev.support_arm, -1, (lay.support_arm_angle_deg(0.0), lay.support_arm_angle_deg(1.0))),
        ("bonding_arm.length_mm", d.bonding_arm.length_mm, lay.bonding_pivot, dev.bonding_arm, +1,
         (lay.bonding_arm_angle_deg(0.0), lay.bonding_arm_angle_deg(1.0))),
        ("compensation_arm.length_mm", d.compensation_arm.length_mm, lay.compensation_pivot, dev.compensation_arm, +1,
         (lay.compensation_angle_deg(False), lay.compensation_angle_deg(True))),
    )
    for key, length, pivot, bar, side, angles in arms:
        lo_z = _a(pivot[1]) - bar.hub_radius_mm
        lo_y, hi_y = _a(pivot[0]) - bar.hub_radius_mm, _a(pivot[0]) + bar.hub_radius_mm
        for ang in angles:
            for cy, cz in _bar_corners(pivot, length, bar.thickness_mm, side, ang):
                lo_z, lo_y, hi_y = np.minimum(lo_z, cz), np.minimum(lo_y, cy), np.maximum(hi_y, cy)
        bad = (lo_z < floor) | (lo_y < _a(y0) + d.frame.wall_mm) | (hi_y > y1)
        out.append(Failure(key, bad, length,
                           "over its stroke the arm reaches y = {lo_y} .. {hi_y} mm and down to z = {lo_z} mm, "
                           "outside the frame (y {y0} .. {y1} mm, base plate top z = {floor} mm with clearance)",
                           "a shorter arm, or its pivot further from the frame's walls and plate",
                           {"lo_y": lo_y, "hi_y": hi_y, "lo_z": lo_z, "y0": _a(y0) + d.frame.wall_mm, "y1": y1,
                            "floor": floor}))
    return out


def _point_segment(p, a, b):
    """Distance (mm) from points p to segments a-b in the (y, z) plane; every argument a (y, z) pair of arrays."""
    (py, pz), (ay, az), (by, bz) = p, a, b
    dy, dz = _a(by) - ay, _a(bz) - az
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(((_a(py) - ay) * dy + (_a(pz) - az) * dz) / (dy * dy + dz * dz), 0.0, 1.0)
    t = np.nan_to_num(t)
    return np.hypot(_a(py) - (ay + t * dy), _a(pz) - (az + t * dz))


def _segment_segment(a0, a1, b0, b1):
    """Distance (mm) between two segments in the (y, z) plane: 0 where they cross."""
    d = np.minimum(np.minimum(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1)),
                   np.minimum(_point_segment(b0, a0, a1), _point_segment(b1, a0, a1)))

    def orient(p, q, r):
        return (_a(q[0]) - p[0]) * (_a(r[1]) - p[1]) - (_a(q[1]) - p[1]) * (_a(r[0]) - p[0])

    cross = (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)
    return np.where(cross, 0.0, d)


@rule
def compensation_arms_clear_the_support_arms(dev) -> list[Failure]:
    """The compensation arms (above the tube, their pads facing down) and the support arms (under it,
    their top faces up) share the tapes' lines. The compensation arm's whole side profile and hub and
    the support arms' top faces and hubs keep the fit clearance in every combination of the ends of
    their strokes (they move independently: a compensation arm stays pressed while the inducer strokes)."""
    lay, d, fit = dev.layout, dev.design, dev.design.print_fit
    gap = None
    for stroke in (0.0, 1.0):
        s = _bar_corners(lay.support_pivot, d.wrinkle_inducer.support_arm_length_mm, dev.support_arm.thickness_mm,
                         -1, lay.support_arm_angle_deg(stroke))
        for pressed in (False, True):
            c = _bar_corners(lay.compensation_pivot, d.compensation_arm.length_mm, dev.compensation_arm.thickness_mm,
                             +1, lay.compensation_angle_deg(pressed))
            # every edge of the compensation arm's side profile (pad face, tip end, back, pivot end)
            g = _point_segment(lay.compensation_pivot, s[0], s[2]) - dev.compensation_arm.hub_radius_mm
            for e0, e1 in ((c[0], c[2]), (c[2], c[3]), (c[3], c[1]), (c[1], c[0])):
                g = np.minimum(g, np.minimum(_segment_segment(s[0], s[2], e0, e1),
                                             _point_segment(lay.support_pivot, e0, e1) - dev.support_arm.hub_radius_mm))
            gap = g if gap is None else np.minimum(gap, g)
    return [Failure("compensation_arm.pivot_y_mm", gap < fit.clearance_mm, d.compensation_arm.pivot_y_mm,
                    "a compensation arm comes {gap} mm from a support arm (faces or hubs) at an end of their strokes; "
                    "they need print_fit.clearance_mm = {c} mm",
                    "the compensation pivot further upstream (more negative) or higher, or a shorter compensation arm",
                    {"gap": gap, "c": fit.clearance_mm})]


def _face_z(p0, p1, y):
    """z of the segment p0-p1 at y (it is not vertical: arms tip at most 90 deg)."""
    (y0, z0), (y1, z1) = p0, p1
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (y - y0) / (y1 - y0)
    return z0 + t * (z1 - z0)


@rule
def support_arms_clear_the_bonding_arms(dev) -> list[Failure]:
    """The support arms' bodies (under their top faces) stay above the bonding arms' pad faces
    wherever both are, at both ends of the stroke (two straight edges: their vertical gap over the
    y range they share is smallest at an end of it)."""
    lay, d, fit = dev.layout, dev.design, dev.design.print_fit
    gap = None
    for stroke in (0.0, 1.0):
        s = _bar_corners(lay.support_pivot, d.wrinkle_inducer.support_arm_length_mm, dev.support_arm.thickness_mm,
                         -1, lay.support_arm_angle_deg(stroke))
        b = _bar_corners(lay.bonding_pivot, d.bonding_arm.length_mm, dev.bonding_arm.thickness_mm, +1,
                         lay.bonding_arm_angle_deg(stroke))
        s_bottom, b_face = (s[1], s[3]), (b[0], b[2])
        lo = np.maximum(np.minimum(s_bottom[0][0], s_bottom[1][0]), np.minimum(b_face[0][0], b_face[1][0]))
        hi = np.minimum(np.maximum(s_bottom[0][0], s_bottom[1][0]), np.maximum(b_face[0][0], b_face[1][0]))
        for y in (lo, hi):
            g = np.where(hi >= lo, _face_z(*s_bottom, y) - _face_z(*b_face, y), np.inf)
            gap = g if gap is None else np.minimum(gap, g)
    return [Failure("wrinkle_inducer.support_arm_thickness_mm", gap < fit.clearance_mm,
                    d.wrinkle_inducer.support_arm_thickness_mm,
                    "the support arms' undersides come {gap} mm from the bonding arms' pads (they share the tapes' "
                    "lines) at an end of the stroke", "thinner support arms, or the bonding arm lower or further "
                    "downstream", {"gap": gap})]


@rule
def servo_outputs_sit_inside_their_pockets(dev) -> list[Failure]:
    """A servo's output (its spline, and the horn adapter on it) turns inside the body's outline,
    which is the pocket in the cheek."""
    s, r = dev.design.servo, dev.horn_adapter.radius_mm
    room = np.minimum(np.minimum(_a(s.shaft_offset_mm), _a(s.body_length_mm) - s.shaft_offset_mm),
                      _a(s.body_width_mm) / 2.0)
    return [Failure("servo.shaft_offset_mm", room < r, s.shaft_offset_mm,
                    "the horn adapter ({r} mm radius) on the servo's output must turn inside the body's outline (the "
                    "pocket in the cheek), but the output is only {room} mm from the body's edge",
                    "{r} <= shaft_offset_mm <= body_length_mm - {r} (and body_width_mm >= {d})",
                    {"r": r, "room": room, "d": 2 * _a(r)})]


@rule
def motor_sticks_out_for_its_clamp(dev) -> list[Failure]:
    m, fit = dev.design.roller_motor, dev.design.print_fit
    cheek = dev.layout.cheek_thickness_mm
    out = _a(m.body_length_mm) + m.encoder_length_mm - cheek
    return [Failure("roller_motor.body_length_mm", out < fit.min_wall_mm, m.body_length_mm,
                    "the motor (body + encoder) sticks out of the {cheek} mm cheek (set by frame.wall_mm, "
                    "frame.bearing_width_mm and the servo's height) by only {out} mm, too little for the clamp to hold",
                    "a thinner cheek, or body_length_mm + encoder_length_mm >= {need}",
                    {"cheek": cheek, "out": out, "need": _a(cheek) + fit.min_wall_mm})]


@rule
def coupler_clears_the_side_gears(dev) -> list[Failure]:
    """The coupler link runs beside the roller ends, where the side gears are: its plate (the eye
    radius wide about the line between the crank pins) stays outside both gears' tip circles over the
    stroke (checked at its ends and its middle)."""
    lay, link, fit = dev.layout, dev.link, dev.design.print_fit
    half_c = _a(dev.design.rollers.centre_distance_mm) / 2.0
    gap = None
    for stroke in (0.0, 0.5, 1.0):
        a, b = linkage.crank_tips(lay.support_pivot, lay.bonding_pivot, link.support_crank_mm, link.bonding_crank_mm,
                                  lay.support_rotation_deg(stroke), lay.bonding_rotation_deg(stroke))
        for axis_z in (half_c, -half_c):
            g = _point_segment((0.0 * half_c, axis_z), (a[0], a[1]), (b[0], b[1])) - dev.gear.tip_radius_mm \
                - link.hub_radius_mm
            gap = g if gap is None else np.minimum(gap, g)
    return [Failure("bonding_arm.bonding_crank_mm", gap < fit.clearance_mm, dev.design.bonding_arm.bonding_crank_mm,
                    "the coupler link passes {gap} mm from a side gear's tip circle (radius {tip} mm) during the "
                    "stroke; it needs print_fit.clearance_mm = {c} mm",
                    "cranks that keep the coupler further from the rollers (the bonding pivot further upstream, "
                    "longer cranks), or a smaller wrinkle_inducer.rotation_deg",
                    {"gap": gap, "tip": dev.gear.tip_radius_mm, "c": fit.clearance_mm})]


def _roller_gap(dev, y, z, radius, roller_radius):
    """Smallest gap (mm) from a circle (y, z, radius) to the two rollers' circles of ``roller_radius``."""
    half_c = _a(dev.design.rollers.centre_distance_mm) / 2.0
    up = np.hypot(_a(y), _a(z) - half_c) - roller_radius - radius
    lo = np.hypot(_a(y), _a(z) + half_c) - roller_radius - radius
    return np.minimum(up, lo)


@rule
def linkage_and_arms_clear_the_rollers(dev) -> list[Failure]:
    """The bonding and support arms' hubs and profiles at both ends of their stroke, their pins
    (which run the whole width, past the side gears) and the crank tips stay clear of the rollers:
    the rubber's outer circle, and for the pins the gears' tip circle."""
    lay, d, fit, link = dev.layout, dev.design, dev.design.print_fit, dev.link
    rubber = _a(dev.roller.rubber_outer_diameter_mm) / 2.0
    tip = np.maximum(rubber, dev.gear.tip_radius_mm)
    c = fit.clearance_mm
    out = []
    for key, pivot, bar, length, side, angles, crank, crank_angles in (
            ("bonding_arm.pivot_y_mm", lay.bonding_pivot, dev.bonding_arm, d.bonding_arm.length_mm, +1,
             (lay.bonding_arm_angle_deg(0.0), lay.bonding_arm_angle_deg(1.0)), link.bonding_crank_mm,
             (90.0 - lay.bonding_rotation_deg(0.0), 90.0 - lay.bonding_rotation_deg(1.0))),
            ("wrinkle_inducer.pivot_y_mm", lay.support_pivot, dev.support_arm, d.wrinkle_inducer.support_arm_length_mm,
             -1, (lay.support_arm_angle_deg(0.0), lay.support_arm_angle_deg(1.0)), link.support_crank_mm,
             (-90.0 + lay.support_rotation_deg(0.0), -90.0 + lay.support_rotation_deg(1.0)))):
        gap = np.minimum(_roller_gap(dev, pivot[0], pivot[1], bar.hub_radius_mm, rubber),
                         _roller_gap(dev, pivot[0], pivot[1], link.pin_radius_mm, tip))
        for ang in angles:
            for cy, cz in _bar_corners(pivot, length, bar.thickness_mm, side, ang):
                gap = np.minimum(gap, _roller_gap(dev, cy, cz, 0.0, rubber))
        for ang in crank_angles:
            ty = _a(pivot[0]) + _a(crank) * np.cos(np.radians(ang))
            tz = _a(pivot[1]) + _a(crank) * np.sin(np.radians(ang))
            gap = np.minimum(gap, _roller_gap(dev, ty, tz, link.hub_radius_mm, rubber))
        out.append(Failure(key, gap < c, _a(pivot[0]),
                           "the arm's hub, pin, tip or crank comes {gap} mm from a roller (the rubber, radius "
                           "{rubber} mm; the gears' tip circle, {tip} mm, for the pin) at some point of its stroke; "
                           "it needs print_fit.clearance_mm = {c} mm",
                           f"{key} further upstream (more negative), or a pivot further from the nip plane",
                           {"gap": gap, "rubber": rubber, "tip": tip, "c": c}))
    return out



@rule
def bonding_arm_works_from_below(dev) -> list[Failure]:
    """The bonding arm is the lower one (paper: "a lower bonding arm"): it presses the tape up onto the
    fold from under the tube, so its pivot lies below the nip plane."""
    b = dev.design.bonding_arm
    return [Failure("bonding_arm.pivot_z_mm", _a(b.pivot_z_mm) >= 0.0, b.pivot_z_mm,
                    "the bonding arm presses the tape up onto the fold from under the tube, so its pivot must lie "
                    "below the nip plane", "pivot_z_mm < 0 (and |pivot_z_mm| < bonding_arm.length_mm)", {})]


@rule
def motor_fits_its_place(dev) -> list[Failure]:
    """The gear motor's body holds its shaft, and hangs on the driven roller's axis clear of the idler shaft."""
    m, fit = dev.design.roller_motor, dev.design.print_fit
    reach = _a(dev.design.rollers.centre_distance_mm) - _a(dev.design.rollers.shaft_diameter_mm) / 2 - fit.clearance_mm
    return [
        Failure("roller_motor.body_width_mm", _a(m.body_width_mm) <= _a(m.shaft_diameter_mm) + 2 * fit.min_wall_mm,
                m.body_width_mm, "the motor's body must be wider than its shaft with a wall each side",
                "body_width_mm > {need}", {"need": _a(m.shaft_diameter_mm) + 2 * fit.min_wall_mm}),
        Failure("roller_motor.body_height_mm", (_a(m.body_height_mm) <= _a(m.shaft_diameter_mm) + 2 * fit.min_wall_mm)
                | (_a(m.body_height_mm) / 2 > reach), m.body_height_mm,
                "the motor's body (centred on the driven roller's axis) must be taller than its shaft and reach no "
                "further than {reach} mm towards the idler's shaft", "{need} < body_height_mm <= {most}",
                {"reach": reach, "need": _a(m.shaft_diameter_mm) + 2 * fit.min_wall_mm, "most": 2 * reach}),
    ]


@rule
def tape_guides_stand_apart(dev) -> list[Failure]:
    """The two tape guides stand on the tapes' lines x = +/- tape_x: they must not reach each other."""
    g, x, c = dev.tape_guide, _a(dev.layout.tape_x_mm), dev.design.print_fit.clearance_mm
    half = _a(g.post_width_mm) / 2.0
    return [Failure("tape.width_mm", half + c / 2 > x, dev.design.tape.width_mm,
                    "the tape guides ({w} mm wide, for the tape and its walls) on the tapes' lines x = +/- {x} mm "
                    "would reach each other", "a narrower tape, or the tapes further apart (a smaller tape.angle_deg)",
                    {"w": 2 * half, "x": x})]


@rule
def tape_guide_eye_above_its_foot(dev) -> list[Failure]:
    g, fr = dev.tape_guide, dev.design.frame
    bottom = _a(g.slot_centre_z_mm) - g.slot_height_mm / 2.0
    return [Failure("frame.wall_mm", bottom < _a(g.foot_thickness_mm) + dev.eye_wall_mm, fr.wall_mm,
                    "the tape guide's eye (bottom {bottom} mm above the base plate, at the tape's level) would cut "
                    "through its foot, which is frame.wall_mm thick",
                    "frame.wall_mm <= {most}", {"bottom": bottom, "most": bottom - dev.eye_wall_mm})]


# -- the four-tape end-device (tape.layers = "both", docs/four-tape-end-device.md) ----------------
# The bottom inducer station is the top one reflected through the nip plane and moved
# ``layout.lower_station_offset_mm`` upstream (vinedesign.device.layout). Each rule reads that
# station from the device and holds only where the design asks for four tapes.


def _four(dev):
    return np.asarray(dev.design.tape.layers) == "both"


@rule
def inducer_stations_do_not_overlap(dev) -> list[Failure]:
    """The bottom station occupies the top one's y-extent moved upstream by the offset; it must end
    ``print_fit.clearance_mm`` before the top one begins. (The derived offset is exactly the extent plus
    the clearance, so this holds by construction; the rule is what the offset promises.)"""
    lay, c = dev.layout, dev.design.print_fit.clearance_mm
    lo, hi = lay.station_y_extent_mm
    dy = _a(lay.lower_station_offset_mm)
    gap = _a(lo) - (_a(hi) - dy)
    return [Failure("tape.layers", _four(dev) & (gap < _a(c) - 1e-9), dev.design.tape.layers,
                    "two tapes too close to fit two inducers: the tapes lower_left and lower_right lie under left and "
                    "right at the same x = +/- {x} mm, so the bottom inducer station must sit upstream of the top one, "
                    "but the stations (each {extent} mm long in y) are offset by {dy} mm, {short} mm too little "
                    "to keep print_fit.clearance_mm between them",
                    "a lower-station offset of at least {need} mm (the top station's y-extent plus "
                    "print_fit.clearance_mm), or tape.layers = 'top'",
                    {"x": lay.tape_x_mm, "extent": _a(hi) - lo, "dy": dy, "short": _a(c) - gap,
                     "need": _a(hi) - lo + c})]


@rule
def lower_support_arm_tips_clear_the_upper_roller(dev) -> list[Failure]:
    """The bottom support arms, reflected, tip down towards the upper roller; by the symmetry of the
    rollers about the nip plane their gap is the roller-clearance check of the top arms at the
    bottom station's pivot y (with the top pivot height)."""
    d, lay = dev.design, dev.layout
    wi, r = d.wrinkle_inducer, d.rollers
    gap = roller_clearance_check(wi.support_arm_length_mm, _a(wi.pivot_y_mm) - lay.lower_station_offset_mm,
                                 wi.pivot_z_mm, wi.rest_angle_deg, wi.rotation_deg, r.core_diameter_mm,
                                 r.rubber_thickness_mm, r.centre_distance_mm, d.tube.wall_thickness_mm,
                                 d.print_fit.clearance_mm)["min_gap_mm"]
    return [Failure("wrinkle_inducer.pivot_y_mm", _four(dev) & (_a(gap) < 0.0), wi.pivot_y_mm,
                    "the bottom station's support-arm tips (pivot at y = {py} mm, above the tube, tipping down) "
                    "run {depth} mm into the upper roller during their stroke",
                    "a pivot further upstream (more negative pivot_y_mm), shorter arms or a smaller rotation",
                    {"py": _a(wi.pivot_y_mm) - lay.lower_station_offset_mm, "depth": -_a(gap)})]


def _pocket(design, mount):
    """(y0, y1, z0, z1) of a servo's pocket with its tabs: the body plus clearance, the tabs overhanging in y."""
    s, c = design.servo, design.print_fit.clearance_mm
    py, pz = mount["pivot"]
    over = (_a(s.tab_span_mm) - s.body_length_mm) / 2.0
    y0 = _a(py) - s.shaft_offset_mm - c
    return (y0 - over, y0 + s.body_length_mm + 2 * c + over, _a(pz) - s.body_width_mm / 2 - c,
            _a(pz) + s.body_width_mm / 2 + c)


@rule
def cheeks_hold_their_servo_pockets(dev) -> list[Failure]:
    """Every two servo pockets on a cheek (bodies with their tabs) keep print_fit.min_wall_mm between
    them, and every pocket lies in the cheek, a wall inside its edges. Two tapes: three servos (the
    inducer and the two compensation servos); four tapes: six, three per cheek (right: both inducers
    and two compensation servos' halves; left: the other two compensation servos)."""
    d, lay = dev.design, dev.layout
    wall = d.print_fit.min_wall_mm
    every = np.ones(np.shape(np.asarray(dev.design.tape.layers)), dtype=bool)
    mounts = list(lay.servo_mounts.items())
    y_lo, y_hi = lay.frame_y_mm
    z_lo, z_hi = lay.plate_top_z_mm, lay.frame_z_mm[1]
    out = []
    for i, (a, ma) in enumerate(mounts):
        pa = _pocket(d, ma)
        inside = (pa[0] >= _a(y_lo) + wall) & (pa[1] <= _a(y_hi) - wall) & (pa[2] >= _a(z_lo) + wall) & \
                 (pa[3] <= _a(z_hi) - wall)
        out.append(Failure("frame.wall_mm", every & ~inside, d.frame.wall_mm,
                           f"the pocket of {a} (y {{y0}} .. {{y1}} mm, z {{z0}} .. {{z1}} mm with its tabs) does "
                           "not lie inside its cheek (y {ylo} .. {yhi} mm, z {zlo} .. {zhi} mm) with a wall around it",
                           "servo pivots further inside the frame",
                           {"y0": pa[0], "y1": pa[1], "z0": pa[2], "z1": pa[3], "ylo": y_lo, "yhi": y_hi,
                            "zlo": z_lo, "zhi": z_hi}))
        for b, mb in mounts[i + 1:]:
            if ma["side"] != mb["side"]:
                continue
            pb = _pocket(d, mb)
            gap = np.maximum(np.maximum(pb[0] - pa[1], pa[0] - pb[1]), np.maximum(pb[2] - pa[3], pa[2] - pb[3]))
            out.append(Failure("compensation_arm.pivot_y_mm", every & (gap < wall), d.compensation_arm.pivot_y_mm,
                               f"the pockets of {a} and {b} in the {ma['side']} cheek come {{gap}} mm apart "
                               "(less than print_fit.min_wall_mm = {w} mm): the cheek cannot hold its servos",
                               "the servos' pivots (wrinkle_inducer.pivot_*, compensation_arm.pivot_*) further apart",
                               {"gap": gap, "w": wall}))
    return out


@rule
def lower_station_fits_the_frame(dev) -> list[Failure]:
    """The bottom station's arms, reflected, must stay above the base plate, which is the same as the top
    station's arms staying below the beam across the cheeks' tops (the base plate reflected): every arm's
    profile at both ends of its stroke and its hub, with the fit clearance."""
    lay, d, fit = dev.layout, dev.design, dev.design.print_fit
    floor = _a(lay.plate_top_z_mm) + fit.clearance_mm
    hi_z = None
    for pivot, length, bar, side, angles in (
            (lay.support_pivot, d.wrinkle_inducer.support_arm_length_mm, dev.support_arm, -1,
             (lay.support_arm_angle_deg(0.0), lay.support_arm_angle_deg(1.0))),
            (lay.bonding_pivot, d.bonding_arm.length_mm, dev.bonding_arm, +1,
             (lay.bonding_arm_angle_deg(0.0), lay.bonding_arm_angle_deg(1.0))),
            (lay.compensation_pivot, d.compensation_arm.length_mm, dev.compensation_arm, +1,
             (lay.compensation_angle_deg(False), lay.compensation_angle_deg(True)))):
        z = _a(pivot[1]) + bar.hub_radius_mm
        for ang in angles:
            for _, cz in _bar_corners(pivot, length, bar.thickness_mm, side, ang):
                z = np.maximum(z, cz)
        hi_z = z if hi_z is None else np.maximum(hi_z, z)
    return [Failure("compensation_arm.pivot_z_mm", _four(dev) & (-hi_z < floor), d.compensation_arm.pivot_z_mm,
                    "reflected into the bottom station, an arm reaches down to z = {lo} mm, into the base plate "
                    "(top z = {plate} mm with the clearance)",
                    "arms and pivots nearer the nip plane, or tape.layers = 'top'",
                    {"lo": -hi_z, "plate": floor})]


# -- the tracking marker's mount (issue 19) ------------------------------------------------------


@rule
def marker_pocket_fits_the_mount(dev) -> list[Failure]:
    """The marker's pocket, with a wall on each side, fits between the mount's screw heads across the tube
    (the screws stand in the cheeks' middles) and the mount fits along the frame."""
    m, c = dev.marker_mount, dev.design.print_fit.clearance_mm
    room = np.minimum(-_a(m.screw_x_mm[0]), _a(m.screw_x_mm[1])) - m.head_radius_mm - c
    need = _a(m.pocket_side_mm) / 2 + m.wall_mm
    largest = 2 * (room - m.wall_mm - c)
    y0, y1 = dev.layout.frame_y_mm
    length = _a(m.plate_y_mm[1]) - m.plate_y_mm[0]
    size = dev.design.tracking.marker_size_mm
    return [Failure("tracking.marker_size_mm", need > room, size,
                    "the marker's pocket ({pocket} mm, the marker plus the clearance each side) with a {wall} mm wall "
                    "each side must fit between the mount's screw heads over the cheeks ({width} mm across)",
                    "tracking.marker_size_mm <= {largest}, or wider frame cheeks apart (a longer roller)",
                    {"pocket": m.pocket_side_mm, "wall": m.wall_mm, "width": 2 * room, "largest": largest}),
            Failure("tracking.marker_size_mm", length > _a(y1) - y0, size,
                    "the marker mount ({length} mm along the tube) must fit on the frame ({frame} mm long)",
                    "tracking.marker_size_mm <= {largest}",
                    {"length": length, "frame": _a(y1) - y0, "largest": _a(y1) - y0 - 2 * m.wall_mm - 2 * c})]


def _highest_moving_z(dev):
    """[(design key, highest z (mm) it reaches over the cycle)] of the top station's moving parts: each pivoted
    arm's profile at both ends of its stroke (a turn of less than 90 deg has its extremes there) and its hub,
    the crank tips with their eyes over the stroke, and the side gears' tips. The bottom station (four tapes)
    is the top one reflected below the nip plane, so its highest point is lower than the top one's lowest."""
    lay, d = dev.layout, dev.design
    out = []
    for key, pivot, length, bar, side, angles in (
            ("wrinkle_inducer.support_arm_length_mm", lay.support_pivot, d.wrinkle_inducer.support_arm_length_mm,
             dev.support_arm, -1, (lay.support_arm_angle_deg(0.0), lay.support_arm_angle_deg(1.0))),
            ("bonding_arm.length_mm", lay.bonding_pivot, d.bonding_arm.length_mm, dev.bonding_arm, +1,
             (lay.bonding_arm_angle_deg(0.0), lay.bonding_arm_angle_deg(1.0))),
            ("compensation_arm.length_mm", lay.compensation_pivot, d.compensation_arm.length_mm,
             dev.compensation_arm, +1, (lay.compensation_angle_deg(False), lay.compensation_angle_deg(True)))):
        z = _a(pivot[1]) + bar.hub_radius_mm
        for ang in angles:
            for _, cz in _bar_corners(pivot, length, bar.thickness_mm, side, ang):
                z = np.maximum(z, cz)
        out.append((key, z))
    eye = dev.link.hub_radius_mm
    steps = [k / LINKAGE_STEPS for k in range(LINKAGE_STEPS + 1)]
    for key, pivot, crank, turn in (
            ("bonding_arm.support_crank_mm", lay.support_pivot, lay.support_crank_mm,
             lambda k: -90.0 + lay.support_rotation_deg(k)),
            ("bonding_arm.bonding_crank_mm", lay.bonding_pivot, lay.bonding_crank_mm,
             lambda k: 90.0 - lay.bonding_rotation_deg(k))):
        z = None
        for k in steps:
            zk = _a(pivot[1]) + _a(crank) * np.sin(np.radians(turn(k))) + eye
            z = zk if z is None else np.maximum(z, zk)
        out.append((key, z))
    out.append(("rollers.gear_module_mm", _a(lay.driven_axis_z_mm) + dev.gear.tip_radius_mm))
    return out


@rule
def marker_mount_clears_the_moving_parts(dev) -> list[Failure]:
    """The marker mount lies on the cheeks' top edges; every moving part under it (arms, crank tips, the
    side gears' tips) stays below its underside by the fit clearance in every pose of the cycle."""
    m, c = dev.marker_mount, dev.design.print_fit.clearance_mm
    under = _a(m.underside_z_mm) - c
    return [Failure(key, z > under, dev.design.value(key),
                    "over the wrinkle cycle this part reaches z = {z} mm, into the marker mount on the cheeks' tops "
                    "(its underside at z = {under} mm with the clearance)",
                    "a part that stays lower (shorter, a smaller stroke or a lower pivot)",
                    {"z": z, "under": under}) for key, z in _highest_moving_z(dev)]


@rule
def marker_mount_pilots_clear_the_cheek_bores(dev) -> list[Failure]:
    """The mount's pilot holes, down from the cheeks' top edges, end a wall above every bore and pocket of
    the cheeks they pass over (within a pilot radius and a wall along y): the bearing seats, the motor pocket,
    the pin bores and the servo pockets."""
    lay, d, m = dev.layout, dev.design, dev.marker_mount
    c, wall = d.print_fit.clearance_mm, dev.eye_wall_mm
    zd = _a(lay.driven_axis_z_mm)
    seat_r = d.frame.bearing_outer_diameter_mm / 2 + c
    half_w = d.roller_motor.body_width_mm / 2 + c
    pin_r = lay.pin_diameter_mm / 2 + c
    boxes = [(-seat_r, seat_r, zd + seat_r), (-half_w, half_w, zd + d.roller_motor.body_height_mm / 2 + c)]
    for station in lay.stations:
        for y, z in (station.support_pivot, station.bonding_pivot):
            boxes.append((_a(y) - pin_r, _a(y) + pin_r, _a(z) + pin_r))
    for mount in lay.servo_mounts.values():
        y0, y1 = _servo_pocket_y(d, mount["pivot"])
        boxes.append((y0, y1, _a(mount["pivot"][1]) + d.servo.body_width_mm / 2 + c))
    bottom = _a(m.underside_z_mm) - m.pilot_depth_mm
    reach = m.pilot_radius_mm + wall
    top = _a(-np.inf)
    for y in m.screw_y_mm:
        for b0, b1, zt in boxes:
            over = (_a(y) + reach > b0) & (_a(y) - reach < b1)
            top = np.maximum(top, np.where(over, zt, -np.inf))
    return [Failure("frame.fastener_diameter_mm", bottom - wall < top, d.frame.fastener_diameter_mm,
                    "the marker mount's {L} mm screws need pilot holes down to z = {bottom} mm in the cheeks' top "
                    "edges, less than a wall ({wall} mm) above a bore or pocket under them (its top at z = {top} mm)",
                    "a smaller frame.fastener_diameter_mm, or the bores and pockets under the mount lower",
                    {"L": m.screw_length_mm, "bottom": bottom, "wall": wall, "top": top})]


def _servo_pocket_y(design, pivot):
    """(y0, y1) of a servo pocket in a cheek: the body plus the clearance (as the frame cuts it)."""
    s, c = design.servo, design.print_fit.clearance_mm
    return _a(pivot[0]) - s.shaft_offset_mm - c, _a(pivot[0]) - s.shaft_offset_mm + s.body_length_mm + c




# -- buildable: what the kit's build would otherwise refuse (issue 20) ----------------------------
# The frame joint's nut traps, the printer's bed and build height, and the motor's no-load feed.
# Each is the same arithmetic as the build step that would fail (vinedesign.sizes.frame_split,
# vinedesign.kit.plates, vinedesign.controller.config), vectorised, so that a design the rules
# accept builds (tests/test_buildable.py samples the schema's ranges to hold them to that).

#: Border (mm) the print plates keep free around the bed's edge (vinedesign.kit.plates.MARGIN_MM reads it):
#: the skirt and the purge line (issue 24).
BED_MARGIN_MM = 8.0


def hex_nut_mm(d):
    """(across flats, thickness) of the hex nut for screws of diameter ``d`` (arrays): ISO 4032 where
    listed, else about 1.8 d across flats and 0.8 d thick (rounded to 0.1 mm)."""
    d = _a(d)
    af, t = np.round(1.8 * d, 1), np.round(0.8 * d, 1)
    for k, (a, h) in HEX_NUTS.items():
        af, t = np.where(d == k, a, af), np.where(d == k, h, t)
    return af, t


def _joint(dev):
    """The frame joint's sizes that do not depend on the cut (vinedesign.sizes.frame_split.frame_joint)."""
    d = dev.design
    c, dia = d.print_fit.clearance_mm, d.frame.fastener_diameter_mm
    af, nut_t = hex_nut_mm(dia)
    wall = _a(dev.eye_wall_mm)
    need = 4 * wall + nut_t + 1.0
    stock = np.asarray(SCREW_LENGTHS_MM, dtype=float)
    idx = np.searchsorted(stock, need, side="left")
    length = np.where(idx < len(stock), stock[np.minimum(idx, len(stock) - 1)], np.nan)
    inset = wall + af / math.sqrt(3.0) + c
    return {"af": af, "nut_t": nut_t, "wall": wall, "need": need, "length": length, "inset": inset,
            "cheek_need": inset + _a(dia) / 2 + c}


def frame_split_y_mm(dev):
    """Where the frame is cut into its two printed pieces (mm along y; NaN where no cut clears every
    feature): the same search as :func:`vinedesign.sizes.frame_split.frame_joint`, vectorised --
    the cut nearest the frame's middle whose joint (head pockets, bores and nut traps) clears every
    bore, pocket and hole, else one that clears those at the screws' heights."""
    d, lay = dev.design, dev.layout
    fr, s = d.frame, d.servo
    c = d.print_fit.clearance_mm
    j = _joint(dev)
    wall = j["wall"]
    both, left = ("left", "right"), ("left",)
    boxes = []
    seat_r = _a(fr.bearing_outer_diameter_mm) / 2 + c + wall
    for z in (lay.idler_axis_z_mm, lay.driven_axis_z_mm):
        boxes.append((-seat_r, seat_r, _a(z) - seat_r, _a(z) + seat_r, both))
    clamp = dev.motor_clamp
    half_h = _a(clamp.pocket_h_mm) / 2 + clamp.wall_mm + wall
    boxes.append((-_a(clamp.flange_span_mm) / 2 - wall, _a(clamp.flange_span_mm) / 2 + wall,
                  _a(lay.driven_axis_z_mm) - half_h, _a(lay.driven_axis_z_mm) + half_h, left))
    pin_r = _a(lay.pin_diameter_mm) / 2 + c + wall
    for station in lay.stations:
        for (y, z), cheeks in ((station.support_pivot, left), (station.bonding_pivot, both)):
            boxes.append((_a(y) - pin_r, _a(y) + pin_r, _a(z) - pin_r, _a(z) + pin_r, cheeks))
    over = (_a(s.tab_span_mm) - s.body_length_mm) / 2
    for mount in lay.servo_mounts.values():
        py, pz = mount["pivot"]
        y0 = _a(py) - s.shaft_offset_mm - c
        y1 = _a(py) - s.shaft_offset_mm + s.body_length_mm + c
        z0, z1 = _a(pz) - s.body_width_mm / 2 - c, _a(pz) + s.body_width_mm / 2 + c
        boxes.append((y0 - over - wall, y1 + over + wall, z0 - wall, z1 + wall, (mount["side"],)))
    mm = dev.marker_mount
    for y in mm.screw_y_mm:
        r = mm.pilot_radius_mm + wall
        boxes.append((_a(y) - r, _a(y) + r, _a(mm.underside_z_mm) - mm.pilot_depth_mm - wall,
                      _a(mm.underside_z_mm), both))
    m = _a(fr.fastener_head_diameter_mm)
    fy0, fy1 = lay.frame_y_mm
    for y in (_a(fy0) + m, _a(fy1) - m):
        boxes.append((y - m / 2 - wall, y + m / 2 + wall, _a(lay.frame_z_mm[0]), _a(lay.plate_top_z_mm) + m / 2, both))
    # the joint's extent along y relative to the cut (FrameJoint.extent_y_mm)
    grip = 2 * wall
    head_h = _a(fr.fastener_diameter_mm)
    lo = -grip - (j["length"] + head_h + 2 * c)
    hi = np.maximum(-grip + j["length"] + 1.0, grip + j["nut_t"] + 2 * c)
    half = np.maximum(m / 2, j["af"] / 2) + c + wall
    zhalf = half - wall
    zs = (_a(lay.plate_top_z_mm) + half, _a(lay.frame_z_mm[1]) - half)
    mid = (_a(fy0) + fy1) / 2

    def in_the_way(b):
        hit = np.zeros(np.shape(mid), dtype=bool)
        for z in zs:  # broadcast: on sweep grids some boxes are arrays and some scalars
            hit = hit | ((z + zhalf > b[2]) & (z - zhalf < b[3]))
        return hit

    candidates = [mid] + [b[0] - hi - 0.01 for b in boxes] + [b[1] - lo + 0.01 for b in boxes]

    def best(mask_of):
        out, dist = np.full(np.shape(mid), np.nan), np.full(np.shape(mid), np.inf)
        for y in candidates:
            ok = (_a(fy0) + wall < y + lo) & (y + hi < _a(fy1) - wall)
            for b in boxes:
                ok = ok & (~mask_of(b) | (y + hi <= b[0]) | (y + lo >= b[1]))
            # nearest the middle; on a tie the smaller y (min over (|y - mid|, y) in frame_joint)
            better = ok & ((np.abs(y - mid) < dist) | ((np.abs(y - mid) == dist) & (y < out)))
            out, dist = np.where(better, y, out), np.where(better, np.abs(y - mid), dist)
        return out

    first = best(lambda b: np.ones(np.shape(mid), dtype=bool))
    second = best(in_the_way)
    return np.where(np.isfinite(first), first, second)


@rule
def frame_joint_fits_the_cheeks(dev) -> list[Failure]:
    """The frame's two pieces are joined by screws along y in the cheeks, each with a nut trap a wall
    from the cheek's inner face: the cheek must hold the nut's corner, a wall and half the screw."""
    d, lay, j = dev.design, dev.layout, _joint(dev)
    cheek = _a(lay.cheek_thickness_mm)
    dia = d.frame.fastener_diameter_mm
    return [
        Failure("frame.wall_mm", cheek < j["cheek_need"], d.frame.wall_mm,
                "the frame's cheeks are {cheek} mm thick (the largest of frame.wall_mm, frame.bearing_width_mm + "
                "print_fit.min_wall_mm and the servo's depth below its tabs with its spline): too thin for the frame "
                "joint's M{d} nut trap and a wall, which need {need} mm",
                "frame.wall_mm >= {need} (or a smaller frame.fastener_diameter_mm)",
                {"cheek": cheek, "d": dia, "need": j["cheek_need"]}),
        Failure("frame.fastener_diameter_mm", ~np.isfinite(j["length"]), dia,
                "the frame joint needs a screw of {need} mm (two grips, the nut and 1 mm), longer than the stock "
                "lengths up to 30 mm", "a smaller frame.fastener_diameter_mm or print_fit.min_wall_mm",
                {"need": j["need"]}),
        Failure("wrinkle_inducer.pivot_y_mm", ~np.isfinite(frame_split_y_mm(dev)),
                d.wrinkle_inducer.pivot_y_mm,
                "no cut across the frame for its two printed pieces clears every bore, pocket and hole",
                "the servos and pivots further apart along y", {}),
    ]


def printed_sizes_mm(dev) -> dict:
    """{part: (footprint side, other footprint side, height)} in its print pose (mm) of the printed parts
    that set what bed a design needs: the frame's two pieces on their base plate, the rollers on
    their end, the sleeve mould's cup and lid, the side gears and the marker mount on their faces.
    (The smaller parts -- arms, cranks, links, clamps, guides, the fit coupon -- the property test
    builds and checks against the same bed.)"""
    lay, d = dev.layout, dev.design
    split = frame_split_y_mm(dev)
    fy0, fy1 = lay.frame_y_mm
    wide = _a(lay.right_cheek_outer_x_mm) - lay.left_cheek_outer_x_mm
    tall = _a(lay.frame_z_mm[1]) - lay.frame_z_mm[0]
    r, mo, g, mm = dev.roller, dev.mould, dev.gear, dev.marker_mount
    roller_d = np.maximum(r.shoulder_diameter_mm, r.core_diameter_mm)
    cup_d = 2 * (_a(mo.well_outer_radius_mm) + mo.wall_mm)
    return {
        "frame_front": (wide, _a(fy1) - split, tall),
        "frame_rear": (wide, split - _a(fy0), tall),
        "roller_driven": (roller_d, roller_d, _a(r.seat_length_mm) + 2 * r.shoulder_width_mm + r.hub_length_mm),
        "sleeve_mould_cup": (cup_d, cup_d, _a(mo.well_depth_mm) + mo.wall_mm),
        "side_gear": (2 * _a(g.tip_radius_mm), 2 * _a(g.tip_radius_mm), d.rollers.gear_face_width_mm),
        "marker_mount": (_a(mm.plate_x_mm[1]) - mm.plate_x_mm[0], _a(mm.plate_y_mm[1]) - mm.plate_y_mm[0],
                         mm.plate_thickness_mm),
    }


@rule
def printed_parts_fit_the_printer(dev) -> list[Failure]:
    """Every printed part, in its print pose, fits the bed less the plates' border (turned a quarter turn
    if that fits) and the build height: what ``build`` lays out on its plates (vinedesign.kit.plates)."""
    p = dev.design.printer
    bx, by = _a(p.bed_x_mm) - 2 * BED_MARGIN_MM, _a(p.bed_y_mm) - 2 * BED_MARGIN_MM
    out = []
    for name, (a, b, h) in printed_sizes_mm(dev).items():
        big, small = np.maximum(a, b), np.minimum(a, b)
        flat = ~(((a <= bx) & (b <= by)) | ((b <= bx) & (a <= by)))
        # the bed side too short: the longer one if the part's long side exceeds it, else the shorter one
        key_x = np.where(big > np.maximum(bx, by), bx >= by, bx < by)
        args = {"a": big, "b": small, "h": h, "bx": p.bed_x_mm, "by": p.bed_y_mm, "m": BED_MARGIN_MM,
                "ux": big + 2 * BED_MARGIN_MM, "uy": small + 2 * BED_MARGIN_MM, "H": p.build_height_mm}
        rule_text = (f"part '{name}' is {{a}} x {{b}} x {{h}} mm in its print pose; the plates keep a {{m}} mm "
                     "border, so it does not fit the bed of printer.bed_x_mm x printer.bed_y_mm = {bx} x {by} mm")
        valid = "a bed of at least {ux} x {uy} mm (--printer NAME), or a smaller part"
        out.append(Failure("printer.bed_x_mm", flat & key_x, p.bed_x_mm, rule_text, valid, args))
        out.append(Failure("printer.bed_y_mm", flat & ~key_x, p.bed_y_mm, rule_text, valid, args))
        out.append(Failure("printer.build_height_mm", _a(h) > p.build_height_mm, p.build_height_mm,
                           f"part '{name}' stands {{h}} mm tall in its print pose, more than the printer's build "
                           "height ({H} mm)", "printer.build_height_mm >= {h} (--printer NAME), or a smaller part",
                           args))
    return out


@rule
def growth_speed_below_no_load_feed(dev) -> list[Failure]:
    """The roller motor must feed the tube faster at no load than the growth speed asked of it (the
    controller's feedforward is the speed's share of the no-load feed, vinedesign.controller.config)."""
    op, m = dev.design.operation, dev.design.roller_motor
    feed = _a(m.no_load_speed_rpm) / 60.0 * 2.0 * math.pi * _a(dev.drive.rolling_radius_mm)
    return [Failure("operation.growth_speed_mm_per_s", _a(op.growth_speed_mm_per_s) >= feed,
                    op.growth_speed_mm_per_s,
                    "faster than the roller motor's no-load feed {feed} mm/s (roller_motor.no_load_speed_rpm = {rpm} "
                    "at the rolling radius {r} mm)", "growth_speed_mm_per_s < {feed}",
                    {"feed": feed, "rpm": m.no_load_speed_rpm, "r": dev.drive.rolling_radius_mm})]


@rule
def support_crank_pin_clears_the_horn_adapter(dev) -> list[Failure]:
    """The support crank sits on the support-arm pin beside the inducer servo's horn adapter; its crank
    pin (at the crank's tip, standing out of the plate towards the adapter) must pass outside the
    adapter's radius with the fit clearance. (Found by the sampled-design property test: a 5.4 mm crank
    on the reference design overlaps the adapter by 0.025 mm^3 in every state.)"""
    link, c = dev.link, dev.design.print_fit.clearance_mm
    need = _a(dev.horn_adapter.radius_mm) + link.pin_radius_mm + c
    return [Failure("bonding_arm.support_crank_mm", _a(link.support_crank_mm) < need, link.support_crank_mm,
                    "the support crank's pin (radius {pin} mm, at the crank's tip) would run into the inducer "
                    "servo's horn adapter (radius {r} mm) on the same pin",
                    "support_crank_mm >= {need}", {"pin": link.pin_radius_mm, "r": dev.horn_adapter.radius_mm,
                                                   "need": need})]


__all__ = ["BED_MARGIN_MM", "Failure", "RULES", "check_rules", "frame_split_y_mm", "hex_nut_mm", "printed_sizes_mm",
           "rule_failures", "undercut_min_teeth"]
