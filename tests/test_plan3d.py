"""3D planning: the exact free-space planner against brute force (one HiGHS LP per tape sequence),
obstacle plans re-checked on the mesh by trimesh, the scene and CLI error messages."""

import json
import math
from itertools import combinations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from vinedesign.cli import main
from vinedesign.model import bend3d
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.device import derive, load_design
from vinedesign.model import load_calibration
from vinedesign.plan3d import Pose3D, Problem3D, Scene, device_from_design, load_scene, plan3d
from vinedesign.plan3d.device import Device3D, make_device
from vinedesign.plan3d.document import replay_plan3d
from vinedesign.plan3d.freespace import _solve_bases, basis_table, plan_exhaustive, plan_free_space3d
from vinedesign.plan3d.scene import self_clearance_mm


def _random_query(rng, device, max_turns, heading=False, weight=0.0):
    """A start pitched so that the two-tape device (which bends only upward) can reach goals ahead."""
    start = Pose3D(*rng.uniform(-300, 300, 3), float(rng.uniform(-180, 180)), float(rng.uniform(-40, 0)),
                   float(rng.uniform(-20, 20)))
    F = start.frame()
    ahead = rng.uniform(600, 2500) * (F[:, 0] + rng.uniform(-0.5, 0.5) * F[:, 1] + rng.uniform(-0.1, 0.6) * F[:, 2])
    goal = tuple(start.xyz + ahead)
    gh = None
    if heading:
        t = F @ bend3d.bend_directions_body(device.psi_deg[int(rng.integers(len(device.tapes)))], 20.0)
        gh = bend3d.yaw_pitch_deg(t)
    return Problem3D(start, goal, device, goal_heading=gh, max_turns=max_turns, turn_weight_mm=weight,
                     first_mm=float(rng.choice([0.0, 50.0])), last_mm=float(rng.choice([0.0, 80.0])))


STAGGER = (("lower_right", 140.0), ("lower_left", 140.0))  # a bottom station 140 mm upstream


@pytest.mark.parametrize("layers,max_turns,n_queries,stations", [("top", 4, 10, ()), ("both", 3, 8, ()),
                                                                  ("both", 3, 8, STAGGER)])
def test_free_space_planner_matches_exhaustive_enumeration(layers, max_turns, n_queries, stations):
    rng = np.random.default_rng(14 if layers == "top" else 41)
    device = make_device(layers, 45.0, 30.32, spacing_mm=150.0, station_offsets_mm=stations)
    reached = 0
    for q in range(n_queries):
        problem = _random_query(rng, device, max_turns, heading=(q % 3 == 2), weight=(25.0 if q % 4 == 1 else 0.0))
        best, ref = plan_exhaustive(problem)
        try:
            path = plan_free_space3d(problem, self_clear=False)
        except PlanInfeasible:
            assert best == math.inf
            continue
        reached += 1
        assert path.stats["cost_mm"] == pytest.approx(best, abs=1e-6)
        assert path.length_mm + problem.turn_weight_mm * path.turns == pytest.approx(best, abs=1e-6)
        assert np.linalg.norm(path.points()[-1] - np.asarray(problem.goal_xyz)) < 1e-6
        b = np.full(path.turns + 1, device.spacing_mm)
        if path.turns:
            b[0], b[-1] = problem.first_mm, problem.last_mm
        else:
            b[:] = max(problem.first_mm, problem.last_mm)
        b[:-1] += [dict(stations).get(t, 0.0) for t in path.tapes]  # the segment before a bottom wrinkle
        assert np.all(np.asarray(path.lengths_mm) >= b - 1e-9)
    assert reached >= n_queries // 2


def test_streaks_are_planned_exactly():
    """A device whose bend shrinks along a same-tape streak: the cached sequence tables and the
    brute force (frames_along with same_tape_streaks) agree."""
    device = Device3D((("left", 45.0), ("right", 135.0)), (32.0, 28.0, 25.0, 23.0), 120.0, 66.8)
    rng = np.random.default_rng(7)
    for _ in range(6):
        problem = _random_query(rng, device, 4)
        best, _ = plan_exhaustive(problem)
        if math.isfinite(best):
            assert plan_free_space3d(problem, self_clear=False).stats["cost_mm"] == pytest.approx(best, abs=1e-6)


def _corners_by_lstsq(u, r):
    """Independent vertex enumeration: least squares on every subset of 1-3 headings, kept when
    independent, exact and non-negative."""
    out = []
    for k in (1, 2, 3):
        for cols in combinations(range(len(u)), k):
            A = u[list(cols)].T
            sol = np.linalg.lstsq(A, r, rcond=None)[0]
            if np.linalg.matrix_rank(A, tol=1e-9) == k and np.linalg.norm(A @ sol - r) < 1e-7 and np.all(sol > -1e-9):
                out.append(float(np.maximum(sol, 0).sum()))
    return sorted(out)


def test_basis_enumeration_is_the_lp_optimum_and_lists_every_corner():
    rng = np.random.default_rng(3)
    for _ in range(60):
        m = int(rng.integers(1, 6))
        u = rng.normal(size=(m, 3))
        if m >= 3 and rng.random() < 0.3:
            u[2] = u[0] + u[1]            # a coplanar triple (singular basis)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = u.T @ rng.uniform(0, 500, m) if rng.random() < 0.8 else rng.normal(size=3) * 300
        cost, t = _solve_bases(u[None], r[None])
        table, ts = basis_table(u[None], r[None])
        corners = sorted(c for c in table[0] if np.isfinite(c))
        assert corners == pytest.approx(_corners_by_lstsq(u, r), abs=1e-6)
        if corners:
            assert cost[0] == pytest.approx(corners[0], abs=1e-9)
            assert u.T @ t[0] == pytest.approx(r, abs=1e-6) and np.all(t[0] >= 0)
            for c, tt in zip(table[0], ts[0]):
                if np.isfinite(c):
                    assert u.T @ tt == pytest.approx(r, abs=1e-6) and tt.sum() == pytest.approx(c)
        else:
            assert cost[0] == math.inf


def test_the_two_tape_device_cannot_bend_down_and_the_four_tape_device_can():
    down = (2000.0, 0.0, -600.0)
    with pytest.raises(PlanInfeasible, match="turn_limit"):
        plan_free_space3d(Problem3D(Pose3D(0, 0, 0, 0, 0), down, make_device("top"), max_turns=6))
    path = plan_free_space3d(Problem3D(Pose3D(0, 0, 0, 0, 0), down, make_device("both"), max_turns=6))
    assert set(path.tapes) & {"lower_left", "lower_right"} and path.points()[-1] == pytest.approx(down, abs=1e-6)


def test_device_from_the_reference_design(reference_path):
    dev = device_from_design(derive(load_design(reference_path)))
    assert dev.names == ("left", "right")
    assert dev.bend_deg(0) == pytest.approx(math.degrees(18.217 * math.pi / 105.0), abs=1e-3)   # paper projection, uncalibrated
    assert dev.spacing_mm == pytest.approx(118.217, abs=1e-3)
    assert dev.body_width_mm == pytest.approx(2 * 105 / math.pi)
    assert device_from_design(derive(load_design(reference_path, {"tape.layers": "both"}))).names == ("left", "right", "lower_right", "lower_left")


def _sampled_gap(points, mesh, step=2.0):
    """Independent clearance: the centreline sampled every ``step`` mm, trimesh's signed distance
    to the mesh (positive inside), minus nothing: the centre's distance to the surface."""
    samples = []
    for a, b in zip(points[:-1], points[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        samples.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    s = np.vstack(samples)
    sd = trimesh.proximity.signed_distance(mesh, s)
    return s, -sd        # distance outside (negative inside)


def test_obstacle_plan_is_clear_by_an_independent_check(tmp_path):
    rock = trimesh.creation.icosphere(subdivisions=2, radius=220.0)
    rock.apply_translation([1700.0, 180.0, 60.0])
    rock.export(tmp_path / "rock.stl")
    (tmp_path / "scene.json").write_text(json.dumps({
        "boxes": [{"name": "block", "min_mm": [800, -170, -170], "max_mm": [1100, 170, 170]}],
        "meshes": [{"name": "rock", "path": "rock.stl"}]}))
    scene = load_scene(tmp_path / "scene.json")
    assert [o.name for o in scene.obstacles] == ["block", "rock"]
    device = make_device("both")
    problem = Problem3D(Pose3D(0, 0, 0, 0, 0), (2600.0, 0.0, 0.0), device, max_turns=6, margin_mm=5.0)
    result = plan3d(problem, scene, max_expansions=400)
    pts = result.path.points()
    assert np.linalg.norm(pts[-1] - np.asarray(problem.goal_xyz)) < 1e-6
    gaps = []
    for ob in scene.obstacles:
        s, d = _sampled_gap(pts, ob.mesh)
        gaps.append(d.min() - device.body_radius_mm)
    # the body keeps the margin from every obstacle; fcl's figure is the sampled one (to sampling error)
    assert min(gaps) > problem.margin_mm
    assert result.min_clearance_mm == pytest.approx(min(gaps), abs=0.5)
    # self-clearance re-checked on samples: points far apart along the body are a body width apart
    s = np.vstack([a + np.linspace(0, 1, 200)[:, None] * (b - a) for a, b in zip(pts[:-1], pts[1:])])
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(s, axis=0), axis=1))])
    for i, j in cKDTree(s).query_pairs(device.body_width_mm):
        assert abs(arc[i] - arc[j]) < 3 * device.body_width_mm
    # the straight body would hit the block
    assert scene.body_clearance_mm(np.array([[0, 0, 0], [2600, 0, 0.0]]), device.body_radius_mm) < 0


def test_fcl_capsule_clearance_against_closed_forms():
    scene = Scene().add_box([100, -50, -50], [200, 50, 50], "b")
    r = 10.0
    # fcl's capsule-box distance is iterative (GJK): exact to about 1e-3 mm
    assert scene.segment_clearance_mm([0, 0, 0], [60, 0, 0], r) == pytest.approx(30.0, abs=1e-3)
    assert scene.segment_clearance_mm([150, 100, 0], [150, 200, 0], r) == pytest.approx(40.0, abs=1e-3)
    assert scene.segment_clearance_mm([0, 0, 0], [150, 0, 0], r) < 0
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=100.0)
    s2 = Scene().add_mesh(sphere, "ball")
    assert s2.segment_clearance_mm([-20, 0, 0], [20, 0, 0], r) < 0        # inside the closed mesh
    assert s2.segment_clearance_mm([300, -50, 0], [300, 50, 0], r) == pytest.approx(190.0, abs=0.2)
    pts = np.array([[0, 0, 0], [500, 0, 0], [500, 100, 0], [0, 100, 0.0]])
    assert self_clearance_mm(pts, 66.8) == pytest.approx(100 - 66.8, abs=1e-6)


def test_scene_errors_name_the_problem(tmp_path):
    open_mesh = trimesh.creation.box(extents=[10, 10, 10])
    open_mesh.update_faces(np.arange(len(open_mesh.faces) - 2))
    open_mesh.export(tmp_path / "open.stl")
    with pytest.raises(Exception, match="not closed"):
        Scene().add_mesh_file(tmp_path / "open.stl")
    (tmp_path / "bad.json").write_text(json.dumps({"boxes": [{"min_mm": [0, 0, 0], "max_mm": [1, -1, 1]}]}))
    with pytest.raises(Exception, match="min_mm < max_mm"):
        load_scene(tmp_path / "bad.json")
    (tmp_path / "keys.json").write_text(json.dumps({"box": []}))
    with pytest.raises(Exception, match="valid keys: boxes, meshes"):
        load_scene(tmp_path / "keys.json")


def test_cli_plans_prints_json_and_draws(tmp_path, capsys):
    png = tmp_path / "plan.png"
    rc = main(["plan3d", "--start=0,0,0,0,0", "--goal=2400,0,0", "--tapes", "both",
               "--box=900,-150,-150,1200,150,150", "--json", "--plot", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["planner"] == "search3d" and out["min_clearance_mm"] > 0
    assert out["centreline"][-1] == pytest.approx([2400, 0, 0], abs=1e-3)
    assert [s["tape"] for s in out["steps"] if s["op"] == "wrinkle"] == out["tapes"]
    assert png.stat().st_size > 20000
    rc = main(["plan3d", "--start=0,0,0,0,-20", "--goal=2000,0,-300", "parts/two-tape-prototype.toml",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["planner"] == "optimal3d" and set(out["tapes"]) <= {"left", "right"}
    assert all(s["side"] == s["tape"] for s in out["steps"] if s["op"] == "wrinkle")


@pytest.mark.parametrize("argv,fragments", [
    (["--start=0,0,0", "--goal=1,2,3"], ["--start", "needs 4 or 5 or 6", "x_mm, y_mm, z_mm, yaw_deg"]),
    (["--start=0,0,0,0,95", "--goal=1000,0,0"], ["start.pitch_deg", "-90 < pitch < 90"]),
    # --tapes goes through the loader, as tape.layers
    (["--start=0,0,0,0,0", "--goal=1000,0,0", "--tapes=four"], ["tape.layers", "'four'", "'top', 'both'"]),
    (["--start=0,0,0,0,0", "--goal=1000,0,0", "--tapes=both", "--max-turns=12"],
     ["max_turns = 12", "tape sequences", "valid: 0..8 for 4 tapes"]),
    (["--start=0,0,0,0,0", "--goal=1000,0,0", "--box=400,-100,-100,600,100,100", "--goal=500,0,0"],
     ["goal = (500, 0, 0)", "touches obstacle '--box 1'"]),
    (["--start=0,0,0,0,0", "--goal=1000,0,0", "--bend=95"], ["bend_deg = 95", "(0, 90) deg"]),
])
def test_cli_bad_input_exits_2_with_a_message(argv, fragments, capsys):
    assert main(["plan3d", *argv]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for f in fragments:
        assert f in err, (f, err)


def test_cli_infeasible_goal_exits_1(capsys):
    assert main(["plan3d", "--start=0,0,0,0,0", "--goal=2000,0,-600", "--max-turns=3"]) == 1
    assert "turn_limit" in capsys.readouterr().err


def test_config_takes_a_3d_plan_made_for_its_design_and_refuses_one_for_another(tmp_path, capsys, reference_path):
    """A 3D plan carries the design hash, the turn model and the wrinkle cycle, and its grows are
    net of the cycle's advance: config takes it for its own design (two tapes, and four with
    tape.layers = both), refuses it for another design, and with --allow-mismatch still refuses a
    four-tape plan's bottom tapes on a two-tape configuration, naming the field and the valid tapes."""
    for layers, goal in (("top", "2000,0,-300"), ("both", "2000,0,-900")):
        assert main(["plan3d", "--start=0,0,0,0,-20", f"--goal={goal}", str(reference_path),
                     "--tapes", layers, "--json"]) == 0
        plan = json.loads(capsys.readouterr().out)
        assert plan["format"] == "vinedesign-plan3d" and plan["tape_layers"] == layers
        dev = derive(load_design(reference_path, [f"tape.layers={layers}"]))
        assert plan["design_hash"] == dev.hash and plan["turn_model"]["id"] == dev.turn_model().id
        assert dev.cycle.fed_mm(plan["steps"]) == pytest.approx(plan["length_mm"], abs=1e-3)
        assert sum(plan["segments_mm"]) == pytest.approx(plan["length_mm"], abs=1e-3)
        (tmp_path / f"{layers}.json").write_text(json.dumps(plan))
        args = ["config", str(reference_path), "--plan", str(tmp_path / f"{layers}.json"), "--out", str(tmp_path / layers)]
        if layers == "top":
            assert main(args) == 0, capsys.readouterr().err
            capsys.readouterr()
            program = json.loads((tmp_path / layers / "program.json").read_text())
            assert [s["side"] for s in program["steps"] if s["op"] == "wrinkle"] == plan["tapes"]
            continue
        assert main(args) == 2
        assert "was made for another design or turn model" in capsys.readouterr().err
        assert main(args + ["--allow-mismatch"]) == 2
        err = capsys.readouterr().err
        assert any(t.startswith("lower_") for t in plan["tapes"])
        assert "plan.steps[" in err and ".tape = 'lower_" in err and "valid: one of left, right" in err
        assert main(args + ["--set", "tape.layers=both"]) == 0, capsys.readouterr().err
        capsys.readouterr()
        program = json.loads((tmp_path / layers / "program.json").read_text())
        assert [s.get("tape", s.get("side")) for s in program["steps"] if s["op"] == "wrinkle"] == plan["tapes"]


def test_the_quick_clear_test_agrees_with_the_clearance(tmp_path):
    rng = np.random.default_rng(9)
    rock = trimesh.creation.icosphere(subdivisions=2, radius=120.0)
    rock.apply_translation([400.0, 0.0, 0.0])
    rock.export(tmp_path / "rock.obj")
    scene = load_scene(tmp_path / "rock.obj")            # a mesh file given as the scene (OBJ)
    scene.add_box([-300, 200, -100], [-100, 400, 100])
    assert [o.name for o in scene.obstacles][0] == "rock.obj"
    for _ in range(300):
        a, b = rng.uniform(-600, 800, 3), rng.uniform(-600, 800, 3)
        margin = float(rng.choice([0.0, 20.0]))
        gap = scene.segment_clearance_mm(a, b, 33.4)
        if abs(gap - margin) > 1e-2:
            assert scene.segment_clear(a, b, 33.4, margin) == (gap > margin)


def test_a_calibration_carries_over_to_the_3d_bends(tmp_path, reference, reference_path, capsys):
    from vinedesign.device import predict_design

    cal_path = tmp_path / "cal.json"
    assert main(["calibrate", "--measurements", "studies/data/synthetic-turns.csv", "--out", str(cal_path)]) == 0
    capsys.readouterr()
    pred = predict_design(reference, calibration=load_calibration(cal_path))
    tm = pred["turn_model"]
    dev = device_from_design(derive(load_design(reference_path)), load_calibration(cal_path))
    c = math.cos(math.radians(45.0))                       # the reference uses the paper's projection
    assert dev.bend_deg(0) == pytest.approx(pred["planar_turn_angle_deg"] / c, abs=1e-9)
    assert dev.bend_deg(0) - dev.bend_deg(3) == pytest.approx(3 * tm["streak_decrement_deg"] / c, abs=1e-9)
    assert tm["streak_decrement_deg"] > 0


@pytest.mark.parametrize("layers,goal", [("top", "1500,300,350"), ("both", "1500,-300,-400")])
def test_the_program_replayed_exactly_grows_the_planned_body(capsys, reference_path, layers, goal):
    """The program's grows are net of the wrinkle cycle: feeding them, and one advance after each
    wrinkle, and replaying the wrinkles in 3D gives the plan's centreline and tip exactly; a
    wrinkle not yet carried past the nip is not in the body."""
    from_cycle = derive(load_design(reference_path, [f"tape.layers={layers}"])).cycle
    assert main(["plan3d", "--start=10,20,30,15,5", f"--goal={goal}", str(reference_path), "--tapes", layers,
                 "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    fed, at, tapes = 0.0, [], []
    for st in plan["steps"]:
        if st["op"] == "grow":
            fed += st["length_mm"]
        else:
            at.append(fed)
            tapes.append(st["tape"])
            fed += from_cycle.advance_of(st["tape"])  # a bottom-station tape's advance is dy longer
    assert fed == pytest.approx(plan["length_mm"], abs=1e-3) and tapes == plan["tapes"]
    # the plan keeps each segment at least the cycle's bound for its pair of tapes
    bounds = from_cycle.segment_bounds_mm(tapes)
    assert all(L >= b - 1e-6 for L, b in zip(plan["segments_mm"], bounds)), (plan["segments_mm"], bounds)
    if layers == "both":
        assert set(tapes) & {"lower_left", "lower_right"}  # the goal below needs the bottom set
    body = replay_plan3d(plan, at, tapes, fed, from_cycle)
    assert np.allclose(body.centreline, plan["centreline"], atol=2e-3)
    assert np.allclose(body.bends_mm, np.cumsum(plan["segments_mm"])[:-1], atol=1e-5)
    early = replay_plan3d(plan, at, tapes, at[-1] + 1.0, from_cycle)  # the last fold is still upstream
    assert len(early.bends_mm) == len(at) - 1
