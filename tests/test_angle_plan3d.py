"""Issue 22 in 3D: the variable-bend free-space planner against an independent exact enumeration
(every tape x level sequence, one HiGHS LP each) and beside the fixed-angle 3D planner."""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest
from scipy.optimize import linprog

from vinedesign.device import derive, load_design
from vinedesign.model import bend3d
from vinedesign.model.angle import planar_levels_deg
from vinedesign.plan3d.angles import bends_of, lower_bound_3d_mm, plan_free_space3d_angles
from vinedesign.plan3d.device import device_from_design
from vinedesign.plan3d.freespace import lower_bounds_mm, plan_free_space3d
from vinedesign.plan3d.path import Pose3D, Problem3D


@pytest.fixture(scope="module")
def setup():
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    dev = derive(design)
    return design, dev, device_from_design(dev), dev.turn_model(None)


def brute(problem, levels, tm, phi, projection, k_max):
    dev = problem.device
    F0 = problem.start.frame()
    d = np.asarray(problem.goal_xyz, float) - problem.start.xyz
    best = math.inf
    T = len(dev.names)
    for k in range(k_max + 1):
        for seq in product(range(T * len(levels)), repeat=k):
            codes = np.array([seq], dtype=np.int64).reshape(1, k)
            tape, bend = bends_of(codes, T, levels, tm, phi, projection, problem.initial_streak, dev.names)
            F = bend3d.frames_along(F0, [dev.psi_deg[j] for j in tape[0]], list(bend[0]))
            U = F[:, :, 0].T
            b = lower_bounds_mm(k, dev.spacing_mm, problem.first_mm, problem.last_mm,
                                [dev.station_offsets[j] for j in tape[0]] if k else None)
            res = linprog(np.ones(k + 1), A_eq=U, b_eq=d, bounds=list(zip(b, [None] * (k + 1))), method="highs")
            if res.status == 0:
                best = min(best, float(res.fun) + problem.turn_weight_mm * k)
    return best


@pytest.mark.parametrize("goal", [(1000.0, 30.0, 30.0), (800.0, -150.0, 300.0)])
def test_variable_bend_3d_optimum_equals_exact_enumeration(setup, goal):
    design, dev, dev3, tm = setup
    problem = Problem3D(Pose3D(0.0, 0.0, 0.0, 0.0), goal, dev3, turn_weight_mm=500.0,
                        first_mm=dev.cycle.first_mm, last_mm=dev.cycle.last_mm).validate()
    levels = planar_levels_deg(design, 8.0)   # 3 levels
    path = plan_free_space3d_angles(problem, levels, tm, design.tape.angle_deg, design.model.planar_projection,
                                    fixed_incumbent=False)
    assert path.stats["proven"], path.stats
    k = path.stats["enumerated_turns"]
    want = brute(problem, levels, tm, design.tape.angle_deg, design.model.planar_projection, k)
    assert path.stats["cost_mm"] == pytest.approx(want, abs=1e-4)
    assert want <= lower_bound_3d_mm(problem, k + 1) + 1e-9
    tip = path.points()[-1]
    assert np.linalg.norm(tip - np.asarray(goal)) < 1e-6
    # and beside the fixed bend: never worse
    fixed = plan_free_space3d(problem)
    assert path.stats["cost_mm"] <= fixed.length_mm + 500.0 * fixed.turns + 1e-6


def test_plan3d_angle_step_to_program(tmp_path):
    """plan3d --angle-step -> config: each wrinkle step's rotation and the pulse it needs."""
    import json

    from conftest import cli_json

    from vinedesign.model.angle import inducer_pulse_us, rotation_for_bend_deg
    over = ["--set", "wrinkle_inducer.rotation_min_deg=5"]
    plan = cli_json(["plan3d", *over, "--start", "0,0,0,0", "--goal", "800,-150,300", "--turn-weight", "500",
                     "--angle-step", "1", "--json"])
    wr = [st for st in plan["steps"] if st["op"] == "wrinkle"]
    assert len({round(st["rotation_deg"], 3) for st in wr}) == 2, wr
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    # uncalibrated (factor 1, no decrement): each bend is its rotation's
    assert [st["rotation_deg"] for st in wr] == pytest.approx(
        [float(rotation_for_bend_deg(design, st["bend_deg"])) for st in wr], abs=1e-6)
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    cli_json(["config", *over, "--plan", str(tmp_path / "plan.json"), "--out", str(tmp_path / "ctl"), "--json"])
    program = json.loads((tmp_path / "ctl" / "program.json").read_text())
    assert [st["inducer_us"] for st in program["steps"] if st["op"] == "wrinkle"] == \
        [float(inducer_pulse_us(design, st["rotation_deg"])) for st in wr]
