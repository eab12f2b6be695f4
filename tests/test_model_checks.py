"""The builder's checks, the vectorised prediction, the fold rules and the predict / calibrate commands."""

import json
import math

import numpy as np
import pytest

from vinedesign.design import read_design
from vinedesign.cli import main
from vinedesign.errors import DesignError, InputError
from vinedesign.device import PREDICTION_KEYS, predict_arrays, predict_design
from vinedesign.model import checks
from vinedesign.model.cycle import advance_mm
from vinedesign.model.fold import support_arm_max_tip_y_mm


def test_seal_check_exact_numbers_and_grades():
    c = checks.seal_check(0.1, 0.1, 30.0, 4.0, 37.5, 30.0, 0.2)
    assert c["flat_stack_mm"] == pytest.approx(0.2) and c["wrinkle_stack_mm"] == pytest.approx(0.9)
    assert c["flat_compression_mm"] == pytest.approx(0.7)      # 2 x 4 + 0.2 - 7.5
    assert c["wrinkle_compression_pct"] == pytest.approx(17.5)  # 100 x 1.4 / 8
    assert checks.status_name(c["status"]) == "pass"
    leaks = checks.seal_check(0.1, 0.1, 30.0, 4.0, 38.5, 30.0, 0.2)
    assert checks.status_name(leaks["status"]) == "fail" and leaks["flat_compression_mm"] < 0
    near_limit = checks.seal_check(0.1, 0.1, 30.0, 4.0, 37.5, 20.0, 0.2)   # 17.5 % of 20 % allowed
    assert checks.status_name(near_limit["status"]) == "warn"
    too_much = checks.seal_check(0.1, 0.1, 30.0, 4.0, 37.5, 15.0, 0.2)
    assert checks.status_name(too_much["status"]) == "fail"
    light_preload = checks.seal_check(0.1, 0.1, 30.0, 4.0, 37.9, 30.0, 0.2)  # 0.3 mm < 2 x 0.2 mm
    assert checks.status_name(light_preload["status"]) == "warn"


def test_torque_check_exact_numbers_and_grades():
    c = checks.torque_check(2.0, 105.0, 0.1, 37.5, 430.0, 100.0, 10.0)
    F = 2.0e-3 * 105.0**2 / math.pi
    assert c["tip_force_n"] == pytest.approx(F)
    assert c["rolling_radius_mm"] == pytest.approx(18.65)
    assert c["hold_torque_n_mm"] == pytest.approx(F * 18.65)
    rpm = 60 * 10.0 / (2 * math.pi * 18.65)
    assert c["roller_speed_rpm"] == pytest.approx(rpm)
    assert c["torque_at_speed_n_mm"] == pytest.approx(430.0 * (1 - rpm / 100.0))
    assert checks.status_name(c["status"]) == "pass"
    assert checks.status_name(checks.torque_check(2.0, 105.0, 0.1, 37.5, 200.0, 100.0, 10.0)["status"]) == "warn"
    assert checks.status_name(checks.torque_check(5.0, 105.0, 0.1, 37.5, 300.0, 100.0, 10.0)["status"]) == "fail"
    too_fast = checks.torque_check(2.0, 105.0, 0.1, 37.5, 430.0, 100.0, 200.0)   # 102 rpm > no-load
    assert checks.status_name(too_fast["status"]) == "fail"


def spacing(pivot_y, arm, rest, rot, fold, flat_width, fold_offset=0.0):
    """The spacing check as the device computes it: the min spacing is the wrinkle cycle's
    advance max(-pivot_y, fold_offset) + D, the tip's highest y from the arm's stroke."""
    return checks.spacing_check(advance_mm(pivot_y, fold_offset, fold), -pivot_y,
                                support_arm_max_tip_y_mm(arm, pivot_y, rest, rot), flat_width)


def test_spacing_check():
    c = spacing(-80.0, 70.0, 0.0, 15.0, 18.2, 105.0)
    assert c["min_wrinkle_spacing_mm"] == pytest.approx(98.2)   # -pivot_y + D
    assert c["lifted_span_mm"] == pytest.approx(80.0)
    assert c["tube_diameter_mm"] == pytest.approx(210.0 / math.pi)
    assert checks.status_name(c["status"]) == "pass"
    # a fold bonded further upstream than the pivot: the advance is fold_offset + D
    assert spacing(-80.0, 70.0, 0.0, 15.0, 18.2, 105.0, fold_offset=100.0)["min_wrinkle_spacing_mm"] == \
        pytest.approx(118.2)
    short = spacing(-40.0, 30.0, 0.0, 30.0, 15.1, 105.0)   # 55.1 mm < 66.8 mm
    assert checks.status_name(short["status"]) == "warn"
    into_nip = spacing(-60.0, 70.0, 0.0, 15.0, 18.2, 105.0)
    assert checks.status_name(into_nip["status"]) == "fail"


def test_roller_clearance_closest_point_matches_a_dense_sweep():
    arm, py, pz, rest, rot = 70.0, -95.0, 2.0, -5.0, 25.0
    c = checks.roller_clearance_check(arm, py, pz, rest, rot, 30.0, 4.0, 37.5, 0.1, 0.2)
    a = np.radians(np.linspace(rest, rest + rot, 200001))
    ty, tz = py + arm * np.cos(a), pz + arm * np.sin(a)
    upper = np.min(np.hypot(ty, tz - 18.75)) - 19.0 - 0.2
    lower = np.min(np.hypot(ty, tz + 18.75)) - 19.0 - 0.2
    assert c["upper_roller_gap_mm"] == pytest.approx(upper, abs=1e-6)
    assert c["lower_roller_gap_mm"] == pytest.approx(lower, abs=1e-6)


def test_arm_tip_too_close_to_the_nip_runs_into_the_upper_roller(reference):
    """The first reference geometry (pivot at y = -80 mm) put the induced tip 7 mm inside the upper roller."""
    # the model's check, on the design layer alone: the loader now refuses this geometry (its rule reads the same check)
    close = predict_design(read_design(reference.source).with_values({"wrinkle_inducer.pivot_y_mm": -80.0}))
    assert close["checks"]["roller_clearance"]["status"] == "fail"
    # the axis lies at atan(18.75 / 80) = 13.2 deg from the pivot, inside the 0..15 deg stroke, so the
    # closest approach is |pivot - axis| - L_arm
    assert close["checks"]["roller_clearance"]["upper_roller_gap_mm"] == pytest.approx(
        math.hypot(80.0, 18.75) - 70.0 - 19.0 - 0.2)
    assert predict_design(reference)["checks"]["roller_clearance"]["status"] == "pass"


def test_predict_arrays_matches_predict_design_elementwise(reference):
    rng = np.random.default_rng(0)
    n = 50
    values = {
        "wrinkle_inducer.rotation_deg": rng.uniform(5, 30, n),
        "wrinkle_inducer.support_arm_length_mm": rng.uniform(40, 75, n),
        "tube.flat_width_mm": rng.uniform(80, 112, n),
        "tube.pressure_kpa": rng.uniform(1, 5, n),
        "model.planar_projection": rng.choice(["paper", "exact"], n),
    }
    out = predict_arrays(values, base=reference)
    assert out["valid"].all()
    for i in range(0, n, 7):
        one = predict_design(reference.with_values({k: v[i].item() for k, v in values.items()}))
        for key in ("fold_length_mm", "bend_angle_deg", "planar_turn_angle_deg", "min_wrinkle_spacing_mm"):
            assert out[key][i] == pytest.approx(one[key], rel=1e-12)
        for name, check in one["checks"].items():
            assert checks.status_name(out["checks"][name]["status"][i]) == check["status"]


def test_predict_arrays_needs_every_key_or_a_base():
    with pytest.raises(InputError, match="no value for tube.flat_width_mm"):
        predict_arrays({"wrinkle_inducer.rotation_deg": np.ones(3)})
    with pytest.raises(InputError, match="unknown key"):
        predict_arrays({"wrinkle_inducer.rotation": np.ones(3)})


def test_predict_arrays_without_a_design(reference):
    values = {k: np.full(4, reference.value(k)) if k != "model.planar_projection" else "paper" for k in PREDICTION_KEYS}
    values["wrinkle_inducer.rotation_deg"] = np.array([5.0, 15.0, 95.0, 60.0])
    out = predict_arrays(values)
    assert out["fold_length_mm"][1] == pytest.approx(predict_design(reference)["fold_length_mm"])
    assert out["valid"].tolist() == [True, True, False, False]   # past vertical; fold >= L/2


@pytest.mark.parametrize("overrides, key, words", [
    ({"wrinkle_inducer.rotation_deg": 80.0}, "wrinkle_inducer.support_arm_length_mm", "a fold the tube cannot take"),
    ({"wrinkle_inducer.rest_angle_deg": -30.0}, "wrinkle_inducer.rotation_deg", "lift a fold only tipped up"),
    ({"wrinkle_inducer.rest_angle_deg": 40.0, "wrinkle_inducer.rotation_deg": 60.0,
      "wrinkle_inducer.support_arm_length_mm": 20.0}, "wrinkle_inducer.rotation_deg", "past 90 deg"),
    ({"wrinkle_inducer.pivot_z_mm": -30.0}, "wrinkle_inducer.pivot_z_mm", "lifts no fold"),
    ({"wrinkle_inducer.pivot_y_mm": -60.0}, "wrinkle_inducer.pivot_y_mm", "at or past the nip line"),
    ({"servo.travel_deg": 20.0}, "wrinkle_inducer.rotation_deg", "the inducer servo turns 10 deg each way"),
])
def test_bad_arm_geometry_is_refused_with_the_rule(reference, overrides, key, words):
    with pytest.raises(DesignError) as info:
        reference.with_values(overrides)
    assert any(p.key == key and words in p.rule for p in info.value.problems), str(info.value)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_predict_json(capsys, reference_path):
    code, out, err = run(capsys, "predict", str(reference_path), "--json")
    assert code == 0 and not err
    r = json.loads(out)
    for key in ("fold_length_mm", "bend_angle_deg", "planar_turn_angle_deg", "planar_turn_spread_deg",
                "min_wrinkle_spacing_mm", "checks", "turn_model"):
        assert key in r
    assert set(r["checks"]) >= {"seal", "torque", "spacing"}
    assert all(c["status"] in ("pass", "warn", "fail") for c in r["checks"].values())
    assert set(r["turn_model"]) >= {"nominal_deg", "factor", "streak_decrement_deg", "spread_deg"}


def test_predict_text_with_set_and_target(capsys, reference_path):
    code, out, _ = run(capsys, "predict", str(reference_path), "--set", "wrinkle_inducer.rotation_deg=20",
                       "--target-planar-turn-deg", "21.5")
    assert code == 0
    D = 70 * math.sin(math.radians(20)) + 0.1
    assert f"{D:8.2f} mm" in out
    assert "wrinkle_inducer.rotation_deg = 14.593" in out
    for name in ("seal", "torque", "spacing"):
        assert name in out


def test_calibrate_then_predict(capsys, tmp_path, reference_path):
    csv_path = reference_path.parents[1] / "studies" / "data" / "synthetic-turns.csv"
    out_path = tmp_path / "cal.json"
    code, out, err = run(capsys, "calibrate", str(reference_path), "--measurements", str(csv_path),
                           "--out", str(out_path))
    assert code == 0, err
    assert "factor" in out and out_path.exists()
    code, out, _ = run(capsys, "predict", str(reference_path), "--calibration", str(out_path), "--json")
    r = json.loads(out)
    saved = json.loads(out_path.read_text())
    assert r["turn_model"]["factor"] == saved["factor"] and r["turn_model"]["calibrated"] is True
    assert r["planar_turn_angle_deg"] == pytest.approx(saved["factor"] * r["turn_model"]["nominal_deg"])


@pytest.mark.parametrize("argv, words", [
    (["predict", "--target-planar-turn-deg", "75"], "out of reach"),
    (["predict", "--calibration", "nowhere.json"], "does not exist"),
    (["predict", "--set", "wrinkle_inducer.rotation_deg=120"], "wrinkle_inducer.rotation_deg"),
    (["calibrate", "--measurements", "nowhere.csv"], "does not exist"),
])
def test_command_errors_exit_2_without_traceback(capsys, monkeypatch, reference_path, argv, words):
    monkeypatch.chdir(reference_path.parents[1])
    code, out, err = run(capsys, *argv)
    assert code == 2 and words in err and "Traceback" not in err


def test_calibrate_bad_file_names_line_and_column(capsys, tmp_path):
    bad = tmp_path / "m.csv"
    bad.write_text("sequence_id,turn_index,side,planar_angle_deg\na,1,R,20\na,2,Q,x\n")
    code, _, err = run(capsys, "calibrate", "--measurements", str(bad))
    assert code == 2
    assert "line 3, column side = 'Q'" in err and "line 3, column planar_angle_deg = 'x'" in err
