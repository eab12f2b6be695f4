"""`vinedesign plan`: program output, JSON keys, plot, and a table of bad inputs with their messages."""

import json
import math
import re

import pytest

from vinedesign.cli import main


def run_plan(argv, capsys):
    code = main(["plan", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_program(capsys):
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert {"steps", "length_mm", "turns", "centreline", "min_clearance_mm"} <= set(data)
    # the steps are the board program: grows net of each wrinkle's advance, so the grows plus one
    # advance per wrinkle feed exactly the plan's length
    grown = sum(s["length_mm"] for s in data["steps"] if s["op"] == "grow")
    advance = data["wrinkle_cycle"]["advance_mm"]
    assert grown + data["turns"] * advance == pytest.approx(data["length_mm"], abs=0.01)
    assert sum(data["segments_mm"]) == pytest.approx(data["length_mm"], abs=0.01)
    assert sum(s["op"] == "wrinkle" for s in data["steps"]) == data["turns"]
    assert all(s["side"] in ("left", "right") for s in data["steps"] if s["op"] == "wrinkle")
    # the tip ends inside the goal region (the 1 mm default disc), at its cheapest point
    assert math.dist(data["centreline"][-1], [1500.0, 800.0]) <= 1.0 + 1e-3
    assert data["min_clearance_mm"] is None   # no map


def test_text_and_plot_with_map(tmp_path, capsys):
    from vinedesign.plan.maps import shipped_maps
    png = tmp_path / "plan.png"
    code, out, err = run_plan(["--start", "300,400,10", "--goal", "3700,1600", "--map", str(shipped_maps()["clutter5"]),
                               "--plot", str(png), "--max-ms", "none"], capsys)
    assert code == 0, err
    assert "min clearance" in out and "wrinkle" in out
    shown = float(re.search(r"clear probability: ([0-9.]+) \(target 0.95, spread 1.5 deg; closed loop", out).group(1))
    assert shown >= 0.95
    assert "cost:" in out and "optimality gap:" in out
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("argv, code, words", [
    (["--start", "0,0,abc", "--goal", "1,1"], 2, ["--start heading_deg", "'abc'", "must be a number"]),
    (["--start", "0,0", "--goal", "1,1"], 2, ["--start", "needs 3"]),
    (["--start", "0,0,0", "--goal", "1,2,3,4"], 2, ["--goal", "2 or 3"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--alpha", "-5"], 2, ["--alpha", "positive"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--spacing", "0"], 2, ["--spacing", "positive"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--max-turns", "two"], 2, ["--max-turns", "whole number"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--planner", "astar"], 2, ["--planner", "optimal, paper"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--map", "/nonexistent.geojson"], 2, ["--map", "does not exist"]),
    (["--start", "0,0,0", "--goal", "1500,800,10", "--heading-tolerance", "0.5"], 1, ["heading_unreachable", "nearest reachable"]),
    (["--start", "0,0,0", "--goal", "100,800", "--max-turns", "2"], 1, ["turn_limit", "limit is 2"]),
    # the design is given like every command's, so --calibration no longer needs --design; a missing file is named
    (["--start", "0,0,0", "--goal", "1000,0", "--calibration", "c.json"], 2, ["c.json", "does not exist"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--streak-decrement", "0.3"], 2, ["--streak-decrement", "only with --alpha"]),
])
def test_bad_inputs(argv, code, words, capsys):
    got, out, err = run_plan(argv, capsys)
    assert got == code
    assert "Traceback" not in err
    for w in words:
        assert w in err


def test_goal_inside_obstacle_and_malformed_map(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [100, 0], [100, 100], [0, 0]]]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 0]]]}}]}))
    code, _, err = run_plan(["--start", "0,0,0", "--goal", "1000,0", "--map", str(bad)], capsys)
    assert code == 2 and "features[1]" in err and "at least 4 positions" in err
    good = tmp_path / "one.json"
    good.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "obstacle"},
         "geometry": {"type": "Polygon", "coordinates": [[[900, -100], [1100, -100], [1100, 100], [900, 100], [900, -100]]]}}]}))
    code, _, err = run_plan(["--start", "0,0,0", "--goal", "1000,0", "--map", str(good)], capsys)
    assert code == 2 and "goal" in err and "inside obstacle 0" in err


def test_alpha_conflicts_with_a_calibration(tmp_path, capsys, reference_path):
    cal = tmp_path / "cal.json"
    csv_path = reference_path.parents[1] / "studies" / "data" / "synthetic-turns.csv"
    assert main(["calibrate", str(reference_path), "--measurements", str(csv_path), "--out", str(cal)]) == 0
    capsys.readouterr()
    code, _, err = run_plan([str(reference_path), "--start", "0,0,0", "--goal", "1000,0", "--alpha", "21.44",
                             "--calibration", str(cal)], capsys)
    assert code == 2 and "--alpha" in err and "conflicts with --calibration" in err and "Traceback" not in err


def test_negative_coordinates(capsys):
    code, out, err = run_plan(["--start", "-100,0,90", "--goal", "-100,1200", "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert data["centreline"][0] == pytest.approx([-100.0, 0.0], abs=1e-6)
    assert data["centreline"][-1] == pytest.approx([-100.0, 1199.0], abs=1e-3)   # straight, 1 mm goal region


def test_json_reports_cost_terms_probability_and_gap(capsys):
    from vinedesign.plan.maps import shipped_maps
    code, out, err = run_plan(["--start", "300,400,10", "--goal", "3700,1600", "--map", str(shipped_maps()["clutter5"]),
                               "--json", "--max-ms", "none"], capsys)
    assert code == 0, err
    data = json.loads(out)
    cost = data["cost"]
    assert cost["length_mm"] == pytest.approx(data["length_mm"], abs=1e-2)
    assert cost["wrinkles_mm"] == pytest.approx(500.0 * data["turns"])
    assert cost["total_mm"] == pytest.approx(cost["length_mm"] + cost["wrinkles_mm"] + cost["streak_mm"]
                                             + cost["clearance_mm"], abs=1e-2)
    assert cost["clearance_mm"] == pytest.approx(4000.0 * (1 - data["clear_probability"]), abs=0.01)
    assert data["clear_probability_target"] == 0.95 and data["clear_probability"] >= 0.95
    assert data["spread_deg"] == 1.5
    assert 0.0 <= data["optimality_gap"] <= 0.02


def test_json_error_object_when_there_is_no_plan(capsys):
    """A blocked query prints a JSON error (reason, message, what was tried) on stdout, exit 1."""
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "100,800", "--max-turns", "2", "--json"], capsys)
    assert code == 1
    error = json.loads(out)["error"]
    assert error["reason"] == "turn_limit" and "limit is 2" in error["message"]
    from vinedesign.plan.maps import shipped_maps
    code, out, err = run_plan(["--start", "200,1000,0", "--goal", "3800,1000", "--map", str(shipped_maps()["clutter50"]),
                               "--json", "--max-ms", "30"], capsys)
    assert code == 1
    error = json.loads(out)["error"]
    assert error["reason"] in ("time_budget", "blocked")
    tried = error["tried"]
    assert tried["clear_probability"] == 0.95 and tried["spread_deg"] == 1.5 and tried["max_ms"] == 30.0
    assert tried["expansions"] >= 0 and tried["obstacles"] == 50
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1000,0", "--spacing", "0", "--json"], capsys)
    assert code == 2 and json.loads(out)["error"]["reason"] == "bad_input"


def test_cost_options_change_the_plan(capsys):
    """--turn-weight 0 lets a shorter body with more wrinkles win; the default does not."""
    argv = ["--start", "0,0,0", "--goal", "2500,900,0", "--json"]
    _, out, _ = run_plan(argv, capsys)
    default = json.loads(out)
    _, out, _ = run_plan(argv + ["--turn-weight", "0"], capsys)
    free = json.loads(out)
    assert free["cost_weights"]["turn_weight_mm"] == 0.0 and default["cost_weights"]["turn_weight_mm"] == 500.0
    assert free["length_mm"] <= default["length_mm"] + 1e-6
    assert default["turns"] <= free["turns"]


def test_plot_into_missing_folder_or_onto_a_folder_is_bad_input(tmp_path, capsys):
    argv = ["--start", "0,0,0", "--goal", "1500,800"]
    code, out, err = run_plan(argv + ["--plot", str(tmp_path / "nope" / "plan.png")], capsys)
    assert code == 2 and "does not exist" in err and "Traceback" not in err
    code, out, err = run_plan(argv + ["--plot", str(tmp_path)], capsys)
    assert code == 2 and "is a folder" in err
    assert not (tmp_path.parent / (tmp_path.name + ".png")).exists()
    code, out, err = run_plan(argv + ["--plot", str(tmp_path / "plan.pdf")], capsys)
    assert code == 2 and ".png" in err
    assert list(tmp_path.iterdir()) == []


def test_angle_options_are_merged_and_capped(capsys):
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", "--angles", "10,10,10,10", "--json"], capsys)
    assert code == 0, err   # one extra angle after merging: {21.44, 10}
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", "--angles", "10,12,14,16,18"], capsys)
    assert code == 2 and "angle_options_deg" in err and "at most 4 distinct angles" in err
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", "--angles", "10,12,14", "--max-turns", "40"], capsys)
    assert code == 2 and "words" in err and "fewer wrinkles" in err


@pytest.mark.parametrize("argv, words", [
    (["--clear-probability", "1"], ["--clear-probability", "below 1"]),
    (["--clear-probability", "x"], ["--clear-probability", "must be a number"]),
    (["--max-ms", "0"], ["--max-ms", "positive"]),
    (["--spread", "-1"], ["--spread", "at least 0"]),
    (["--clearance-weight", "-5"], ["--clearance-weight", "at least 0"]),
    (["--turn-weight", "nan"], ["--turn-weight"]),
])
def test_new_options_bad_values(argv, words, capsys):
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", *argv], capsys)
    assert code == 2 and "Traceback" not in err
    for w in words:
        assert w in err
