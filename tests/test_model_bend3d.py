"""The 3D wrinkle model: no twist, opposite tapes cancel, table projection, reduction to the planar turn, span."""

import math

import numpy as np
import pytest
from scipy.optimize import nnls
from scipy.spatial.transform import Rotation

from vinedesign.device import load_design, predict_design
from vinedesign.errors import DesignError
from vinedesign.model import bend3d, turn
from vinedesign.plan.geometry import headings_from_turns, polyline

FOUR = bend3d.tape_positions_deg(45.0, "both")


def _random_body(rng, n, tapes=FOUR):
    names = list(tapes)
    seq = [names[i] for i in rng.integers(0, len(names), n)]
    bends = rng.uniform(5.0, 40.0, n)
    F0 = bend3d.frame_from_pose(*rng.uniform(-180, 180, 1), *rng.uniform(-60, 60, 1), *rng.uniform(-90, 90, 1))
    return seq, bends, F0, bend3d.frames_along(F0, [tapes[s] for s in seq], bends)


def test_tape_positions_of_the_layers():
    assert bend3d.tape_positions_deg(45.0) == {"left": 45.0, "right": 135.0}
    assert bend3d.tape_positions_deg(30.0, "both") == {"left": 30.0, "right": 150.0, "lower_right": 210.0,
                                                       "lower_left": 330.0}
    with pytest.raises(ValueError, match="top"):
        bend3d.tape_positions_deg(45.0, "three")


def test_one_wrinkle_turns_the_heading_toward_its_tape_by_the_bend():
    for psi in (0.0, 45.0, 135.0, 200.0, 315.0):
        for theta in (1.0, 31.23, 80.0):
            t1 = bend3d.bend_directions_body(psi, theta)
            rho = bend3d.tape_radial_body(psi)
            assert t1 == pytest.approx(math.cos(math.radians(theta)) * np.array([1, 0, 0])
                                       + math.sin(math.radians(theta)) * rho, abs=1e-12)
            B = bend3d.wrinkle_rotation_body(psi, theta)
            assert B.T @ B == pytest.approx(np.eye(3), abs=1e-12) and np.linalg.det(B) == pytest.approx(1.0)


def test_frames_are_carried_without_twist():
    """Each frame is the previous one parallel-transported along the centreline: scipy's smallest
    rotation between consecutive headings (computed from the headings alone) reproduces it, and
    the step rotation has no component about the tube's axis."""
    rng = np.random.default_rng(1)
    for _ in range(30):
        seq, bends, F0, F = _random_body(rng, 8)
        for k in range(len(seq)):
            rot, _ = Rotation.align_vectors([F[k + 1][:, 0]], [F[k][:, 0]])
            assert rot.as_matrix() @ F[k] == pytest.approx(F[k + 1], abs=1e-9)
            step = Rotation.from_matrix(F[k].T @ F[k + 1]).as_rotvec(degrees=True)
            assert step[0] == pytest.approx(0.0, abs=1e-9)          # no roll about the axis
            assert np.linalg.norm(step) == pytest.approx(bends[k], abs=1e-9)
            assert F[k + 1].T @ F[k + 1] == pytest.approx(np.eye(3), abs=1e-12)


def test_rotations_compose_in_the_body_frame():
    """The frame after a sequence is the start frame times the body rotations in order, and two
    wrinkles on one tape are one wrinkle of twice the bend (the axis stays fixed in the body)."""
    rng = np.random.default_rng(2)
    seq, bends, F0, F = _random_body(rng, 6)
    product = F0.copy()
    for name, b in zip(seq, bends):
        product = product @ bend3d.wrinkle_rotation_body(FOUR[name], b)
    assert F[-1] == pytest.approx(product, abs=1e-12)
    twice = bend3d.frames_along(F0, [FOUR["left"]] * 2, [12.0, 19.0])[-1]
    assert twice == pytest.approx(F0 @ bend3d.wrinkle_rotation_body(45.0, 31.0), abs=1e-12)


def test_two_opposite_tapes_cancel():
    for a, b in (("left", "lower_right"), ("right", "lower_left")):
        for theta in (5.0, 31.23, 70.0):
            F0 = bend3d.frame_from_pose(30.0, 10.0, 5.0)
            F = bend3d.frames_along(F0, [FOUR[a], FOUR[b]], [theta, theta])
            assert F[-1] == pytest.approx(F0, abs=1e-12)
    # the two top tapes are not opposite: left then right pitches the tube up and leaves it there
    F = bend3d.frames_along(np.eye(3), [45.0, 135.0], [31.0, 31.0])
    assert bend3d.yaw_pitch_deg(F[-1][:, 0])[1] > 30.0


def test_table_projection_is_theta_cos_elevation_for_each_tape():
    theta = 31.23
    for phi in (20.0, 45.0, 70.0):
        for name, psi in bend3d.tape_positions_deg(phi, "both").items():
            sign = 1.0 if name in ("left", "lower_left") else -1.0
            rv = bend3d.rotation_vector_deg(psi, theta)
            # yaw component of the rotation vector: the paper's theta cos(phi), exactly
            assert rv[2] == pytest.approx(sign * theta * math.cos(math.radians(phi)), abs=1e-12)
            assert np.linalg.norm(rv) == pytest.approx(theta)
            # turn of the projected heading: vinedesign's exact projection, exactly
            assert bend3d.table_turn_deg(psi, theta) == pytest.approx(
                sign * turn.planar_turn_angle_deg(theta, phi, "exact"), abs=1e-12)


def test_the_paper_projection_is_the_first_order_of_the_table_turn():
    """exact - paper = theta^3 c (1 - c^2) / 3 + O(theta^5), c = cos(phi)."""
    c = math.cos(math.radians(45.0))
    for theta_rad in (0.02, 0.01, 0.005):
        theta = math.degrees(theta_rad)
        diff = math.radians(bend3d.table_turn_deg(45.0, theta) - turn.planar_turn_angle_deg(theta, 45.0, "paper"))
        assert diff == pytest.approx(theta_rad ** 3 * c * (1 - c * c) / 3, rel=2e-3)


def test_two_tape_device_on_a_table_reduces_exactly_to_the_planar_turn(reference):
    """Any left/right sequence on a table: the 3D model's headings and centreline are the planar
    model's with the exact projection of the reference design's bend, to rounding."""
    pred = predict_design(reference)
    theta, phi = pred["bend_angle_deg"], reference.tape.angle_deg
    tapes = bend3d.tape_positions_deg(phi, reference.tape.layers)
    planar = float(turn.planar_turn_angle_deg(theta, phi, "exact"))
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = int(rng.integers(1, 12))
        sides = [("left", "right")[i] for i in rng.integers(0, 2, n)]
        h0 = float(rng.uniform(-180, 180))
        F = bend3d.frames_along(bend3d.frame_from_pose(h0, 0.0), [tapes[s] for s in sides], [theta] * n, on_table=True)
        lengths = rng.uniform(0, 500, n + 1)
        pts = bend3d.centreline_mm([10.0, -20.0, 0.0], F, lengths)
        want = headings_from_turns(h0, sides, [planar] * n)
        yaws = np.degrees(np.arctan2(F[:, 1, 0], F[:, 0, 0]))
        assert np.allclose((yaws - want + 180) % 360 - 180, 0.0, atol=1e-9)
        assert np.allclose(F[:, 2, 0], 0.0, atol=1e-12) and np.allclose(pts[:, 2], 0.0, atol=1e-9)
        assert pts[:, :2] == pytest.approx(polyline([10.0, -20.0], want, lengths), abs=1e-7)
    # the paper's projection agrees to first order: 1.1 deg per turn at the reference's 31.2 deg bend
    assert planar - pred["nominal_planar_turn_angle_deg"] == pytest.approx(1.1240, abs=1e-4)


def test_a_calibrated_planar_turn_carries_over_exactly_with_the_exact_projection():
    for planar in (15.0, 21.4, 30.0):
        theta = bend3d.calibrated_bend_deg(planar, 45.0, "exact")
        assert bend3d.table_turn_deg(45.0, theta) == pytest.approx(planar, abs=1e-12)
        # the paper's inverse gives the paper's bend, which turns a little more on the table
        assert bend3d.calibrated_bend_deg(planar, 45.0, "paper") == pytest.approx(planar / math.cos(math.pi / 4))
    b = bend3d.bend_by_streak_deg(22.0, 0.97, 0.3, 45.0, "paper", 3)
    assert b == pytest.approx([(22.0 * 0.97 - 0.3 * s) / math.cos(math.pi / 4) for s in range(4)])
    assert bend3d.same_tape_streaks(["left", "left", "lower_left", "lower_left", "lower_left", "left"]) == [0, 1, 0, 1, 2, 0]


def test_four_tape_bends_span_all_directions_and_two_do_not():
    """Every direction across the tube is a non-negative mix of the four tapes' bends (small-angle
    rotation vectors), so the four-tape device can steer anywhere; the two top tapes only into the quarter between them."""
    rng = np.random.default_rng(4)
    dirs = rng.normal(size=(200, 2))
    for layers, expect_all in (("both", True), ("top", False)):
        psi = np.array(list(bend3d.tape_positions_deg(45.0, layers).values()))
        A = bend3d.tape_radial_body(psi)[:, 1:].T       # (2, k): (l, u) components of each bend direction
        assert np.linalg.matrix_rank(A) == 2
        residual = np.array([nnls(A, d)[1] for d in dirs])
        if expect_all:
            assert residual.max() < 1e-9
        else:
            # only the quarter between the two tapes' directions (45 to 135 deg from the left)
            ang = np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0]))
            inside = (ang > 45.0) & (ang < 135.0)
            assert inside.any() and residual[inside].max() < 1e-9 and residual[~inside].min() > 1e-6
    # and the finite bends: the four one-wrinkle headings surround the axis (largest angular gap 90 deg)
    heads = bend3d.bend_directions_body(np.array(list(FOUR.values())), 31.0)
    ang = np.sort(np.degrees(np.arctan2(heads[:, 2], heads[:, 1])) % 360)
    gaps = np.diff(np.concatenate([ang, [ang[0] + 360]]))
    assert gaps.max() == pytest.approx(90.0)


def test_the_design_names_its_tapes(reference, reference_path):
    assert reference.tape.layers == "top"
    four = load_design(reference_path, {"tape.layers": "both"})
    assert bend3d.tape_positions_deg(four.tape.angle_deg, four.tape.layers)["lower_left"] == 315.0
    with pytest.raises(DesignError) as e:
        load_design(reference_path, {"tape.layers": "both", "tape.angle_deg": 0.0})
    msg = str(e.value)
    assert "tape.angle_deg" in msg and "coincide" in msg and "0 < tape.angle_deg < 90" in msg
    with pytest.raises(DesignError, match="'top', 'both'"):
        load_design(reference_path, {"tape.layers": "all"})
