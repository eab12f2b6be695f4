"""Export and validation of ``controller.json`` and ``program.json``.

``controller.json`` is everything the firmware needs and nothing it must compute from the
design, all read from the design's derived device (:func:`vinedesign.device.derive`): the pin
map, PWM frequencies, each servo's pulse width in every state of the wrinkle cycle for a left and
a right wrinkle (from the device's servo angles), the cycle's timings and advance
(:mod:`vinedesign.model.cycle`), roller millimetres per encoder count (the device's roller
drive), the turn model and the minimum wrinkle spacing, the growth speed and the limits.
``program.json`` is a plan's board program. Both carry a schema version (JSON Schemas in
``controller/``), units in their key names and provenance: the design hash that is also in the
parts manifest and the id of the turn model; :func:`check_plan` refuses a plan (and
:func:`build_config` a calibration) made for another design or turn model.

Servo model (vinedesign's; the paper gives no pulse widths): a servo's pulse is linear in its
angle, ``pulse_us = (pulse_min_us + pulse_max_us) / 2 + angle_deg / travel_deg *
(pulse_max_us - pulse_min_us)``, with angle 0 at the middle of its travel.

* The inducer servo sits on the support-arm pivot with its middle at the arms parallel to the
  nip plane: standby is ``wrinkle_inducer.rest_angle_deg``, induced is rest plus
  ``wrinkle_inducer.rotation_deg``. The bonding arm turns with it, opposite in sense, through
  the crank-and-coupler linkage (vinedesign.model.linkage; paper: "synchronized but move in
  opposite directions and can be driven by one servo").
* Each compensation arm has its standby at the middle of its travel and presses at
  ``compensation_arm.rotation_deg``; the right arm is mounted mirrored, so its pressed angle is
  negative. For a wrinkle on one side, the arm of the *other* side presses during
  ``compensate`` (paper, section III-B step 1) and is back in standby before the fold lifts.

Tapes (``tapes``): each tape the design has (``tape.layers``) with its inducer set, the set's
inducer servo, the compensation arm over it and the compensation servo that presses during its
wrinkle (:data:`TAPE_SERVOS`); the firmware drives those two through the tape's tables and holds
every other servo safe. With ``tape.layers = "both"`` the bottom set's three servos
(:data:`BOTTOM_SERVOS`, pins :data:`BOTTOM_PINS`) mirror the top set's pulses (:data:`MIRROR`;
``left`` -> ``lower_left``, ``right`` -> ``lower_right``), each with its own trim. A program's
wrinkle step names a tape of the configuration (``side`` for the top tapes, ``tape`` for the
others); :func:`build_program` refuses any other.

Every pulse width is rounded to 0.1 us, far below a hobby servo's dead band, so the device's
nanosecond duty is exactly ``round(pulse_us * 1000)`` in single precision too.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

from vinedesign import __version__
from vinedesign.device import Device, derive
from vinedesign.document_hash import edited, seal
from vinedesign.errors import InputError, Problem, VineDesignError
from vinedesign.model.angle import pulse_per_deg_us, rotation_range_deg
from vinedesign.model.binding import PLAN_KEYS, TURN_MODEL_KEYS, changed_keys
from vinedesign.model.calibration import load_calibration as load_turn_calibration
from vinedesign.contract import board_config, proto
from vinedesign.model.cycle import CYCLE_STATES
from vinedesign.model.turns import SIDES, TurnModel, differences
from vinedesign.inputs import read_json
from vinedesign.output import write_file_atomic

# The documents' names and versions and the servo sets are the firmware's (vinedesign.contract).
CONFIG_SCHEMA = board_config.CONFIG_SCHEMA
PROGRAM_SCHEMA = board_config.PROGRAM_SCHEMA
CONFIG_SCHEMA_VERSION = board_config.CONFIG_SCHEMA_VERSION
PROGRAM_SCHEMA_VERSION = board_config.PROGRAM_SCHEMA_VERSION
SERVOS = board_config.SET_SERVOS["top"]
#: The bottom inducer set's servos (``tape.layers = "both"``): the top set mirrored through the nip plane.
BOTTOM_SERVOS = board_config.SET_SERVOS["bottom"]
#: Each tape: its inducer set, its set's inducer servo, the compensation arm over it and the
#: compensation servo that presses during its wrinkle (the arm over the set's other tape, paper
#: section III-B step 1). The bottom set mirrors the top one through the nip plane z = 0, which
#: takes ``left`` (psi = phi) to ``lower_left`` (360 - phi) and ``right`` to ``lower_right``.
TAPE_SERVOS: dict[str, tuple[str, str, str, str]] = {
    "left": ("top", "inducer", "compensation_left", "compensation_right"),
    "right": ("top", "inducer", "compensation_right", "compensation_left"),
    "lower_right": ("bottom", "inducer_bottom", "compensation_lower_right", "compensation_lower_left"),
    "lower_left": ("bottom", "inducer_bottom", "compensation_lower_left", "compensation_lower_right"),
}
#: The servo of the bottom set that mirrors each top servo (same pulse widths).
MIRROR = {"inducer_bottom": "inducer", "compensation_lower_left": "compensation_left",
          "compensation_lower_right": "compensation_right"}

#: Default pin map (Raspberry Pi Pico GPIO numbers). Servos on PWM slices 1 and 2 (50 Hz),
#: the motor PWM alone on slice 3, so the frequencies never collide (slice = (gpio >> 1) & 7).
DEFAULT_PINS: dict[str, int] = {
    "servo_inducer": 2,
    "servo_compensation_left": 4,
    "servo_compensation_right": 5,
    "motor_pwm": 6,
    "motor_dir": 7,
    "encoder_a": 8,
    "encoder_b": 9,
}
#: Pins of the bottom set's servos, added with ``tape.layers = "both"``: GPIO 3 is the free B
#: channel of slice 1 (beside the top inducer, same 50 Hz), GPIO 10/11 both channels of slice 5;
#: no other output uses slice 5, and none shares a channel (GPIO n and n + 16).
BOTTOM_PINS: dict[str, int] = {
    "servo_inducer_bottom": 3,
    "servo_compensation_lower_left": 10,
    "servo_compensation_lower_right": 11,
}


def default_pin_map(layers: str) -> dict[str, int]:
    """The pin map ``controller.json`` gets for a design's ``tape.layers`` before any ``--pin``:
    :data:`DEFAULT_PINS`, plus :data:`BOTTOM_PINS` with ``"both"`` (the kit's wiring table reads it too)."""
    pins = dict(DEFAULT_PINS)
    if layers == "both":
        pins.update(BOTTOM_PINS)
    return pins


SERVO_FREQ_HZ = 50.0
MOTOR_FREQ_HZ = 20000.0
DEFAULT_LIMITS: dict[str, Any] = {
    "max_grow_step_mm": 5000.0,
    "max_program_length_mm": 100000.0,
    "max_motor_duty_pct": 100.0,
    "stall_timeout_ms": 1000,
    "link_timeout_ms": 3000,
    "step_time_factor": 3.0,
}


class ConfigError(VineDesignError):
    """The configuration or program cannot be made, or breaks a rule the board needs."""

    def __init__(self, problems: list[Problem], what: str = "configuration"):
        self.problems = list(problems)
        lines = [f"invalid {what} ({len(self.problems)} problem{'s' if len(self.problems) != 1 else ''}):"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


#: CRC-32 of bytes: the firmware's own function.
crc32 = proto.crc32


def servo_pulse_us(angle_deg: float, pulse_min_us: float, pulse_max_us: float, travel_deg: float) -> float:
    """Pulse width (us) for a servo angle (deg from the middle of travel), rounded to 0.1 us."""
    mid = (pulse_min_us + pulse_max_us) / 2.0
    return round(mid + angle_deg / travel_deg * (pulse_max_us - pulse_min_us), 1)


def load_calibration(path: str | Path | None) -> dict[str, Any] | None:
    """Read a calibration file.

    Either the file ``vinedesign calibrate`` writes (``"format": "vinedesign-calibration"``: the
    turn model, which sets the calibrated planar turn angle), to which a builder may add the two
    controller keys below, or a file with only the controller keys:
    ``{"servo_trim_us": {servo: us}, "mm_per_count": mm}``, both optional.
    """
    if path is None:
        return None
    p = Path(path)

    # bounded, regular, UTF-8, finite numbers, shallow nesting (vinedesign.inputs)
    cal = read_json(p, "--calibration", "calibration", "a readable JSON calibration file")
    problems = []
    if not isinstance(cal, dict):
        raise InputError(f"--calibration {p}: must be a JSON object with 'servo_trim_us' and/or 'mm_per_count'")
    turn = None
    if "format" in cal:
        turn = load_turn_calibration(p)  # the turn model; its own keys are checked there
    else:
        for k in cal:
            if k not in ("servo_trim_us", "mm_per_count", "note"):
                problems.append(Problem(f"calibration.{k}", cal[k], "unknown key",
                                        "servo_trim_us, mm_per_count, note (or a file written by 'vinedesign calibrate')"))
    trims = cal.get("servo_trim_us", {})
    if not isinstance(trims, dict):
        problems.append(Problem("calibration.servo_trim_us", trims, "must be an object", "{servo name: trim in us}"))
        trims = {}
    for name, t in trims.items():
        if name not in SERVOS + BOTTOM_SERVOS:
            problems.append(Problem(f"calibration.servo_trim_us.{name}", t, "unknown servo",
                                    ", ".join(SERVOS + BOTTOM_SERVOS)))
        elif isinstance(t, bool) or not isinstance(t, (int, float)) or not -300 <= t <= 300:
            problems.append(Problem(f"calibration.servo_trim_us.{name}", t, "trim out of range", "a number in [-300, 300] us"))
    mpc = cal.get("mm_per_count")
    if mpc is not None and (isinstance(mpc, bool) or not isinstance(mpc, (int, float)) or not 0 < mpc < 10):
        problems.append(Problem("calibration.mm_per_count", mpc, "measured feed per count out of range", "a number in (0, 10) mm"))
    if problems:
        raise ConfigError(problems, "calibration")
    cal["_turn"] = turn
    cal["_crc32"] = crc32(p.read_bytes())
    cal["_source"] = str(p)
    return cal


class MismatchError(VineDesignError):
    """A plan or calibration was made for another design or turn model."""


def check_binding(what: str, source: str | None, design_hash: str | None, turn_model: dict | None,
                  device: Device, expected: TurnModel, allow_mismatch: bool, design_keys: Any = None,
                  required: tuple[str, ...] = ()) -> None:
    """Refuse (or, with ``allow_mismatch``, warn loudly about) a ``what`` made for another design or turn model.

    An artifact that records ``design_keys`` (the values of the design keys it depends on,
    :mod:`vinedesign.model.binding`; ``required`` those it must record) is bound to those keys:
    any other key may change (the printer, the fit clearance). One without them (written before
    issue 20, or by hand) is bound to the whole design by its hash."""
    diffs = []
    if design_keys is not None:
        changed = changed_keys(design_keys, device.design, required)
        if changed:
            diffs.append("the design keys it depends on changed (" + "; ".join(changed) + ")")
    elif design_hash != device.hash:
        diffs.append(f"design hash {design_hash!r}, not this design's {device.hash!r} (it records no design_keys, "
                     "so it is bound to the whole design)")
    if turn_model is not None:
        try:
            theirs = TurnModel.from_dict(turn_model)
        except (TypeError, ValueError) as exc:
            diffs.append(f"an unreadable turn model ({exc})")
        else:
            d = differences(theirs, expected)
            if d:
                diffs.append(f"turn model {theirs.id} ({', '.join(d)}), not {expected.id}")
    if not diffs:
        return
    msg = (f"{what} {source or ''} was made for another design or turn model: " + "; ".join(diffs)
           + "; valid: re-make it for this design (and calibration), or pass --allow-mismatch to use it anyway")
    if not allow_mismatch:
        raise MismatchError(msg)
    print(f"vinedesign: WARNING (--allow-mismatch): {msg}", file=sys.stderr)


def build_config(design: Any, calibration: dict[str, Any] | None = None,
                 pins: dict[str, int] | None = None, allow_mismatch: bool = False) -> dict[str, Any]:
    """The controller.json document of a validated design (or its device); raises ConfigError.

    A turn calibration made for another design is refused (:class:`MismatchError`) unless
    ``allow_mismatch``.
    """
    dev = derive(design)
    design = dev.design
    v = design.value
    problems: list[Problem] = []
    pmin, pmax, travel = v("servo.pulse_min_us"), v("servo.pulse_max_us"), v("servo.travel_deg")
    lo, hi = min(pmin, pmax), max(pmin, pmax)
    trims = (calibration or {}).get("servo_trim_us", {})
    turn_cal = (calibration or {}).get("_turn")
    if turn_cal is not None:
        check_binding("--calibration", turn_cal.source, turn_cal.design_hash, None, dev, dev.turn_model(turn_cal),
                      allow_mismatch, getattr(turn_cal, "design_keys", None), TURN_MODEL_KEYS)
    angles = dev.servos

    def pulse(servo: str, angle: float, key: str) -> float:
        us = round(servo_pulse_us(angle, pmin, pmax, travel) + trims.get(servo, 0.0), 1)
        if not lo <= us <= hi:
            problems.append(Problem(key, design.value(key) if "." in key else angle,
                                    f"servo '{servo}' would need {us:g} us at {angle:g} deg",
                                    f"an angle whose pulse lies in servo.pulse_min_us..pulse_max_us = {lo:g}..{hi:g} us "
                                    f"(|angle| <= {travel / 2:g} deg about the middle of travel)"))
        return us

    ind_rest = pulse("inducer", angles.inducer_standby_deg, "wrinkle_inducer.rest_angle_deg")
    ind_lift = pulse("inducer", angles.inducer_induced_deg, "wrinkle_inducer.rotation_deg")
    servos: dict[str, Any] = {"inducer": {"safe_us": ind_rest}}
    for side in SIDES:
        servos["inducer"][side] = {"compensate_us": ind_rest, "induce_us": ind_lift, "bond_us": ind_lift,
                                   "retract_us": ind_rest, "advance_us": ind_rest}
    for arm in ("compensation_left", "compensation_right"):
        standby = pulse(arm, angles.compensation_deg(arm, False), "compensation_arm.rotation_deg")
        pressed = pulse(arm, angles.compensation_deg(arm, True), "compensation_arm.rotation_deg")
        servos[arm] = {"safe_us": standby}
        for side in SIDES:
            # The arm of the side opposite the wrinkle pre-bonds its tape.
            press = pressed if (side == "right") == (arm == "compensation_left") else standby
            servos[arm][side] = {"compensate_us": press, "induce_us": standby, "bond_us": standby,
                                 "retract_us": standby, "advance_us": standby}
    rot_lo, rot_hi = rotation_range_deg(design)
    variable = rot_hi > rot_lo
    if variable:
        # issue 22: the pulses a wrinkle at a chosen angle may give the inducer (its range's ends)
        ends = [pulse("inducer", angles.inducer_standby_deg + r, "wrinkle_inducer.rotation_min_deg") for r in (rot_lo, rot_hi)]
        servos["inducer"]["induce_range_us"] = sorted(ends)
    layers = design.tape.layers
    tape_names = [t for t, row in TAPE_SERVOS.items() if row[0] == "top" or layers == "both"]
    if layers == "both":
        # the bottom set mirrors the top one: each servo the pulses of its mirror, with the
        # mirrored tape in place of each top tape (left -> lower_left, right -> lower_right)
        for name, top in MIRROR.items():
            shift = trims.get(name, 0.0) - trims.get(top, 0.0)  # each servo its own trim
            servos[name] = {"safe_us": round(servos[top]["safe_us"] + shift, 1)}
            for tape, top_tape in (("lower_right", "right"), ("lower_left", "left")):
                servos[name][tape] = {k: round(us + shift, 1) for k, us in servos[top][top_tape].items()}
            if "induce_range_us" in servos[top]:
                servos[name]["induce_range_us"] = [round(us + shift, 1) for us in servos[top]["induce_range_us"]]
            worst = [us for tab in servos[name].values()
                     for us in (tab.values() if isinstance(tab, dict) else tab if isinstance(tab, list) else [tab])
                     if not lo <= us <= hi]
            if worst:
                problems.append(Problem(f"calibration.servo_trim_us.{name}", trims.get(name, 0.0),
                                        f"servo '{name}' would need {worst[0]:g} us",
                                        f"a trim that keeps its pulses in {lo:g}..{hi:g} us"))
    tapes = {t: {"set": TAPE_SERVOS[t][0], "inducer_servo": TAPE_SERVOS[t][1], "compensation_arm": TAPE_SERVOS[t][2],
                 "compensation_servo": TAPE_SERVOS[t][3]} for t in tape_names}
    for t in tape_names:
        # a station upstream of the top one (the bottom set): its own advance, dy longer
        # (WrinkleCycle.advance_of); the top tapes use the wrinkle cycle's
        if dev.cycle.station_offset_of(t) > 0:
            tapes[t]["advance_mm"] = round(dev.cycle.advance_of(t), 6)
            tapes[t]["station_offset_mm"] = round(dev.cycle.station_offset_of(t), 6)

    turn_model = dev.turn_model(turn_cal)
    drive = dev.drive
    radius = drive.rolling_radius_mm
    mpc = float((calibration or {}).get("mm_per_count") or drive.mm_per_count)
    speed = float(v("operation.growth_speed_mm_per_s"))
    no_load_mm_per_s = drive.no_load_feed_mm_per_s
    if speed >= no_load_mm_per_s:
        problems.append(Problem("operation.growth_speed_mm_per_s", speed,
                                f"faster than the roller motor's no-load feed {no_load_mm_per_s:.1f} mm/s",
                                f"< {no_load_mm_per_s:.1f} mm/s"))
    cycle = dev.cycle
    fold = dev.fold_length_mm
    if problems:
        raise ConfigError(problems)
    pin_map = default_pin_map(layers)
    for name, gpio in (pins or {}).items():
        if name not in pin_map:
            raise ConfigError([Problem(f"pins.{name}", gpio, "unknown output", ", ".join(pin_map))])
        pin_map[name] = gpio
    cal_prov = None
    if calibration:
        cal_prov = {"source": calibration["_source"], "crc32": calibration["_crc32"]}
    return seal({
        "schema": CONFIG_SCHEMA,
        "schema_version": CONFIG_SCHEMA_VERSION,
        "provenance": {
            "design_hash": design.hash,
            "design_source": getattr(design, "source", None),
            "vinedesign_version": __version__,
            "calibration": cal_prov,
            "turn_model_id": turn_model.id,
            "tape_layers": layers,
            "servo_model": v("servo.model"),
            "roller_motor_model": v("roller_motor.model"),
        },
        "pins": pin_map,
        "pwm": {"servo_freq_hz": SERVO_FREQ_HZ, "motor_freq_hz": MOTOR_FREQ_HZ},
        "servo_range": {"pulse_min_us": float(lo), "pulse_max_us": float(hi), "travel_deg": float(travel)},
        "servos": servos,
        "tapes": tapes,
        "wrinkle_cycle": [{"state": st, "duration_ms": float(ms)} for st, ms in zip(CYCLE_STATES, cycle.durations_ms)]
        + [{"state": "advance", "advance_mm": round(cycle.advance_mm, 6),
            "fold_offset_mm": round(cycle.fold_offset_mm, 6)}],
        "roller": {"mm_per_count": mpc, "rolling_radius_mm": radius, "counts_per_roller_rev": drive.counts_per_roller_rev},
        "motion": {
            "growth_speed_mm_per_s": speed,
            # Open-loop share of the duty: the speed's fraction of the no-load feed.
            "feedforward_duty_pct": round(min(100.0 * speed / no_load_mm_per_s, DEFAULT_LIMITS["max_motor_duty_pct"]), 2),
            "kp_pct_per_mm_per_s": 1.0,
            "ki_pct_per_mm": 2.0,
            "control_period_ms": 20,
        },
        "turn": {**({"rotation_range_deg": [rot_lo, rot_hi], "inducer_us_per_deg": pulse_per_deg_us(design)}
                    if variable else {}),
                 "planar_turn_angle_deg": turn_model.base_deg,
                 "min_wrinkle_spacing_mm": cycle.min_spacing_mm,
                 "fold_length_mm": fold if math.isfinite(fold) else None,
                 "model": turn_model.as_dict()},
        "limits": dict(DEFAULT_LIMITS),
    })


def plan_hash(plan: dict[str, Any]) -> str:
    """The plan's own ``plan_hash`` if it has one, else the first 16 hex digits of the SHA-256 of
    its canonical JSON (sorted keys, no spaces): the same plan gives the same hash, so the board
    can tell which plan it holds. Documents carry no timestamp, so an unchanged design and plan
    export byte-identical files with the same CRC."""
    own = plan.get("plan_hash") if isinstance(plan, dict) else None
    if isinstance(own, str):
        return own
    text = json.dumps(plan, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def build_program(plan: dict[str, Any], config: dict[str, Any], source: str | None = None) -> dict[str, Any]:
    """The program.json document of a plan (``{"steps": [...], ...}``), for a configuration."""
    problems: list[Problem] = []
    tapes = config.get("tapes") or {t: None for t in SIDES}
    steps = plan.get("steps") if isinstance(plan, dict) else None
    if not isinstance(steps, list):
        raise ConfigError([Problem("plan.steps", type(steps).__name__, "missing or not a list",
                                   'a list like [{"op": "grow", "length_mm": 150.0}, {"op": "wrinkle", "side": "left"}]')],
                          "plan")
    out = []
    for i, st in enumerate(steps):
        op = st.get("op") if isinstance(st, dict) else None
        if op == "grow":
            mm = st.get("length_mm")
            if isinstance(mm, bool) or not isinstance(mm, (int, float)) or not mm > 0 or not math.isfinite(mm):
                problems.append(Problem(f"plan.steps[{i}].length_mm", mm, "grow length must be positive", "a number > 0 mm"))
                continue
            out.append({"op": "grow", "length_mm": float(mm)})
        elif op == "wrinkle":
            side, tape = st.get("side"), st.get("tape")
            if tape is None:
                if side not in SIDES:
                    problems.append(Problem(f"plan.steps[{i}].side", side, "unknown side", "'left' or 'right'"))
                    continue
                tape = side
            elif side is not None and side != tape:
                problems.append(Problem(f"plan.steps[{i}].side", side, f"names another tape than tape = {tape!r}",
                                        "the same tape as 'tape', or only one of them"))
                continue
            if not isinstance(tape, str) or tape not in tapes:
                problems.append(Problem(f"plan.steps[{i}].tape", tape, "not a tape of this configuration",
                                        f"one of {', '.join(tapes)} (the design's tape.layers = "
                                        f"{config['provenance'].get('tape_layers', 'top')!r}; controller.json tapes)"))
                continue
            # the top tapes are written as side (the sides of planar programs), the others as tape
            step = {"op": "wrinkle", "side": tape} if tape in SIDES else {"op": "wrinkle", "tape": tape}
            if st.get("rotation_deg") is not None:
                try:
                    step.update(angle_step(config, tape, st.get("rotation_deg"), f"plan.steps[{i}].rotation_deg"))
                except InputError as exc:
                    problems.append(Problem(f"plan.steps[{i}].rotation_deg", st.get("rotation_deg"), str(exc),
                                            "a rotation in the configuration's turn.rotation_range_deg"))
                    continue
            out.append(step)
        else:
            problems.append(Problem(f"plan.steps[{i}].op", op, "unknown step", "'grow' or 'wrinkle'"))
    if problems:
        raise ConfigError(problems, "plan")
    return seal({
        "schema": PROGRAM_SCHEMA,
        "schema_version": PROGRAM_SCHEMA_VERSION,
        "provenance": {"design_hash": config["provenance"]["design_hash"], "plan_source": source,
                       "turn_model_id": config["provenance"].get("turn_model_id"),
                       "plan_hash": plan_hash(plan), "vinedesign_version": __version__},
        "length_mm": plan.get("length_mm"),
        "turns": plan.get("turns"),
        "steps": out,
    })


def angle_step(config: dict[str, Any], tape: str, rotation_deg: Any, field: str = "rotation_deg") -> dict[str, float]:
    """``{"rotation_deg", "inducer_us"}`` of a wrinkle at a chosen angle on ``tape`` (issue 22), from
    the configuration alone: ``inducer_us = safe_us + rotation x turn.inducer_us_per_deg`` of the
    tape's inducer servo (its trim included), rounded to 0.1 us like every pulse of controller.json.
    InputError when the configuration has one fixed angle or the rotation is out of its range."""
    turn = config.get("turn", {})
    rng = turn.get("rotation_range_deg")
    if rng is None:
        raise InputError(f"{field} = {rotation_deg!r}: the configuration has one fixed angle (its design has no "
                         "wrinkle_inducer.rotation_min_deg); valid: a wrinkle without a rotation")
    if isinstance(rotation_deg, bool) or not isinstance(rotation_deg, (int, float)) or not math.isfinite(rotation_deg) \
            or not rng[0] - 1e-6 <= rotation_deg <= rng[1] + 1e-6:
        raise InputError(f"{field} = {rotation_deg!r}: outside the device's rotation range; valid: a number in "
                         f"[{rng[0]:g}, {rng[1]:g}] deg (turn.rotation_range_deg)")
    rot = min(max(float(rotation_deg), rng[0]), rng[1])
    servo = (config.get("tapes") or {}).get(tape, {}).get("inducer_servo", "inducer")
    us = round(config["servos"][servo]["safe_us"] + rot * turn["inducer_us_per_deg"], 1)
    return {"rotation_deg": round(rot, 6), "inducer_us": us}


def firmware_checks():
    """The firmware's own ``vine_config`` module (:mod:`vinedesign.contract`): the board's rules."""
    return board_config


def _problem_from_device_message(msg: str) -> Problem:
    # The firmware's messages read "field = value: rule; valid: what".
    head, _, valid = msg.partition("; valid: ")
    key, _, rest = head.partition(" = ")
    value, _, rule = rest.partition(": ")
    return Problem(key or "document", value, rule or msg, valid or "see the schema")


def validate(config: dict[str, Any], program: dict[str, Any] | None = None) -> dict[str, Any]:
    """Check documents with the board's own rules (PWM slices, pulse ranges, spacing, limits).

    Returns the values the device will apply for the configuration; raises ConfigError.
    """
    fw = firmware_checks()
    ProtoError = proto.ProtoError

    try:
        applied = fw.check_config(config)
    except ProtoError as e:
        raise ConfigError([_problem_from_device_message(e.msg)]) from None
    if program is not None:
        try:
            fw.check_program(program, applied)
        except ProtoError as e:
            raise ConfigError([_problem_from_device_message(e.msg)], "program") from None
    return applied


def dump(doc: dict[str, Any]) -> bytes:
    """The exact bytes written (and pushed): indented JSON, ASCII, newline-terminated."""
    return (json.dumps(doc, indent=1, ensure_ascii=True) + "\n").encode("ascii")


def check_plan(plan: Any, device: Device, turn_model: TurnModel, source: str | None, allow_mismatch: bool) -> None:
    """Refuse a plan made for another design or turn model, or one whose program does not feed its length."""
    if not isinstance(plan, dict):
        raise ConfigError([Problem("plan", type(plan).__name__, "must be a JSON object", "a file written by 'vinedesign plan --json'")], "plan")
    why = edited(plan)
    if why is not None:
        msg = (f"--plan {source}: the plan is not as 'vinedesign plan' or 'plan3d' wrote it: {why}; valid: plan it "
               f"again ('vinedesign plan DESIGN --start ... --goal ... --json > {source}', or plan3d), or pass "
               "--allow-mismatch to use a plan made by hand (docs/planning.md, \"Documents and their hashes\")")
        if not allow_mismatch:
            raise MismatchError(msg)
        print(f"vinedesign: WARNING (--allow-mismatch): {msg}", file=sys.stderr)
    check_binding("--plan", source, plan.get("design_hash"), plan.get("turn_model") or {"nominal_deg": float("nan")},
                  device, turn_model, allow_mismatch, plan.get("design_keys"), PLAN_KEYS)
    cycle = plan.get("wrinkle_cycle")
    if plan.get("design_keys") is not None and cycle != json.loads(json.dumps(device.cycle.as_dict())):
        msg = (f"--plan {source}: it was netted of another wrinkle cycle than this design's ({cycle!r}, not "
               f"{device.cycle.as_dict()!r}); valid: plan it again for this design, or --allow-mismatch")
        if not allow_mismatch:
            raise MismatchError(msg)
        print(f"vinedesign: WARNING (--allow-mismatch): {msg}", file=sys.stderr)
    length = plan.get("length_mm")
    steps = plan.get("steps")
    if isinstance(length, (int, float)) and isinstance(steps, list) and all(isinstance(st, dict) for st in steps):
        try:
            fed = device.cycle.fed_mm(steps)
        except (KeyError, TypeError):
            return  # the step checks of build_program name what is wrong
        if abs(fed - length) > 1e-3 and not allow_mismatch:
            raise MismatchError(f"--plan {source}: its steps feed {fed:.3f} mm with this design's wrinkle cycle "
                                f"(advance {device.cycle.advance_mm:.3f} mm per wrinkle) but the plan says "
                                f"length_mm = {length:.3f}; valid: a plan made by 'vinedesign plan' for this design")


def export(out_dir: str | Path, design: Any, plan: dict[str, Any] | None = None, plan_source: str | None = None,
           calibration: dict[str, Any] | None = None, pins: dict[str, int] | None = None,
           allow_mismatch: bool = False) -> dict[str, Path]:
    """Write controller.json and program.json (an empty program without a plan) into ``out_dir``.

    The plan must have been made for this design and turn model (:func:`check_plan`); both
    documents are validated with the board's rules before anything is written.
    """
    dev = derive(design)
    config = build_config(dev, calibration, pins, allow_mismatch)
    if plan is not None:
        check_plan(plan, dev, dev.turn_model((calibration or {}).get("_turn")), plan_source, allow_mismatch)
    program = build_program(plan if plan is not None else {"steps": []}, config, plan_source)
    validate(config, program)
    out = Path(out_dir)
    paths = {"config": out / "controller.json", "program": out / "program.json"}
    write_file_atomic(paths["config"], dump(config), "--out")
    write_file_atomic(paths["program"], dump(program), "--out")
    return paths
