"""Export and validation of ``controller.json`` and ``program.json``.

``controller.json`` is everything the firmware needs and nothing it must compute from the
design: the pin map, PWM frequencies, each servo's pulse width in every state of the wrinkle
cycle for a left and a right wrinkle, the cycle's timings, roller millimetres per encoder
count, the turn angle and minimum wrinkle spacing from the prediction, the growth speed and
the limits. ``program.json`` is a plan's steps. Both carry a schema version (JSON Schemas in
``controller/``), units in their key names and provenance: the design hash that is also in the
parts manifest.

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

Every pulse width is rounded to 0.1 us, far below a hobby servo's dead band, so the device's
nanosecond duty is exactly ``round(pulse_us * 1000)`` in single precision too.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import tempfile
import zlib
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from vinedesign import __version__
from vinedesign.errors import InputError, Problem, VineDesignError

CONFIG_SCHEMA = "vinedesign.controller"
PROGRAM_SCHEMA = "vinedesign.program"
CONFIG_SCHEMA_VERSION = 1
PROGRAM_SCHEMA_VERSION = 1
CYCLE_STATES = ("compensate", "induce", "bond", "retract", "advance")
SERVOS = ("inducer", "compensation_left", "compensation_right")
SIDES = ("left", "right")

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


def crc32(data: bytes) -> int:
    """CRC-32 of bytes (the firmware's ``binascii.crc32``)."""
    return zlib.crc32(data) & 0xFFFFFFFF


def servo_pulse_us(angle_deg: float, pulse_min_us: float, pulse_max_us: float, travel_deg: float) -> float:
    """Pulse width (us) for a servo angle (deg from the middle of travel), rounded to 0.1 us."""
    mid = (pulse_min_us + pulse_max_us) / 2.0
    return round(mid + angle_deg / travel_deg * (pulse_max_us - pulse_min_us), 1)


def mm_per_count(rolling_radius_mm: float, gear_ratio: float, encoder_counts_per_motor_rev: int) -> float:
    """Tube fed per encoder count (mm): ``2 pi R / (counts per motor rev x gear ratio)``.

    The motor (through its gearbox) drives one roller directly and the side gears are 1:1,
    so one output revolution feeds one rolling circumference ``2 pi R``.
    """
    return 2.0 * math.pi * rolling_radius_mm / (encoder_counts_per_motor_rev * gear_ratio)


def prediction(design: Any, turn_calibration: Any = None) -> dict[str, float]:
    """Planar turn angle (calibrated when a turn calibration is given), minimum wrinkle spacing and
    fold length of a design (deg, mm), from :func:`vinedesign.model.predict_design`."""
    from vinedesign.model import predict_design

    out = predict_design(design, turn_calibration)
    return {k: float(out[k]) for k in ("planar_turn_angle_deg", "min_wrinkle_spacing_mm", "fold_length_mm")}


def _rolling_radius_mm(design: Any) -> float:
    try:
        from vinedesign.model.checks import rolling_radius_mm

        return float(rolling_radius_mm(design.value("rollers.centre_distance_mm"), design.value("tube.wall_thickness_mm")))
    except ImportError:
        return design.value("rollers.core_diameter_mm") / 2.0 + design.value("rollers.rubber_thickness_mm")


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
    from vinedesign.inputs import read_json

    # bounded, regular, UTF-8, finite numbers, shallow nesting (vinedesign.inputs)
    cal = read_json(p, "--calibration", "calibration", "a readable JSON calibration file")
    problems = []
    if not isinstance(cal, dict):
        raise InputError(f"--calibration {p}: must be a JSON object with 'servo_trim_us' and/or 'mm_per_count'")
    turn = None
    if "format" in cal:
        from vinedesign.model import load_calibration as load_turn_calibration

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
        if name not in SERVOS:
            problems.append(Problem(f"calibration.servo_trim_us.{name}", t, "unknown servo", ", ".join(SERVOS)))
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


def build_config(design: Any, calibration: dict[str, Any] | None = None,
                 pins: dict[str, int] | None = None) -> dict[str, Any]:
    """The controller.json document of a validated design (raises ConfigError)."""
    v = design.value
    problems: list[Problem] = []
    if v("compensation_arm.count") != 2:
        problems.append(Problem("compensation_arm.count", v("compensation_arm.count"),
                                "the controller drives one compensation servo per tape", "2"))
    pmin, pmax, travel = v("servo.pulse_min_us"), v("servo.pulse_max_us"), v("servo.travel_deg")
    lo, hi = min(pmin, pmax), max(pmin, pmax)
    trims = (calibration or {}).get("servo_trim_us", {})
    rest = v("wrinkle_inducer.rest_angle_deg")
    lift = rest + v("wrinkle_inducer.rotation_deg")
    comp = v("compensation_arm.rotation_deg")

    def pulse(servo: str, angle: float, key: str) -> float:
        us = round(servo_pulse_us(angle, pmin, pmax, travel) + trims.get(servo, 0.0), 1)
        if not lo <= us <= hi:
            problems.append(Problem(key, design.value(key) if "." in key else angle,
                                    f"servo '{servo}' would need {us:g} us at {angle:g} deg",
                                    f"an angle whose pulse lies in servo.pulse_min_us..pulse_max_us = {lo:g}..{hi:g} us "
                                    f"(|angle| <= {travel / 2:g} deg about the middle of travel)"))
        return us

    ind_rest = pulse("inducer", rest, "wrinkle_inducer.rest_angle_deg")
    ind_lift = pulse("inducer", lift, "wrinkle_inducer.rotation_deg")
    servos: dict[str, Any] = {"inducer": {"safe_us": ind_rest}}
    for side in SIDES:
        servos["inducer"][side] = {"compensate_us": ind_rest, "induce_us": ind_lift, "bond_us": ind_lift,
                                   "retract_us": ind_rest, "advance_us": ind_rest}
    for arm, sign in (("compensation_left", 1.0), ("compensation_right", -1.0)):
        standby = pulse(arm, 0.0, "compensation_arm.rotation_deg")
        pressed = pulse(arm, sign * comp, "compensation_arm.rotation_deg")
        servos[arm] = {"safe_us": standby}
        for side in SIDES:
            # The arm of the side opposite the wrinkle pre-bonds its tape.
            press = pressed if (side == "right") == (arm == "compensation_left") else standby
            servos[arm][side] = {"compensate_us": press, "induce_us": standby, "bond_us": standby,
                                 "retract_us": standby, "advance_us": standby}

    pred = prediction(design, (calibration or {}).get("_turn"))
    radius = _rolling_radius_mm(design)
    cpr = int(v("roller_motor.encoder_counts_per_motor_rev"))
    ratio = float(v("roller_motor.gear_ratio"))
    mpc = float((calibration or {}).get("mm_per_count") or mm_per_count(radius, ratio, cpr))
    speed = float(v("operation.growth_speed_mm_per_s"))
    no_load_mm_per_s = v("roller_motor.no_load_speed_rpm") / 60.0 * 2.0 * math.pi * radius
    if speed >= no_load_mm_per_s:
        problems.append(Problem("operation.growth_speed_mm_per_s", speed,
                                f"faster than the roller motor's no-load feed {no_load_mm_per_s:.1f} mm/s",
                                f"< {no_load_mm_per_s:.1f} mm/s"))
    pivot_y = v("wrinkle_inducer.pivot_y_mm")
    fold = pred.get("fold_length_mm", float("nan"))
    advance = max(-pivot_y, fold if math.isfinite(fold) else 0.0)
    if not advance > 0:
        problems.append(Problem("wrinkle_inducer.pivot_y_mm", pivot_y, "the fold must travel to the nip after bonding",
                                "a pivot upstream of the nip (negative)"))
    if problems:
        raise ConfigError(problems)
    pin_map = dict(DEFAULT_PINS)
    for name, gpio in (pins or {}).items():
        if name not in pin_map:
            raise ConfigError([Problem(f"pins.{name}", gpio, "unknown output", ", ".join(pin_map))])
        pin_map[name] = gpio
    op = design.section("operation")
    cal_prov = None
    if calibration:
        cal_prov = {"source": calibration["_source"], "crc32": calibration["_crc32"]}
    return {
        "schema": CONFIG_SCHEMA,
        "schema_version": CONFIG_SCHEMA_VERSION,
        "provenance": {
            "design_hash": design.hash,
            "design_source": getattr(design, "source", None),
            "vinedesign_version": __version__,
            "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "calibration": cal_prov,
            "servo_model": v("servo.model"),
            "roller_motor_model": v("roller_motor.model"),
        },
        "pins": pin_map,
        "pwm": {"servo_freq_hz": SERVO_FREQ_HZ, "motor_freq_hz": MOTOR_FREQ_HZ},
        "servo_range": {"pulse_min_us": float(lo), "pulse_max_us": float(hi), "travel_deg": float(travel)},
        "servos": servos,
        "wrinkle_cycle": [
            {"state": "compensate", "duration_ms": float(op["compensate_ms"])},
            {"state": "induce", "duration_ms": float(op["induce_ms"])},
            {"state": "bond", "duration_ms": float(op["bond_ms"])},
            {"state": "retract", "duration_ms": float(op["retract_ms"])},
            {"state": "advance", "advance_mm": round(advance, 3)},
        ],
        "roller": {"mm_per_count": mpc, "rolling_radius_mm": radius, "counts_per_roller_rev": cpr * ratio},
        "motion": {
            "growth_speed_mm_per_s": speed,
            # Open-loop share of the duty: the speed's fraction of the no-load feed.
            "feedforward_duty_pct": round(min(100.0 * speed / no_load_mm_per_s, DEFAULT_LIMITS["max_motor_duty_pct"]), 2),
            "kp_pct_per_mm_per_s": 1.0,
            "ki_pct_per_mm": 2.0,
            "control_period_ms": 20,
        },
        "turn": {"planar_turn_angle_deg": pred["planar_turn_angle_deg"],
                 "min_wrinkle_spacing_mm": pred["min_wrinkle_spacing_mm"],
                 "fold_length_mm": fold if math.isfinite(fold) else None},
        "limits": dict(DEFAULT_LIMITS),
    }


def build_program(plan: dict[str, Any], config: dict[str, Any], source: str | None = None) -> dict[str, Any]:
    """The program.json document of a plan (``{"steps": [...], ...}``), for a configuration."""
    problems: list[Problem] = []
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
            side = st.get("side")
            if side not in SIDES:
                problems.append(Problem(f"plan.steps[{i}].side", side, "unknown side", "'left' or 'right'"))
                continue
            out.append({"op": "wrinkle", "side": side})
        else:
            problems.append(Problem(f"plan.steps[{i}].op", op, "unknown step", "'grow' or 'wrinkle'"))
    if problems:
        raise ConfigError(problems, "plan")
    return {
        "schema": PROGRAM_SCHEMA,
        "schema_version": PROGRAM_SCHEMA_VERSION,
        "provenance": {"design_hash": config["provenance"]["design_hash"], "plan_source": source,
                       "vinedesign_version": __version__,
                       "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")},
        "length_mm": plan.get("length_mm"),
        "turns": plan.get("turns"),
        "steps": out,
    }


def firmware_checks():
    """The firmware's own ``vine_config`` module, loaded in CPython: the board's rules, once."""
    from vinedesign.controller.sim import firmware_dir

    d = firmware_dir()
    import sys

    if str(d) not in sys.path:
        sys.path.append(str(d))  # vine_config imports vine_proto by name
    spec = importlib.util.spec_from_file_location("vine_config", d / "vine_config.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
    from vine_proto import ProtoError  # loaded by firmware_checks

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


def write_atomic(path: Path, data: bytes) -> None:
    """Write a file through a temporary name and a rename, so no half file is left."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def export(out_dir: str | Path, design: Any, plan: dict[str, Any] | None = None, plan_source: str | None = None,
           calibration: dict[str, Any] | None = None, pins: dict[str, int] | None = None) -> dict[str, Path]:
    """Write controller.json and program.json (an empty program without a plan) into ``out_dir``.

    Both are validated with the board's rules before anything is written.
    """
    config = build_config(design, calibration, pins)
    program = build_program(plan if plan is not None else {"steps": []}, config, plan_source)
    validate(config, program)
    out = Path(out_dir)
    paths = {"config": out / "controller.json", "program": out / "program.json"}
    write_atomic(paths["config"], dump(config))
    write_atomic(paths["program"], dump(program))
    return paths
