"""The table of bad inputs: each gets a message naming the key, the value, the rule and what is valid."""

import pytest

from vinedesign.cli import main
from vinedesign.device import design_from_dict, load_design
from vinedesign.errors import DesignError


def _set(raw, dotted, value):
    section, key = dotted.split(".")
    raw[section][key] = value


def _delete(raw, dotted):
    section, key = dotted.split(".")
    del raw[section][key]


# (case id, mutation of the reference TOML dict, expected problem key, fragments of the message)
BAD_INPUTS = [
    ("unknown key", lambda r: _set(r, "tube.flat_wdth_mm", 105.0), "tube.flat_wdth_mm",
     ["unknown key in [tube]", "did you mean 'flat_width_mm'"]),
    ("unknown section", lambda r: r.update(roller={"x": 1}), "roller", ["unknown section", "did you mean 'rollers'"]),
    ("missing key", lambda r: _delete(r, "tape.thickness_mm"), "tape.thickness_mm", ["missing", "a number in [0.01, 2]"]),
    ("missing section", lambda r: r.pop("servo"), "servo", ["section missing", "pulse_min_us"]),
    ("wrong type: string for a length", lambda r: _set(r, "rollers.core_diameter_mm", "thirty"),
     "rollers.core_diameter_mm", ["'thirty'", "must be a number, not a string", "a number in [0.01, 300]"]),
    ("wrong type: boolean", lambda r: _set(r, "tube.pressure_kpa", True), "tube.pressure_kpa",
     ["must be a number, not a boolean"]),
    ("wrong type: fraction of a tooth", lambda r: _set(r, "rollers.gear_teeth", 24.5), "rollers.gear_teeth",
     ["must be a whole number", "an integer in [6, 400]"]),
    ("wrong type: number for a string", lambda r: _set(r, "tube.material", 3), "tube.material",
     ["must be a string"]),
    ("unknown choice", lambda r: _set(r, "tube.material", "steel"), "tube.material",
     ["not a known choice", "'PVC', 'LDPE', 'TPU', 'nylon'"]),
    ("negative length", lambda r: _set(r, "rollers.length_mm", -115.0), "rollers.length_mm",
     ["-115.0", "out of range", "a number in [0.01, 2000]"]),
    ("zero length", lambda r: _set(r, "tube.wall_thickness_mm", 0.0), "tube.wall_thickness_mm",
     ["out of range", "[0.01, 5]"]),
    ("not finite", lambda r: _set(r, "frame.wall_mm", float("nan")), "frame.wall_mm", ["must be finite"]),
    ("gear that cannot mesh", lambda r: _set(r, "rollers.gear_teeth", 24), "rollers.gear_teeth",
     ["side gears mesh only if", "1.5 x 24 = 36 mm", "37.5 mm", "gear_module_mm = 1.5625 for 24 teeth"]),
    ("roller shorter than the tube", lambda r: _set(r, "rollers.length_mm", 100.0), "rollers.length_mm",
     ["rollers must be longer than the flat tube is wide", "rollers.length_mm > 105"]),
    ("undercut gear", lambda r: (_set(r, "rollers.gear_teeth", 15), _set(r, "rollers.gear_module_mm", 2.5)),
     "rollers.gear_teeth", ["needs at least 17 teeth to avoid undercut"]),
    ("rubber cannot absorb a taped wrinkle", lambda r: _set(r, "tape.thickness_mm", 1.0),
     "rollers.rubber_thickness_mm", ["taped wrinkle", "more than rollers.rubber_allowed_compression_pct (30 %)"]),
    ("nip does not seal", lambda r: (_set(r, "rollers.centre_distance_mm", 40.5), _set(r, "rollers.gear_teeth", 27)),
     "rollers.centre_distance_mm", ["air leaks through the nip", "centre_distance_mm < 38.2"]),
    ("shoulders collide", lambda r: _set(r, "rollers.rubber_thickness_mm", 8.0), "rollers.rubber_thickness_mm",
     ["shoulders", "smaller than rollers.centre_distance_mm"]),
    ("hub too big for the gear", lambda r: (_set(r, "rollers.core_diameter_mm", 33.0),
                                             _set(r, "rollers.rubber_thickness_mm", 2.5),
                                             _set(r, "rollers.gear_teeth", 17),
                                             _set(r, "rollers.gear_module_mm", 37.5 / 17),
                                             _set(r, "rollers.hub_hex_across_flats_mm", 26.0)),
     "rollers.hub_hex_across_flats_mm", ["root circle", "hub_hex_across_flats_mm <="]),
    ("servo pulses reversed", lambda r: _set(r, "servo.pulse_max_us", 400.0), "servo.pulse_max_us",
     ["must be greater than servo.pulse_min_us (500 us)"]),
    ("arm rotation beyond the servo", lambda r: _set(r, "servo.travel_deg", 20.0), "wrinkle_inducer.rotation_deg",
     ["the inducer servo turns 10 deg each way from its middle", "rest_angle_deg + rotation_deg <= 10"]),
    ("compensation beyond the servo", lambda r: _set(r, "servo.travel_deg", 50.0), "compensation_arm.rotation_deg",
     ["each compensation servo turns 25 deg each way", "rotation_deg <= 25"]),
    ("bonding crank too short for the coupler", lambda r: _set(r, "bonding_arm.bonding_crank_mm", 4.0),
     "bonding_arm.bonding_crank_mm", ["the coupler's eye (3.2 mm radius) would rub the pin", "bonding_crank_mm >= 4.9"]),
    ("cranks reach each other", lambda r: (_set(r, "bonding_arm.support_crank_mm", 40.0),
                                           _set(r, "bonding_arm.bonding_crank_mm", 40.0)),
     "bonding_arm.bonding_crank_mm", ["would reach each other", "support_crank_mm + bonding_crank_mm < 76.6551"]),
    ("coupler locks", lambda r: (_set(r, "bonding_arm.bonding_crank_mm", 5.0), _set(r, "wrinkle_inducer.rotation_deg", 40.0)),
     "bonding_arm.bonding_crank_mm", ["the coupler link locks before the support arms have turned 40 deg"]),
    ("bonding pivot too far below the nip plane", lambda r: _set(r, "bonding_arm.pivot_z_mm", -45.0),
     "bonding_arm.pivot_z_mm", ["|pivot_z_mm| < bonding_arm.length_mm (40)"]),
    ("tape too wide", lambda r: _set(r, "tape.width_mm", 60.0), "tape.width_mm", ["tape.width_mm < 52.5"]),
    ("not a D-shaft", lambda r: _set(r, "roller_motor.shaft_flat_mm", 1.0), "roller_motor.shaft_flat_mm",
     ["1.5 < shaft_flat_mm < 3"]),
    ("coupling deeper than the shaft", lambda r: _set(r, "rollers.motor_coupling_depth_mm", 12.0),
     "rollers.motor_coupling_depth_mm", ["roller_motor.shaft_length_mm = 10"]),
    ("chord error too coarse", lambda r: _set(r, "print_fit.chord_error_mm", 0.5), "print_fit.chord_error_mm",
     ["chord_error_mm <= 0.375"]),
    ("clearance as big as a wall", lambda r: _set(r, "print_fit.clearance_mm", 1.5), "print_fit.clearance_mm",
     ["clearance_mm < min_wall_mm (1.2)"]),
]


@pytest.mark.parametrize("case, mutate, key, fragments", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_gets_a_message(reference_raw, case, mutate, key, fragments):
    mutate(reference_raw)
    with pytest.raises(DesignError) as err:
        design_from_dict(reference_raw, "bad.toml")
    problems: dict[str, str] = {}
    for p in err.value.problems:
        problems[p.key] = problems.get(p.key, "") + str(p) + "\n"
    assert key in problems, f"{case}: expected a problem on {key}, got {list(problems)}"
    message = str(err.value)
    assert message.startswith("invalid design in bad.toml")
    for fragment in fragments:
        assert fragment in problems[key], f"{case}: {fragment!r} not in {problems[key]!r}"
    assert "valid:" in problems[key]


def test_all_problems_are_reported_at_once(reference_raw):
    _set(reference_raw, "tube.wall_thickness_mm", -1.0)
    _set(reference_raw, "servo.model", 5)
    _set(reference_raw, "frame.bogus_mm", 1.0)
    with pytest.raises(DesignError) as err:
        design_from_dict(reference_raw)
    assert {p.key for p in err.value.problems} == {"tube.wall_thickness_mm", "servo.model", "frame.bogus_mm"}


def test_file_problems(tmp_path):
    with pytest.raises(DesignError, match="the design file does not exist"):
        load_design(tmp_path / "nope.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[tube\nflat_width_mm = 105")
    with pytest.raises(DesignError, match="not valid TOML"):
        load_design(broken)


def test_command_line_exits_2_without_traceback(reference_path, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["build", str(reference_path), "--set", "rollers.gear_teeth=24", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert "rollers.gear_teeth = 24" in err and "valid:" in err
    assert not out.exists()  # nothing written


def test_command_line_rejects_malformed_override(reference_path, tmp_path, capsys):
    code = main(["build", str(reference_path), "--set", "rollers.core_diameter_mm", "--out", str(tmp_path)])
    assert code == 2
    assert "an override must look like section.key=value" in capsys.readouterr().err
