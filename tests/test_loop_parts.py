"""The closed loop's parts, each against an independent computation: the online turn model (the
conjugate update against least squares and against sampling), the simulated table (the body its
board log grows against :func:`vinedesign.model.cycle.replay`), the in-process board model (the
firmware's own feed arithmetic) and the measurement sources."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import shapely.geometry as sg

from vinedesign.controller.config import build_config, validate
from vinedesign.controller.link import DeviceError
from vinedesign.device import derive, load_design
from vinedesign.errors import InputError
from vinedesign.loop.board import ModelBoard, check_board_design
from vinedesign.loop.measure import CameraMeasure, ManualMeasure, MeasureFailed, Measurement, dead_reckoned, parse_manual_pose
from vinedesign.loop.world import SimTable
from vinedesign.model.cycle import replay
from vinedesign.model.online import OnlineTurnModel
from vinedesign.model.turns import TurnModel
from vinedesign.plan.geometry import Pose
from vinedesign.plan.maps import WorkspaceMap
from vinedesign.track.tracker import TrackingError


@pytest.fixture(scope="module")
def device():
    return derive(load_design(None, []))


@pytest.fixture(scope="module")
def applied(device):
    return validate(build_config(device.design))


# -- the online turn model ------------------------------------------------------------------

def test_online_model_without_turns_is_its_prior():
    prior = TurnModel(22.0, spread_deg=1.5)
    m = OnlineTurnModel(prior, prior_base_std_deg=1.0).turn_model()
    assert m.base_deg == pytest.approx(22.0) and m.streak_decrement_deg == 0.0
    # predictive spread of the first turn: the turn spread and the prior uncertainty of its mean
    assert m.spread_deg == pytest.approx(math.sqrt(1.5 ** 2 + 1.0 ** 2))


def test_online_update_is_the_regularised_least_squares_solution():
    prior = TurnModel(22.0, streak_decrement_deg=0.1, spread_deg=1.5)
    online = OnlineTurnModel(prior, measurement_std_deg=0.4, prior_base_std_deg=1.0, prior_decrement_std_deg=0.3)
    rng = np.random.default_rng(3)
    streaks = [0, 1, 2, 0, 1, 0, 3, 0]
    ys = [21.0 - 0.4 * s + rng.normal(0, 1.5) for s in streaks]
    for s, y in zip(streaks, ys):
        online.update("left", s, y)
    e = online.estimate
    # independent: ridge regression towards the prior, weights v0 / prior_std^2
    v0 = 1.5 ** 2 + 2 * 0.4 ** 2
    X = np.column_stack([np.ones(len(ys)), -np.array(streaks, float)])
    A = np.vstack([X, np.diag([math.sqrt(v0) / 1.0, math.sqrt(v0) / 0.3])])
    b = np.concatenate([ys, [math.sqrt(v0) / 1.0 * 22.0, math.sqrt(v0) / 0.3 * 0.1]])
    beta, *_ = np.linalg.lstsq(A, b, rcond=None)
    assert e["base_deg"] == pytest.approx(beta[0], abs=1e-9)
    assert e["streak_decrement_deg"] == pytest.approx(beta[1], abs=1e-9)
    # the variance: c_n / (a_n - 1) with the penalised residual sum of squares
    rss = float(np.sum((A @ beta - b) ** 2))
    ev = (v0 * 1.0 + 0.5 * rss) / (2.0 + 0.5 * len(ys) - 1.0)
    assert e["spread_deg"] == pytest.approx(math.sqrt(ev - 2 * 0.4 ** 2), rel=1e-9)


def test_online_estimates_converge_and_cover_the_truth():
    """200 SYNTHETIC turns from a known model: the estimates land within their own 3 std, and over
    60 seeds of 12 turns each the true first-turn angle lies within 2 std about 95 % of the time."""
    truth_base, truth_dec, truth_sd, meas = 21.5, 0.3, 1.5, 0.3
    rng = np.random.default_rng(11)
    online = OnlineTurnModel(TurnModel(22.08, spread_deg=1.5), measurement_std_deg=meas)
    for k in range(200):
        s = k % 5
        online.update("right", s, truth_base - truth_dec * s + rng.normal(0, truth_sd) + rng.normal(0, meas * math.sqrt(2)))
    e = online.estimate
    assert abs(e["base_deg"] - truth_base) < 3 * e["base_std_deg"] and e["base_std_deg"] < 0.3
    assert abs(e["streak_decrement_deg"] - truth_dec) < 3 * e["streak_decrement_std_deg"]
    assert abs(e["spread_deg"] - truth_sd) < 0.25
    covered = 0
    for seed in range(60):
        r = np.random.default_rng(100 + seed)
        o = OnlineTurnModel(TurnModel(truth_base + r.normal(0, 1.0), spread_deg=1.5))
        for k in range(12):
            s = k % 3
            o.update("left", s, truth_base - truth_dec * s + r.normal(0, truth_sd))
        est = o.estimate
        covered += abs(est["base_deg"] - truth_base) <= 2 * est["base_std_deg"]
    assert covered >= 51, covered   # 95 % of 60 is 57; allow the Student-t tails and chance


def test_online_refuses_a_non_finite_turn():
    with pytest.raises(ValueError, match="not finite"):
        OnlineTurnModel(TurnModel(22.0)).update("left", 0, float("nan"))


# -- the in-process board and the simulated table ----------------------------------------------

def test_model_board_feeds_whole_counts_and_keeps_the_spacing_rule(applied):
    board = ModelBoard(applied)
    events = []
    board.listeners.append(events.append)
    mpc = applied["mm_per_count"]
    done = board.grow(100.0)
    assert done["grown_mm"] == pytest.approx(round(100.0 / mpc) * mpc)
    board.wrinkle("left")
    advance = applied["advance_counts"]["left"] * mpc
    assert events[-1]["grown_mm"] == pytest.approx(advance)
    # right after a cycle the advance has fed the spacing: another wrinkle is allowed at once
    board.wrinkle("right")
    assert [e["ev"] for e in events] == ["step", "done"] * 3
    with pytest.raises(DeviceError) as err:
        board.grow(1e9)
    assert err.value.code == 30 and "max_grow_step_mm" in str(err.value)
    with pytest.raises(DeviceError) as err:
        board.wrinkle("up")
    assert err.value.code == 7


def test_model_board_refuses_a_wrinkle_too_soon(applied):
    board = ModelBoard(applied)
    board.wrinkle("left")
    board.wrinkle("left")
    # the spacing rule of the firmware: a stop before the advance ended would leave too little
    board.wrinkle_count = board.count - 10
    with pytest.raises(DeviceError) as err:
        board.wrinkle("right")
    assert err.value.code == 29 and "grow at least" in str(err.value)


def test_simulated_table_grows_the_body_the_board_log_describes(device, applied):
    """The table's body from live jobs equals cycle.replay of the same log with the same angles."""
    truth = TurnModel(device.turn_model().nominal_deg, factor=0.97, streak_decrement_deg=0.3, spread_deg=1.5)
    world = SimTable(Pose(200.0, 1000.0, 0.0), truth, device.cycle, seed=5)
    board = ModelBoard(applied)
    board.listeners.append(world.on_event)
    for mm, tape in ((300.0, "left"), (150.0, "left"), (0.0, "right"), (400.0, None)):
        if mm:
            board.grow(mm)
        if tape:
            board.wrinkle(tape)
    assert len(world.wrinkles) == 3
    assert [w.streak for w in world.wrinkles] == [0, 1, 0]
    angles = [w.angle_deg for w in world.wrinkles]
    # the true angles: mean max(0, base - d s) plus the seeded spread (not the mean itself)
    means = [truth.angle_deg(s) for s in (0, 1, 0)]
    assert all(abs(a - m) < 6 * 1.5 for a, m in zip(angles, means)) and angles != means
    fixed = TurnModel(1.0, factor=1.0, spread_deg=0.0)
    ref = replay([w.fed_mm for w in world.wrinkles], [w.tape for w in world.wrinkles], world.fed_mm, device.cycle,
                 fixed, start_xy=(200.0, 1000.0), start_heading_deg=0.0)
    # replay with the true angles: rebuild with the angles through a per-wrinkle model
    heading, pts, last = 0.0, [np.array([200.0, 1000.0])], 0.0
    for s, w in zip(ref.bends_mm, world.wrinkles):
        h = math.radians(heading)
        pts.append(pts[-1] + (s - last) * np.array([math.cos(h), math.sin(h)]))
        last = s
        heading += (1 if w.tape == "left" else -1) * w.angle_deg
    h = math.radians(heading)
    pts.append(pts[-1] + (world.fed_mm - last) * np.array([math.cos(h), math.sin(h)]))
    assert np.allclose(world.centreline(), np.vstack(pts), atol=1e-9)
    assert world.tip().heading_deg == pytest.approx(heading)
    # the fed length is the board's whole counts
    mpc = applied["mm_per_count"]
    assert world.fed_mm == pytest.approx(sum(e["grown_mm"] for e in world.events if e["ev"] == "done"))
    assert world.fed_mm / mpc == pytest.approx(round(world.fed_mm / mpc), abs=1e-6)


def test_simulated_table_measures_contact_on_the_map(device, applied):
    box = sg.box(500.0, 950.0, 600.0, 1150.0)
    wmap = WorkspaceMap((box,), sg.box(0, 0, 4000, 2000))
    world = SimTable(Pose(200.0, 1000.0, 0.0), TurnModel(22.0, spread_deg=0.0), device.cycle, wmap,
                     body_width_mm=66.8)
    board = ModelBoard(applied)
    board.listeners.append(world.on_event)
    board.grow(200.0)                     # tip at x = 400: 100 mm from the box, body radius 33.4
    assert world.clearance_mm() == pytest.approx(100.0 - 33.4, abs=0.02)
    assert not world.in_contact()
    board.grow(80.0)                      # tip at 480: 20 mm from the box
    assert world.in_contact() and world.clearance_mm() == pytest.approx(20.0 - 33.4, abs=0.02)


def test_board_of_another_design_is_refused():
    with pytest.raises(InputError, match="configured for another design"):
        check_board_design({"design_hash": "abc", "config_crc": 1}, "def", 1)
    with pytest.raises(InputError, match="differs from this design's controller.json"):
        check_board_design({"design_hash": "def", "config_crc": 2}, "def", 1)
    check_board_design({"design_hash": "def", "config_crc": 1}, "def", 1)


# -- measurements -------------------------------------------------------------------------------

def test_manual_pose_parsing_names_the_rule():
    m = parse_manual_pose("1520, 980, 12.5", 5.0, 1.0)
    assert (m.pose.x_mm, m.pose.y_mm, m.pose.heading_deg, m.std_xy_mm, m.source) == (1520.0, 980.0, 12.5, 5.0, "manual")
    assert parse_manual_pose("1 2 3 4 0.5", 5.0, 1.0).std_heading_deg == 0.5
    for bad, why in (("1,2", "needs 3 or 5 numbers"), ("a,b,c", "not numbers"), ("1,2,inf", "finite"),
                     ("1,2,3,0,1", "positive")):
        with pytest.raises(InputError, match=why):
            parse_manual_pose(bad, 5.0, 1.0)


def test_manual_measure_asks_again_then_gives_up():
    said = []
    m = ManualMeasure(iter(["oops\n", "10,20,30\n"]), prompt=said.append)()
    assert m.pose.xy.tolist() == [10.0, 20.0] and any("needs 3 or 5" in s for s in said)
    with pytest.raises(MeasureFailed, match="input ended"):
        ManualMeasure(iter([]), prompt=said.append)()


def test_dead_reckoning_moves_and_widens():
    last = Measurement(Pose(0.0, 0.0, 0.0), 2.0, 0.5, "camera")
    p = dead_reckoned(last, 100.0, 90.0, 50.0, 1.5)
    assert p.pose.xy == pytest.approx([100.0, 50.0]) and p.pose.heading_deg == 90.0
    assert p.std_heading_deg == pytest.approx(math.hypot(0.5, 1.5))
    assert p.std_xy_mm == pytest.approx(math.sqrt(4 + (math.radians(0.5) * 150) ** 2 + (math.radians(1.5) * 50) ** 2))
    assert p.source == "predicted"


def test_camera_measure_flushes_buffered_frames_and_combines_the_rest():
    """CameraMeasure drops `flush` frames, then combines tracked ones (median, circular mean)."""
    frames = iter(["stale"] * 5 + ["hidden", "a", "b", "c"])

    class Fake:
        def track(self, frame):
            assert frame != "stale", "a buffered frame reached the tracker"
            if frame == "hidden":
                raise TrackingError("tip marker (id 10) not seen")
            h = {"a": 179.0, "b": -179.0, "c": 180.0}[frame]
            return SimpleNamespace(x_mm=10.0, y_mm=20.0 + len(frame), heading_deg=h, std_xy_mm=0.9, std_heading_deg=0.3,
                                   as_dict=lambda: {})

    m = CameraMeasure(lambda: next(frames, None), Fake(), per_measure=3, flush=5)()
    assert m.frames == 3 and m.refused == ["tip marker (id 10) not seen"]
    assert abs(((m.pose.heading_deg - 180.0) + 180.0) % 360.0 - 180.0) < 1e-9    # across the +-180 seam
    assert m.std_xy_mm == pytest.approx(0.9 / math.sqrt(3))
