"""controller.json / program.json export: values derived from the design, schemas, validation."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import jsonschema
import pytest

from vinedesign.document_hash import seal
from vinedesign.controller import config as C
from vinedesign.device import load_design
from vinedesign.device import derive, predict_design

SCHEMAS = Path(__file__).resolve().parents[1] / "controller"


@pytest.fixture(scope="module")
def design():
    return load_design("parts/two-tape-prototype.toml")


@pytest.fixture(scope="module")
def cfg(design):
    return C.build_config(design)


def plan_for(design, segments_mm, sides):
    """A plan as `vinedesign plan --json` writes it for this design: bound to its hash and turn model,
    its steps the board program of the body's segments (they feed exactly its length)."""
    dev = derive(design)
    return seal({"steps": dev.cycle.program_steps(segments_mm, sides), "length_mm": float(sum(segments_mm)),
                 "turns": len(sides), "segments_mm": list(segments_mm), "design_hash": dev.hash,
                 "turn_model": dev.turn_model().as_dict(), "wrinkle_cycle": dev.cycle.as_dict()})


def spaced(cfg, extra_mm):
    """The configuration with a minimum wrinkle spacing ``extra_mm`` longer than the cycle's advance.

    The configurations vinedesign writes have spacing = advance (vinedesign.model.cycle: a completed
    cycle leaves the tube ready for the next wrinkle), so the board's spacing rule can only bind on a
    configuration that asks for more straight growth than the advance; this is one."""
    c = copy.deepcopy(cfg)
    c["turn"]["min_wrinkle_spacing_mm"] = c["wrinkle_cycle"][4]["advance_mm"] + extra_mm
    return c


def test_exported_documents_follow_the_json_schemas(tmp_path, design):
    plan = plan_for(design, [150.0, 150.0, 100.0], ["left", "right"])
    paths = C.export(tmp_path, design, plan, "plan.json")
    config = json.loads(paths["config"].read_text())
    program = json.loads(paths["program"].read_text())
    jsonschema.validate(config, json.loads((SCHEMAS / "controller.schema.json").read_text()))
    jsonschema.validate(program, json.loads((SCHEMAS / "program.schema.json").read_text()))
    assert config["provenance"]["design_hash"] == design.hash == program["provenance"]["design_hash"]
    assert program["steps"] == plan["steps"] and program["turns"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["controller.json", "program.json"]


def test_pulse_widths_follow_the_servo_model(design, cfg):
    # SG90 in the reference design: 500..2400 us over 180 deg, middle 1450 us.
    span = 2400.0 - 500.0
    rest = design.value("wrinkle_inducer.rest_angle_deg")
    lift = rest + design.value("wrinkle_inducer.rotation_deg")
    assert cfg["servos"]["inducer"]["safe_us"] == round(1450.0 + rest / 180.0 * span, 1)
    assert cfg["servos"]["inducer"]["left"]["induce_us"] == round(1450.0 + lift / 180.0 * span, 1) == 1608.3
    comp = design.value("compensation_arm.rotation_deg")
    # A left wrinkle: the right arm pre-bonds its tape (mirrored: negative angle), the left stays.
    assert cfg["servos"]["compensation_right"]["left"]["compensate_us"] == round(1450.0 - comp / 180.0 * span, 1)
    assert cfg["servos"]["compensation_left"]["left"]["compensate_us"] == 1450.0
    assert cfg["servos"]["compensation_left"]["right"]["compensate_us"] == round(1450.0 + comp / 180.0 * span, 1)
    for arm in ("compensation_left", "compensation_right"):
        for side in ("left", "right"):
            assert cfg["servos"][arm][side]["induce_us"] == cfg["servos"][arm]["safe_us"]


def test_roller_feed_per_count_and_cycle(design, cfg):
    R = (design.value("rollers.centre_distance_mm") - 2 * design.value("tube.wall_thickness_mm")) / 2
    counts = design.value("roller_motor.encoder_counts_per_motor_rev") * design.value("roller_motor.gear_ratio")
    assert cfg["roller"]["mm_per_count"] == pytest.approx(2 * math.pi * R / counts, rel=1e-12)
    op = design.section("operation")
    assert [s["state"] for s in cfg["wrinkle_cycle"]] == list(C.CYCLE_STATES)
    assert [s.get("duration_ms") for s in cfg["wrinkle_cycle"][:4]] == [op["compensate_ms"], op["induce_ms"],
                                                                        op["bond_ms"], op["retract_ms"]]
    # the advance is the wrinkle cycle's: max(-support pivot_y, fold_offset) + D, fold_offset =
    # -(bonding pivot_y - bonding length cos(psi_pressed)), psi_pressed = asin(-bonding pivot_z / length)
    # (118.217 mm for the reference; it was -pivot_y = 100 mm before the wrinkle cycle)
    v = design.value
    D = v("wrinkle_inducer.support_arm_length_mm") * math.sin(math.radians(v("wrinkle_inducer.rotation_deg"))) \
        + v("tube.wall_thickness_mm")
    psi = math.asin(-v("bonding_arm.pivot_z_mm") / v("bonding_arm.length_mm"))
    offset = -(v("bonding_arm.pivot_y_mm") - v("bonding_arm.length_mm") * math.cos(psi))
    advance = max(-v("wrinkle_inducer.pivot_y_mm"), offset) + D
    assert cfg["wrinkle_cycle"][4]["advance_mm"] == pytest.approx(advance, abs=1e-6)
    assert cfg["wrinkle_cycle"][4]["fold_offset_mm"] == pytest.approx(offset, abs=1e-6)
    assert advance == pytest.approx(118.217, abs=1e-3)
    assert cfg["motion"]["growth_speed_mm_per_s"] == op["growth_speed_mm_per_s"]
    pred = predict_design(design)
    assert cfg["turn"]["planar_turn_angle_deg"] == pred["planar_turn_angle_deg"]
    assert cfg["turn"]["min_wrinkle_spacing_mm"] == pred["min_wrinkle_spacing_mm"]
    assert 15.0 < pred["planar_turn_angle_deg"] < 30.0  # the paper's ~21 deg turns


def test_config_takes_the_calibration_file_of_vinedesign_calibrate(tmp_path, design):
    """The file `vinedesign calibrate` writes sets the calibrated turn angle in controller.json."""
    from vinedesign.cli import main
    from vinedesign.model import load_calibration

    cal_path = tmp_path / "cal.json"
    assert main(["calibrate", "--measurements", "studies/data/synthetic-turns.csv", "--out", str(cal_path)]) == 0
    out = tmp_path / "cfg"
    assert main(["config", "parts/two-tape-prototype.toml", "--calibration", str(cal_path), "--out", str(out)]) == 0
    cfg = json.loads((out / "controller.json").read_text())
    turn = load_calibration(cal_path)
    expected = predict_design(design, turn)["planar_turn_angle_deg"]
    assert cfg["turn"]["planar_turn_angle_deg"] == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(predict_design(design)["planar_turn_angle_deg"] * turn.factor, rel=1e-12)
    assert turn.factor != 1.0


def test_calibration_trims_and_measured_feed(tmp_path, design):
    f = tmp_path / "cal.json"
    f.write_text(json.dumps({"servo_trim_us": {"inducer": 12.5}, "mm_per_count": 0.0151}))
    cfg = C.build_config(design, C.load_calibration(f))
    assert cfg["servos"]["inducer"]["left"]["induce_us"] == 1620.8
    assert cfg["roller"]["mm_per_count"] == 0.0151
    assert cfg["provenance"]["calibration"]["crc32"] == C.crc32(f.read_bytes())
    f.write_text(json.dumps({"servo_trim_us": {"elbow": 1}}))
    with pytest.raises(C.ConfigError, match="calibration.servo_trim_us.elbow"):
        C.load_calibration(f)


BAD = [
    # (design overrides, pins, words in the message)
    # a growth speed above the motor's no-load feed is a design rule now (tests/test_buildable.py)
    ([], {"motor_pwm": 3}, "shares PWM slice 1"),
    ([], {"motor_pwm": 18}, "slice 1"),  # GP18 is slice 1 too (n and n+16 share)
    ([], {"servo_compensation_right": 20}, "the same output as pins.servo_compensation_left"),
    ([], {"encoder_a": 2}, "already used by pins.servo_inducer"),
    ([], {"buzzer": 3}, "unknown output"),
]


def test_servo_angles_beyond_the_pulse_range_are_refused(tmp_path):
    """A servo with less travel is refused when the design loads (the rule in design/rules.py);
    a servo trim from a calibration that pushes a pulse out of range is refused by the export."""
    from vinedesign.errors import DesignError

    for overrides, key in ((["servo.travel_deg=40", "wrinkle_inducer.rest_angle_deg=10"], "wrinkle_inducer.rotation_deg"),
                           (["servo.travel_deg=40"], "compensation_arm.rotation_deg")):
        with pytest.raises(DesignError) as e:
            load_design("parts/two-tape-prototype.toml", overrides)
        assert key in str(e.value) and "each way from its middle" in str(e.value)
    design = load_design("parts/two-tape-prototype.toml")
    with pytest.raises(C.ConfigError) as e:
        C.export(tmp_path, design, calibration={"servo_trim_us": {"inducer": 900.0}})
    assert "wrinkle_inducer.rotation_deg" in str(e.value) and "pulse_min_us..pulse_max_us" in str(e.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("overrides,pins,words", BAD)
def test_what_would_break_on_the_board_is_refused(tmp_path, overrides, pins, words):
    design = load_design("parts/two-tape-prototype.toml", overrides or None)
    with pytest.raises(C.ConfigError) as e:
        C.export(tmp_path, design, pins=pins)
    assert words in str(e.value)
    assert "valid" in str(e.value)
    assert list(tmp_path.iterdir()) == []  # nothing half written


def test_program_steps_shorter_than_the_spacing_are_refused(tmp_path, design, cfg):
    # spacing = advance in what vinedesign writes: two wrinkles back to back are a valid program
    assert cfg["turn"]["min_wrinkle_spacing_mm"] == pytest.approx(cfg["wrinkle_cycle"][4]["advance_mm"], abs=1e-6)
    back_to_back = {"steps": [{"op": "wrinkle", "side": "left"}, {"op": "wrinkle", "side": "left"}]}
    C.validate(cfg, C.build_program(back_to_back, cfg))
    # a configuration that asks for more spacing than the advance: the board's rule refuses the short grow
    wide = spaced(cfg, 30.0)
    spacing = wide["turn"]["min_wrinkle_spacing_mm"]
    advance = wide["wrinkle_cycle"][4]["advance_mm"]
    short = spacing - advance - 1.0
    plan = {"steps": [{"op": "wrinkle", "side": "left"}, {"op": "grow", "length_mm": short},
                      {"op": "wrinkle", "side": "left"}]}
    with pytest.raises(C.ConfigError) as e:
        C.validate(wide, C.build_program(plan, wide))
    assert "steps[2]" in str(e.value) and "min_wrinkle_spacing_mm" in str(e.value)
    plan["steps"][1]["length_mm"] = spacing - advance + 0.01
    C.validate(wide, C.build_program(plan, wide))
    # export writes a plan made for the design
    C.export(tmp_path, design, plan_for(design, [100.0, 150.0, 60.0], ["left", "left"]))
    for bad, words in [({"steps": [{"op": "jump"}]}, "plan.steps[0].op"),
                       ({"steps": [{"op": "grow", "length_mm": -3}]}, "plan.steps[0].length_mm"),
                       ({"steps": [{"op": "wrinkle", "side": "up"}]}, "plan.steps[0].side"),
                       ({"turns": 3}, "plan.steps")]:
        with pytest.raises(C.ConfigError, match=words.replace("[", r"\[").replace("]", r"\]")):
            C.build_program(bad, cfg)


def test_firmware_rules_are_the_ones_checked_on_the_host(cfg):
    bad = copy.deepcopy(cfg)
    bad["wrinkle_cycle"][1], bad["wrinkle_cycle"][2] = bad["wrinkle_cycle"][2], bad["wrinkle_cycle"][1]
    with pytest.raises(C.ConfigError, match="compensate -> induce -> bond -> retract -> advance"):
        C.validate(bad)
    bad = copy.deepcopy(cfg)
    bad["schema_version"] = 7
    with pytest.raises(C.ConfigError, match="supports 1"):
        C.validate(bad)


# -- tapes and inducer sets (tape.layers = "both": the bottom set, the top one mirrored) -------------

def _plan3d_for(design, segments_mm, tapes):
    dev = derive(design)
    return seal({"steps": dev.cycle.program_steps_tapes(segments_mm, tapes), "length_mm": float(sum(segments_mm)),
                 "turns": len(tapes), "design_hash": dev.hash, "turn_model": dev.turn_model().as_dict()})


def test_four_tape_configuration_names_each_tape_with_its_set_and_servos(tmp_path):
    design = load_design("parts/two-tape-prototype.toml", ["tape.layers=both"])
    # the bottom station stands dy upstream: the segment before a bottom wrinkle needs dy more
    plan = _plan3d_for(design, [250.0, 150.0, 300.0, 100.0], ["lower_left", "left", "lower_right"])
    paths = C.export(tmp_path, design, plan, "plan3d.json")
    config = json.loads(paths["config"].read_text())
    program = json.loads(paths["program"].read_text())
    jsonschema.validate(config, json.loads((SCHEMAS / "controller.schema.json").read_text()))
    jsonschema.validate(program, json.loads((SCHEMAS / "program.schema.json").read_text()))
    cycle = derive(design).cycle
    dy = cycle.station_offset_of("lower_left")
    assert dy == pytest.approx(142.92774, abs=1e-4)  # docs/four-tape-end-device.md
    assert config["tapes"]["lower_left"] == {"set": "bottom", "inducer_servo": "inducer_bottom",
                                             "compensation_arm": "compensation_lower_left",
                                             "compensation_servo": "compensation_lower_right",
                                             "advance_mm": round(cycle.advance_mm + dy, 6),
                                             "station_offset_mm": round(dy, 6)}
    assert "advance_mm" not in config["tapes"]["left"]  # the top tapes advance by the cycle's advance
    assert config["tapes"]["left"]["compensation_servo"] == "compensation_right"
    assert {k: config["pins"][k] for k in C.BOTTOM_PINS} == {"servo_inducer_bottom": 3,
                                                             "servo_compensation_lower_left": 10,
                                                             "servo_compensation_lower_right": 11}
    sv = config["servos"]
    # the bottom set mirrors the top one: left <-> lower_left, right <-> lower_right
    for bottom, top in C.MIRROR.items():
        assert sv[bottom]["safe_us"] == sv[top]["safe_us"]
        assert sv[bottom]["lower_left"] == sv[top]["left"] and sv[bottom]["lower_right"] == sv[top]["right"]
    assert [s.get("tape", s.get("side")) for s in program["steps"] if s["op"] == "wrinkle"] == \
        ["lower_left", "left", "lower_right"]
    applied = C.validate(config, program)
    assert applied["tapes"]["lower_right"] == ("inducer_bottom", "compensation_lower_left")
    mpc = applied["mm_per_count"]
    assert applied["advance_counts"]["left"] == applied["cycle"][-1][2]
    assert applied["advance_counts"]["lower_left"] == round((cycle.advance_mm + dy) / mpc)
    # the program feeds the plan's length by the board's own count, each wrinkle its tape's advance
    fw = C.firmware_checks()
    info = fw.program_info(program, fw.check_program(program, applied), applied)
    assert info["feed_mm"] == pytest.approx(plan["length_mm"], abs=4 * mpc)
    assert set(applied["servo_duty_ns"]) == set(C.SERVOS + C.BOTTOM_SERVOS)
    # today's two-tape configuration is unchanged but for the tapes table naming its two tapes
    top = C.build_config(load_design("parts/two-tape-prototype.toml"))
    assert sorted(top["tapes"]) == ["left", "right"] and set(top["servos"]) == set(C.SERVOS)
    assert not set(C.BOTTOM_PINS) & set(top["pins"])


def test_a_program_naming_a_tape_the_configuration_lacks_is_refused(tmp_path, design, cfg):
    plan = _plan3d_for(design, [150.0, 150.0], ["lower_left"])  # a two-tape plan naming a bottom tape
    with pytest.raises(C.ConfigError) as e:  # by config, on the host
        C.export(tmp_path, design, plan, "plan3d.json")
    assert "plan.steps[1].tape = 'lower_left': not a tape of this configuration; valid: one of left, right" in str(e.value)
    fw = C.firmware_checks()
    from vine_proto import ProtoError  # noqa: E402  (the firmware's, loaded by firmware_checks)
    applied = fw.check_config(cfg)
    prog = {"schema": C.PROGRAM_SCHEMA, "schema_version": 1, "provenance": {"design_hash": design.hash},
            "steps": [{"op": "grow", "length_mm": 150.0}, {"op": "wrinkle", "tape": "lower_left"}]}
    with pytest.raises(ProtoError) as e:  # and by the firmware
        fw.check_program(prog, applied)
    assert "steps[1].tape = 'lower_left': unknown tape: not a tape of the configuration; valid: one of 'left', 'right'" in e.value.msg
    prog["steps"][1] = {"op": "wrinkle", "tape": "left", "side": "right"}
    with pytest.raises(ProtoError, match=r"steps\[1\].side = 'right': names another tape"):
        fw.check_program(prog, applied)
    prog["steps"][1] = {"op": "wrinkle", "tape": "left", "side": "left"}
    assert fw.check_program(prog, applied)[1] == ("wrinkle", "left")
    # a tapes table naming a set the configuration has no servos for, or the wrong compensation servo
    bad = copy.deepcopy(cfg)
    bad["tapes"]["lower_left"] = {"set": "bottom", "compensation_servo": "compensation_lower_right"}
    with pytest.raises(ProtoError, match=r"tapes.lower_left.set = 'bottom': not an inducer set of this configuration; valid: 'top'"):
        fw.check_config(bad)
    bad = copy.deepcopy(cfg)
    bad["tapes"]["left"]["compensation_servo"] = "inducer"
    with pytest.raises(ProtoError, match=r"tapes.left.compensation_servo = 'inducer': not a compensation servo of the top set"):
        fw.check_config(bad)
    # a configuration without a tapes table (written before it) still has left and right
    old = copy.deepcopy(cfg)
    del old["tapes"]
    assert fw.check_config(old)["tapes"] == {"left": ("inducer", "compensation_right"),
                                             "right": ("inducer", "compensation_left")}


def test_each_bottom_servo_takes_its_own_trim(tmp_path):
    four = load_design("parts/two-tape-prototype.toml", ["tape.layers=both"])
    (tmp_path / "cal.json").write_text(json.dumps({"servo_trim_us": {"inducer": 5.0, "inducer_bottom": -12.5}}))
    sv = C.build_config(four, C.load_calibration(tmp_path / "cal.json"))["servos"]
    plain = C.build_config(four)["servos"]
    assert sv["inducer"]["safe_us"] == plain["inducer"]["safe_us"] + 5.0
    assert sv["inducer_bottom"]["safe_us"] == plain["inducer"]["safe_us"] - 12.5
    assert sv["inducer_bottom"]["lower_left"]["induce_us"] == plain["inducer"]["left"]["induce_us"] - 12.5
    assert sv["compensation_lower_left"] == plain["compensation_lower_left"]
