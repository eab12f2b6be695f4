"""The 3D chain, as a user runs it: design -> ``plan3d`` to a 3D goal -> ``config --plan`` -> the
simulated board runs the program -> the board's own log is replayed in 3D (bend3d) and its servo
trace is read back.

For the two-tape reference and the four-tape design (``tape.layers = both``), in free space and
round a box: the tip the board's feed and wrinkles produce lands within the plan's goal
tolerance, the tube fed is the plan's ``length_mm`` within one encoder count per step, the
wrinkles are on the plan's tapes and land at the plan's bends, and for each wrinkle exactly the
tape's inducer servo and its compensation servo (controller.json ``tapes``) leave their safe
pulse. The board runs the firmware under the MicroPython unix port in real time, so the designs
run fast (``--set``; no geometry changes), as in tests/test_end_to_end.py.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import QUICK_DRIVE, cli_json, sets

from vinedesign.cli import main
from vinedesign.controller.sim import SimBoard
from vinedesign.device import derive, load_design
from vinedesign.plan3d.document import replay_plan3d
from vinedesign.plan3d.scene import Scene

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

#: Short servo moves, and the quick drive (conftest.QUICK_DRIVE): the planar end-to-end test keeps
#: the reference drive for its reference design.
FAST = QUICK_DRIVE + ["operation.compensate_ms=50", "operation.induce_ms=50", "operation.bond_ms=50",
                      "operation.retract_ms=50"]
BOX = "900,-150,-150,1200,150,150"
#: How far the roller may run past a move's last count: the firmware's encoder interrupt cuts the
#: motor at the edge that reaches the target (controller/README.md), and the simulated roller has
#: no inertia, so nothing beyond the one count per step of rounding (as tests/test_end_to_end.py).
#: Before that stop, a loaded machine let it coast 0.04-0.21 mm past a move.
COAST_MM = 0.0
CASES = {
    # name: (design overrides, start, goal, boxes)
    "two tapes, free space": ([], "0,0,0,0,0", "1500,300,350", []),
    "four tapes, free space": (["tape.layers=both"], "0,0,0,0,0", "1500,-300,-400", []),
    "four tapes, round a box": (["tape.layers=both"], "0,0,0,0,0", "2400,0,0", [BOX]),
}
#: Which servos move for a wrinkle on each tape (the pulse leaves its safe value), by name.
EXPECTED_SERVOS = {"left": {"inducer", "compensation_right"}, "right": {"inducer", "compensation_left"},
                   "lower_right": {"inducer_bottom", "compensation_lower_left"},
                   "lower_left": {"inducer_bottom", "compensation_lower_right"}}


def servo_episodes(trace_path, config: dict) -> list[set[str]]:
    """The servos that left their safe pulse in each stretch of the trace where any servo did.

    One wrinkle's compensate, induce and bond states run back to back and its retract brings every
    servo back to safe, so each stretch is one wrinkle."""
    servo_of_pin = {g: name[len("servo_"):] for name, g in config["pins"].items() if name.startswith("servo_")}
    safe_ns = {name: int(round(sv["safe_us"] * 1000)) for name, sv in config["servos"].items()}
    duty: dict[str, int] = {}
    episodes: list[set[str]] = []
    current: set[str] | None = None
    for line in trace_path.read_text().splitlines():
        row = json.loads(line)
        if row["what"] == "duty_ns" and row["pin"] in servo_of_pin:
            duty[servo_of_pin[row["pin"]]] = row["v"]
        elif row["what"] == "loop":
            moved = {n for n, v in duty.items() if v != safe_ns[n]}
            if moved:
                current = moved if current is None else current | moved
            elif current is not None:
                episodes.append(current)
                current = None
    return episodes


@pytest.mark.parametrize("name", list(CASES))
def test_a_3d_plan_run_on_the_board_lands_on_its_goal(tmp_path, name):
    over, start, goal, boxes = CASES[name]
    over = over + FAST
    design = load_design(None, over)
    device = derive(design)
    args = ["plan3d", *sets(over), "--start", start, "--goal", goal, *[f"--box={b}" for b in boxes], "--json"]
    plan = cli_json(args)
    assert plan["format"] == "vinedesign-plan3d" and plan["design_hash"] == design.hash and plan["turns"] >= 1
    assert plan["turn_model"]["id"] == device.turn_model().id
    if "four" in name:
        assert any(t.startswith("lower_") for t in plan["tapes"])  # the bottom set is used
    (tmp_path / "plan3d.json").write_text(json.dumps(plan))
    cfg = cli_json(["config", *sets(over), "--plan", str(tmp_path / "plan3d.json"), "--out", str(tmp_path / "ctl"),
                    "--json"])
    assert cfg["design_hash"] == design.hash
    config = json.loads((tmp_path / "ctl" / "controller.json").read_text())
    program = json.loads((tmp_path / "ctl" / "program.json").read_text())
    trace = tmp_path / "trace.jsonl"
    full_duty = device.drive.no_load_feed_mm_per_s / device.drive.mm_per_count  # counts/s at 100 % duty
    with SimBoard(counts_per_s=round(full_duty), trace=trace) as board:
        port = board.address
        assert main(["push", str(tmp_path / "ctl"), "--port", port]) == 0
        log = cli_json(["run", "--port", port, "--json", "--max-seconds", "120"])
    events = log["events"]
    assert "done" in log, events[-3:]
    mpc = device.drive.mm_per_count
    n_steps = len(program["steps"])
    # the tube fed is the plan's length, within one encoder count per step plus one move's coast
    # past its last count (COAST_MM)
    fed = log["done"]["grown_mm"]
    print(f"{name}: fed {fed:.3f} mm, the plan says {plan['length_mm']:.3f} mm")
    assert abs(fed - plan["length_mm"]) <= n_steps * mpc + COAST_MM, (fed, plan["length_mm"])
    # the board's log: the feed at the start of each wrinkle step and its tape, then the total
    wrinkles = [(e["grown_mm"], e["arg"]) for e in events if e["ev"] == "step" and e["op"] == "wrinkle"]
    tapes = [t for _, t in wrinkles]
    assert tapes == plan["tapes"]
    body = replay_plan3d(plan, [f for f, _ in wrinkles], tapes, fed, device.cycle)
    assert len(body.bends_mm) == plan["turns"]
    # where each wrinkle landed along the body: at the plan's bend, within the counts fed per step
    # plus one move's coast (a wrinkle right after another's advance has no grow between them to
    # take the cumulative target back)
    planned_bends = np.cumsum(plan["segments_mm"])[:-1]
    print(f"{name}: bends off the plan's by at most {np.max(np.abs(np.subtract(body.bends_mm, planned_bends))):.3f} mm")
    assert np.allclose(body.bends_mm, planned_bends, atol=n_steps * mpc + COAST_MM)
    assert np.allclose(body.bends_deg, plan["bends_deg"], atol=1e-6)
    # the tip lands within the plan's goal tolerance
    g = [float(v) for v in goal.split(",")]
    miss = math.dist(body.tip_xyz, g)
    print(f"{name}: {plan['turns']} wrinkles on {plan['tapes']}, {fed:.1f} mm fed, tip misses the goal by {miss:.3f} mm")
    assert miss <= plan["goal_tolerance_mm"], miss
    # and points where the plan's tip points (the same bends on the same tapes)
    yaw, pitch = body.tip_yaw_pitch_deg
    assert yaw == pytest.approx(plan["tip"]["yaw_deg"], abs=1e-3) and pitch == pytest.approx(plan["tip"]["pitch_deg"], abs=1e-3)
    # round a box: the body the board grew keeps clear of it (fcl capsules, as the planner measures)
    if boxes:
        scene = Scene()
        for k, b in enumerate(boxes):
            c = [float(v) for v in b.split(",")]
            scene.add_box(c[:3], c[3:], f"box {k}")
        clearance = scene.body_clearance_mm(body.centreline, device.body_width_mm / 2)
        assert clearance >= plan["min_clearance_mm"] - 0.05 and clearance > 0.0, clearance
    # the servo trace: for each wrinkle exactly its tape's inducer set's servo and compensation servo moved
    episodes = servo_episodes(trace, config)
    assert len(episodes) == len(tapes), episodes
    for tape, moved in zip(tapes, episodes):
        row = config["tapes"][tape]
        assert moved == {row["inducer_servo"], row["compensation_servo"]} == EXPECTED_SERVOS[tape], (tape, moved)
