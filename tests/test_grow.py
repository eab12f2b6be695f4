"""The closed loop through the whole chain: `vinedesign grow` plans, drives a board, measures the
tip in rendered camera frames, learns the turn model and replans after every wrinkle, until the
tip is in the goal region; the simulated table owns the truth and judges the run.

Two boards: the in-process model of the firmware's feed arithmetic (quick), and the real firmware
on the simulated board (``controller-sim``, in real time, with a fast drive and short cycle steps
that change no geometry). The success criterion is the issue's: the TRUE tip inside a 30 mm goal
region, and the TRUE body never within its radius of an obstacle or the bounds.
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from conftest import QUICK_DRIVE, sets

from vinedesign.cli import main, make_parser
from vinedesign.commands.plan import build_problem
from vinedesign.controller.sim import SimBoard
from vinedesign.device import derive, load_design
from vinedesign.loop.board import ModelBoard
from vinedesign.loop.grow import RunLog, grow_loop, in_region
from vinedesign.loop.measure import ManualMeasure
from vinedesign.loop.montecarlo import closed_loop_trial, open_loop_plan, open_loop_trial, sim_truth
from vinedesign.loop.world import SimTable
from vinedesign.controller.config import build_config, validate
from vinedesign.plan.geometry import Pose
from vinedesign.plan.maps import load_map

MAPS = Path(__file__).resolve().parents[1] / "vinedesign" / "plan" / "maps"
CLUTTER15 = MAPS / "clutter15.json"
QUERY = ["--start", "200,1000,0", "--goal", "3800,1000"]
#: Short cycle steps for the real-time board (50 ms each instead of 0.4-0.6 s): no geometry changes.
FAST_CYCLE = ["operation.compensate_ms=50", "operation.induce_ms=50", "operation.bond_ms=50", "operation.retract_ms=50"]


def run_cli(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(args)
    return code, buf.getvalue()


def read_log(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def check_run(summary: dict, records: list[dict], wmap) -> None:
    """What every successful run must show, from its JSON summary and its log."""
    truth = summary["simulated_truth"]
    assert summary["reached"] and truth["success"], summary
    assert truth["tip_error_mm"] <= 30.0
    assert truth["clearance_mm"] >= 0.0
    kinds = {r["kind"] for r in records}
    assert {"start", "plan", "board", "frame", "measure", "turn", "end"} <= kinds
    # the measured tip at the end agrees with the true tip (the tracker never read it)
    tip, ttip = summary["tip"], truth["tip"]
    assert math.dist((tip["x_mm"], tip["y_mm"]), (ttip["x_mm"], ttip["y_mm"])) < 8.0
    # one replan after every wrinkle; each observed turn is in the log
    assert summary["wrinkles"] == len(truth["true_angles_deg"]) == sum(r["kind"] == "turn" for r in records)
    assert summary["replan_ms"]["count"] >= summary["wrinkles"]
    # the observed turns are the true ones within the tracker's heading error (two headings each)
    observed = [r["observed_deg"] for r in records if r["kind"] == "turn"]
    assert np.allclose(observed, truth["true_angles_deg"], atol=2.0)
    # the tube the board fed (its own log) is what the table grew
    fed = sum(r["event"]["grown_mm"] for r in records if r["kind"] == "board" and r["event"]["ev"] == "done")
    assert fed == pytest.approx(truth["fed_mm"], abs=1e-3) and fed == pytest.approx(summary["fed_mm"], abs=1e-3)


def test_grow_reaches_the_goal_through_clutter15_on_the_model_board(tmp_path):
    """The shipped map's own query, which has no open-loop plan at 95 %: closed loop, it succeeds."""
    log, plot = tmp_path / "run.jsonl", tmp_path / "run.png"
    code, out = run_cli(["grow", "--map", str(CLUTTER15), *QUERY, "--port", "model", "--camera", "sim",
                         "--seed", "3", "--log", str(log), "--plot", str(plot), "--replan-ms", "1000", "--json"])
    summary = json.loads(out)
    assert code == 0, summary
    check_run(summary, read_log(log), load_map(CLUTTER15))
    assert plot.stat().st_size > 20_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the online model learned the table's bias: nominal 22.08 deg, true first turn 21.5 deg
    est = summary["turn_model_estimate"]
    assert est["turns"] == summary["wrinkles"] >= 3
    assert abs(est["base_deg"] - 21.5) < abs(22.08 - 21.5) + 2 * est["base_std_deg"]


def test_open_loop_has_no_plan_where_the_closed_loop_succeeds():
    device = derive(load_design(None, []))
    wmap = load_map(CLUTTER15)
    args = ["grow", *QUERY, "--port", "model", "--camera", "sim", "--goal-tolerance", "30"]
    problem = build_problem(make_parser().parse_args(args), device)
    assert problem.risk_model == "closed_loop"
    assert open_loop_plan(problem, wmap) is None
    applied = validate(build_config(device.design))
    truth = sim_truth(problem.turn_model)
    t = open_loop_trial(None, problem, wmap, device, truth, 0, applied=applied)
    assert not t.success and t.reason == "no open-loop plan"
    # planner-only closed-loop runs (the truth plus tracker-sized noise), a few seeds
    trials = [closed_loop_trial(problem, wmap, device, truth, seed, camera=False, replan_ms=1000.0, applied=applied)
              for seed in range(3)]
    assert all(t.success for t in trials), [t.reason for t in trials]


@pytest.mark.slow
def test_grow_on_the_real_firmware(tmp_path):
    """The loop on the real firmware (MicroPython unix port, in real time): config -> push -> grow."""
    over = FAST_CYCLE + QUICK_DRIVE
    device = derive(load_design(None, over))
    assert main(["config", *sets(over), "--out", str(tmp_path / "ctl")]) == 0
    log = tmp_path / "run.jsonl"
    full_duty = device.drive.no_load_feed_mm_per_s / device.drive.mm_per_count
    with SimBoard(counts_per_s=round(full_duty)) as board:
        assert main(["push", str(tmp_path / "ctl"), "--port", board.address]) == 0
        code, out = run_cli(["grow", *sets(over), "--map", str(CLUTTER15), *QUERY, "--port", board.address,
                             "--camera", "sim", "--seed", "5", "--log", str(log), "--replan-ms", "1000", "--json"])
    summary = json.loads(out)
    assert code == 0, summary
    records = read_log(log)
    check_run(summary, records, load_map(CLUTTER15))
    # the board's own events: each job a live one, every wrinkle on a tape of the board
    events = [r["event"] for r in records if r["kind"] == "board"]
    assert {e.get("source") for e in events if e["ev"] == "step"} == {"live"}
    assert {e["arg"] for e in events if e["ev"] == "step" and e["op"] == "wrinkle"} <= {"left", "right"}


def test_grow_refuses_a_board_of_another_design(tmp_path):
    assert main(["config", "--out", str(tmp_path / "ctl")]) == 0
    with SimBoard() as board:
        assert main(["push", str(tmp_path / "ctl"), "--port", board.address]) == 0
        code, _ = run_cli(["grow", "--set", "operation.growth_speed_mm_per_s=12", *QUERY, "--port", board.address,
                           "--camera", "sim"])
    assert code == 2


@pytest.mark.parametrize("args, message", [
    (["--camera", "/nonexistent/frames"], "--camera"),
    (["--camera", "manual", "--truth-spread", "2"], "only with --camera sim"),
    (["--camera", "sim", "--frames", "0"], "--frames"),
    (["--camera", "sim", "--goal-tolerance", "-1"], "--goal-tolerance"),
    (["--camera", "sim", "--replan-ms", "x"], "--replan-ms"),
    (["--camera", "sim", "--plot", "out.txt"], "--plot"),
])
def test_grow_bad_input_names_the_option(args, message, capsys):
    code = main(["grow", *QUERY, "--port", "model", *args])
    assert code == 2
    assert message in capsys.readouterr().err


def test_grow_with_typed_poses(tmp_path):
    """--camera manual: the user types each pose (here read from the table with a tape-measure error)."""
    device = derive(load_design(None, []))
    problem = build_problem(make_parser().parse_args(["grow", "--start", "0,0,0", "--goal", "1500,400", "--port",
                                                      "model", "--camera", "manual"]), device)
    world = SimTable(problem.start, sim_truth(problem.turn_model), device.cycle, None, seed=4)
    board = ModelBoard(validate(build_config(device.design)))
    board.listeners.append(world.on_event)
    rng = np.random.default_rng(0)

    def typed():
        while True:
            t = world.tip()
            yield f"{t.x_mm + rng.normal(0, 3):.1f}, {t.y_mm + rng.normal(0, 3):.1f}, {t.heading_deg + rng.normal(0, 0.5):.2f}\n"

    prompts = []
    log = RunLog(tmp_path / "r.jsonl")
    result = grow_loop(problem, None, device.cycle, board, ManualMeasure(typed(), prompt=prompts.append, std_mm=3.0,
                                                                          std_deg=0.5), log=log)
    assert result.reached and math.dist(world.tip().xy, (1500.0, 400.0)) <= 30.0
    # a pose typed after every wrinkle (and after a last straight run, when the plan ends with one)
    kinds = [r["kind"] for r in log.records if r["kind"] in ("measure", "board")]
    assert len(prompts) == kinds.count("measure") >= result.wrinkles >= 1
    assert all(r["source"] == "manual" for r in log.records if r["kind"] == "measure")
    assert in_region(Pose(1510.0, 400.0, 0.0), problem) and not in_region(Pose(1540.0, 400.0, 0.0), problem)


def test_config_of_a_closed_loop_plan_says_what_running_it_blind_means(tmp_path, capsys):
    code, out = run_cli(["plan", "--map", str(CLUTTER15), *QUERY, "--json"])
    plan = json.loads(out)
    assert code == 0 and plan["risk_model"] == "closed_loop" and plan["open_loop_clear_probability"] < 0.95
    (tmp_path / "plan.json").write_text(out)
    assert main(["config", "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl")]) == 0
    err = capsys.readouterr().err
    assert "run blind by 'vinedesign run' it is" in err and f"{plan['open_loop_clear_probability']:.4f}" in err
    assert main(["config", "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl2"), "--json"]) == 0
    assert "vinedesign grow" in json.loads(capsys.readouterr().out)["note"]
