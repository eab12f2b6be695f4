"""Every study runs at its small size and writes CSV and PNG whose values agree with the model."""

from __future__ import annotations

import csv
import importlib.util
import math

import numpy as np
import pytest
from conftest import ROOT

from vinedesign.design import read_design
from vinedesign.device import derive, predict_arrays, predict_design
from vinedesign.model.calibration import calibrate, read_measurements
from vinedesign.model.checks import STATUS_NAMES

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"


def load_study(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_study(name, out):
    module = load_study(name)
    assert module.__doc__ and module.__doc__.startswith("Study ")
    assert module.main(["--out", str(out), "--small"]) == 0
    return module


def rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def assert_png(path):
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 5000, path


@pytest.fixture(scope="module")
def calibration(reference):
    return calibrate(read_measurements(SYNTHETIC), reference, derive(reference).nominal_planar_turn_deg)


def test_01_reproduction(tmp_path, reference, calibration):
    run_study("01_reproduction", tmp_path)
    table = {r["quantity"]: r for r in rows(tmp_path / "reproduction.csv")}
    fold = table["fold length D for a 15 deg rotation [mm]"]
    assert float(fold["paper_printed"]) == 18.0
    assert float(fold["model"]) == pytest.approx(predict_design(reference)["fold_length_mm"], rel=1e-12)
    theta = table["bend angle theta for D = 19 mm [deg]"]
    assert float(theta["paper_printed"]) == 30.3
    assert float(theta["paper_recomputed"]) == pytest.approx(19.0 * 180.0 / 105.0, rel=1e-12)
    assert "DISCREPANCY" in theta["note"] and "32.57" in theta["note"]
    planar = table["planar turn theta' = theta cos 45 [deg]"]
    assert float(planar["paper_printed"]) == 21.44
    assert float(planar["model"]) == pytest.approx(predict_design(reference)["planar_turn_angle_deg"], rel=1e-12)
    cal = table["planar turn, calibrated on SYNTHETIC turns [deg]"]
    assert float(cal["model"]) == pytest.approx(predict_design(reference, calibration)["planar_turn_angle_deg"])
    assert_png(tmp_path / "reproduction.png")


def test_02_design_space(tmp_path, reference):
    run_study("02_design_space", tmp_path)
    sweep = rows(tmp_path / "turn_vs_rotation_and_arm" / "results.csv")
    rot = np.array([float(r["wrinkle_inducer.rotation_deg"]) for r in sweep])
    arm = np.array([float(r["wrinkle_inducer.support_arm_length_mm"]) for r in sweep])
    want = predict_arrays({"wrinkle_inducer.rotation_deg": rot, "wrinkle_inducer.support_arm_length_mm": arm},
                          base=reference)["planar_turn_angle_deg"]
    got = np.array([float(r["planar_turn_angle_deg"]) for r in sweep])
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert any(r["valid"] == "false" and r["reason"] for r in sweep)
    assert_png(tmp_path / "turn_vs_rotation_and_arm" / "plots" / "planar_turn_angle_deg.png")
    assert_png(tmp_path / "turn_vs_tube_width" / "plots" / "planar_turn_angle_deg.png")

    inverse = rows(tmp_path / "inverse.csv")
    assert {float(r["planar_turn_deg"]) for r in inverse} == {15.0, 30.0, 45.0}
    for r in inverse:
        if r["value"]:
            # the model's answer, on the design layer (the study records whether the loader accepts it)
            design = read_design(reference.source).with_values({r["solve_for"]: float(r["value"])})
            assert predict_design(design)["planar_turn_angle_deg"] == pytest.approx(float(r["planar_turn_deg"]), rel=1e-9)
            assert r["design_valid"] in ("True", "False") and (r["design_valid"] == "True" or r["reason"])
        else:
            assert "out of reach" in r["reason"]

    checks = rows(tmp_path / "checks.csv")
    seal = [r for r in checks if r["check"] == "seal"]
    torque = [r for r in checks if r["check"] == "torque"]
    for r in seal[::17]:
        out = predict_arrays({"rollers.rubber_thickness_mm": float(r["rollers.rubber_thickness_mm"]),
                              "tube.wall_thickness_mm": float(r["tube.wall_thickness_mm"])}, base=reference)
        assert r["status"] == STATUS_NAMES[int(out["checks"]["seal"]["status"])]
    for r in torque[::17]:
        out = predict_arrays({"tube.pressure_kpa": float(r["tube.pressure_kpa"]),
                              "tube.flat_width_mm": float(r["tube.flat_width_mm"])}, base=reference)
        assert r["status"] == STATUS_NAMES[int(out["checks"]["torque"]["status"])]
    assert {r["status"] for r in seal} >= {"pass", "fail"} and {r["status"] for r in torque} >= {"pass", "fail"}
    assert_png(tmp_path / "checks.png")
    assert_png(tmp_path / "inverse.png")


def test_03_experiments(tmp_path, reference, calibration):
    run_study("03_experiments", tmp_path)
    tm = predict_design(reference, calibration)["turn_model"]
    summary = rows(tmp_path / "experiments_summary.csv")
    assert [r["group"] for r in summary].count("same_side") == 10
    for r in summary:
        streak = int(r["turn"]) - 1 if r["group"] == "same_side" else 0
        expected = tm["nominal_deg"] * tm["factor"] - tm["streak_decrement_deg"] * streak
        assert float(r["model_expected_deg"]) == pytest.approx(expected, rel=1e-12)
        runs = int(r["runs"])
        assert abs(float(r["sim_mean_deg"]) - expected) < 5 * tm["spread_deg"] / math.sqrt(runs)
        assert float(r["sim_sd_deg"]) == pytest.approx(tm["spread_deg"], rel=0.3)
    draws = rows(tmp_path / "experiments.csv")
    assert len(draws) == int(summary[0]["runs"]) * (1 + 10 + 10)
    assert_png(tmp_path / "experiments.png")


def test_04_planning(tmp_path, reference):
    run_study("04_planning", tmp_path)
    plans = rows(tmp_path / "planners.csv")
    assert {r["planner"] for r in plans} == {"paper", "optimal"}
    op = reference.section("operation")
    cycle = (op["compensate_ms"] + op["induce_ms"] + op["bond_ms"] + op["retract_ms"]) / 1000.0
    for r in plans:
        if r["found"] == "True":
            straight = math.dist((200.0, 1000.0), (float(r["goal_x_mm"]), float(r["goal_y_mm"])))
            assert float(r["length_mm"]) >= straight - 1.0
            assert float(r["growth_time_s"]) == pytest.approx(
                float(r["length_mm"]) / op["growth_speed_mm_per_s"] + int(r["wrinkles"]) * cycle, rel=1e-12)
        else:
            assert r["reason"]
    # the optimal planner is never longer than the paper's on the same query
    for r in plans:
        if r["planner"] == "paper" and r["found"] == "True":
            best = next(o for o in plans if o["planner"] == "optimal" and o["map"] == r["map"]
                        and o["goal_x_mm"] == r["goal_x_mm"] and o["goal_y_mm"] == r["goal_y_mm"])
            assert best["found"] == "True" and float(best["length_mm"]) <= float(r["length_mm"]) + 1e-6
    rep = {r["mode"]: r for r in rows(tmp_path / "replanning.csv")}
    assert float(rep["replanned"]["median_error_mm"]) < float(rep["open_loop"]["median_error_mm"])
    for p in [*tmp_path.glob("paths_*.png"), tmp_path / "replanning.png"]:
        assert_png(p)
    assert len(list(tmp_path.glob("paths_*.png"))) == 2


def test_05_variable_fold(tmp_path, reference, calibration):
    run_study("05_variable_fold", tmp_path)
    angles = rows(tmp_path / "angle_sets.csv")
    own = [r for r in angles if float(r["nominal_deg"]) == pytest.approx(predict_design(reference)["nominal_planar_turn_angle_deg"])]
    for r in own:  # the design's own angle needs the design's own rotation
        assert float(r["rotation_deg"]) == pytest.approx(reference.value("wrinkle_inducer.rotation_deg"), rel=1e-9)
    for r in angles:
        if r["rotation_deg"]:
            design = reference.with_values({"wrinkle_inducer.rotation_deg": float(r["rotation_deg"])})
            assert predict_design(design, calibration)["planar_turn_angle_deg"] == pytest.approx(
                float(r["calibrated_deg"]), rel=1e-9)
    bodies = rows(tmp_path / "variable_fold.csv")
    fixed = next(r for r in bodies if r["set"] == "fixed")
    for r in bodies:
        if r["found"] == "True":
            # more angles to choose from never make the optimal body longer in free space
            assert float(r["length_mm"]) <= float(fixed["length_mm"]) + 1e-6
            assert float(r["mean_error_mm"]) > 0
    assert_png(tmp_path / "variable_fold.png")


@pytest.mark.slow
def test_08_mass(tmp_path):
    """Study 8 (issue 23): the relaxations only lighten, and the load rows are the model's closed forms."""
    from vinedesign.model import mass as mm

    run_study("08_mass", tmp_path)
    costs = rows(tmp_path / "constraint_cost.csv")
    assert costs and all(float(c["cost_g"]) >= 0.0 for c in costs)
    assert all(float(c["relaxed_mass_g"]) <= float(c["strict_mass_g"]) for c in costs)
    load = rows(tmp_path / "load.csv")
    r = 105.0 / math.pi
    for row in load:
        assert float(row["collapse_moment_n_mm"]) == pytest.approx(float(row["pressure_kpa"]) * 1e-3 * math.pi * r ** 3,
                                                                  abs=0.01)
        assert float(row["tip_moment_n_mm"]) == pytest.approx(float(row["mass_g"]) * 1e-3 * mm.G_M_S2
                                                              * float(row["com_behind_tip_mm"]), rel=1e-3)
    ref = [row for row in load if row["device"] == "reference"]
    opt = [row for row in load if row["device"] == "optimum"]
    # lighter reaches at least as far at every pressure
    assert all(float(o["max_horizontal_reach_mm"]) >= float(f["max_horizontal_reach_mm"]) for o, f in zip(opt, ref))
    assert_png(tmp_path / "mass.png")
