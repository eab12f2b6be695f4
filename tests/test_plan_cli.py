"""`vinedesign plan`: program output, JSON keys, plot, and a table of bad inputs with their messages."""

import argparse
import json

import pytest

from vinedesign.plan import command


def run_plan(argv, capsys):
    parser = argparse.ArgumentParser(prog="vinedesign")
    sub = parser.add_subparsers(dest="command")
    command.add_parser(sub)
    args = parser.parse_args(["plan", *argv])
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_program(capsys):
    code, out, err = run_plan(["--start", "0,0,0", "--goal", "1500,800", "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert {"steps", "length_mm", "turns", "centreline", "min_clearance_mm"} <= set(data)
    grown = sum(s["length_mm"] for s in data["steps"] if s["op"] == "grow")
    assert grown == pytest.approx(data["length_mm"], abs=0.01)
    assert sum(s["op"] == "wrinkle" for s in data["steps"]) == data["turns"]
    assert all(s["side"] in ("left", "right") for s in data["steps"] if s["op"] == "wrinkle")
    assert data["centreline"][-1] == pytest.approx([1500.0, 800.0], abs=1e-3)
    assert data["min_clearance_mm"] is None   # no map


def test_text_and_plot_with_map(tmp_path, capsys):
    from vinedesign.plan.maps import shipped_maps
    png = tmp_path / "plan.png"
    code, out, err = run_plan(["--start", "300,400,10", "--goal", "3700,1600", "--map", str(shipped_maps()["clutter5"]),
                               "--plot", str(png), "--max-ms", "none"], capsys)
    assert code == 0, err
    assert "min clearance" in out and "wrinkle" in out
    assert "clear probability: 0.95" in out and "(target 0.95, spread 1.5 deg)" in out
    assert "cost:" in out and "optimality gap:" in out
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("argv, code, words", [
    (["--start", "0,0,abc", "--goal", "1,1"], 2, ["--start heading_deg", "'abc'", "not a number"]),
    (["--start", "0,0", "--goal", "1,1"], 2, ["--start", "needs 3"]),
    (["--start", "0,0,0", "--goal", "1,2,3,4"], 2, ["--goal", "2 or 3"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--alpha", "-5"], 2, ["--alpha", "positive"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--spacing", "0"], 2, ["--spacing", "positive"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--max-turns", "two"], 2, ["--max-turns", "whole number"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--planner", "astar"], 2, ["--planner", "optimal, paper"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--map", "/nonexistent.geojson"], 2, ["--map", "cannot read"]),
    (["--start", "0,0,0", "--goal", "1500,800,10", "--heading-tolerance", "0.5"], 1, ["heading_unreachable", "nearest reachable"]),
    (["--start", "0,0,0", "--goal", "100,800", "--max-turns", "2"], 1, ["turn_limit", "limit is 2"]),
    (["--start", "0,0,0", "--goal", "1000,0", "--calibration", "c.json"], 2, ["--calibration", "needs --design"]),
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
