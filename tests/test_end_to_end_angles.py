"""Issue 22 end to end: a plan with mixed angles -> config -> push -> run on the simulated board ->
the board's log replayed through the model (each wrinkle's turn from the pulse the board drove)
ends within 1 mm of the goal; each wrinkle's pulse is the one the plan's rotation needs.
"""

from __future__ import annotations

import json
import math

import pytest

from conftest import cli_json, sets

from vinedesign.cli import main
from vinedesign.controller.sim import SimBoard
from vinedesign.device import derive, load_design
from vinedesign.model.angle import inducer_pulse_us, rotation_of_pulse_deg, turns_of_rotations_deg
from vinedesign.model.cycle import replay
from vinedesign.model.turns import TurnModel

FAST = ["operation.growth_speed_mm_per_s=150", "operation.compensate_ms=50", "operation.induce_ms=50",
        "operation.bond_ms=50", "operation.retract_ms=50", "wrinkle_inducer.rotation_min_deg=5"]
START, GOAL = "0,0,0", "1000,-1500"


def test_mixed_angles_plan_config_and_program(tmp_path):
    """The host side alone (fast): the plan's rotations become pulses the board's own rules accept."""
    over = sets(FAST)
    design = load_design(None, FAST)
    plan = cli_json(["plan", *over, "--start", START, "--goal", GOAL, "--angle-step", "1", "--json"])
    rots = [st["rotation_deg"] for st in plan["steps"] if st["op"] == "wrinkle"]
    assert len(set(round(r, 3) for r in rots)) >= 2, rots   # mixed angles
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    cli_json(["config", *over, "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl"), "--json"])
    program = json.loads((tmp_path / "ctl" / "program.json").read_text())
    config = json.loads((tmp_path / "ctl" / "controller.json").read_text())
    steps = [st for st in program["steps"] if st["op"] == "wrinkle"]
    assert [st["rotation_deg"] for st in steps] == pytest.approx(rots, abs=1e-6)
    assert [st["inducer_us"] for st in steps] == [float(inducer_pulse_us(design, r)) for r in rots]
    assert config["turn"]["rotation_range_deg"] == [5.0, 15.0]
    # a pulse that is not its rotation's, or a rotation out of the range, is refused by the board's rules
    from vinedesign.controller.config import firmware_checks
    fw = firmware_checks()
    applied = fw.check_config(config)
    fw.check_program(program, applied)
    bad = json.loads(json.dumps(program))
    next(st for st in bad["steps"] if st["op"] == "wrinkle")["inducer_us"] += 1.0
    with pytest.raises(Exception, match="inducer_us"):
        fw.check_program(bad, applied)
    bad = json.loads(json.dumps(program))
    next(st for st in bad["steps"] if st["op"] == "wrinkle")["rotation_deg"] = 16.0
    with pytest.raises(Exception, match="rotation_deg"):
        fw.check_program(bad, applied)


@pytest.mark.slow
def test_mixed_angles_run_on_the_board_land_on_the_goal(tmp_path):
    over = sets(FAST)
    design = load_design(None, FAST)
    device = derive(design)
    # half a millimetre of the 1 mm for the plan: the pulses are rounded to 0.1 us (up to 0.005 deg of
    # rotation, 0.007 deg of turn: 0.2 mm over this body) and the feed to whole encoder counts
    plan = cli_json(["plan", *over, "--start", START, "--goal", GOAL, "--angle-step", "1", "--goal-tolerance", "0.5",
                     "--json"])
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    cli_json(["config", *over, "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl"), "--json"])
    full_duty = device.drive.no_load_feed_mm_per_s / device.drive.mm_per_count
    with SimBoard(counts_per_s=round(full_duty)) as board:
        port = board.address
        assert main(["push", str(tmp_path / "ctl"), "--port", port]) == 0
        log = cli_json(["run", "--port", port, "--json", "--max-seconds", "120"])
    events = log["events"]
    wrinkles = [e for e in events if e["ev"] == "step" and e["op"] == "wrinkle"]
    planned = [st for st in plan["steps"] if st["op"] == "wrinkle"]
    # each wrinkle's pulse as the board drove it (ns) is the one the plan's rotation needs
    assert [e["inducer_ns"] for e in wrinkles] == [round(float(inducer_pulse_us(design, st["rotation_deg"])) * 1000)
                                                   for st in planned]
    rotations = rotation_of_pulse_deg(design, [e["inducer_ns"] / 1000.0 for e in wrinkles])
    model = TurnModel.from_dict(plan["turn_model"])
    sides = [e["arg"] for e in wrinkles]
    angles = turns_of_rotations_deg(design, model, sides, rotations)
    body = replay([e["grown_mm"] for e in wrinkles], sides, log["done"]["grown_mm"], device.cycle, model,
                  start_xy=(0.0, 0.0), start_heading_deg=0.0, angles_deg=angles)
    gx, gy = (float(v) for v in GOAL.split(","))
    assert math.dist(body.tip_xy, (gx, gy)) <= 1.0
    assert math.dist(body.tip_xy, (plan["tip"]["x_mm"], plan["tip"]["y_mm"])) <= 0.5   # what the board added


@pytest.mark.slow
def test_drive_wrinkles_at_a_chosen_rotation(tmp_path):
    """``drive``'s scripted ``wrinkle TAPE ROTATION_DEG``: the pulse from the board's own configuration;
    a rotation out of the range gets a message naming the range, and the session goes on."""
    import io

    from test_controller_cli import NO_LOAD_COUNTS_PER_S, cli, fast

    from vinedesign.commands import controller as command  # noqa: F401  (cli parses its commands)

    design_args = fast(["parts/two-tape-prototype.toml", "--set", "wrinkle_inducer.rotation_min_deg=5"])
    out = tmp_path / "ctl"
    assert cli(["config"] + design_args + ["--out", str(out)])[0] == 0
    design = load_design(None, ["wrinkle_inducer.rotation_min_deg=5"])
    with SimBoard(counts_per_s=NO_LOAD_COUNTS_PER_S) as board:
        assert cli(["push", str(out), "--port", board.address])[0] == 0
        keys = io.StringIO("g 130\nwait 20\nwrinkle left 8\nwait 20\nwrinkle right 30\nq\n")
        code, text = cli(["drive", "--port", board.address], stdin=keys)
    assert code == 0 and "Traceback" not in text, text
    assert f"wrinkle left at rotation 8 deg ({float(inducer_pulse_us(design, 8.0)):g} us)" in text, text
    assert "not a rotation for this board: '30'" in text and "[5, 15] deg" in text, text


@pytest.mark.slow
def test_mixed_bends_3d_run_on_the_board_land_on_the_goal(tmp_path):
    """plan3d --angle-step -> config -> push -> run on the simulated board -> the log replayed in 3D
    with each wrinkle's bend from the pulse the board drove ends within 1 mm of the goal."""
    from vinedesign.model.bend3d import calibrated_bend_deg
    from vinedesign.model.cycle import replay3d
    from vinedesign.plan3d.device import device_from_design

    over = sets(FAST)
    design = load_design(None, FAST)
    device = derive(design)
    goal = (800.0, -150.0, 300.0)
    plan = cli_json(["plan3d", *over, "--start", "0,0,0,0", "--goal", ",".join(f"{v:g}" for v in goal),
                     "--turn-weight", "500", "--angle-step", "1", "--goal-tolerance", "0.5", "--json"])
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    cli_json(["config", *over, "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl"), "--json"])
    full_duty = device.drive.no_load_feed_mm_per_s / device.drive.mm_per_count
    with SimBoard(counts_per_s=round(full_duty)) as board:
        assert main(["push", str(tmp_path / "ctl"), "--port", board.address]) == 0
        log = cli_json(["run", "--port", board.address, "--json", "--max-seconds", "120"])
    wrinkles = [e for e in log["events"] if e["ev"] == "step" and e["op"] == "wrinkle"]
    planned = [st for st in plan["steps"] if st["op"] == "wrinkle"]
    assert [e["inducer_ns"] for e in wrinkles] == [round(float(inducer_pulse_us(design, st["rotation_deg"])) * 1000)
                                                   for st in planned]
    rotations = rotation_of_pulse_deg(design, [e["inducer_ns"] / 1000.0 for e in wrinkles])
    tapes = [e["arg"] for e in wrinkles]
    model = device.turn_model(None)
    bends = calibrated_bend_deg(turns_of_rotations_deg(design, model, tapes, rotations), design.tape.angle_deg,
                                design.model.planar_projection)
    dev3 = device_from_design(device)
    body = replay3d([e["grown_mm"] for e in wrinkles], tapes, log["done"]["grown_mm"], device.cycle,
                    dict(dev3.tapes), dev3.bend_by_streak_deg, bends_deg=bends)
    assert math.dist(body.centreline[-1], goal) <= 1.0
