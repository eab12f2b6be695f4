"""Assembly instructions, generated from the assembly: ordered steps, pictures, fasteners, wiring.

:data:`STEPS` orders the device's instances into steps; each instance is added in exactly one
step (tested against the assembly, so a new part without a step fails the tests) and comes
*from* a direction: its picture shows it moved ``EXPLODE_MM`` that way from its place (exploded
along its insertion direction; twice as far for a part that goes on after another from the same
side), with an arrow home, and the parts of earlier steps in grey (the frame as a
backdrop: the inner sides of its walls, drawn under everything).
The fasteners a step uses are the BOM lines of its joints. The last section is the wiring
table from the pin map the controller's configuration gets for the design
(``vinedesign.controller.config.default_pin_map``: six servos with ``tape.layers = "both"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinedesign.kit import device
from vinedesign.kit.render import hex_to_rgb, render
from vinedesign.model.angle import inducer_pulse_us, rotation_range_deg, tip_lift_at_rotation_mm

EXPLODE_MM = 40.0
X, Y, Z = np.eye(3)


@dataclass(frozen=True)
class Step:
    title: str
    text: str
    parts: dict  # instance name -> direction it comes from (world unit vector)
    joints: tuple[str, ...] = ()  # BOM fastener joints used
    extra: tuple[str, ...] = ()  # BOM items (by category) not in the assembly (bearings ...)


def _side(name: str) -> float:
    return -1.0 if "left" in name else 1.0


def steps(asm) -> list[Step]:
    """The steps for this assembly (instance names are the assembly's)."""
    names = [i.name for i in asm.instances]
    screws = [n for n in names if n.startswith("frame_screw_")]
    nuts = [n for n in names if n.startswith("frame_nut_")]
    j = device.frame_joint(asm.design)
    cheek_of = {f"frame_nut_{k}": s[2] for k, s in enumerate(j.screws, start=1)}
    out = [
        Step("Join the frame", "Put a hex nut in each of the four nut traps of `frame_front` (they open to the "
             "cheeks' outer faces). Butt `frame_rear` against it and drive the four screws from the head "
             "pockets of `frame_rear` into the nuts.",
             {"frame_rear": 0 * Y, "frame_front": Y, **{n: -Y for n in screws},
              **{n: (-X if cheek_of[n] == "left" else X) for n in nuts}}, ("frame",)),
        Step("Roller motor", "Slide the two nuts for the motor clamp into the slots beside the motor pocket of the "
             "left cheek, from inside the pocket. Push the gear motor through the pocket from outside until its "
             "gearbox face is flush with the cheek's inner face, cap it with `motor_clamp` and screw the clamp home.",
             {"roller_motor": -X, "motor_clamp": -2 * X}, ("motor clamp",)),
        Step("Rollers, sleeves, gears and shafts", "Press a bearing (table below) into each of the three seats (two "
             "in the right cheek, one in the left). Stretch a cast sleeve onto each roller, slide a side gear onto each hexagon "
             "hub (the lower one turned half a tooth), lower the rollers between the cheeks, the driven roller's "
             "D-bore onto the motor shaft, and push the shafts in from the right cheek.",
             {"rubber_sleeve_upper": Z, "rubber_sleeve_lower": Z, "roller_driven": Z, "roller_idler": Z,
              "side_gear_upper": X, "side_gear_lower": X, "shaft_idler": X, "shaft_driven": X}, (), ("bearing",)),
        Step("Servos and horn adapters", "Press a horn adapter onto each servo's spline, then put each servo into its "
             "cheek pocket from outside, adapter first, and screw its tabs to the cheek with the servo's own screws.",
             {n: _side(n) * X for n in names if n.startswith("servo_")}, ("servo tabs",)),
        Step("Wrinkle inducer", "Hold the support arms, the support crank, the bonding arms and the bonding crank in "
             "place between the cheeks and push the support pin and the bonding pin through them from the left "
             "cheek (the support pin ends in the inducer servo's adapter). Fit the coupler link over the two crank "
             "pins. Fix each arm and crank on its pin (a drop of glue or a set screw: the hubs are round).",
             {"support_arm_left": Z, "support_arm_right": Z, "support_crank": Z, "bonding_arm_left": -Z,
              "bonding_arm_right": -Z, "bonding_crank": -Z, "support_pin": -X, "bonding_pin": -X,
              "coupler_link": X}),
        Step("Compensation arms", "Put each compensation arm on its pin and push the pin into its servo's horn "
             "adapter from inside the frame.",
             {"compensation_arm_left": Z, "compensation_arm_right": Z, "compensation_pin_left": X,
              "compensation_pin_right": -X}),
        Step("Tape guides", "Screw a tape guide to the base plate on each tape's line, nuts under the plate; thread "
             "each tape through its guide's eye, adhesive side up.", {"tape_guide_left": Z, "tape_guide_right": Z},
             ("tape guide",)),
    ]
    mm = asm.device.marker_mount
    out.append(Step("Tracking marker", f"Print the marker sheet (`vinedesign track --sheet markers.pdf`) at 100 % "
                    "(no fit-to-page) and check its scale bar with a ruler. Cut out the tip marker (ArUco "
                    f"{mm.marker_id}, {mm.marker_size_mm:g} mm with its white border) and glue it flat into the pocket "
                    "of `marker_mount`, its +x toward the nip (the rollers' end). Lay the mount on the cheeks' top "
                    "edges, flush with the frame's roller end, and screw it down with the four screws. The tracker "
                    f"reads the marker {mm.marker_height_mm:.2f} mm above the table and {mm.marker_offset_mm:.2f} mm "
                    "from the nip line along the growth direction (`vinedesign predict`).",
                    {"marker_mount": Z}, ("marker mount",), ("tracking",)))
    if asm.layout.four_tapes:  # the bottom station (tape.layers = "both"): the top one reflected, upstream
        out += [
            Step("Lower wrinkle inducer", "The bottom station is the top one upside down, upstream of it. Hold the "
                 "lower support arms (above the tube's path, their flat faces down), the lower support crank, the "
                 "lower bonding arms and the lower bonding crank between the cheeks and push the lower support pin "
                 "and the lower bonding pin through them from the left cheek (the support pin ends in the lower "
                 "inducer servo's adapter). Fit the lower coupler link over the two crank pins and fix each arm and "
                 "crank on its pin.",
                 {"support_arm_lower_left": -Z, "support_arm_lower_right": -Z, "support_crank_lower": -Z,
                  "bonding_arm_lower_left": Z, "bonding_arm_lower_right": Z, "bonding_crank_lower": Z,
                  "support_pin_lower": -X, "bonding_pin_lower": -X, "coupler_link_lower": X}),
            Step("Lower compensation arms", "Put each lower compensation arm (under the tube's path, pad up) on its "
                 "pin and push the pin into its servo's horn adapter from inside the frame.",
                 {"compensation_arm_lower_left": -Z, "compensation_arm_lower_right": -Z,
                  "compensation_pin_lower_left": X, "compensation_pin_lower_right": -X}),
            Step("Lower tape guides", "Screw a tape guide under the beam across the cheeks' tops on each tape's "
                 "line, nuts on top of the beam; thread each lower tape through its guide's eye, adhesive side down.",
                 {"tape_guide_lower_left": -Z, "tape_guide_lower_right": -Z}, ("lower tape guide",)),
        ]
    return out


#: colour of the bought parts a step adds (the assembly's grey is kept for the parts already in)
NEW_BOUGHT_RGB = (70, 90, 150)


def _colour(inst) -> tuple[int, int, int]:
    rgb = hex_to_rgb(device.colour_of(inst.name, inst.part))
    return NEW_BOUGHT_RGB if rgb == hex_to_rgb(device.colour_of("", None)) else rgb


def step_pictures(asm, step_list: list[Step]) -> list[bytes]:
    st = device.state("standby")
    posed = {i.name: i.posed(st).arrays() for i in asm.instances}
    by = {i.name: i for i in asm.instances}
    allv = np.vstack([v for v, _ in posed.values()])
    lo, hi = allv.min(0) - EXPLODE_MM * 0.6, allv.max(0) + EXPLODE_MM * 0.6
    done: list[str] = []
    out = []
    for k, s in enumerate(step_list, start=1):
        layers, arrows = [], []
        frames = [n for n in done if n.startswith("frame_") and by[n].part is not None]
        for n in frames:  # the frame as a backdrop: its far walls' inner sides, under everything
            layers.append((*posed[n], (205, 205, 205), -1))
        for n in done:
            if n not in frames:
                layers.append((*posed[n], (150, 150, 150), 255))
        for n, d in s.parts.items():
            v, t = posed[n]
            off = np.asarray(d, float) * EXPLODE_MM
            layers.append((v + off, t, _colour(by[n]), 255))
            c = (v.min(0) + v.max(0)) / 2
            if np.any(off):
                arrows.append((c + off * 0.8, c + off * 0.25))
        out.append(render(layers, title=f"Step {k}: {s.title}", arrows=arrows, bounds=(lo, hi), floor=len(frames)))
        done += list(s.parts)
    return out


#: What each output of the controller's pin map goes to.
WIRED_TO = {
    "servo_inducer": "inducer servo signal (support arms + bonding arm)",
    "servo_compensation_left": "left compensation servo signal",
    "servo_compensation_right": "right compensation servo signal",
    "servo_inducer_bottom": "lower inducer servo signal (lower support arms + lower bonding arm)",
    "servo_compensation_lower_left": "lower left compensation servo signal",
    "servo_compensation_lower_right": "lower right compensation servo signal",
    "motor_pwm": "motor driver PWM / enable input (DRV8838 EN)",
    "motor_dir": "motor driver direction input (DRV8838 PH; 1 = grow)",
    "encoder_a": "motor encoder channel A (3.3 V)",
    "encoder_b": "motor encoder channel B (3.3 V)",
}


def wiring_rows(layers: str = "top") -> list[tuple[str, str, str, str]]:
    """(signal, Pico GPIO, Pico pin, goes to) from the pin map ``vinedesign config`` writes for a
    design with this ``tape.layers`` (:func:`vinedesign.controller.config.default_pin_map`): with
    ``"both"`` the bottom set's three servos too."""
    rows = []
    for name, gp in device.default_pin_map(layers).items():
        rows.append((name, f"GP{gp}", str(PICO_PIN[gp]), WIRED_TO.get(name, name)))
    rows.append(("GND", "-", "3, 8, 13, 18, 23, 28, 33, 38", "common ground of servos, driver, encoder and supply"))
    rows.append(("3V3", "-", "36", "encoder supply"))
    return rows


#: Raspberry Pi Pico: GPIO number -> physical pin (Pico datasheet pinout).
PICO_PIN = {0: 1, 1: 2, 2: 4, 3: 5, 4: 6, 5: 7, 6: 9, 7: 10, 8: 11, 9: 12, 10: 14, 11: 15, 12: 16, 13: 17, 14: 19,
            15: 20, 16: 21, 17: 22, 18: 24, 19: 25, 20: 26, 21: 27, 22: 29, 26: 31, 27: 32, 28: 34}


def instructions_md(asm, step_list: list[Step], bought: list, picture_names: list[str], fit_text: str) -> str:
    d = asm.design
    lines = [f"# Assembly instructions: {d.source} (design {d.hash})", "",
             "Print the parts on the plates (`plate_*.3mf`); buy the parts in `bom.md`.", "",
             "## 0. Fit test first", "", fit_text, ""]
    for k, (s, pic) in enumerate(zip(step_list, picture_names), start=1):
        lines += [f"## {k}. {s.title}", "", f"![step {k}]({pic})", "", s.text, "",
                  "Parts added: " + ", ".join(f"`{n}`" for n in s.parts) + "."]
        used = [b for b in bought if b.key.get("joint") in s.joints] + [b for b in bought if b.category in s.extra]
        if used:
            lines += ["", "| bought part | qty | where |", "| --- | ---: | --- |"]
            lines += [f"| {b.item} | {b.quantity} | {b.spec} |" for b in used]
        lines.append("")
    lines += [f"## {len(step_list) + 1}. Wiring", "",
              "From the controller's pin map (`vinedesign config --pin NAME=GPIO` changes it; `controller/README.md`). "
              "Power the servos and the motor driver from the 5-6 V supply, never from the Pico, and join the grounds.",
              "", "| signal | GPIO | Pico pin | goes to |", "| --- | --- | ---: | --- |"]
    lines += [f"| `{a}` | {b} | {c} | {e} |" for a, b, c, e in wiring_rows(d.tape.layers)]
    lines += servo_trim_lines(d, len(step_list) + 2)
    return "\n".join(lines) + "\n"


def servo_trim_lines(design, number: int) -> list[str]:
    """A variable-angle design (issue 22): how to trim the inducer servo over its rotation range,
    with the tip lift the model expects at each end (vinedesign.model.angle); nothing for a fixed angle."""
    lo, hi = rotation_range_deg(design)
    if not hi > lo:
        return []
    rows = [(r, float(inducer_pulse_us(design, r)), float(tip_lift_at_rotation_mm(design, r))) for r in (lo, hi)]
    out = ["", f"## {number}. Trimming the inducer servo over its range", "",
           f"This design commands any support-arm rotation from {lo:g} to {hi:g} deg per wrinkle. With the tube out, "
           "drive a wrinkle at each end of the range (`vinedesign drive`, scripted line `wrinkle left ROTATION_DEG`) "
           "and measure the height of the support-arm tip's top face above the nip plane while the fold is lifted:",
           "", "| rotation | inducer pulse | expected tip lift |", "| ---: | ---: | ---: |"]
    out += [f"| {r:g} deg | {us:.1f} us | {lift:.2f} mm |" for r, us, lift in rows]
    slope = (rows[1][2] - rows[0][2]) / (hi - lo)
    out += ["", f"If both ends are high (or low) by the same height, the horn sits off by a constant angle: "
            f"put `servo_trim_us.inducer` in the calibration file ({abs(inducer_pulse_us(design, hi) - inducer_pulse_us(design, hi - 1.0)):.1f} us per "
            f"degree, about {slope:.2f} mm of lift per degree here; a lift too high needs a trim of the opposite sign to "
            "the pulse per degree) and export the configuration again. If the two ends are off by different "
            "heights, the servo's travel is not the datasheet's: set `servo.pulse_min_us`/`pulse_max_us` from it, "
            "since a trim moves the whole range by one angle."]
    return out
