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

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.kit import device
from vinedesign.exchange.render import font, hex_to_rgb, render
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
    explode: float = 1.0  # times EXPLODE_MM: a dense step is drawn further apart (issue 24)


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
             "pins. Fix each arm and crank on its pin with a drop of the BOM's epoxy (the hubs are round and have no set "
             "screw); let it set before the arms are moved.",
             {"support_arm_left": Z, "support_arm_right": Z, "support_crank": Z, "bonding_arm_left": -Z,
              "bonding_arm_right": -Z, "bonding_crank": -Z, "support_pin": -X, "bonding_pin": -X,
              "coupler_link": X}, explode=2.0),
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
    out.append(Step("Mount on a base", "Screw the frame's base plate to a flat base (12-18 mm plywood or an "
                    "aluminium plate, at least 100 mm longer than the frame on the nip side so the growing tube "
                    "lies on it) through the four mounting holes (ringed), nuts under the base. Nothing moves in "
                    "this step: the picture shows the whole device.", {}, ("mount",)))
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


def _short(name: str) -> str:
    return name.replace("_", " ")


def step_callouts(asm, step_list: list[Step], bought: list = ()) -> list[list[tuple[str, np.ndarray, str]]]:
    """Per step, its picture's callouts as (text, world point, kind): each part added (kind "part",
    at its exploded place) and each bought fastener of the step's joints ("fastener", one callout
    per BOM line at its first hole, every hole of the line ringed: :func:`step_marks`)."""
    st = device.state("standby")
    out = []
    for s in step_list:
        calls = []
        for n, d in s.parts.items():
            lo, hi = asm.instance(n).posed(st).bounds
            calls.append((_short(n), (lo + hi) / 2 + np.asarray(d, float) * EXPLODE_MM * s.explode, "part"))
        for b in bought:
            if b.key.get("joint") in s.joints and b.holes:
                calls.append((f"{b.quantity} x {b.item.split(' (')[0]}", np.asarray(b.holes[0].point, float),
                              "fastener"))
        out.append(calls)
    return out


def step_marks(step: Step, bought: list = ()) -> list[np.ndarray]:
    """Where the step's bought fasteners go: every hole of its joints' BOM lines (world mm)."""
    return [np.asarray(h.point, float) for b in bought if b.key.get("joint") in step.joints for h in b.holes]


def step_pictures(asm, step_list: list[Step], bought: list = ()) -> list[bytes]:
    """One picture per step: the parts it adds exploded along their way in, with arrows home and a
    labelled callout each, its fasteners' holes ringed and labelled, earlier parts grey."""
    st = device.state("standby")
    callouts = step_callouts(asm, step_list, bought)
    posed = {i.name: i.posed(st).arrays() for i in asm.instances}
    by = {i.name: i for i in asm.instances}
    allv = np.vstack([v for v, _ in posed.values()])
    lo0, hi0 = allv.min(0), allv.max(0)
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
            off = np.asarray(d, float) * EXPLODE_MM * s.explode
            layers.append((v + off, t, _colour(by[n]), 255))
            c = (v.min(0) + v.max(0)) / 2
            if np.any(off):
                arrows.append((c + off * 0.8, c + off * 0.25))
        lo, hi = lo0 - EXPLODE_MM * 0.6 * s.explode, hi0 + EXPLODE_MM * 0.6 * s.explode
        labels = [(p, text) for text, p, _ in callouts[k - 1]]
        out.append(render(layers, title=f"Step {k}: {s.title}", arrows=arrows, bounds=(lo, hi), floor=len(frames),
                          labels=labels, marks=step_marks(s, bought)))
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


#: The casting silicone the instructions name, with its maker's data-sheet figures (Smooth-On,
#: Dragon Skin Series technical bulletin: mix 1A:1B by volume or weight, at 23 C).
SILICONE = {"name": "Smooth-On Dragon Skin 20", "shore": "20A", "pot_life_min": 25, "cure_h": 4}


def casting_text(design) -> list[str]:
    """The page for casting the two rubber sleeves in the printed mould."""
    sl = device.sleeve_dims(design)
    vol = math.pi / 4 * (sl.outer_diameter_mm ** 2 - sl.inner_diameter_mm ** 2) * sl.length_mm / 1000
    si = SILICONE
    return ["## Casting the rubber sleeves", "",
            f"Each roller carries a rubber sleeve, {sl.inner_diameter_mm:g} mm bore, {sl.outer_diameter_mm:g} mm "
            f"outside, {sl.length_mm:g} mm long ({vol:.0f} cm^3 of rubber each), cast in the printed mould "
            "(`sleeve_mould_cup` and `sleeve_mould_lid`). The kit names "
            f"{si['name']} (Shore {si['shore']}; its data sheet: mix 1A:1B by volume or weight, pot life "
            f"{si['pot_life_min']} min, cure {si['cure_h']} h at 23 C); any two-part platinum silicone of Shore "
            "20-40 A does (Ecoflex is softer than the nip needs). Follow your rubber's own data sheet where it differs.",
            "",
            "1. **Prepare**: brush or spray a mould release (or a thin film of petroleum jelly) on the cup's inside "
            "and the lid's core; stand the cup on a level surface.",
            f"2. **Mix**: weigh part A and part B 1:1 into a clean cup, {1.3 * vol:.0f} cm^3 in all per sleeve (30 % "
            "more than the sleeve, for the sprue and the cup's walls); stir for 3 minutes, scraping the sides and "
            "bottom. Degas in a vacuum chamber if you have one.",
            f"3. **Pour**: within the pot life ({si['pot_life_min']} min), pour in a thin stream into the lowest "
            "corner of the cup, let it rise, then press the lid home so that the core centres the bore; the "
            "excess leaves through the lid's vent.",
            f"4. **Cure**: leave it undisturbed for the full cure time ({si['cure_h']} h at room temperature; "
            "longer when it is cold).",
            "5. **Release**: pull the lid off with its core, then push the sleeve out of the cup; trim the sprue and "
            "the flash with a sharp knife. Cast the second sleeve the same way.", ""]


def threading_text(design) -> list[str]:
    """The page for threading the lay-flat tube and the tapes through the device."""
    t, tube = design.tape, design.tube
    tapes = 4 if design.tape.layers == "both" else 2
    return ["## Threading the tube and the tapes", "",
            f"1. Cut a length of the {tube.material} lay-flat tube ({tube.flat_width_mm:g} mm flat) and roll it "
            "flat on a spool; tape or heat-seal its far end shut.",
            "2. The rollers press their sleeves together (the nip's preload), so the tube cannot be pushed "
            "through by hand: run the motor slowly forward (the controller's grow command) and feed the sealed "
            "end of the flat tube into the nip from the arms' end, centred between the cheeks, until 50 mm "
            "comes out on the nip side.",
            f"3. Thread each of the {tapes} tapes ({t.width_mm:g} mm wide) through its tape guide's eye "
            + ("(the top tapes adhesive side up, under the tube; the lower tapes adhesive side down, over it)"
               if tapes == 4 else "(adhesive side up, under the tube's edges)")
            + ", along the tube's edge, into the nip beside the tube; press the first 30 mm onto the tube by hand.",
            "4. Check that the support arms and the bonding arms clear the tube in standby (`vinedesign check`).", ""]


def air_text(design) -> list[str]:
    """The page for the air supply and the power."""
    tube = design.tube
    return ["## Air supply and power", "",
            f"The tube is inflated from its base end at {tube.pressure_kpa:g} kPa above ambient "
            f"({tube.pressure_kpa * 10:g} mbar), the design's `tube.pressure_kpa`: the seal and torque checks "
            "(`vinedesign check`) use it. The paper names an air pump at the tube's base but no pressure; "
            "low-pressure vine robots run at 1-5 kPa.",
            "",
            "- **Pump**: a small diaphragm air pump (12 V, 2-5 L/min) or an aquarium pump; add a bleed valve "
            "(a T with a needle valve to the room) to set the pressure, and a low-pressure gauge (0-10 kPa) or a "
            "water manometer (1 kPa = 102 mm of water).",
            "- **Connection**: push a 6-10 mm hose barb into the open end of the tube and clamp the tube around it "
            "with a hose clamp or several wraps of tape; the hose goes to the pump through the bleed T.",
            "- **Power**: one 5-6 V supply for the servos and the motor driver's motor input (BOM), the Pico from "
            "USB; join every ground (the wiring diagram below).", ""]


def wiring_picture(layers: str = "top") -> bytes:
    """A wiring diagram: the Pico, the motor driver, the gear motor and its encoder, the servos and
    the supply, each wire labelled with its signal and pins (from :func:`wiring_rows`)."""
    import io

    from PIL import Image, ImageDraw

    rows = wiring_rows(layers)
    by = {r[0]: r for r in rows}
    servos = [r for r in rows if r[0].startswith("servo_")]
    H = 300 + 40 * len(servos) + 120
    img = Image.new("RGB", (1000, H), (255, 255, 255))
    d = ImageDraw.Draw(img)
    f, big = font(13), font(16)
    boxes = {"Pico": (40, 60, 250, H - 20), "motor driver (DRV8838)": (420, 60, 640, 170),
             "gear motor + encoder": (760, 60, 960, 240), "5-6 V supply": (420, H - 110, 640, H - 20)}
    for name, (x0, y0, x1, y1) in boxes.items():
        d.rectangle([x0, y0, x1, y1], outline=(0, 0, 0), width=2)
        d.text((x0 + 8, y0 + 6), name, fill=(0, 0, 0), font=big)
    d.text((10, 10), "Wiring: signals from the controller's pin map (GPIO / Pico pin); join every ground",
           fill=(0, 0, 0), font=big)

    def wire(name, y, x_to, colour, end):
        r = by[name]
        d.line([(250, y), (x_to, y)], fill=colour, width=2)
        d.text((256, y - 17), f"{name}: {r[1]} / pin {r[2]}", fill=colour, font=f)
        d.text((x_to + 4, y - 8), end, fill=colour, font=f)

    red, green, blue, orange = (200, 30, 30), (30, 120, 30), (40, 70, 160), (220, 120, 0)
    wire("motor_pwm", 95, 420, red, "EN")
    wire("motor_dir", 125, 420, red, "PH")
    wire("encoder_a", 200, 760, green, "A")
    wire("encoder_b", 228, 760, green, "B")
    for y, text in ((95, "OUT1 -> motor +"), (125, "OUT2 -> motor -")):
        d.line([(640, y), (760, y)], fill=(0, 0, 0), width=3)
        d.text((646, y - 17), text, fill=(0, 0, 0), font=f)
    d.text((452, 140), "VCC: 3V3 (pin 36), SLP: VCC", fill=(0, 0, 0), font=f)
    d.text((452, 154), "VIN: supply +, GND: common", fill=(0, 0, 0), font=f)
    d.text((770, 160), "encoder VCC: 3V3, GND", fill=green, font=f)
    d.line([(530, H - 110), (530, 170)], fill=orange, width=3)
    for k, r in enumerate(servos):
        sy = 290 + 40 * k
        d.line([(250, sy), (760, sy)], fill=blue, width=2)
        d.rectangle([760, sy - 14, 995, sy + 14], outline=blue, width=2)
        d.text((766, sy - 8), r[0], fill=blue, font=f)
        d.text((256, sy - 17), f"signal: {r[1]} / pin {r[2]}", fill=blue, font=f)
    d.text((650, H - 90), "+ to every servo's red wire", fill=orange, font=f)
    d.text((650, H - 72), "and the driver's VIN; - to GND", fill=orange, font=f)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def instructions_md(asm, step_list: list[Step], bought: list, picture_names: list[str], fit_text: str,
                    wiring_name: str | None = None) -> str:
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
    lines += casting_text(d) + threading_text(d) + air_text(d)
    lines += [f"## {len(step_list) + 1}. Wiring", ""]
    if wiring_name:
        lines += [f"![wiring diagram]({wiring_name})", "",
                  "The gear motor's two leads go to the driver's OUT1 and OUT2 (swap them if `grow` turns the "
                  "rollers backwards); the driver's logic side (VCC) takes the Pico's 3.3 V, its SLP pin is tied "
                  "to VCC so that it is awake, its motor side (VIN) the supply's 5-6 V; EN takes the PWM, PH the "
                  "direction. The encoder runs on 3.3 V; its A and B go to the pins below.", ""]
    lines += [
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
