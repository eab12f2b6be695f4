"""The whole chain, as a user runs it: design -> plan on a shipped map -> config -> the simulated
board runs the program -> the board's own log is replayed through the one turn model.

For the reference design and two others, the tip the board's feed and wrinkles produce must land
within the plan's goal tolerance, the body must keep the plan's clearance from every obstacle
(shapely, on the map's own polygons), and the tube fed must equal the plan's ``length_mm`` within
one encoder count per step. The board runs the firmware under the MicroPython unix port
(``vinedesign.controller.sim.SimBoard``) in real time, so the designs run fast: 150 mm/s growth and
50 ms cycle steps (``--set``), which change no geometry.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely.geometry as sg

from conftest import QUICK_DRIVE, cli_json, sets

from vinedesign.cli import main
from vinedesign.controller.sim import SimBoard
from vinedesign.device import load_design
from vinedesign.device import derive
from vinedesign.model.cycle import replay
from vinedesign.model.turns import TurnModel
from vinedesign.plan.maps import load_map

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

MAP = Path("vinedesign/plan/maps/clutter5.json")
FAST = ["operation.growth_speed_mm_per_s=150", "operation.compensate_ms=50", "operation.induce_ms=50",
        "operation.bond_ms=50", "operation.retract_ms=50"]
DESIGNS = {
    "reference": [],
    "shallow turn": ["wrinkle_inducer.rotation_deg=11"] + QUICK_DRIVE,
    "long arms, pivots further upstream": ["wrinkle_inducer.support_arm_length_mm=80",
                                          "wrinkle_inducer.pivot_y_mm=-110"] + QUICK_DRIVE,
}
START, GOAL = "700,250,0", "1900,850"


@pytest.mark.parametrize("name", list(DESIGNS))
def test_a_plan_run_on_the_board_lands_on_its_goal(tmp_path, name):
    over = sets(FAST + DESIGNS[name])
    design = load_design(None, FAST + DESIGNS[name])
    device = derive(design)
    plan = cli_json(["plan", *over, "--map", str(MAP), "--start", START, "--goal", GOAL, "--json"])
    assert plan["design_hash"] == design.hash and plan["turns"] >= 1
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    cfg = cli_json(["config", *over, "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl"), "--json"])
    assert cfg["design_hash"] == design.hash
    full_duty = device.drive.no_load_feed_mm_per_s / device.drive.mm_per_count  # counts/s at 100 % duty
    with SimBoard(counts_per_s=round(full_duty)) as board:
        port = board.address
        assert main(["push", str(tmp_path / "ctl"), "--port", port]) == 0
        log = cli_json(["run", "--port", port, "--json", "--max-seconds", "120"])
    events = log["events"]
    mpc = device.drive.mm_per_count
    program = json.loads((tmp_path / "ctl" / "program.json").read_text())
    n_steps = len(program["steps"])
    # the tube fed is the plan's length, within one encoder count per step
    fed = log["done"]["grown_mm"]
    assert abs(fed - plan["length_mm"]) <= n_steps * mpc + 1e-9, (fed, plan["length_mm"])
    # the board's log: the feed at the start of each wrinkle step, then the total
    wrinkles = [(e["grown_mm"], e["arg"]) for e in events if e["ev"] == "step" and e["op"] == "wrinkle"]
    assert [s for _, s in wrinkles] == [st["side"] for st in plan["steps"] if st["op"] == "wrinkle"]
    model = TurnModel.from_dict(plan["turn_model"])
    body = replay([f for f, _ in wrinkles], [s for _, s in wrinkles], fed, device.cycle, model,
                  start_xy=(700.0, 250.0), start_heading_deg=0.0)
    assert len(body.bends_mm) == plan["turns"]
    # where each wrinkle landed along the body: at the plan's bend, within the counts fed per step
    planned_bends = np.cumsum(plan["segments_mm"])[:-1]
    assert np.allclose(body.bends_mm, planned_bends, atol=n_steps * mpc)
    # the tip lands within the plan's goal tolerance (1 mm)
    gx, gy = (float(v) for v in GOAL.split(","))
    assert math.dist(body.tip_xy, (gx, gy)) <= 1.0
    # the body keeps the plan's clearance from every obstacle, measured on the map's polygons
    wmap = load_map(MAP)
    line = sg.LineString(body.centreline)
    clearance = min(line.distance(o) for o in wmap.obstacles) - device.body_width_mm / 2
    assert clearance >= plan["min_clearance_mm"] - 0.05
    assert clearance >= 0.0
