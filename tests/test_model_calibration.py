"""Calibration: recovers known parameters from noisy synthetic turns, reads files strictly, round-trips."""

import json

import numpy as np
import pytest

from vinedesign.errors import InputError
from vinedesign.model import calibration as cal
from vinedesign.device import derive, predict_design
from vinedesign.model import same_side_streaks
from vinedesign.model.turns import sequence_turn_angles_deg
from vinedesign.model.calibration import MeasurementError, parse_measurements

TRUE = {"factor": 0.96, "streak_decrement_deg": 0.35, "spread_deg": 1.4}


def synthetic_sides(rng):
    """28 runs like the paper's: single turns, ten-turn same-side streaks, ten-turn alternations."""
    runs = [[rng.choice(["L", "R"])] for _ in range(20)]
    runs += [[s] * 10 for s in "LRLR"]
    runs += [["L", "R"] * 5, ["R", "L"] * 5, ["L", "R"] * 5, ["R", "L"] * 5]
    return runs


def draw(nominal, rng, **true):
    model = {"nominal_deg": nominal, **true}
    angles, streaks = [], []
    for sides in synthetic_sides(rng):
        angles.append(sequence_turn_angles_deg(sides, model, rng))
        streaks.append(same_side_streaks(sides))
    return np.concatenate(angles), np.concatenate(streaks)


def test_streaks():
    assert same_side_streaks("RRLLL").tolist() == [0, 1, 0, 1, 2]
    assert same_side_streaks(["left", "Right", "r", "L"]).tolist() == [0, 0, 1, 0]
    with pytest.raises(ValueError, match="up"):
        same_side_streaks(["L", "up"])


def test_expected_sequence_follows_the_model():
    model = {"nominal_deg": 22.0, "factor": 0.95, "streak_decrement_deg": 0.5, "spread_deg": 1.0}
    assert sequence_turn_angles_deg("RRRL", model).tolist() == pytest.approx([20.9, 20.4, 19.9, 20.9])


def test_fit_recovers_exact_parameters_without_noise():
    rng = np.random.default_rng(1)
    angles, streak = draw(22.0, rng, factor=0.97, streak_decrement_deg=0.3, spread_deg=0.0)
    c = cal.fit_turn_model(angles, 22.0, streak)
    assert c.factor == pytest.approx(0.97, abs=1e-12)
    assert c.streak_decrement_deg == pytest.approx(0.3, abs=1e-10)
    assert c.spread_deg == pytest.approx(0.0, abs=1e-9)


def test_fit_recovers_known_parameters_within_their_uncertainty():
    angles, streak = draw(22.08, np.random.default_rng(7), **TRUE)
    c = cal.fit_turn_model(angles, 22.08, streak)
    assert abs(c.factor - TRUE["factor"]) < 3 * c.factor_std
    assert abs(c.streak_decrement_deg - TRUE["streak_decrement_deg"]) < 3 * c.streak_decrement_std_deg
    assert abs(c.spread_deg - TRUE["spread_deg"]) < 3 * c.spread_std_deg
    assert c.decrement_identified and c.n_turns == 100


def test_reported_uncertainties_cover_the_truth_at_the_nominal_rate():
    """Over 300 noisy data sets, the 2-sigma intervals hold the true values about 95 % of the time."""
    hits = {k: 0 for k in TRUE}
    n = 300
    rng = np.random.default_rng(2024)
    for _ in range(n):
        angles, streak = draw(22.08, rng, **TRUE)
        c = cal.fit_turn_model(angles, 22.08, streak)
        hits["factor"] += abs(c.factor - TRUE["factor"]) < 2 * c.factor_std
        hits["streak_decrement_deg"] += abs(c.streak_decrement_deg - TRUE["streak_decrement_deg"]) < 2 * c.streak_decrement_std_deg
        hits["spread_deg"] += abs(c.spread_deg - TRUE["spread_deg"]) < 2 * c.spread_std_deg
    for k, h in hits.items():
        assert 0.90 <= h / n <= 0.99, (k, h / n)


def test_decrement_not_identified_without_same_side_streaks():
    angles = np.array([21.0, 22.0, 20.5, 21.5])
    c = cal.fit_turn_model(angles, 22.0, np.zeros(4))
    assert not c.decrement_identified and c.streak_decrement_deg == 0.0 and c.streak_decrement_std_deg is None
    assert c.factor == pytest.approx(angles.mean() / 22.0)


def test_too_few_turns():
    with pytest.raises(InputError, match="at least 3 turns"):
        cal.fit_turn_model([21.0, 20.0], 22.0, [0, 1])


def test_shipped_synthetic_file_calibrates_the_reference(reference, reference_path):
    m = cal.read_measurements(reference_path.parents[1] / "studies" / "data" / "synthetic-turns.csv")
    assert len(m) == 100 and m.n_sequences == 28
    c = cal.calibrate(m, reference, derive(reference).nominal_planar_turn_deg)
    # drawn around 21.5 deg from a nominal of 22.08 deg, losing 0.3 deg per same-side turn
    assert c.factor == pytest.approx(21.5 / 22.08, abs=3 * c.factor_std)
    assert c.streak_decrement_deg == pytest.approx(0.3, abs=3 * c.streak_decrement_std_deg)
    r = predict_design(reference, c)
    assert 20.0 <= r["planar_turn_angle_deg"] <= 23.0
    assert r["turn_model"]["calibrated"] and r["turn_model"]["factor"] == c.factor


def test_measured_fold_sets_that_turns_nominal(reference):
    text = "sequence_id,turn_index,side,planar_angle_deg,fold_length_mm\n" + "".join(
        f"s{i},1,R,{20.0 + 0.1 * i},{17.0 + 0.1 * i}\n" for i in range(5))
    m = parse_measurements(text)
    c = cal.calibrate(m, reference, derive(reference).nominal_planar_turn_deg)
    nominal = np.degrees((17.0 + 0.1 * np.arange(5)) * np.pi / 105.0) * np.cos(np.pi / 4)
    y = 20.0 + 0.1 * np.arange(5)
    assert c.factor == pytest.approx(float(nominal @ y / (nominal @ nominal)))


def test_calibration_file_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    angles, streak = draw(22.0, rng, **TRUE)
    c = cal.fit_turn_model(angles, 22.0, streak, design_hash="abc", nominal_design_deg=22.0)
    path = tmp_path / "c.json"
    cal.write_calibration(c, path)
    back = cal.load_calibration(path)
    assert back == c and back.source == str(path)
    assert json.loads(path.read_text())["format"] == "vinedesign-calibration"


@pytest.mark.parametrize("content, message", [
    ("not json", "is not JSON"),
    ('{"format": "other"}', "'format' must be 'vinedesign-calibration'"),
    ('{"format": "vinedesign-calibration", "version": 9}', "version 9 is not supported"),
    ('{"format": "vinedesign-calibration", "version": 1, "factor": "big"}', "factor = 'big' must be a finite number"),
])
def test_bad_calibration_files(tmp_path, content, message):
    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(cal.CalibrationFileError, match=message):
        cal.load_calibration(path)
    with pytest.raises(cal.CalibrationFileError, match="does not exist"):
        cal.load_calibration(tmp_path / "missing.json")


HEADER = "sequence_id,turn_index,side,planar_angle_deg\n"


@pytest.mark.parametrize("text, problems", [
    ("sequence_id,turn_index,planar_angle_deg\na,1,20\n", ["line 1 (header)", "missing column side"]),
    ("# comment\nseq,turn_index\n", ["line 2 (header)", "missing columns sequence_id, side, planar_angle_deg"]),
    (HEADER + "a,1,R,twenty\n", ["line 2, column planar_angle_deg = 'twenty': not a number"]),
    (HEADER + "a,1,R,20\na,2,up,21\n", ["line 3, column side = 'up': unknown side; valid: L, R, left or right"]),
    (HEADER + "a,one,R,20\n", ["line 2, column turn_index = 'one': not a whole number"]),
    (HEADER + "a,1,R,20\na,3,R,21\n", ["line 3, column turn_index = 3: sequence 'a' has no turn 2"]),
    (HEADER + "a,1,R,20\na,1,L,21\n", ["line 3, column turn_index = 1: turn 1 of sequence 'a' appears twice"]),
    (HEADER + ",1,R,20\n", ["line 2, column sequence_id = '': empty"]),
    ("sequence_id,turn_index,side,planar_angle_deg,fold_length_mm\na,1,R,20,-3\n",
     ["line 2, column fold_length_mm = '-3': not a number > 0"]),
    (HEADER + "a,1,R,nan\nb,1,X,20\n", ["line 2, column planar_angle_deg", "line 3, column side"]),
    ("", ["no header row"]),
    (HEADER, ["no measured turns"]),
])
def test_bad_measurement_files_name_the_row_and_column(text, problems):
    with pytest.raises(MeasurementError) as info:
        parse_measurements(text, "m.csv")
    for p in problems:
        assert p in str(info.value)


def test_measurements_parse_comments_sides_and_order():
    m = parse_measurements("# SYNTHETIC\n" + HEADER + "b,2,left,19\nb,1,L,20\n\na,0,right,21\na,1,r,22\n")
    assert m.sequence_id == ("b", "b", "a", "a")
    assert m.side == ("left", "left", "right", "right")  # parse_side spells sides "left"/"right" inside the tool
    assert m.streak.tolist() == [0, 1, 0, 1]
    assert m.planar_angle_deg.tolist() == [20, 19, 21, 22]
    assert m.line.tolist() == [4, 3, 6, 7]
    assert np.all(np.isnan(m.fold_length_mm))
